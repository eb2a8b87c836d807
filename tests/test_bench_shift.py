"""The benchmark's production row: the shift's cell, made a shift of hours by --set."""

from __future__ import annotations

from pathlib import Path

from palplan.bench.shift import hours_edits
from palplan.cellfile.load import load_cell

CELL = Path(__file__).resolve().parents[1] / "cell" / "shift.toml"


def test_the_hours_are_the_shift_with_a_duration():
    shift, hours = load_cell(str(CELL)), load_cell(str(CELL), hours_edits(8.0))
    assert hours.production.shift_s == 8 * 3600.0 and hours.production.shift_pallets is None
    assert shift.production.shift_pallets is not None
    # everything else is the shift's own
    assert [s.obstacle for s in hours.production.stations] == [s.obstacle for s in shift.production.stations]
    assert hours.production.arrivals == shift.production.arrivals
    assert len(hours.pallet.slots) == len(shift.pallet.slots)
