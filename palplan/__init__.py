"""palplan: offline trajectory planning and export for a KUKA KR5 R850 palletizing cell."""

__version__ = "0.1.0"

__all__ = ["__version__"]
