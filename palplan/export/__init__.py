"""Writers and readers of palplan's trajectory files."""
