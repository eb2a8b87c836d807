"""The benchmark's targets file and how the bench holds its figures against it (no plan is run:
the figures are made up, so every status can be reached)."""

from __future__ import annotations

from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from palplan.bench import run as bench
from palplan.bench.targets import MET, NOT_COMPARED, NOT_MET, OUT_OF_REACH, load_targets, target_rows
from palplan.errors import CellError

ROOT = Path(__file__).resolve().parent.parent
TARGETS = ROOT / "cell" / "benchmark.toml"


def figures(duration: float, physical: float = 13.0, with_lines: float = 17.5, controller: float = 64.0,
            wall: float = 1.3, planning: float = 0.05, boxes: int = 6) -> dict:
    """The fields of bench.job_figures that the targets read."""
    return {"trajectory_s": duration, "physical_bound_s": physical, "line_aware_bound_s": with_lines,
            "report_controller": {"total_s": controller}, "boxes": boxes,
            "wall_to_export_s": {"median": wall, "min": wall * 0.9, "max": wall * 1.1},
            "stage_wall_s_median": {"planning": planning}}


def test_the_shipped_targets_are_issue_5s():
    targets = load_targets(TARGETS)
    assert (targets.default_plan_wall_s, targets.planning_stage_wall_s, targets.long_job_wall_s) == (2.0, 0.1, 10.0)
    assert (targets.ratio_to_physical_bound, targets.speedup_vs_report_controller) == (1.25, 4.0)
    on_default = {(o.trajectory_s, o.compared_on) for o in targets.others if o.compared_on == "default"}
    assert on_default == {(20.8, "default"), (19.7, "default"), (25.88, "default"), (165.61, "default")}


def test_wall_times_and_the_planning_stage_are_met_or_not():
    targets = load_targets(TARGETS)
    quick = target_rows(targets, "default", figures(20.0, wall=1.9, planning=0.09), figures(200.0, wall=9.0, boxes=60))
    slow = target_rows(targets, "default", figures(20.0, wall=2.1, planning=0.11), figures(200.0, wall=11.0))
    assert [row.status for row in quick[:3]] == [MET, MET, MET]
    assert [row.status for row in slow[:3]] == [NOT_MET, NOT_MET, NOT_MET]
    assert "60 boxes" in quick[2].target and "<= 10 s" in quick[2].target
    # without the long job, no row for it
    assert len(target_rows(targets, "default", figures(20.0), None)) == len(quick) - 1


def test_a_missed_duration_is_out_of_reach_only_where_the_bound_with_the_lines_is_above_it():
    targets = load_targets(TARGETS)
    # 1.25 x 13 = 16.25 s, 64 / 4 = 16 s
    above = target_rows(targets, "default", figures(21.0, with_lines=17.5), None)
    below = target_rows(targets, "default", figures(21.0, with_lines=15.0), None)
    met = target_rows(targets, "default", figures(15.9, with_lines=15.0), None)
    assert [row.status for row in above[2:4]] == [OUT_OF_REACH, OUT_OF_REACH]
    assert "17.50 s" in above[2].note and "16.25 s" in above[2].note and "16.00 s" in above[3].note
    assert [row.status for row in below[2:4]] == [NOT_MET, NOT_MET]
    assert [row.status for row in met[2:4]] == [MET, MET]


def test_the_other_planners_are_compared_on_their_own_cell_only():
    targets = load_targets(TARGETS)
    others = len(targets.others)
    rows = target_rows(targets, "default", figures(20.0), None)[-others:]
    between = [row for row in rows if row.status != NOT_COMPARED]  # the four measured on the default cell
    assert [row.status for row in between] == [MET, NOT_MET, MET, MET]
    assert "breaks the jerk limit" in between[0].note and "passes every check" in between[0].note
    elsewhere = target_rows(targets, "square_base", figures(10.0), None)[-others:]
    assert {row.status for row in elsewhere} == {NOT_COMPARED}
    assert "'default'" in elsewhere[0].note and "'square_base'" in elsewhere[0].note
    # a cluttered cell is held against roboplan's figure on that cell only
    fence = [row for row in target_rows(targets, "clutter_fence", figures(20.0), None)[-others:]
             if row.status != NOT_COMPARED]
    assert [row.status for row in fence] == [NOT_MET, MET, MET]  # roboplan's own, jerk-limited, level
    assert all("roboplan" in row.target for row in fence)


@settings(max_examples=200, deadline=None)
@given(st.floats(5.0, 60.0), st.floats(4.0, 40.0), st.floats(0.0, 1.0), st.floats(10.0, 200.0))
def test_a_duration_row_says_met_exactly_when_the_duration_is_within_it(duration, physical, share, controller):
    targets = load_targets(TARGETS)
    with_lines = physical + share * (duration - physical) if duration > physical else physical
    rows = target_rows(targets, "default", figures(duration, physical, with_lines, controller), None)
    for row, limit in ((rows[2], 1.25 * physical), (rows[3], controller / 4.0)):
        assert (row.status == MET) == (duration <= limit)
        # out of reach only for a miss that the bound with the lines shows no plan could avoid
        assert (row.status == OUT_OF_REACH) == (duration > limit and with_lines > limit)


OTHER = '[[others]]\nname = "x"\ncompared_on = "default"\ntrajectory_s = {}\nplanning_s = 1\n'
ADDED = f"others[{len(load_targets(TARGETS).others)}]"  # an entry appended to the shipped ones


@pytest.mark.parametrize("edit, field", [
    (lambda text: text.replace("planning_stage_wall_s = 0.100\n", ""), "targets.planning_stage_wall_s"),
    (lambda text: text.replace("default_plan_wall_s = 2.0", "default_plan_wall_s = -1.0"),
     "targets.default_plan_wall_s"),
    (lambda text: text.replace("default_plan_wall_s", "default_plan_wal_s"), "targets.default_plan_wal_s"),
    (lambda text: text + OTHER.format(0), f"{ADDED}.trajectory_s"),
    (lambda text: text + OTHER.format(1) + "planing_s = 2\n", f"{ADDED}.planing_s"),
    (lambda text: "others = 3\n" + text.split("[[others]]")[0], "others"),
])
def test_a_bad_targets_file_names_its_field(tmp_path, edit, field):
    path = tmp_path / "targets.toml"
    path.write_text(edit(TARGETS.read_text()))
    with pytest.raises(CellError) as info:
        load_targets(path)
    assert info.value.path == str(path) and info.value.field == field


def test_the_bench_refuses_a_bad_targets_file_before_it_plans(tmp_path, capsys):
    path = tmp_path / "targets.toml"
    path.write_text("[targets]\n")
    assert bench.main(["--targets", str(path), "--out", str(tmp_path / "out")]) == 2
    assert f"{path}: targets.default_plan_wall_s: missing" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()
