"""The robot model (pinocchio): FK and Jacobians of the tool frame; the only pinocchio import."""
