"""Timed motions and dwells joined into one trajectory on the sample clock."""
