"""The cell description: schema, loading and validation, and the task pattern."""

from palplan.cellfile.load import load_cell
from palplan.cellfile.schema import Cell

__all__ = ["Cell", "load_cell"]
