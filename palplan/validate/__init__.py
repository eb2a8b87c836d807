"""Checks of a sampled trajectory against the cell's limits and rules."""
