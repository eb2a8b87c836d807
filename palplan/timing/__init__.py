"""Time laws: Ruckig's jerk-limited laws of the vertical lines (line.py) and of the transit
through its vias (joins.py), each candidate fitted within every limit (fit.py), the quickest
collision-free one chosen (motion.py)."""
