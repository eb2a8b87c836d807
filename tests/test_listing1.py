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


def test_a_pallet_beyond_the_arm_is_rejected_as_out_of_reach_with_the_distances(cell_copy, tmp_path, capsys):
    """The pallet moved 0.6 m further: every slot out of reach, said with the wrist point's distance
    from A2 against the arm's reach (0.365 + hypot(0.405, 0.090) = 0.780 m from the spec)."""
    import re

    text = cell_copy.read_text().replace("center_m = [0.0, 0.60, 0.05]", "center_m = [0.0, 1.20, 0.05]")
    cell_copy.write_text(text)
    out = tmp_path / "out"
    assert main(["plan", str(cell_copy), "--out", str(out)]) == 1
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if "release at" in line]
    assert len(lines) == 6
    for line in lines:
        assert "out of the arm's reach" in line and "the arm reaches 0.780 m" in line
        distance = float(re.search(r"the wrist point ([0-9.]+) m from A2", line).group(1))
        assert distance > 0.780
    assert not out.exists() or not any(out.rglob("*"))


def test_a_pick_at_the_edge_of_reach_is_rejected_for_its_vertical_line(cell_copy, tmp_path, capsys):
    """The pick moved to (0.707, 0.398): its grasp is reachable, at 6 mm short of full stretch, but
    2 cm up its vertical line leaves the arm's reach; the error says so with the distances."""
    text = cell_copy.read_text().replace("center_m = [0.69, 0.20, 0.62]", "center_m = [0.707, 0.398, 0.62]")
    cell_copy.write_text(text)
    out = tmp_path / "out"
    assert main(["plan", str(cell_copy), "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert "grasp box 1) approach: the vertical line is unreachable" in err
    assert "beyond the arm's reach: the wrist point" in err and "the arm reaches 0.7799 m" in err
    assert not out.exists() or not any(out.rglob("*"))
