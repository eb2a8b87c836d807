"""A production shift planned into one trajectory (cell/shift.toml): the files, their events and
report read back, palplan validate on it and on its mutations, and the shift's rules kept by
trajectories assembled from the same planned motions under other scenarios."""

from __future__ import annotations

import csv
import json
import math
import re
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader

from palplan import __version__
from palplan.cellfile.pattern import slot_supports
from palplan.cli import main
from palplan.export.bundle import planned_files
from palplan.planning.shift import slot_tasks
from palplan.production.report import production_report
from palplan.production.scenario import ListedArrivals, RateArrivals
from palplan.production.timeline import EXCHANGE, NO_BOX, SHEET, WAIT
from palplan.shift_pipeline import ShiftMotions, shift_timeline, shift_trajectory
from palplan.validate.run import check_trajectory
from tests.test_replay_browser import _run as _browse

CELL = Path(__file__).resolve().parents[1] / "cell" / "shift.toml"


@pytest.fixture(scope="module")
def planned(tmp_path_factory):
    """The shift planned once: its result, and its files written into a folder."""
    result, files = planned_files(str(CELL), 1, __version__)
    folder = tmp_path_factory.mktemp("shift")
    for name, data in files.items():
        (folder / name).write_bytes(data)
    return result, folder


def _motions(result) -> ShiftMotions:
    return ShiftMotions(slot_tasks(result.cell), result.shift.states, result.shift.plans, result.motions, None)


def _reschedule(result, **scenario):
    """The same planned motions under another scenario: the timeline, the trajectory, its checks."""
    cell = replace(result.cell, production=replace(result.cell.production, **scenario))
    motions = _motions(result)
    timeline = shift_timeline(cell, motions, result.laws)
    trajectory, _ = shift_trajectory(cell, motions, result.laws, timeline)
    return timeline, trajectory, check_trajectory(result.robot, cell, trajectory)


def _failed(checks) -> list[str]:
    return [c.line() for c in checks if not c.ok]


def _rows(path: Path) -> list[list[float]]:
    with path.open() as handle:
        rows = list(csv.reader(handle))
    return [[float(v) for v in row] for row in rows[1:]]


# --- the shift as planned ------------------------------------------------------------------------

def test_the_shift_is_one_trajectory_from_home_to_home(planned):
    result, folder = planned
    rows = _rows(folder / "trajectory.csv")
    home = result.cell.robot.home
    assert np.allclose(rows[0][1:7], home) and np.allclose(rows[-1][1:7], home)
    record = json.loads((folder / "trajectory.json").read_text())["production"]
    report = record["report"]
    assert report["boxes_placed"] == 36 and report["pallets_completed"] == 6 and report["swaps"] == 5
    assert math.isclose(rows[-1][0], report["span_s"], abs_tol=1e-6)
    assert math.isclose(report["boxes_per_hour"], 36 / report["span_s"] * 3600, rel_tol=1e-5)
    kinds = {e["kind"] for e in record["events"]}
    assert kinds == {"arrival", "wait", "grasp", "release", "swap start", "swap end"}
    assert (folder / "production.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert all(c.ok for c in result.checks)


def test_no_grasp_before_its_box_arrives_at_the_scenarios_times(planned):
    """The arrivals drawn again here, by hand: beat k at k * 60 / rate, plus numpy's uniform
    jitter from default_rng(seed); delayed only while the belt holds queue_max boxes."""
    result, folder = planned
    record = json.loads((folder / "trajectory.json").read_text())["production"]
    arrivals = result.cell.production.arrivals
    assert isinstance(arrivals, RateArrivals)
    boxes = record["boxes"]
    late = np.random.default_rng(arrivals.seed).uniform(0.0, arrivals.jitter_s, len(boxes))
    releases = [b["release_s"] for b in boxes]
    for k, box in enumerate(boxes):
        due = k * 60.0 / arrivals.rate_per_min + late[k]
        assert math.isclose(box["due_s"], due, abs_tol=1e-6)
        ahead = k - result.cell.production.queue_max  # the belt advances as that box is released
        room = releases[ahead] if ahead >= 0 and releases[ahead] is not None else 0.0
        if box["arrival_s"] is not None:
            assert math.isclose(box["arrival_s"], max(due, room), abs_tol=1e-6)
        if box["grasp_s"] is not None:
            assert box["grasp_s"] >= box["arrival_s"] - 1e-9
    # the CSV's box column says the same: each box taken no earlier than its arrival
    rows = _rows(folder / "trajectory.csv")
    column = [int(r[-1]) for r in rows]
    first_held = {}
    for row, box in zip(rows, column):
        if box >= 0 and box not in first_held:
            first_held[box] = row[0]
    assert all(first_held[b] >= boxes[b]["arrival_s"] - 1e-9 for b in first_held)


def test_layer_two_is_turned_and_neighbours_are_10_mm_apart(planned):
    result, folder = planned
    events = json.loads((folder / "trajectory.json").read_text())["events"]
    releases = [e for e in events if e["kind"] == "release"]
    per_pallet = len(result.cell.pallet.slots)

    def yaw(event) -> float:
        w, x, y, z = event["box_pose"]["quaternion_wxyz"]
        return math.degrees(math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))) % 180.0

    for pallet in range(6):
        layer = [releases[pallet * per_pallet + k] for k in range(per_pallet)]
        assert math.isclose(yaw(layer[0]), yaw(layer[1]), abs_tol=1e-6)
        turned = abs(yaw(layer[2]) - yaw(layer[0])) % 180.0
        assert math.isclose(turned, 90.0, abs_tol=1e-6)  # layer 2 across layer 1
        a, b = (np.array(layer[k]["box_pose"]["position_m"]) for k in (0, 1))
        width = float(result.cell.box.size[1])
        assert math.isclose(float(np.linalg.norm(a - b)) - width, 0.010, abs_tol=1e-9)
    # the layer-2 boxes stand on both boxes below them
    assert all(len(s) == 2 for s, slot in zip(slot_supports(result.cell.pallet, result.cell.box.size),
                                               result.cell.pallet.slots) if slot.layer == 1)
    clearance = next(c for c in result.checks if c.name == "clearance")
    assert clearance.ok and clearance.worst >= 0.010 - 1e-9


def test_the_mcap_shows_arrivals_swaps_and_boxes_leaving_with_their_pallet(planned):
    _, folder = planned
    messages: dict[str, list[bytes]] = {}
    with (folder / "trajectory.mcap").open("rb") as handle:
        for _, channel, message in make_reader(handle).iter_messages():
            messages.setdefault(channel.topic, []).append(message.data)
    events = b"".join(messages["/events"])
    assert b"arrives on the belt" in events and b"taken away" in events and b"wait (no box)" in events
    # box 1 is shown at the pick, held, on its pallet, and deleted when its pallet is taken away
    assert sum(1 for data in messages["/cell/boxes"] if b"box/1\x00" in data or b"box/1\"" in data
               or b"box/1" in data) >= 3


# --- palplan validate ----------------------------------------------------------------------------

def test_the_shift_validates_and_a_grasp_moved_before_its_arrival_fails(planned, tmp_path, capsys):
    result, folder = planned
    assert main(["validate", str(folder / "trajectory.csv"), "--cell", str(CELL)]) == 0
    assert main(["validate", str(folder / "trajectory.json")]) == 0
    capsys.readouterr()
    record = json.loads((folder / "trajectory.json").read_text())["production"]
    arrivals = {e["box"]: e["t"] for e in record["events"] if e["kind"] == "arrival"}
    grasps = {e["box"]: e["t"] for e in record["events"] if e["kind"] == "grasp"}
    # a wait long enough that, taken out, its box's grasp comes a clear 0.1 s before the box arrives
    wait = next(e for e in record["events"] if e["kind"] == "wait" and e["cause"] == NO_BOX and e["t"] > 5.0
                and grasps[e["box"]] - (e["until"] - e["t"]) < arrivals[e["box"]] - 0.1)
    rows = _rows(folder / "trajectory.csv")
    period = result.cell.motion.sample_period
    first, last = round(wait["t"] / period) + 1, round(wait["until"] / period)
    cut = rows[:first] + rows[last:]  # the wait taken out: what follows comes earlier
    for k, row in enumerate(cut):
        row[0] = k * period
    path = tmp_path / "early.csv"
    _write(path, folder / "trajectory.csv", cut)
    assert main(["validate", str(path), "--cell", str(CELL)]) == 1
    out = capsys.readouterr().out
    assert "FAIL  shift: grasp after arrival" in out


@pytest.mark.parametrize("swap_index, into_s", [(0, None), (1, 0.2)])
def test_a_sample_pushed_into_a_station_during_its_swap_fails(planned, tmp_path, capsys, swap_index, into_s):
    """Samples over the station being exchanged: in the middle of its swap, or just after it
    began (at station 2, as the robot comes back from the ready pose)."""
    result, folder = planned
    record = json.loads((folder / "trajectory.json").read_text())
    swap = record["production"]["swaps"][swap_index]
    station = swap["station"]
    # a configuration over that station: the robot at one of its releases
    release = next(e for e in record["events"] if e["kind"] == "release"
                   and record["production"]["boxes"][e["box"]]["station"] == station)
    rows = _rows(folder / "trajectory.csv")
    period = result.cell.motion.sample_period
    over = rows[round(release["time_s"] / period)][1:7]
    at = swap["start_s"] + into_s if into_s is not None else (swap["start_s"] + swap["end_s"]) / 2.0
    for k in range(round(at / period), round(at / period) + 5):
        rows[k][1:7] = over
    path = tmp_path / "pushed.csv"
    _write(path, folder / "trajectory.csv", rows)
    assert main(["validate", str(path), "--cell", str(CELL)]) == 1
    out = capsys.readouterr().out
    line = next(x for x in out.splitlines() if "shift: stations closed during swaps" in x)
    assert "FAIL" in line and "keep_out_" in line


def test_a_shift_of_a_duration_plans_with_a_swap_running_at_its_end(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["plan", str(CELL), "--set", "production.shift_s=60", "--out", str(out), "--quiet"]) == 0
    folder = out / "shift"
    record = json.loads((folder / "trajectory.json").read_text())
    span = record["production"]["report"]["span_s"]
    assert span >= 60.0 and any(s["end_s"] > span for s in record["production"]["swaps"])
    capsys.readouterr()
    assert main(["validate", str(folder / "trajectory.csv"), "--cell", str(CELL),
                 "--set", "production.shift_s=60"]) == 0
    # cut short, at rest at the ready pose: not the whole shift
    rows = _rows(folder / "trajectory.csv")
    wait = next(e for e in record["production"]["events"] if e["kind"] == "wait" and 30.0 < e["t"] < 55.0)
    cut = rows[:round(wait["t"] / 0.004) + 2]
    path = tmp_path / "cut.csv"
    _write(path, folder / "trajectory.csv", cut)
    capsys.readouterr()
    assert main(["validate", str(path), "--cell", str(CELL), "--set", "production.shift_s=60"]) == 1
    assert "FAIL  shift: whole and accounted for" in capsys.readouterr().out


def _write(path: Path, original: Path, rows: list[list[float]]) -> None:
    header = original.read_text().splitlines()[0]
    lines = [header] + [",".join(repr(v) if i < len(row) - 1 else str(int(v)) for i, v in enumerate(row))
                        for row in rows]
    path.write_text("\n".join(lines) + "\n")


# --- the same motions under other scenarios ------------------------------------------------------

def test_gaps_longer_than_a_cycle_make_the_robot_wait_for_each_box(planned):
    result, _ = planned
    times = tuple(12.0 * k for k in range(13))  # 12 s apart, the cycle about 4 s
    timeline, trajectory, checks = _reschedule(result, arrivals=ListedArrivals(times), shift_pallets=1)
    assert not _failed(checks)
    waits = [s for s in timeline.spans if s.kind == WAIT]
    # a wait before every box but the first (due at 0, the robot not yet at the ready pose)
    assert len([s for s in waits if s.what == NO_BOX]) >= 5 and all(s.what == NO_BOX for s in waits)
    for box in timeline.boxes:
        if box.grasp_s is not None:
            assert box.arrival_s == box.due_s and box.grasp_s >= box.arrival_s


def test_gaps_shorter_than_a_cycle_fill_the_queue_and_the_robot_works_on(planned):
    result, _ = planned
    timeline, _, checks = _reschedule(result, arrivals=RateArrivals(30.0, 0.0, 1), shift_pallets=1)
    assert not _failed(checks)
    first_grasp = min(b.grasp_s for b in timeline.boxes if b.grasp_s is not None)
    later = [s for s in timeline.spans if s.kind == WAIT and s.what == NO_BOX and s.start_s > first_grasp]
    assert not later  # after the first box, never waiting for one
    assert max(step.boxes for step in timeline.queue) == result.cell.production.queue_max
    delayed = [b for b in timeline.boxes if b.delay_s > 0]
    assert delayed  # the full belt held boxes back
    report = production_report(timeline)
    assert report["queue"]["arrivals_delayed"] == len(delayed) and report["queue"]["full_s"] > 0


def test_one_station_waits_out_each_swap_and_two_do_not(planned, tmp_path):
    result, _ = planned
    two, _, checks = _reschedule(result, swap_s=20.0, shift_pallets=2)  # shorter than a pallet's work
    assert not _failed(checks)
    assert not [s for s in two.spans if s.kind == WAIT and s.what == EXCHANGE]
    single = tmp_path / "single.toml"
    (tmp_path / "kr5_r850.urdf").write_bytes((CELL.parent / "kr5_r850.urdf").read_bytes())
    text = CELL.read_text()
    cut = text.index("[[production.stations]]")
    single.write_text(text[:cut] + "\n")  # no stations: the cell's pallet is the one station
    one_result, _ = planned_files(str(single), 1, __version__, edits={"production.shift_pallets": 2,
                                                                      "production.swap_s": 30.0})
    one = one_result.shift.timeline
    exchange = [s for s in one.spans if s.kind == WAIT and s.what == EXCHANGE]
    assert len(one.swaps) == 1 and exchange
    swap = one.swaps[0]
    # no box placed during the swap, and the robot is back at work right after it
    assert not [b for b in one.boxes if b.release_s is not None and swap.start_s < b.release_s < swap.end_s]
    assert math.isclose(exchange[-1].end_s, swap.end_s, abs_tol=result.cell.motion.sample_period)
    assert all(c.ok for c in one_result.checks)


def test_slip_sheets_are_waits_after_their_layers(planned):
    result, _ = planned
    timeline, _, checks = _reschedule(result, sheet_s=(2.0, 0.0, 3.0), shift_pallets=1)
    assert not _failed(checks)
    sheets = [s for s in timeline.spans if s.kind == WAIT and s.what == SHEET]
    assert [round(s.duration_s, 3) for s in sheets] == [2.0, 3.0]  # after layers 1 and 3


def test_the_replay_page_shows_the_shifts_events(planned, chromium, tmp_path):
    _, folder = planned
    run = _browse(chromium, tmp_path, (folder / "replay.html").as_uri() + "#selftest", "--dump-dom")
    found = re.search(r'<pre id="selftest-result">(.*?)</pre>', run.stdout, re.S)
    assert found, run.stderr[-2000:]
    result = json.loads(found.group(1).replace("&quot;", '"').replace("&amp;", "&"))
    assert result["errors"] == []
    events = json.loads((folder / "trajectory.json").read_text())["production"]["events"]
    shown = [e for e in events if e["t"] <= result["sliderTime"] + 1e-9][-1]
    assert result["event"].startswith(shown["text"])


def test_a_shift_takes_no_pallets_option(tmp_path, capsys):
    assert main(["plan", str(CELL), "--pallets", "2", "--out", str(tmp_path / "out")]) == 2
    assert "--pallets" in capsys.readouterr().err
