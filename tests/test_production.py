"""Production shifts: the [production] scenario as read, and the scheduler's timeline on made-up
motion times (no planning)."""

from __future__ import annotations

import math
import shutil

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from palplan.cellfile import load_cell
from palplan.cli import main
from palplan.errors import CellError
from palplan.production.arrivals import arrival_times_s
from palplan.production.checks import timeline_problems
from palplan.production.inputs import CycleTimes, ShiftRules, SlotMotions
from palplan.production.plot import production_png
from palplan.production.report import production_report, report_lines
from palplan.production.rules import shift_rules
from palplan.production.scenario import ListedArrivals, RateArrivals
from palplan.production.scheduler import schedule
from palplan.production.timeline import (
    CARRY,
    DWELL,
    EXCHANGE,
    GRASP,
    MOVE,
    NO_BOX,
    READY_TO_GRASP,
    RELEASE_TO_READY,
    SHEET,
    WAIT,
    WAIT_CAUSES,
    Timeline,
)
from tests.conftest import DEFAULT_CELL, ROOT

SHIFT_CELL = ROOT / "cell" / "shift.toml"
TOLERANCE_S = 1e-9

# made-up motion times (s), about the default cell's
READY_TO_GRASP_S = 0.5
DWELL_S = 0.2
CARRY_S = 1.0
TO_GRASP_S = 0.8
TO_READY_S = 0.6
# one box straight after another: from a release to the next release
CYCLE_S = TO_GRASP_S + DWELL_S + CARRY_S + DWELL_S


def _cycle(stations: int = 1, per_pallet: int = 2, period_s: float = 0.0) -> CycleTimes:
    slot = SlotMotions(carry_s=CARRY_S, release_to_grasp_s=TO_GRASP_S, release_to_ready_s=TO_READY_S)
    return CycleTimes(ready_to_grasp_s=READY_TO_GRASP_S, dwell_s=DWELL_S,
                      slots=tuple((slot,) * per_pallet for _ in range(stations)), sample_period_s=period_s)


def _rules(arrivals_s, *, queue_max: int = 10, stations: int = 1, slot_layers=(0, 0), sheet_s=None,
           swap_s: float = 0.0, shift_pallets: int | None = 1, shift_s: float | None = None) -> ShiftRules:
    layers = slot_layers[-1] + 1
    return ShiftRules(arrivals_s=tuple(arrivals_s), queue_max=queue_max, stations=stations,
                      slot_layers=tuple(slot_layers), sheet_s=tuple(sheet_s or (0.0,) * layers), swap_s=swap_s,
                      shift_pallets=None if shift_s is not None else shift_pallets, shift_s=shift_s)


def _waits(timeline: Timeline, cause: str) -> list:
    return [s for s in timeline.spans if s.kind == WAIT and s.what == cause]


def _grasps(timeline: Timeline) -> list[float]:
    return [b.grasp_s for b in timeline.boxes if b.grasp_s is not None]


# --- the scheduler ------------------------------------------------------------------------------

def test_a_small_shift_by_hand():
    """Two boxes, 10 s apart, on one pallet of two: every span and figure worked out by hand."""
    timeline = schedule(_rules([0.0, 10.0]), _cycle())
    assert [(s.kind, s.what, round(s.start_s, 9), round(s.end_s, 9)) for s in timeline.spans] == [
        (MOVE, READY_TO_GRASP, 0.0, 0.5), (DWELL, GRASP, 0.5, 0.7), (MOVE, CARRY, 0.7, 1.7),
        (DWELL, "release", 1.7, 1.9), (MOVE, RELEASE_TO_READY, 1.9, 2.5), (WAIT, NO_BOX, 2.5, 10.0),
        (MOVE, READY_TO_GRASP, 10.0, 10.5), (DWELL, GRASP, 10.5, 10.7), (MOVE, CARRY, 10.7, 11.7),
        (DWELL, "release", 11.7, 11.9), (MOVE, RELEASE_TO_READY, 11.9, 12.5)]
    report = production_report(timeline)
    assert report["span_s"] == 12.5 and report["boxes_placed"] == 2
    assert report["boxes_per_hour"] == pytest.approx(2 / 12.5 * 3600)
    assert report["cases_per_min"] == pytest.approx(2 / 12.5 * 60)
    assert report["utilisation"] == pytest.approx(5.0 / 12.5)
    assert report["idle_s"] == {NO_BOX: 7.5, EXCHANGE: 0.0, SHEET: 0.0}
    assert report["time_per_box_s"] == pytest.approx(6.25)
    assert report["queue"] == {"longest_boxes": 1, "mean_boxes": pytest.approx(1.0 / 12.5), "full_s": 0.0,
                               "arrivals_delayed": 0, "delay_total_s": 0.0}
    assert report["pallets_completed"] == 1 and report["boxes_left_on_belt"] == 0
    assert len(report_lines(report)) == 5


def test_arrivals_further_apart_than_a_cycle_make_the_robot_wait_for_each_box():
    arrivals = [0.0, 6.0, 12.0, 18.0]
    timeline = schedule(_rules(arrivals, slot_layers=(0, 0, 1, 1)), _cycle(per_pallet=4))
    waits = _waits(timeline, NO_BOX)
    assert len(waits) == 3  # before each box after the first, at the ready pose
    for box in timeline.boxes:
        assert box.grasp_s == pytest.approx(box.arrival_s + READY_TO_GRASP_S)  # it goes once the box is there
    assert [w.box for w in waits] == [1, 2, 3]
    assert all(w.end_s == pytest.approx(a) for w, a in zip(waits, arrivals[1:]))
    assert not timeline_problems(timeline)


def test_arrivals_closer_than_a_cycle_grow_the_queue_and_the_robot_works_without_pause():
    arrivals = [0.5 * k for k in range(8)]
    timeline = schedule(_rules(arrivals, slot_layers=(0, 0, 1, 1, 2, 2, 3, 3), sheet_s=(0.0,) * 4),
                        _cycle(per_pallet=8))
    assert not [s for s in timeline.spans if s.kind == WAIT]
    # straight from each release to the next grasp: one cycle per box
    grasps = _grasps(timeline)
    assert all(b - a == pytest.approx(CYCLE_S) for a, b in zip(grasps, grasps[1:]))
    report = production_report(timeline)
    assert report["utilisation"] == pytest.approx(1.0)
    assert report["queue"]["longest_boxes"] > 3 and report["queue"]["arrivals_delayed"] == 0


def test_a_full_queue_delays_arrivals_and_the_report_says_so():
    arrivals = [0.5 * k for k in range(6)]
    timeline = schedule(_rules(arrivals, queue_max=2, slot_layers=(0, 0, 1, 1, 2, 2)), _cycle(per_pallet=6))
    delayed = [b for b in timeline.boxes if b.delay_s > 0]
    assert delayed
    for box in delayed:  # it joins the belt when the box two ahead of it is released: the belt advances
        assert box.arrival_s == pytest.approx(timeline.boxes[box.index - 2].release_s)
    assert max(step.boxes for step in timeline.queue) == 2
    report = production_report(timeline)
    assert report["queue"]["arrivals_delayed"] == len(delayed)
    assert report["queue"]["delay_total_s"] == pytest.approx(sum(b.arrival_s - b.due_s for b in delayed))
    assert report["queue"]["full_s"] > 0
    assert not timeline_problems(timeline)


def test_with_one_station_a_swap_pauses_stacking_for_its_duration():
    swap_s = 30.0
    arrivals = [0.5 * k for k in range(6)]
    timeline = schedule(_rules(arrivals, shift_pallets=2, swap_s=swap_s), _cycle())
    (swap,) = timeline.swaps
    (wait,) = _waits(timeline, EXCHANGE)
    assert wait.duration_s == pytest.approx(swap_s) and wait.start_s == pytest.approx(swap.start_s)
    last_release = timeline.boxes[1].release_s + DWELL_S
    assert swap.start_s == pytest.approx(last_release + TO_READY_S)  # once the robot is out
    assert timeline.boxes[2].grasp_s == pytest.approx(swap.end_s + READY_TO_GRASP_S)
    assert timeline.pallets_completed == 2 and not timeline_problems(timeline)


def test_with_two_stations_the_robot_stacks_on_one_while_the_other_is_exchanged():
    arrivals = [0.5 * k for k in range(8)]
    rules = _rules(arrivals, stations=2, shift_pallets=4, swap_s=2.5)  # a swap shorter than a pallet's fill
    timeline = schedule(rules, _cycle(stations=2))
    assert not _waits(timeline, EXCHANGE)
    grasps = _grasps(timeline)
    assert all(b - a == pytest.approx(CYCLE_S) for a, b in zip(grasps, grasps[1:]))  # no pause at all
    assert [b.station for b in timeline.boxes[:8]] == [0, 0, 1, 1, 0, 0, 1, 1]
    assert [(s.station, s.pallet) for s in timeline.swaps] == [(0, 0), (1, 1), (0, 2)]  # not the last
    carries = [s for s in timeline.spans if s.what == CARRY]
    first = timeline.swaps[0]
    assert any(c.station == 1 and c.start_s < first.end_s and c.end_s > first.start_s for c in carries)
    assert not timeline_problems(timeline)
    # a swap longer than a pallet's fill: the robot waits the rest of it out
    slow = schedule(_rules(arrivals, stations=2, shift_pallets=4, swap_s=20.0), _cycle(stations=2))
    assert _waits(slow, EXCHANGE) and not timeline_problems(slow)


def test_slip_sheets_add_their_waits_after_each_layer():
    arrivals = [0.5 * k for k in range(6)]
    layers = (0, 0, 1, 1, 2, 2)
    plain = schedule(_rules(arrivals, slot_layers=layers), _cycle(per_pallet=6))
    sheeted = schedule(_rules(arrivals, slot_layers=layers, sheet_s=(2.0, 3.0, 0.0)), _cycle(per_pallet=6))
    waits = _waits(sheeted, SHEET)
    assert [w.duration_s for w in waits] == pytest.approx([2.0, 3.0])
    assert [w.box for w in waits] == [1, 3]  # after the last box of layers 1 and 2
    # each sheet: to the ready pose and back instead of straight on, and the wait
    detour = TO_READY_S + READY_TO_GRASP_S - TO_GRASP_S
    assert sheeted.span_s - plain.span_s == pytest.approx(2.0 + 3.0 + 2 * detour)
    assert production_report(sheeted)["idle_s"][SHEET] == pytest.approx(5.0)


def test_a_shift_of_a_duration_takes_no_box_after_its_end():
    arrivals = [1.0 * k for k in range(40)]
    timeline = schedule(_rules(arrivals, shift_s=10.0, slot_layers=(0, 0, 1, 1)), _cycle(per_pallet=4))
    assert all(g <= 10.0 for g in _grasps(timeline))
    starts = [s.start_s for s in timeline.spans if s.what in (READY_TO_GRASP, "release->grasp")]
    assert all(t < 10.0 for t in starts)
    assert timeline.span_s >= 10.0 and timeline.infeed_end_s == 10.0
    assert len(timeline.arrived) == 11  # 0 s to 10 s, or the queue's limit
    assert timeline.left_on_belt == len(timeline.arrived) - len(timeline.placed) > 0
    assert not timeline_problems(timeline)


def test_waits_end_on_the_trajectory_clock():
    period = 0.004
    arrivals = [0.0, 3.3333, 7.0001]
    timeline = schedule(_rules(arrivals, shift_pallets=2, swap_s=1.2345), _cycle(period_s=period))
    for span in timeline.spans:
        assert span.end_s / period == pytest.approx(round(span.end_s / period), abs=1e-6)
    assert not timeline_problems(timeline)


def test_inputs_it_cannot_use_are_named():
    with pytest.raises(ValueError, match="queue_max"):
        schedule(_rules([0.0], queue_max=0), _cycle())
    with pytest.raises(ValueError, match="2 stations, 1 in the cycle"):
        schedule(_rules([0.0], stations=2), _cycle())
    with pytest.raises(ValueError, match="arrivals_s"):
        schedule(_rules([1.0, 0.5]), _cycle())


def test_the_plot_draws(tmp_path):
    arrivals = [0.7 * k for k in range(20)]
    timeline = schedule(_rules(arrivals, queue_max=3, stations=2, shift_pallets=4, swap_s=4.0,
                               sheet_s=(1.0, 0.0), slot_layers=(0, 0, 1, 1)), _cycle(stations=2, per_pallet=4))
    png = production_png(timeline)
    assert png.startswith(b"\x89PNG")


@st.composite
def _shifts(draw):
    boxes = draw(st.integers(1, 30))
    gaps = draw(st.lists(st.floats(0.01, 8.0), min_size=boxes, max_size=boxes))
    first = draw(st.floats(0.0, 5.0))
    arrivals = [first + sum(gaps[:k]) for k in range(boxes)]
    layers = draw(st.integers(1, 3))
    per_layer = draw(st.integers(1, 3))
    slot_layers = tuple(layer for layer in range(layers) for _ in range(per_layer))
    stations = draw(st.integers(1, 3))
    period = draw(st.sampled_from([0.0, 0.004]))
    durations = st.floats(0.0, 3.0) if period == 0 else st.integers(0, 750).map(lambda n: n * 0.004)
    slots = tuple(tuple(SlotMotions(draw(durations), draw(durations), draw(durations)) for _ in slot_layers)
                  for _ in range(stations))
    cycle = CycleTimes(ready_to_grasp_s=draw(durations), dwell_s=draw(durations), slots=slots,
                       sample_period_s=period)
    duration = draw(st.booleans())
    rules = ShiftRules(arrivals_s=tuple(arrivals), queue_max=draw(st.integers(1, 5)), stations=stations,
                       slot_layers=slot_layers, sheet_s=tuple(draw(st.floats(0.0, 4.0)) for _ in range(layers)),
                       swap_s=draw(st.floats(0.0, 30.0)),
                       shift_pallets=None if duration else draw(st.integers(1, 4)),
                       shift_s=draw(st.floats(0.5, 120.0)) if duration else None)
    return rules, cycle


@settings(max_examples=300, deadline=None)
@given(_shifts())
def test_every_shift_keeps_the_rules(shift):
    rules, cycle = shift
    timeline = schedule(rules, cycle)
    # no grasp precedes its box's arrival, nor an arrival its due time
    for box in timeline.boxes:
        if box.grasp_s is not None:
            assert box.arrival_s is not None and box.grasp_s >= box.arrival_s - TOLERANCE_S
        if box.arrival_s is not None:
            assert box.arrival_s >= box.due_s - TOLERANCE_S
    # the queue never exceeds queue_max: counted from the boxes, at every arrival
    for box in timeline.arrived:
        on_belt = sum(1 for b in timeline.arrived if b.arrival_s <= box.arrival_s
                      and (b.grasp_s is None or b.grasp_s > box.arrival_s))
        assert on_belt <= rules.queue_max
    assert all(0 <= step.boxes <= rules.queue_max for step in timeline.queue)
    # every arrived box is placed or left on the belt; every placed box had arrived
    placed = [b for b in timeline.boxes if b.release_s is not None]
    assert all(b.arrival_s is not None for b in placed)
    assert len(placed) + timeline.left_on_belt == len(timeline.arrived)
    # the robot's busy time and its waits fill the shift's span, one after another
    busy = sum(s.duration_s for s in timeline.spans if s.kind in (MOVE, DWELL))
    waits = sum(s.duration_s for s in timeline.spans if s.kind == WAIT)
    assert busy + waits == pytest.approx(timeline.span_s, abs=1e-6)
    assert all(s.what in WAIT_CAUSES for s in timeline.spans if s.kind == WAIT)
    assert not timeline_problems(timeline)
    if rules.shift_pallets is not None and len(rules.arrivals_s) >= rules.shift_pallets * rules.boxes_per_pallet:
        assert timeline.pallets_completed == rules.shift_pallets
    report = production_report(timeline)
    assert report["busy_s"] + sum(report["idle_s"].values()) == pytest.approx(report["span_s"], abs=1e-5)


# --- arrivals -----------------------------------------------------------------------------------

def test_jittered_arrivals_are_the_same_for_a_seed_and_keep_their_order():
    rate = RateArrivals(rate_per_min=20.0, jitter_s=2.9, seed=7)
    times = arrival_times_s(rate, 200)
    assert times == arrival_times_s(rate, 200)
    assert times[:50] == arrival_times_s(rate, 50)  # the first boxes whatever the count
    assert times != arrival_times_s(RateArrivals(20.0, 2.9, 8), 200)
    assert all(b > a for a, b in zip(times, times[1:]))
    assert all(k * 3.0 <= t < k * 3.0 + 2.9 for k, t in enumerate(times))
    assert arrival_times_s(ListedArrivals((0.0, 1.0, 4.0)), 2) == (0.0, 1.0)


# --- the scenario in the cell file ----------------------------------------------------------------

@pytest.fixture
def shift_copy(tmp_path):
    """A writable copy of cell/shift.toml and its URDF."""
    shutil.copy(SHIFT_CELL, tmp_path / "shift.toml")
    shutil.copy(ROOT / "cell" / "kr5_r850.urdf", tmp_path / "kr5_r850.urdf")
    return tmp_path / "shift.toml"


def test_the_shift_cell_loads_and_the_default_cell_has_no_shift():
    assert load_cell(DEFAULT_CELL).production is None
    cell = load_cell(SHIFT_CELL)
    scenario = cell.production
    assert scenario is not None and [s.obstacle for s in scenario.stations] == ["pallet", "pallet_2"]
    assert scenario.shift_pallets == 6 and scenario.shift_s is None and scenario.queue_max == 3
    assert isinstance(scenario.arrivals, RateArrivals)
    assert scenario.queue_centers_m[1].tolist() == pytest.approx([0.69, 0.67, 0.62])  # 0.42 m box + 0.05 m gap
    assert scenario.stations[1].keep_out_max_m.tolist() == pytest.approx([0.3, -0.3, 1.1])
    rules = shift_rules(scenario, (0, 0, 1, 1, 2, 2))
    assert len(rules.arrivals_s) == 6 * 6 + 3  # the shift's boxes and a full belt
    cycle = CycleTimes(READY_TO_GRASP_S, DWELL_S, tuple((SlotMotions(1.2, 1.1, 0.9),) * 6 for _ in range(2)))
    assert not timeline_problems(schedule(rules, cycle))


def test_one_station_is_the_cells_pallet_by_default(shift_copy):
    text = shift_copy.read_text()
    shift_copy.write_text(text[:text.index("[[production.stations]]")])
    (station,) = load_cell(shift_copy).production.stations
    assert station.obstacle == "pallet"


def test_set_edits_the_scenario_as_any_field(shift_copy):
    cell = load_cell(shift_copy, {"production.swap_s": 35.0, "production.seed": 3})
    assert cell.production.swap_s == 35.0 and cell.production.arrivals.seed == 3


def _replace(path, old: str, new: str) -> None:
    text = path.read_text()
    assert old in text
    path.write_text(text.replace(old, new, 1))


_RATE = "rate_per_min = 14.0"
_STATION_2 = 'obstacle = "pallet_2"'


@pytest.mark.parametrize("old,new,field", [
    (_RATE, "rate_per_min = 0.0", "production.rate_per_min"),
    (_RATE, "rate_per_min = -4.0", "production.rate_per_min"),
    ("jitter_s = 1.5", "jitter_s = 4.5", "production.jitter_s"),
    ("queue_max = 3", "queue_max = 0", "production.queue_max"),
    ("queue_max = 3", "queue_max = 4", "production.queue_max"),  # the 4th box off the belt
    ("queue_gap_m = 0.05", "queue_gap_m = -0.05", "production.queue_gap_m"),
    (_STATION_2, 'obstacle = "pallet_3"', "production.stations[1].obstacle"),
    (_STATION_2, 'obstacle = "pallet"', "production.stations[1].obstacle"),
    (_STATION_2, 'obstacle = "conveyor"', "production.stations[1].obstacle"),
    ("center_m = [0.0, -0.60, 0.05]", "center_m = [0.0, -0.35, 0.05]", "production.stations[1].obstacle"),
    ("swap_s = 20.0", "swap_seconds = 20.0", "production.swap_s"),  # missing: the file has swap_seconds
    ("swap_s = 20.0", "swap_s = 20.0\nswap_minutes = 1", "production.swap_minutes"),  # unknown
    ("swap_s = 20.0", "swap_s = -1.0", "production.swap_s"),
    ("swap_keep_out_height_m = 1.0", "swap_keep_out_height_m = 0.3", "production.swap_keep_out_height_m"),
    ("shift_pallets = 6", "shift_pallets = 0", "production.shift_pallets"),
    ("shift_pallets = 6", "shift_pallets = 20000", "production.shift_pallets"),
    ("shift_pallets = 6", "shift_pallets = 6\nshift_s = 600.0", "production.shift_pallets"),
    ("shift_pallets = 6", "shift_s = 1e6", "production.shift_s"),
    ("# sheet_s = [2.0, 2.0, 0.0]", "sheet_s = [2.0, 0.0]", "production.sheet_s"),
    ("# sheet_s = [2.0, 2.0, 0.0]", "sheet_s = [2.0, -1.0, 0.0]", "production.sheet_s[1]"),
    (_RATE, "arrivals_s = [0.0, 4.0]\n" + _RATE, "production.arrivals_s"),
])
def test_bad_scenarios_name_the_field(shift_copy, old, new, field):
    _replace(shift_copy, old, new)
    with pytest.raises(CellError) as info:
        load_cell(shift_copy)
    assert info.value.field == field, info.value
    assert str(shift_copy) in str(info.value) and info.value.reason


def _listed(shift_copy, arrivals: str) -> None:
    text = shift_copy.read_text()
    start = text.index(_RATE)
    end = text.index("queue_max")
    shift_copy.write_text(text[:start] + f"arrivals_s = {arrivals}\n" + text[end:])


@pytest.mark.parametrize("arrivals,field", [
    ("[0.0, 4.0, 3.0]", "production.arrivals_s[2]"),  # not increasing
    ("[0.0, 4.0, 4.0]", "production.arrivals_s[2]"),
    ("[0.0, -1.0]", "production.arrivals_s[1]"),
    ("[]", "production.arrivals_s"),
    ("[0.0, 4.0]", "production.arrivals_s"),  # fewer than the 36 boxes of the shift's 6 pallets
])
def test_bad_arrival_lists_name_the_field(shift_copy, arrivals, field):
    _listed(shift_copy, arrivals)
    with pytest.raises(CellError) as info:
        load_cell(shift_copy)
    assert info.value.field == field, info.value


def test_a_listed_shift_loads_and_a_rate_partner_without_the_rate_is_named(shift_copy):
    _listed(shift_copy, str([4.0 * k for k in range(36)]))
    assert load_cell(shift_copy).production.arrivals.times_s[:2] == (0.0, 4.0)
    _replace(shift_copy, "queue_max = 3", "queue_max = 3\njitter_s = 1.0")
    with pytest.raises(CellError) as info:
        load_cell(shift_copy)
    assert info.value.field == "production.jitter_s"


def test_a_bad_scenario_set_for_one_run_is_named(shift_copy):
    with pytest.raises(CellError) as info:
        load_cell(shift_copy, {"production.queue_max": 0})
    assert info.value.field == "production.queue_max"
    with pytest.raises(CellError) as info:
        load_cell(shift_copy, {"production.stations[1].obstacle": "square_base"})
    assert info.value.field == "production.stations[1].obstacle"


def test_a_bad_scenario_exits_2_naming_the_field(shift_copy, tmp_path, capsys):
    _replace(shift_copy, "queue_max = 3", "queue_max = 0")
    out = tmp_path / "out"
    assert main(["plan", str(shift_copy), "--out", str(out)]) == 2
    assert "production.queue_max" in capsys.readouterr().err
    assert not out.exists() or not any(out.rglob("*"))


def test_a_duration_shift_reads_its_arrivals_to_its_end(shift_copy):
    _replace(shift_copy, "shift_pallets = 6", "shift_s = 60.0")
    scenario = load_cell(shift_copy).production
    rules = shift_rules(scenario, (0, 0, 1, 1, 2, 2))
    assert rules.shift_s == 60.0 and all(t <= 60.0 for t in rules.arrivals_s)
    gap = 60.0 / 14.0
    assert len(rules.arrivals_s) == math.floor(60.0 / gap) + 1 or rules.arrivals_s[-1] + gap > 60.0


def test_set_adds_an_optional_field_and_takes_the_place_of_its_other_form(shift_copy):
    cell = load_cell(shift_copy, {"production.ready_above_pick_m": 0.12, "production.sheet_s": 1.5})
    assert cell.production.ready_above_pick_m == 0.12 and set(cell.production.sheet_s) == {1.5}
    duration = load_cell(shift_copy, {"production.shift_s": 600.0}).production
    assert duration.shift_s == 600.0 and duration.shift_pallets is None
    listed = load_cell(shift_copy, {"production.arrivals_s": [4.0 * k for k in range(40)]}).production
    assert listed.arrivals.times_s[:2] == (0.0, 4.0)
    with pytest.raises(CellError) as info:  # given both in one run: still one too many
        load_cell(shift_copy, {"production.shift_s": 600.0, "production.shift_pallets": 2})
    assert info.value.field in ("production.shift_s", "production.shift_pallets")
    with pytest.raises(CellError) as info:
        load_cell(shift_copy, {"production.ready_above_pick_m": 0.05})
    assert info.value.field == "production.ready_above_pick_m" and "approach line" in str(info.value)
