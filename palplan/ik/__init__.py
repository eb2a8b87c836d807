"""Inverse kinematics by the report's task-function iteration, used as a solver."""
