"""The shift's timeline from its rules and the cycle's motion times: a pure function.

The robot decides on what it sees when it is free (at the end of a release's dwell, or waiting
at the ready pose), never on what will come:

- it goes to the next box only once the box is at the pick: the box has arrived and every box
  before it is taken, so no grasp is ever before its box's arrival;
- it goes to the next box only once that box's station is ready (not being exchanged), so it
  never enters a station during its swap;
- from a release it goes straight to the next grasp if both hold and no slip sheet is due, else
  to the ready pose, where it waits, holding nothing, until both hold;
- a layer done with a slip sheet: the robot waits `sheet_s` of that layer at the ready pose;
- a pallet full: its station's swap begins once the robot has left it (its motion from the last
  release, and any slip sheet, over) and lasts `swap_s`; with two or more stations the robot
  goes on at the next one meanwhile, with one it waits the swap out;
- the belt holds `queue_max` boxes: a box due while it is full joins when the belt advances,
  once the box taken from the pick is released (the pick's place stays empty while it is carried).

A trajectory's shift starts at home and ends there: the first span is the move to the ready
pose, the last the move back (CycleTimes.home_to_ready_s, ready_to_home_s).

The shift ends with the robot back at the ready pose after the last box of its last pallet, or,
for a shift of a duration, at shift_s or once the robot is back at the ready pose after the box
it was working on, whichever is later: it starts no fetch after shift_s (a box it set out for
before then is still grasped, after it). A swap that the shift's end
comes before is not begun.
"""

from __future__ import annotations

import math

from palplan.production.inputs import CycleTimes, ShiftRules, SlotMotions, check_inputs
from palplan.production.timeline import (
    CARRY,
    DWELL,
    EXCHANGE,
    GRASP,
    HOME_TO_READY,
    MOVE,
    NO_BOX,
    READY_TO_GRASP,
    READY_TO_HOME,
    RELEASE,
    RELEASE_TO_GRASP,
    RELEASE_TO_READY,
    SHEET,
    WAIT,
    BoxRecord,
    QueueStep,
    RobotSpan,
    SwapRecord,
    Timeline,
)

_CLOCK_TOLERANCE = 1e-9  # periods: a time this near a tick is on it


def schedule(rules: ShiftRules, cycle: CycleTimes) -> Timeline:
    """The timeline of a shift (see the module's rules). ValueError on inputs it cannot use."""
    check_inputs(rules, cycle)
    run = _Run(rules, cycle)
    run.work()
    return run.timeline()


class _Run:
    """The shift as it runs: the robot's clock and what has happened so far."""

    def __init__(self, rules: ShiftRules, cycle: CycleTimes) -> None:
        self.rules, self.cycle = rules, cycle
        self.per_pallet = rules.boxes_per_pallet
        boxes = len(rules.arrivals_s)
        stacked = boxes if rules.shift_pallets is None else rules.shift_pallets * self.per_pallet
        self.boxes_in_shift = min(boxes, stacked)  # the boxes the robot works on at most
        self.last_take_s = math.inf if rules.shift_s is None else rules.shift_s  # no box taken from then on
        self.t = 0.0
        self.spans: list[RobotSpan] = []
        self.arrivals: list[float] = []  # per box taken, its arrival at the belt
        self.grasps: list[float] = []
        self.releases: list[float] = []
        self.swaps: list[SwapRecord] = []
        self.station_ready_s = [0.0] * rules.stations

    # where each box goes
    def pallet(self, box: int) -> int:
        return box // self.per_pallet

    def slot(self, box: int) -> int:
        return box % self.per_pallet

    def station(self, box: int) -> int:
        return self.pallet(box) % self.rules.stations

    def motions(self, box: int) -> SlotMotions:
        return self.cycle.slots[self.station(box)][self.slot(box)]

    def arrival_s(self, box: int) -> float:
        """When box `box` joins the belt (inf: not in the shift), once every box before it is taken:
        when it is due, or when the belt last made room for it: the box queue_max ahead of it
        released (the belt advances once the carried box is away from the pick)."""
        due = self.rules.arrivals_s[box]
        ahead = box - self.rules.queue_max
        joins = max(due, self.releases[ahead]) if ahead >= 0 else due
        return joins if joins <= self.last_take_s else math.inf

    def on_clock(self, time_s: float) -> float:
        """The first tick of the clock at or after time_s; a time a rounding error past a tick is
        kept as it is (never earlier than asked: a box is not taken before it is due)."""
        period = self.cycle.sample_period_s
        if period <= 0 or not math.isfinite(time_s):
            return time_s
        return max(time_s, math.ceil(time_s / period - _CLOCK_TOLERANCE) * period)

    # the robot's spans
    def span(self, kind: str, what: str, duration_s: float, box: int | None = None, station: int | None = None,
             slot: int | None = None) -> None:
        self.spans.append(RobotSpan(kind, what, self.t, self.t + duration_s, box, station, slot))
        self.t += duration_s

    def wait_until(self, until_s: float, cause: str, box: int | None = None, station: int | None = None) -> None:
        if until_s > self.t:
            self.span(WAIT, cause, until_s - self.t, box, station)

    def wait_for(self, box: int, until_s: float) -> None:
        """Wait at the ready pose until until_s for `box`: while its station is being exchanged
        for that, then for the box itself."""
        station = self.station(box) if box < self.boxes_in_shift else None
        if station is not None:
            self.wait_until(min(until_s, self.on_clock(self.station_ready_s[station])), EXCHANGE, station=station)
        self.wait_until(until_s, NO_BOX, box=box if box < self.boxes_in_shift else None)

    def can_take(self, box: int) -> bool:
        """Whether the robot, free now, may go for `box`: it is at the pick and its station ready."""
        return (box < self.boxes_in_shift and self.t < self.last_take_s and self.arrival_s(box) <= self.t
                and self.station_ready_s[self.station(box)] <= self.t)

    def fetch(self, box: int) -> None:
        """At the grasp of `box` now: grasp, carry it to its slot, release."""
        self.arrivals.append(self.arrival_s(box))
        self.grasps.append(self.t)
        station, slot = self.station(box), self.slot(box)
        self.span(DWELL, GRASP, self.cycle.dwell_s, box)
        self.span(MOVE, CARRY, self.motions(box).carry_s, box, station, slot)
        self.releases.append(self.t)
        self.span(DWELL, RELEASE, self.cycle.dwell_s, box, station, slot)

    def leave(self, box: int) -> bool:
        """After the release of `box`: straight on to the next box (True), or to the ready pose,
        with the layer's slip sheet if it has one (False). A full pallet's swap begins as the
        robot is out, unless the shift is over."""
        station, slot = self.station(box), self.slot(box)
        layers = self.rules.slot_layers
        full = slot == self.per_pallet - 1
        sheet = self.rules.sheet_s[layers[slot]] if full or layers[slot + 1] != layers[slot] else 0.0
        after = box + 1
        onward = (sheet == 0.0 and self.can_take(after) and not (full and self.station(after) == station))
        if onward:
            self.span(MOVE, RELEASE_TO_GRASP, self.motions(box).release_to_grasp_s, after, station, slot)
        else:
            self.span(MOVE, RELEASE_TO_READY, self.motions(box).release_to_ready_s, box, station, slot)
            if sheet > 0.0:
                self.wait_until(min(self.on_clock(self.t + sheet), max(self.t, self.last_take_s)), SHEET, box,
                                station)
        if full and not self.over(after):
            self.swaps.append(SwapRecord(station, self.pallet(box), self.t, self.t + self.rules.swap_s))
            self.station_ready_s[station] = self.t + self.rules.swap_s
        return onward

    def over(self, box: int) -> bool:
        """Whether the shift has no more work for the robot, `box` being the next."""
        return box >= self.boxes_in_shift or self.t >= self.last_take_s

    def work(self) -> None:
        if self.cycle.home_to_ready_s > 0.0:
            self.span(MOVE, HOME_TO_READY, self.cycle.home_to_ready_s)
        box = 0
        while True:
            if box and self.leave(box - 1):
                self.fetch(box)
                box += 1
                continue
            if self.over(box):
                break
            ready = self.on_clock(max(self.arrival_s(box), self.station_ready_s[self.station(box)]))
            if ready >= self.last_take_s:
                break
            self.wait_for(box, ready)
            self.span(MOVE, READY_TO_GRASP, self.cycle.ready_to_grasp_s, box)
            self.fetch(box)
            box += 1
        if self.t < self.last_take_s < math.inf:
            self.wait_for(box, self.on_clock(self.last_take_s))
        if self.cycle.ready_to_home_s > 0.0:
            self.span(MOVE, READY_TO_HOME, self.cycle.ready_to_home_s)

    def timeline(self) -> Timeline:
        span_s = self.t
        infeed_end = span_s if self.rules.shift_s is None else min(self.rules.shift_s, span_s)
        records: list[BoxRecord] = []
        for box, due in enumerate(self.rules.arrivals_s):
            if due > infeed_end:
                break
            taken = box < len(self.grasps)
            if taken:
                joins = self.arrivals[box]
            else:
                ahead = box - self.rules.queue_max
                joins = due if ahead < 0 else self.releases[ahead] if ahead < len(self.releases) else math.inf
                joins = max(due, joins)
            arrival = joins if joins <= infeed_end else None
            records.append(BoxRecord(
                index=box, pallet=self.pallet(box), station=self.station(box), slot=self.slot(box), due_s=due,
                arrival_s=arrival, delay_s=min(joins, infeed_end) - due,
                grasp_s=self.grasps[box] if taken else None, release_s=self.releases[box] if taken else None))
        return Timeline(span_s=span_s, infeed_end_s=infeed_end, spans=tuple(self.spans), boxes=tuple(records),
                        swaps=tuple(self.swaps), queue=_queue_steps(records), queue_max=self.rules.queue_max,
                        boxes_per_pallet=self.per_pallet,
                        pallets_completed=sum(1 for b in records if b.release_s is not None
                                              and b.slot == self.per_pallet - 1))


def _queue_steps(records: list[BoxRecord]) -> tuple[QueueStep, ...]:
    """The queue's length from 0 on: each box on the belt from its arrival to its grasp (a box
    taken makes room before one joins at the same moment)."""
    changes: dict[float, int] = {}
    for record in records:
        if record.arrival_s is not None:
            changes[record.arrival_s] = changes.get(record.arrival_s, 0) + 1
        if record.grasp_s is not None:
            changes[record.grasp_s] = changes.get(record.grasp_s, 0) - 1
    steps = [QueueStep(0.0, 0)]
    for time_s in sorted(changes):
        boxes = steps[-1].boxes + changes[time_s]
        if time_s == steps[-1].time_s:
            steps[-1] = QueueStep(time_s, boxes)
        elif boxes != steps[-1].boxes:
            steps.append(QueueStep(time_s, boxes))
    return tuple(steps)
