"""Joint paths: the level-tool sub-space, vertical approach lines and OMPL transits."""
