"""Time laws: TOPP-RA speed envelope, Ruckig jerk-limited path-parameter profile, checked peaks."""
