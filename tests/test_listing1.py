"""The report's printed cell cannot be reached: rejected, naming each slot and the reason."""

from __future__ import annotations

from palplan.cli import main
from tests.conftest import LISTING1_CELL


def test_listing1_cell_is_rejected_with_the_unreachable_slots(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["plan", str(LISTING1_CELL), "--out", str(out)]) == 1
    err = capsys.readouterr().err
    # stack 1 (pallet y = -0.15) stands at azimuth -176 deg: boxes 1, 3 and 5
    for label in ("box 1 (stack 1, layer 1)", "box 3 (stack 1, layer 2)", "box 5 (stack 1, layer 3)"):
        assert label in err
    assert "stack 2" not in err
    assert "outside A1's range" in err
    assert not out.exists() or not any(out.rglob("*"))
