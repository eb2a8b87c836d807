"""A production shift as one trajectory: the timeline's spans walked in turn, each motion's
samples taken from its time law (planned once, run as often as the timeline says), each dwell
and wait a rest on the same clock.

The box column holds the shift's own box (0-based, in arrival order) from its grasp to its
release; the segments' scenes name the shift's boxes too, the slot motions' boxes put where
they are on their pallet.
"""

from __future__ import annotations

import numpy as np

from palplan.cellfile.pattern import BoxTask, placed_box_name
from palplan.collision.world import HELD_BOX, Scene
from palplan.errors import PlanningError
from palplan.planning.shift import ShiftPlans
from palplan.production.timeline import (
    CARRY,
    DWELL,
    GRASP,
    MOVE,
    RELEASE_TO_GRASP,
    RELEASE_TO_READY,
    RobotSpan,
    Timeline,
)
from palplan.timing.fit import TimedMotion
from palplan.types import Event, MotionPath, Segment, Trajectory

_ON_CLOCK = 1e-6  # periods: a span this near a whole number of periods is that number


def span_samples(span: RobotSpan, period: float) -> int:
    """The sample intervals a span takes on the clock (the scheduler ends every span on it)."""
    count = span.duration_s / period
    whole = round(count)
    if abs(count - whole) > _ON_CLOCK:
        raise PlanningError(f"the shift's {span.kind} {span.what!r} at {span.start_s:.3f} s lasts "
                            f"{span.duration_s:.6f} s, not a whole number of samples of {period:g} s")
    return int(whole)


def motion_of(span: RobotSpan, plans: ShiftPlans) -> int:
    """The plan index of the motion a move span runs."""
    at_slot = span.what in (CARRY, RELEASE_TO_GRASP, RELEASE_TO_READY)
    return plans.by_name[(span.what, span.station if at_slot else None, span.slot if at_slot else None)]


class _Walk:
    """The trajectory as the spans are walked: its pieces so far and what is where."""

    def __init__(self, tasks: list[BoxTask], slots: list[BoxTask], period: float, start: np.ndarray) -> None:
        self.tasks, self.slots, self.period = tasks, slots, period
        self.per_pallet = sum(1 for t in slots if t.station == 0)
        self.positions: list[np.ndarray] = [start[None, :]]
        self.velocities: list[np.ndarray] = [np.zeros((1, len(start)))]
        self.accelerations: list[np.ndarray] = [np.zeros((1, len(start)))]
        self.boxes: list[np.ndarray] = [np.full(1, -1, dtype=int)]
        self.events: list[Event] = []
        self.segments: list[Segment] = []
        self.samples = 1
        self.held = -1
        self.last_released: int | None = None

    def scene(self, template: Scene, box: int | None) -> Scene:
        """A slot motion's scene with the shift's boxes: `box` the one it carries (its pallet's
        earlier boxes placed before it), else the pallet of the box last released; the box
        waiting at the pick is the next to fetch."""
        names: dict[str, str] = {}
        placed: tuple[int, ...] = ()
        if template.placed:
            anchor = box if box is not None else self.last_released
            first = anchor - anchor % self.per_pallet
            placed = tuple(first + self.slots[i].slot for i in template.placed)
            names = {placed_box_name(i): placed_box_name(g) for i, g in zip(template.placed, placed)}
        waiting = None if template.waiting is None else self.next_box()
        touching = frozenset((names.get(a, a), names.get(b, b)) for a, b in template.touching)
        return Scene(placed, waiting, None if template.held is None else box, touching, template.queued,
                     template.closed)

    def next_box(self) -> int | None:
        """The next box to fetch, if the shift has it."""
        after = 0 if self.last_released is None else self.last_released + 1
        following = self.held + 1 if self.held >= 0 else after
        return following if following < len(self.tasks) else None

    def move(self, index: int, motion: MotionPath, law: TimedMotion, span: RobotSpan) -> None:
        count = len(law.positions) - 1
        if count != span_samples(span, self.period):
            raise PlanningError(f"the shift's {span.what!r} at {span.start_s:.3f} s takes {span.duration_s:.6f} s, "
                                f"its motion ({motion.label}) {count * self.period:.6f} s")
        box = span.box if span.what == CARRY else None
        first = self.samples - 1
        for part, (kind, t0, t1) in enumerate(law.spans):  # widened to the samples that bracket it
            k0 = int(np.floor(t0 / self.period + _ON_CLOCK))
            k1 = count if part == len(law.spans) - 1 else min(count, int(np.ceil(t1 / self.period - _ON_CLOCK)))
            scene = self.scene(motion.scenes[kind], box)
            self.segments.append(Segment(kind, (first + k0) * self.period, (first + k1) * self.period,
                                         self.held, index, scene))
        self._append(law.positions[1:], law.velocities[1:], law.accelerations[1:], self.held)

    def rest(self, count: int, kind: str, index: int, scene: Scene) -> None:
        start = (self.samples - 1) * self.period
        q = self.positions[-1][-1:]
        self._append(np.repeat(q, count, axis=0), np.zeros((count, q.shape[1])), np.zeros((count, q.shape[1])),
                     self.held)
        self.segments.append(Segment(kind, start, start + count * self.period, self.held, index, scene))

    def grasp(self, box: int, count: int, scene: Scene) -> None:
        self.held = box
        self.boxes[-1][-1] = box  # the arrival sample is the grasp's
        self.events.append(Event("grasp", (self.samples - 1) * self.period, box, self.tasks[box].pick_pose))
        placed = scene.placed
        self.rest(count, "dwell", box, Scene(placed, None, box, frozenset({(HELD_BOX, self.tasks[box].pick_support)}),
                                             scene.queued, scene.closed))

    def release(self, box: int, count: int, scene: Scene) -> None:
        self.held = -1
        self.last_released = box
        self.boxes[-1][-1] = -1
        self.events.append(Event("release", (self.samples - 1) * self.period, box, self.tasks[box].place_pose))
        placed = tuple(sorted({*scene.placed, box}))
        self.rest(count, "dwell", box, Scene(placed, None, None, frozenset({("gripper", f"placed_box_{box + 1}")}),
                                             scene.queued, scene.closed))

    def _append(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, held: int) -> None:
        self.positions.append(q)
        self.velocities.append(qd)
        self.accelerations.append(qdd)
        self.boxes.append(np.full(len(q), held, dtype=int))
        self.samples += len(q)

    def trajectory(self) -> Trajectory:
        q = np.vstack(self.positions)
        return Trajectory(times=np.arange(len(q)) * self.period, positions=q, velocities=np.vstack(self.velocities),
                          accelerations=np.vstack(self.accelerations), box=np.concatenate(self.boxes),
                          events=tuple(self.events), segments=tuple(self.segments))


def assemble_shift(timeline: Timeline, plans: ShiftPlans, motions: list[MotionPath], laws: list[TimedMotion],
                   tasks: list[BoxTask], slots: list[BoxTask], period: float, dwell_samples: int) -> Trajectory:
    """The shift's trajectory, from home (the timeline's first span leaves it) to home. tasks:
    the shift's boxes (box_tasks over its pallets); slots: the slot motions' (slot_tasks)."""
    walk = _Walk(tasks, slots, period, motions[0].start.q)
    last_scene = motions[0].scenes["transit"]
    stations = tuple(sorted({t.station for t in slots}))
    for span in timeline.spans:
        if span.kind == MOVE:
            index = motion_of(span, plans)
            walk.move(index, motions[index], laws[index], span)
            last_scene = walk.segments[-1].scene
        elif span.kind == DWELL:
            if span_samples(span, period) != dwell_samples:
                raise PlanningError(f"the shift's dwell at {span.start_s:.3f} s is not the cell's dwell")
            if span.what == GRASP:
                walk.grasp(span.box, dwell_samples, last_scene)
            else:
                walk.release(span.box, dwell_samples, last_scene)
            last_scene = walk.segments[-1].scene
        else:
            count = span_samples(span, period)
            if count:  # at the ready pose, holding nothing: every station closed to it
                scene = Scene(last_scene.placed, walk.next_box(), None, frozenset(), last_scene.queued, stations)
                walk.rest(count, "wait", -1, scene)
    return walk.trajectory()
