"""The collision world (python-fcl): robot links, gripper, held box, cell and placed boxes."""
