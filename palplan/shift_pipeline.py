"""A production shift's stages: the shift's rest poses and motions (each planned and timed once),
the timeline from the arrivals and the motions' times, and the trajectory walking the timeline.
palplan/pipeline.py runs these for a cell with a [production] table."""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from palplan.cellfile.pattern import BoxTask, box_tasks, boxes_per_pallet
from palplan.cellfile.schema import Cell
from palplan.collision.fast import FastWorld
from palplan.collision.world import Scene, resting_box_conflicts
from palplan.errors import CellError, PlanningError
from palplan.job_size import check_motion_times, dwell_samples
from palplan.planning.motions import planned_motions, rest_lines
from palplan.planning.shift import READY_FIELD, ShiftPlans, ShiftStates, shift_plans, shift_states, slot_tasks
from palplan.planning.subspace import LevelSubspace
from palplan.production.inputs import CycleTimes, SlotMotions
from palplan.production.report import production_report
from palplan.production.rules import shift_rules
from palplan.production.scheduler import schedule
from palplan.production.timeline import (
    CARRY,
    HOME_TO_READY,
    READY_TO_GRASP,
    READY_TO_HOME,
    RELEASE_TO_GRASP,
    RELEASE_TO_READY,
    Timeline,
)
from palplan.robot.model import RobotModel
from palplan.timing.fit import TimedMotion
from palplan.trajectory.shift import assemble_shift
from palplan.types import MotionPath, Trajectory
from palplan.work_limits import MAX_SAMPLES


@dataclass(frozen=True)
class ShiftResult:
    """What a shift adds to a plan: its timeline and report, and where its motions are."""

    timeline: Timeline
    report: dict
    plans: ShiftPlans
    states: ShiftStates


@dataclass(frozen=True)
class ShiftMotions:
    """The shift's motions planned, before their timing."""

    slots: list[BoxTask]  # one pallet on each station (slot_tasks)
    states: ShiftStates
    plans: ShiftPlans
    motions: list[MotionPath]
    world: FastWorld  # the planner's, for the timing's checks


def shift_motions(cell: Cell, robot: RobotModel, subspace: LevelSubspace, world_of, run, max_step: float
                  ) -> ShiftMotions:
    """IK, lines and paths of every motion of the shift. world_of(tasks) makes the planner's
    collision world; run(stage, fn, *args) times a stage."""
    slots = slot_tasks(cell)
    conflicts = resting_box_conflicts(cell, slots)
    if conflicts:
        field_name = conflicts[0][0]
        raise CellError(cell.path, field_name, "; ".join(reason for f, reason in conflicts if f == field_name))
    states = run("ik", shift_states, cell, robot, subspace, slots)
    cycle = [states.home, states.ready, states.grasp]
    for row in states.releases:
        for release in row:
            cycle += [release, states.grasp]
    check_motion_times(cell, robot, cycle + [states.ready, states.home])
    world: FastWorld = run("collision world", world_of, slots)
    _check_rest_free(cell, world, states)
    plans = shift_plans(cell, slots, states)
    lines = run("lines", rest_lines, cell, robot, subspace, slots, states.all, plans.plans)
    motions = run("planning", planned_motions, cell, robot, subspace, plans.plans, world, max_step, lines)
    return ShiftMotions(slots, states, plans, motions, world)


def _check_rest_free(cell: Cell, world: FastWorld, states: ShiftStates) -> None:
    """Home and the ready pose clear of the fixed obstacles, the queued boxes and every station's
    keep-out (the robot waits there while stations are exchanged)."""
    every = tuple(range(len(states.releases)))
    queued = cell.production.queue_max - 1
    for field_name, state in (("robot.home_deg", states.home), (READY_FIELD, states.ready)):
        checker = world.path_checker(Scene(placed=(), waiting=None, held=None, queued=queued, closed=every))
        reason = checker.why_not(state.q)
        if reason:
            raise CellError(cell.path, field_name, f"the robot at the {state.kind} pose is not free of the cell, "
                            f"the boxes waiting on the belt and the stations' keep-outs: {reason}")


def cycle_times(cell: Cell, shift: ShiftMotions, laws: list[TimedMotion]) -> CycleTimes:
    """Each motion's time as the trajectory runs it: its samples on the clock."""
    period = cell.motion.sample_period
    by_name = shift.plans.by_name

    def seconds(name: tuple) -> float:
        return (len(laws[by_name[name]].positions) - 1) * period

    slots = tuple(tuple(SlotMotions(seconds((CARRY, s, k)), seconds((RELEASE_TO_GRASP, s, k)),
                                    seconds((RELEASE_TO_READY, s, k))) for k in range(len(row)))
                  for s, row in enumerate(shift.states.releases))
    return CycleTimes(ready_to_grasp_s=seconds((READY_TO_GRASP, None, None)),
                      dwell_s=dwell_samples(cell.motion.dwell, period) * period, slots=slots, sample_period_s=period,
                      home_to_ready_s=seconds((HOME_TO_READY, None, None)),
                      ready_to_home_s=seconds((READY_TO_HOME, None, None)))


def shift_timeline(cell: Cell, shift: ShiftMotions, laws: list[TimedMotion]) -> Timeline:
    """The shift's timeline; refused (naming the shift's field) if its samples are over palplan's limit."""
    layers = tuple(t.layer for t in shift.slots if t.station == 0)
    timeline = schedule(shift_rules(cell.production, layers), cycle_times(cell, shift, laws))
    samples = timeline.span_s / cell.motion.sample_period
    if samples > MAX_SAMPLES:
        field_name = "production.shift_pallets" if cell.production.shift_pallets is not None else "production.shift_s"
        raise CellError(cell.path, field_name, f"the shift takes {timeline.span_s:.0f} s, {samples:.3g} samples of "
                        f"{cell.motion.sample_period:g} s, over palplan's limit of {MAX_SAMPLES} in one trajectory")
    return timeline


def shift_trajectory(cell: Cell, shift: ShiftMotions, laws: list[TimedMotion],
                     timeline: Timeline) -> tuple[Trajectory, list[BoxTask]]:
    """The trajectory walking the timeline, and the shift's boxes (tasks) it places."""
    tasks = shift_tasks(cell, int(np.max([b.index for b in timeline.boxes], initial=0)) + 1)
    trajectory = assemble_shift(timeline, shift.plans, shift.motions, laws, tasks, shift.slots,
                                cell.motion.sample_period, dwell_samples(cell.motion.dwell, cell.motion.sample_period))
    if abs(trajectory.duration - timeline.span_s) > cell.motion.sample_period / 2.0:
        raise PlanningError(f"{cell.path}: the shift's trajectory lasts {trajectory.duration:.3f} s, its timeline "
                            f"{timeline.span_s:.3f} s")
    return replace(trajectory, timeline=timeline), tasks


def shift_tasks(cell: Cell, boxes: int) -> list[BoxTask]:
    """The tasks of a shift's first `boxes` boxes, whole pallets (the last one's rest unused)."""
    per_pallet = boxes_per_pallet(cell)
    return box_tasks(cell, max(1, -(-boxes // per_pallet)))


def shift_result(shift: ShiftMotions, timeline: Timeline) -> ShiftResult:
    return ShiftResult(timeline=timeline, report=production_report(timeline), plans=shift.plans, states=shift.states)
