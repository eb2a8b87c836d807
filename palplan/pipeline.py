"""The stage sequence, top to bottom: cell -> robot -> IK -> collision -> planning -> timing -> checks."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from palplan.cellfile.load import load_cell
from palplan.cellfile.pattern import BoxTask, box_tasks
from palplan.cellfile.schema import Cell
from palplan.collision.check import SceneChecker
from palplan.collision.fast import FastWorld
from palplan.collision.shapes import link_primitives
from palplan.collision.world import CollisionWorld, Scene, resting_box_conflicts
from palplan.collision.wrist import wrist_clearance
from palplan.errors import CellError, PlanningError
from palplan.job_size import check_job_size, check_motion_times, check_timed_samples
from palplan.parallel import SharedWork
from palplan.planning.motions import motion_paths, rest_lines, rest_states
from palplan.planning.subspace import displacement_bounds, level_subspace, reduced_step_factor
from palplan.progress import reporter
from palplan.robot.model import RobotModel, load_robot
from palplan.shift_pipeline import ShiftResult, shift_motions, shift_result, shift_timeline, shift_trajectory
from palplan.timing.fit import TimedMotion
from palplan.timing.motion import time_motion
from palplan.trajectory.assemble import assemble
from palplan.types import MotionPath, Trajectory
from palplan.validate.checks import CheckResult
from palplan.validate.run import check_trajectory


@dataclass
class PlanResult:
    cell: Cell
    robot: RobotModel
    tasks: list[BoxTask]
    motions: list[MotionPath]
    trajectory: Trajectory
    checks: list[CheckResult]
    stage_seconds: dict[str, float] = field(default_factory=dict)
    laws: list[TimedMotion] = field(default_factory=list)  # per motion, its time law (a repeated one shared)
    shift: ShiftResult | None = None  # a production shift's timeline and report

    def summary(self) -> dict:
        return job_summary(self.trajectory, self.tasks)


def job_summary(trajectory: Trajectory, tasks: list[BoxTask]) -> dict:
    """Boxes placed, pallets (a shift's: those completed), duration, time per box, last release."""
    releases = [e.time for e in trajectory.events if e.kind == "release"]
    boxes = len(releases)
    pallets = max(t.pallet for t in tasks) + 1 if tasks else 0
    if trajectory.timeline is not None:
        pallets = trajectory.timeline.pallets_completed
    return {"boxes_placed": boxes, "pallets": pallets, "duration_s": round(trajectory.duration, 6),
            "time_per_box_s": round(trajectory.duration / boxes, 6) if boxes else None,
            "last_release_s": round(releases[-1], 6) if releases else None}


class _Stopwatch:
    def __init__(self) -> None:
        self.seconds: dict[str, float] = {}

    def run(self, name, fn, *args):
        reporter().stage(name)
        began = time.perf_counter()
        result = fn(*args)
        self.seconds[name] = self.seconds.get(name, 0.0) + time.perf_counter() - began
        return result


def _time_motions(robot: RobotModel, cell: Cell, subspace, motions: list[MotionPath], world: FastWorld,
                  max_step: float, optimise: Callable[[MotionPath, TimedMotion], TimedMotion] | None
                  ) -> list[TimedMotion]:
    """Each motion's time law (then `optimise`d, if given), the unique ones shared with the other
    core; a repeated path has the same time law as the first."""
    # the motions holding a box first: their laws take longest (the box's bounds), and the
    # shorter ones left for last keep both cores busy to the end
    unique = sorted((i for i, m in enumerate(motions) if m.reuses is None), key=lambda i: motions[i].held is None)

    def time_one(index: int) -> TimedMotion:
        m = motions[index]
        timed = time_motion(robot, cell, subspace, m, world.path_checker(m.scenes["transit"]).states_free, max_step)
        return timed if optimise is None else optimise(m, timed)

    laws = dict(zip(unique, SharedWork(time_one, unique, on_done=_motions_done).results()))
    return [laws[i] if m.reuses is None else laws[m.reuses] for i, m in enumerate(motions)]


def _motions_done(done: int, total: int) -> None:
    reporter().step(done, total, "motions")


def _optimiser(robot: RobotModel, cell: Cell, subspace, tasks: list[BoxTask],
               prims: dict) -> Callable[[MotionPath, TimedMotion], TimedMotion]:
    """The optimiser stage (timing/optimiser/) with what it checks against: a world of its own,
    inflated by the clearance plus optimiser.padding_m, its laws' states at most
    optimiser.check_step_m of robot motion apart in all six joints (they leave the sub-space), so
    that a law passing it keeps the clearance between its states too. It is finer than the
    planner's world (whose trees' edges are checked by the thousand, a law's states only by the
    hundred), so the laws keep the room the planner's padding would take. Made before the work is
    shared, so the child inherits it."""
    from palplan.timing.optimiser import OptimiserChecks, optimised, tool_expressions  # CasADi only when used

    inflate = cell.motion.clearance_min + cell.optimiser.padding
    world = FastWorld(cell, robot, inflate, tasks, cell.optimiser.check_step)
    inflated = displacement_bounds(robot, prims, cell.box.reach_from_tool, cell.robot.tool_frame, inflate)
    max_step = cell.optimiser.check_step / float(np.linalg.norm(inflated))
    radii = displacement_bounds(robot, prims, cell.box.reach_from_tool, cell.robot.tool_frame, 0.0)
    tools = tool_expressions(robot)
    exact = CollisionWorld(cell, robot, 0.0)
    a5, distance = wrist_clearance(exact)
    wrist_room = (a5, distance - inflate)

    def optimise(motion: MotionPath, timed: TimedMotion) -> TimedMotion:
        transit = SceneChecker(exact, motion.scenes["transit"], tasks)
        checkers = {kind: world.path_checker(scene) for kind, scene in motion.scenes.items()}

        def distances(q: np.ndarray) -> np.ndarray:  # every pair's, in the check's world (exact less its inflation)
            return np.array([c[2] for c in transit.clearances(q)]) - inflate

        checks = OptimiserChecks(
            states_free=lambda kind, states: checkers[kind].states_free(states),
            state_free=lambda kind, q: checkers[kind].valid(q),
            transit_room=lambda q: float(np.min(distances(q))), transit_distances=distances,
            radii=radii, max_step=max_step, wrist_room=wrist_room)
        return optimised(robot, cell, subspace, motion, timed, tools, checks)

    return optimise


def _check_home_free(cell: Cell, world: FastWorld, home: np.ndarray) -> None:
    """Every plan starts and ends at home: the robot there must be clear of the cell's fixed
    obstacles (within the planner's margin). The boxes waiting or placed are the motions' own
    scenes, checked where each motion starts and ends."""
    checker = world.path_checker(Scene(placed=(), waiting=None, held=None))
    reason = checker.why_not(home)
    if reason:
        raise CellError(cell.path, "robot.home_deg", f"the robot at home is not free: {reason}")


def plan(cell_path: str, pallets: int = 1,
         on_assembled: Callable[[Cell, RobotModel, list[BoxTask], Trajectory], None] | None = None,
         edits: dict | None = None) -> PlanResult:
    """Plan the cell's job for `pallets` pallets in a row (an empty one replaces each full one).
    on_assembled is called with the trajectory before it is checked (work that can start on it,
    such as drawing plots, whose result is used only if the checks pass). edits: fields of the
    cell file set to other values first (load_cell).
    Raises CellError, UnreachableError, PlanningError or RetimingError."""
    watch = _Stopwatch()
    cell = watch.run("cell", load_cell, cell_path, edits)
    robot = watch.run("robot model", load_robot, cell)
    if cell.production is not None:
        if pallets != 1:
            raise CellError(cell.path, "--pallets", "a production shift's pallets are its own "
                            "(production.shift_pallets or production.shift_s): plan it without --pallets")
        return _plan_shift(cell, robot, watch, on_assembled)
    check_job_size(cell, pallets)
    tasks = box_tasks(cell, pallets)
    conflicts = resting_box_conflicts(cell, tasks)
    if conflicts:
        field_name = conflicts[0][0]
        raise CellError(cell.path, field_name, "; ".join(reason for f, reason in conflicts if f == field_name))
    subspace = level_subspace(cell, robot)
    states = watch.run("ik", rest_states, cell, robot, subspace, tasks)
    check_motion_times(cell, robot, states, pallets)
    inflate = cell.motion.clearance_min + cell.planner.padding
    world = watch.run("collision world", FastWorld, cell, robot, inflate, tasks)
    _check_home_free(cell, world, states[0].q)
    prims = link_primitives(cell.robot.urdf_text, cell.robot.urdf_path)
    radii = displacement_bounds(robot, prims, cell.box.reach_from_tool, cell.robot.tool_frame, inflate)
    max_step = cell.planner.check_step / reduced_step_factor(radii)
    lines = watch.run("lines", rest_lines, cell, robot, subspace, tasks, states)
    motions = watch.run("planning", motion_paths, cell, robot, subspace, tasks, states, world, max_step, lines)
    optimise = watch.run("optimiser set-up", _optimiser, robot, cell, subspace, tasks,
                         prims) if cell.optimiser.enabled else None
    timed = watch.run("timing", _time_motions, robot, cell, subspace, motions, world, max_step, optimise)
    check_timed_samples(cell, [law.duration for law in timed], sum(1 for s in states if s.box is not None), pallets)
    trajectory = watch.run("assembly", assemble, motions, timed, tasks, cell.motion.sample_period,
                           cell.motion.dwell)
    if on_assembled is not None:
        on_assembled(cell, robot, tasks, trajectory)
    checks = _checked(watch, robot, cell, trajectory, "trajectory")
    return PlanResult(cell=cell, robot=robot, tasks=tasks, motions=motions, trajectory=trajectory,
                      checks=checks, stage_seconds=watch.seconds, laws=timed)


def _checked(watch: _Stopwatch, robot: RobotModel, cell: Cell, trajectory: Trajectory, what: str
             ) -> list[CheckResult]:
    """Every check of the planned trajectory; PlanningError naming those it fails."""
    checks = watch.run("validation", check_trajectory, robot, cell, trajectory)
    failed = [c for c in checks if not c.ok]
    if failed:
        detail = "\n".join("  " + c.line() for c in failed)
        raise PlanningError(f"{cell.path}: the planned {what} fails its own checks:\n{detail}")
    return checks


def _plan_shift(cell: Cell, robot: RobotModel, watch: _Stopwatch,
                on_assembled: Callable[[Cell, RobotModel, list[BoxTask], Trajectory], None] | None) -> PlanResult:
    """A production shift (shift_pipeline.py): its motions planned and timed once, the timeline,
    the trajectory walking it, then every check, the shift's own among them."""
    subspace = level_subspace(cell, robot)
    inflate = cell.motion.clearance_min + cell.planner.padding
    prims = link_primitives(cell.robot.urdf_text, cell.robot.urdf_path)
    radii = displacement_bounds(robot, prims, cell.box.reach_from_tool, cell.robot.tool_frame, inflate)
    max_step = cell.planner.check_step / reduced_step_factor(radii)
    shift = shift_motions(cell, robot, subspace, lambda tasks: FastWorld(cell, robot, inflate, tasks), watch.run,
                          max_step)
    optimise = watch.run("optimiser set-up", _optimiser, robot, cell, subspace, shift.slots,
                         prims) if cell.optimiser.enabled else None
    laws = watch.run("timing", _time_motions, robot, cell, subspace, shift.motions, shift.world, max_step, optimise)
    timeline = watch.run("schedule", shift_timeline, cell, shift, laws)
    trajectory, tasks = watch.run("assembly", shift_trajectory, cell, shift, laws, timeline)
    if on_assembled is not None:
        on_assembled(cell, robot, tasks, trajectory)
    checks = _checked(watch, robot, cell, trajectory, "shift")
    return PlanResult(cell=cell, robot=robot, tasks=tasks, motions=shift.motions, trajectory=trajectory,
                      checks=checks, stage_seconds=watch.seconds, laws=laws, shift=shift_result(shift, timeline))
