"""The benchmark's production row: its cell of hours is the shift's cell with a duration."""

from __future__ import annotations

from pathlib import Path

import pytest

from palplan.bench.shift import hours_cell
from palplan.cellfile.load import load_cell

CELL = Path(__file__).resolve().parents[1] / "cell" / "shift.toml"


def test_the_hours_cell_is_the_shift_with_a_duration(tmp_path):
    copy = hours_cell(str(CELL), 8.0, tmp_path)
    shift, hours = load_cell(str(CELL)), load_cell(str(copy))
    assert hours.production.shift_s == 8 * 3600.0 and hours.production.shift_pallets is None
    assert shift.production.shift_pallets is not None
    # everything else is the shift's own
    assert [s.obstacle for s in hours.production.stations] == [s.obstacle for s in shift.production.stations]
    assert hours.production.arrivals == shift.production.arrivals
    assert len(hours.pallet.slots) == len(shift.pallet.slots)


def test_a_cell_without_a_shift_of_pallets_is_refused(tmp_path):
    with pytest.raises(ValueError, match="shift_pallets"):
        hours_cell(str(CELL.parent / "default.toml"), 1.0, tmp_path)
