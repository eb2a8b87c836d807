"""A motion's minimum-time law in joint space, by a nonlinear program (IPOPT through CasADi).

The timing (timing/motion.py) picks the quickest of a family of laws and re-clocks it along its
own path. This stage, when `optimiser.enabled`, lets the path itself change: the six joints (A5
as its bend off the level sub-space, _solve's note) as a jerk-controlled triple integrator over
three phases, retreat, transit and approach, each of its own duration, the total minimised, with:
- the joints' positions within their ranges, and their speed, acceleration and jerk within `aim`
  of their limits, at every knot, the jerk exactly (it is piecewise constant);
- the tool within `tilt_aim` of the tilt limit at every knot: the box upright;
- the box's acceleration and jerk (their norms) at every knot where it counts (held, or the last
  knots before a grasp: fit.motion_ratios);
- on the lines, the tool tip at the rest pose's distance from A1's axis and within
  `line_knot_share` of the line tolerance of the vertical across it, and A6 still (a box turning
  on its line would sweep into the next stack), the line at least the spec's length plus
  `line_extra_m`. The tool tilting within
  the limit there lets A1 and the arm begin (or end) their transit moves on the line;
- A5 where the wrist clears the forearm in the check's world, less the tube's margin
  (collision/wrist.py: in the level sub-space a joint bound, whatever the arm's posture).
Each motion is solved twice (the second with optimiser.tilt), from the timing's law: in the level
sub-space throughout (the tool straight down: A4 and the bend nil), and with the tool free to
tilt. Other collisions are not in the program: each result is checked like any transit, in a
world of its own (inflated by the clearance plus optimiser.padding_m, finer than the planner's,
states no further apart than optimiser.check_step_m of robot motion in all six joints, each phase
in its scene), its lines for the box's lower edge above the rest's and for their height on the
samples. Where it collides on a line, it is solved again with that line level; where it collides
in the transit, with the transit knots near each collision held in a tube around the law it
started from: each no further (in robot motion, displacement_bounds) from
that law's state at the same fraction of the transit than that state's room in the check's
world, less a margin; round after round, each adding the knots near its own collisions. And,
from the first law that collides in the transit, kept apart (TrajOpt's way): solved again from
that law with the distances of the pairs nearest at the knots near each collision (the check's
exact distances, less its inflation) linear in the joints about its states, at least the margin;
round after round, re-made about each new law that collides. Where the tube holds a knot near the
slower law it started from, these rows let the law stay near the quicker one that collided (on
the default cell 20.124 -> 20.024 s, four held motions 8-49 ms quicker). A law
over a limit (IPOPT's last iterate: converged, over its bounds by IPOPT's tolerance, or out of
iterations) is slowed along its own path by the least factor that brings its samples within every
limit, and solved once more from itself, that law slowed too where it is over one; the quicker
that passes counts (the long job's motion from the full pallet to the next one's first pick:
1.2821 s over a limit, 1.2843 s slowed, where the timing's law takes 1.3488 s). IPOPT takes the
Lagrangian's Hessian exact (CasADi's second derivatives) in the programs named in
optimiser.exact_hessian, by L-BFGS in the others: L-BFGS left the free motions' tilted programs
near their start, slower than the level ones, where exact they converge in 30-60 iterations to
laws 40-90 ms quicker (default cell 19.936 -> 19.612 s); the held motions' programs, with the
box's rows at every knot, took minutes exact and came no quicker. The
quickest law that passes the fit's own measures (every limit) and the
checks is kept if it is quicker than the timing's, which stays otherwise, so this stage can only
shorten a plan. The same program from the same start gives the same law (a test solves one
twice).

The tool pose is a CasADi expression of the joint placements and axes of the pinocchio model
(pinocchio's own CasADi bindings are not in its PyPI wheels); a test holds it to pinocchio's FK.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import casadi as ca
import numpy as np

from palplan.cellfile.schema import Cell
from palplan.collision.wrist import clear_range
from palplan.planning.subspace import LevelSubspace
from palplan.planning.transit import subdivided
from palplan.robot.kinematics import a1_axis_xy, tool_poses, tool_positions
from palplan.robot.model import RobotModel
from palplan.timing.fit import ARRIVAL_SAMPLES, QUANTITY_ORDER, TimedMotion, motion_ratios
from palplan.types import MotionPath
from palplan.validate.checks import line_height

_FAR_RAD = 100.0  # a tube slack no joint displacement reaches
_SLOWING_ROUNDS = 3  # a law over its limits slowed at most this many times (_slowed)
_SLOWING_MARGIN = 1e-4  # each time by this much more than its worst sample's excess


@dataclass(frozen=True)
class ToolExpressions:
    """The tool point, its axis's tilt and the point's time derivatives as functions of the
    joints' state."""

    position: ca.Function  # (x) -> p
    across: ca.Function  # (x) -> the tool axis's horizontal part (its norm: the sine of its tilt)
    acceleration: ca.Function  # (x, v, a) -> p''
    jerk: ca.Function  # (x, v, a, u) -> p'''
    # IPOPT solvers by the program's structure: everything a motion adds is in its bounds and
    # starts, so one solver serves every motion of the same shape (building one takes seconds)
    solvers: dict = field(default_factory=dict, compare=False)


def tool_expressions(robot: RobotModel) -> ToolExpressions:
    x, v, a, u = (ca.SX.sym(name, robot.dof) for name in "xvau")
    p, rotation = symbolic_tool_pose(robot, x)
    velocity = ca.jtimes(p, x, v)
    acceleration = ca.jtimes(velocity, ca.vertcat(x, v), ca.vertcat(v, a))
    jerk = ca.jtimes(acceleration, ca.vertcat(x, v, a), ca.vertcat(v, a, u))
    return ToolExpressions(ca.Function("p", [x], [p]), ca.Function("across", [x], [rotation[:2, 2]]),
                           ca.Function("pdd", [x, v, a], [acceleration]),
                           ca.Function("pddd", [x, v, a, u], [jerk]))


def symbolic_tool_position(robot: RobotModel, q) -> ca.SX:
    """World position of the tool frame for the 6 joint values q (CasADi)."""
    return symbolic_tool_pose(robot, q)[0]


def symbolic_tool_pose(robot: RobotModel, q) -> tuple[ca.SX, ca.SX]:
    """World position and rotation of the tool frame for the 6 joint values q (CasADi), from the
    model's joint placements, joint axes and the tool frame's placement."""
    model = robot.model
    rotation, position = ca.SX.eye(3), ca.SX.zeros(3)
    for joint in range(1, model.njoints):
        placement = model.jointPlacements[joint]
        position = position + rotation @ ca.DM(placement.translation)
        rotation = rotation @ ca.DM(placement.rotation) @ _rotation(_axis(model.joints[joint]), q[joint - 1])
    frame = model.frames[robot.tool_frame_id]
    if frame.parentJoint != model.njoints - 1:
        raise ValueError("the tool frame must hang on the last joint")
    return (position + rotation @ ca.DM(frame.placement.translation) + ca.DM(robot.base_translation),
            rotation @ ca.DM(frame.placement.rotation))


def _axis(joint) -> np.ndarray:
    name = joint.shortname()
    for suffix, axis in (("RX", (1.0, 0.0, 0.0)), ("RY", (0.0, 1.0, 0.0)), ("RZ", (0.0, 0.0, 1.0))):
        if name.endswith(suffix):
            return np.array(axis)
    if "RevoluteUnaligned" in name:
        return np.asarray(joint.extract().axis, dtype=float)
    raise ValueError(f"joint type {name} is not revolute")


def _rotation(axis: np.ndarray, angle) -> ca.SX:
    x, y, z = (float(c) for c in axis / np.linalg.norm(axis))
    c, s = ca.cos(angle), ca.sin(angle)
    k = 1.0 - c
    return ca.vertcat(ca.horzcat(c + x * x * k, x * y * k - z * s, x * z * k + y * s),
                      ca.horzcat(y * x * k + z * s, c + y * y * k, y * z * k - x * s),
                      ca.horzcat(z * x * k - y * s, z * y * k + x * s, c + z * z * k))


@dataclass(frozen=True)
class OptimiserChecks:
    """What the optimised law is checked with: per scene kind, the optimiser's collision check of
    (K, 6) states (its world inflated by the clearance plus optimiser.padding_m); the room of one
    transit state, how far (m) any robot point may move from there and stay free in that world (its
    exact clearance less the inflation); the robot motion per unit joint displacement
    (displacement_bounds, no inflation) and the checks' step; and the wrist's room from the
    forearm over A5 (collision/wrist.py), in the same terms as a transit state's."""

    states_free: Callable[[str, np.ndarray], bool]
    state_free: Callable[[str, np.ndarray], bool]  # one state, in the same world
    transit_room: Callable[[np.ndarray], float]
    radii: np.ndarray  # (6,) m/rad
    max_step: float  # rad, 2-norm of a step in all six joints
    wrist_room: tuple[np.ndarray, np.ndarray] | None = None  # (A5 values, room there), m
    # every pair's distance at one transit state in the check's world (its exact distance less the
    # inflation), in a fixed order of the pairs
    transit_distances: Callable[[np.ndarray], np.ndarray] | None = None


def optimised(robot: RobotModel, cell: Cell, subspace: LevelSubspace, motion: MotionPath, timed: TimedMotion,
              tools: ToolExpressions, checks: OptimiserChecks) -> TimedMotion:
    """The optimised law if it is quicker than `timed` and passes every check, else `timed`.
    In the level sub-space throughout (the tool straight down) and, with optimiser.tilt, with the
    tool free to tilt within the limit, each from the timing's law; the quicker is kept. (IPOPT
    ends at different local optima from different starts: started from the level program's law,
    the tilted one gave 20.39 s on the default cell, from its iterate and multipliers 20.73 s,
    from the timing's law 20.21 s.)"""
    everywhere = frozenset(kind for kind, _ in _phases(cell, motion))
    level = _search(robot, cell, subspace, motion, timed, tools, checks, everywhere)
    tilted = _search(robot, cell, subspace, motion, timed, tools, checks,
                     frozenset()) if cell.optimiser.tilt else None
    best = min((law for law in (level, tilted) if law is not None), key=lambda law: law.duration, default=None)
    return best if best is not None and best.duration < timed.duration - 1e-9 else timed


def _search(robot: RobotModel, cell: Cell, subspace: LevelSubspace, motion: MotionPath, guide: TimedMotion,
            tools: ToolExpressions, checks: OptimiserChecks, level: frozenset[str]) -> TimedMotion | None:
    """The program's law from `guide` (a law that passes the checks), if it passes them too, with
    the phases in `level` in the level sub-space. Where it collides on a line, it is solved again
    with that line level too; where it collides in the transit, with the knots within
    optimiser.tube_window_knots of each collision held in the tube around `guide`, those of
    earlier rounds too, for up to optimiser.tube_rounds rounds; where it is over a limit, once
    more from itself. The first time it collides in the transit, it is also kept apart from what
    it collides with from there (_kept_apart); the quicker law that passes is kept."""
    count = next(c for kind, c in _phases(cell, motion) if kind == "transit")
    tube: tuple[int, ...] = ()
    rounds = cell.optimiser.tube_rounds
    apart: TimedMotion | None = None
    tried_apart = False
    while True:
        law, verdict, where, line = _solved(robot, cell, subspace, motion, guide, tools, checks, tube, level)
        if verdict == "ok":
            return _quicker(law, apart)
        if verdict != "collides":
            return apart
        if line is not None:  # a tilted box or gripper on a line beside a stack, say
            if line in level:
                return apart
            level = level | {line}
            continue
        near = _near_knots(cell, count, where)
        if not tried_apart and checks.transit_distances is not None and cell.optimiser.avoid_pairs > 0:
            tried_apart = True
            apart = _kept_apart(robot, cell, subspace, motion, guide, tools, checks, tube, level, law, near)
        wider = tuple(sorted(set(tube) | near))
        if rounds == 0 or wider == tube:
            return apart  # no rounds left, or it collides between the knots already held
        tube, rounds = wider, rounds - 1


def _near_knots(cell: Cell, count: int, where: np.ndarray) -> set[int]:
    """The inner transit knots within optimiser.tube_window_knots of a collision at `where`
    (fractions of the transit)."""
    window = cell.optimiser.tube_window_knots / count
    return {i for i in range(1, count) if np.any(np.abs(i / count - where) <= window)}


def _quicker(law: TimedMotion | None, other: TimedMotion | None) -> TimedMotion | None:
    return min((x for x in (law, other) if x is not None), key=lambda x: x.duration, default=None)


def _solved(robot: RobotModel, cell: Cell, subspace: LevelSubspace, motion: MotionPath, guide: TimedMotion,
            tools: ToolExpressions, checks: OptimiserChecks, tube: tuple[int, ...], level: frozenset[str],
            warm: TimedMotion | None = None, avoid: np.ndarray | None = None
            ) -> tuple[TimedMotion, str, np.ndarray, str | None]:
    """_solve's law and its _verdict. Over a limit (IPOPT's last iterate: converged, its bounds
    held only to IPOPT's tolerance, or out of iterations, a little over one), it is slowed until
    its speeds, accelerations and jerks are within their limits (_slowed), and the same program is
    solved once more from it, that law slowed too where it is over one: the quickest of them that
    passes is kept. (Motion 5 of the default cell at optimiser.aim 1.0: a converged iterate 7e-5
    over A1's jerk, slowed by 2e-5, kept 1.3090 s where the program solved again from it went 51 x
    over the jerk limit.) Where none passes, the last one's verdict."""
    iterate, first, *judged = _judged(robot, cell, subspace, motion, guide, checks, _solve(
        robot, cell, subspace, motion, guide, tools, checks, tube, level, warm=warm, avoid=avoid))
    if first is iterate and judged[0] != "limits":  # as solved, and not over a limit: ok, short or colliding
        return first, *judged
    _, law, verdict, where, line = _judged(robot, cell, subspace, motion, guide, checks, _solve(
        robot, cell, subspace, motion, guide, tools, checks, tube, level, warm=iterate, avoid=avoid))
    passed = [x for x, x_verdict in ((first, judged[0]), (law, verdict)) if x_verdict == "ok"]
    if passed:
        return min(passed, key=lambda x: x.duration), "ok", np.zeros(0), None
    return law, verdict, where, line


def _judged(robot: RobotModel, cell: Cell, subspace: LevelSubspace, motion: MotionPath, guide: TimedMotion,
            checks: OptimiserChecks, knots: _Knots) -> tuple[TimedMotion, TimedMotion, str, np.ndarray, str | None]:
    """The knots' law as solved, and the law judged with its _verdict: that one, or, where it is
    over a limit, it slowed (_slowed) where that can be done."""
    law = _sampled(cell, subspace, guide, knots)
    verdict = _verdict(robot, cell, motion, law, checks)
    slowed = _slowed(robot, cell, subspace, motion, guide, knots, law) if verdict[0] == "limits" else None
    if slowed is None:
        return law, law, *verdict
    return law, slowed, *_verdict(robot, cell, motion, slowed, checks)


def _slowed(robot: RobotModel, cell: Cell, subspace: LevelSubspace, motion: MotionPath, guide: TimedMotion,
            knots: _Knots, law: TimedMotion) -> TimedMotion | None:
    """The law on the same path, every instant later by the least factor that brings each sampled
    quantity within its limit (a quantity of order k, speed 1 to jerk 3, scales as the factor to
    the -k); None where none is over (the law is over in what time does not change: a range, the
    tilt, a line's offset) or where the slowed law would be no quicker than `guide` (an iterate
    far over its limits, which slowed would last minutes). An iterate at IPOPT's iteration limit
    can be a little over and still well ahead of every law that keeps the limits (the module's
    note: 1.2821 s, slowed 1.2843 s, where the others took 1.3488 s and more)."""
    def excess(law: TimedMotion) -> float:
        ratios = motion_ratios(robot, cell, law.positions, motion)
        return max(float(np.max(values)) ** (1.0 / QUANTITY_ORDER[name]) for name, values in ratios.items())

    factor = excess(law)
    if not factor > 1.0:
        return None
    for _ in range(_SLOWING_ROUNDS):
        # the samples' differences scale as the law's derivatives only nearly: a little more
        factor *= 1.0 + _SLOWING_MARGIN
        if not math.isfinite(factor) or law.duration * factor >= guide.duration:
            return None
        knots = knots.slowed(factor)
        law = _sampled(cell, subspace, guide, knots)
        factor = excess(law)
        if factor <= 1.0:
            break
    return law


def _kept_apart(robot: RobotModel, cell: Cell, subspace: LevelSubspace, motion: MotionPath, guide: TimedMotion,
                tools: ToolExpressions, checks: OptimiserChecks, tube: tuple[int, ...], level: frozenset[str],
                law: TimedMotion, near: set[int]) -> TimedMotion | None:
    """From a law that collides in the transit near the knots `near`: the program again from that
    law with the nearest pairs' distances at those knots linear in the joints about its states
    (_avoidance), at least the tube's margin; re-linearised about each new law that collides, the
    knots near its collisions added, for up to optimiser.tube_rounds rounds."""
    count = next(c for kind, c in _phases(cell, motion) if kind == "transit")
    avoid = _avoidance(cell, subspace, law, checks, count, near, previous=None)
    for _ in range(cell.optimiser.tube_rounds):
        law, verdict, where, line = _solved(robot, cell, subspace, motion, guide, tools, checks, tube, level,
                                            warm=law, avoid=avoid)
        if verdict == "ok":
            return law
        if verdict != "collides" or line in level:
            return None
        if line is not None:  # on a line: solved again with it level, the rows as they are
            level = level | {line}
            continue
        near = near | _near_knots(cell, count, where)
        avoid = _avoidance(cell, subspace, law, checks, count, near, previous=avoid)
    return None


def _phases(cell: Cell, motion: MotionPath) -> list[tuple[str, int]]:
    retreat, transit, approach = cell.optimiser.knots
    return ([("retreat", retreat)] if motion.retreat is not None else []) + [("transit", transit)] + (
        [("approach", approach)] if motion.approach is not None else [])


def _solve(robot: RobotModel, cell: Cell, subspace: LevelSubspace, motion: MotionPath, timed: TimedMotion,
           tools: ToolExpressions, checks: OptimiserChecks, tube: tuple[int, ...], level: frozenset[str],
           warm: TimedMotion | None = None, avoid: np.ndarray | None = None) -> TimedMotion:
    """The program's law; `tube`: the inner transit knots (1 .. count - 1) held in the tube
    around `timed`; `level`: the phases held in the level sub-space; started from `timed`, or
    from `warm`.

    Its coordinates are the joints but A5's: (A1, A2, A3, A4, bend, A6), the bend how far A5 is
    from the level sub-space's c - A2 - A3. In the level sub-space A4 and the bend are nil (fixed
    variables, which IPOPT drops: the program is then the four joints' one), and a tilt of the
    tool within the limit is a bend or an A4 of a few degrees, bounds IPOPT keeps its iterates in."""
    phases = _phases(cell, motion)
    counts = [count for _, count in phases]
    n, dof = sum(counts), robot.dof
    program = _Program()
    durations = program.variable("T", (len(phases), 1), lower=cell.optimiser.shortest_phase)
    x, v, a = (program.variable(name, (dof, n + 1)) for name in ("X", "V", "A"))
    u = program.variable("U", (dof, n))
    c = subspace.pitch_sum
    qx, qv, qa, qu = (_joints(value, c if value is x else 0.0) for value in (x, v, a, u))
    aim = cell.optimiser.aim
    velocity, acceleration, jerk = (limit * aim for limit in
                                    (robot.velocity_limit, robot.acceleration_limit, robot.jerk_limit))
    # the joints' ranges at the knots (the samples between them are measured by the verdict), and
    # the rest states' values, held exactly, where they lie in the inset
    rests = np.array([motion.start.q, motion.end.q])
    lower = np.minimum(robot.lower + cell.optimiser.range_inset, rests.min(axis=0))
    upper = np.maximum(robot.upper - cell.optimiser.range_inset, rests.max(axis=0))
    # A5 where the wrist clears the forearm (a bend that folds the gripper onto link_4 is a joint
    # bound, not a place: no tube answers it well; measured in the level sub-space, which the
    # tilt limit keeps A4 near)
    if checks.wrist_room is not None:
        a5, room = checks.wrist_room
        lower[4], upper[4] = clear_range(a5, room - cell.optimiser.tube_margin, list(rests[:, 4]), lower[4], upper[4])
    # A4 and the bend within a few tilts (a tilt by t is a bend by t with A4 at 0, or an A4 of
    # t over the sine of the tool's angle to the forearm)
    wrist = cell.optimiser.wrist_tilts * cell.motion.tilt_max
    own = [0, 1, 2, 3, 5]  # rows that are joints
    program.bound(x, np.r_[lower[:3], -wrist, -wrist, lower[5]], np.r_[upper[:3], wrist, wrist, upper[5]])
    program.constrain(qx[4, :], lower[4], upper[4])
    for variable, joint_value, limit in ((v, qv, velocity), (a, qa, acceleration), (u, qu, jerk)):
        program.bound(variable, np.where(np.isin(range(dof), own), -limit, -math.inf),
                      np.where(np.isin(range(dof), own), limit, math.inf))
        program.constrain(joint_value[4, :], -limit[4], limit[4])
    ends = _coordinates(np.array([motion.start.q, motion.end.q]), c)
    # at rest at both ends (A4 and the bend at the end follow from a level approach's start)
    for column, rest, rows in ((0, ends[0], range(dof)), (n, ends[1], own if phases[-1][0] in level else range(dof))):
        for row in rows:
            program.fix(x, column, row, rest[row])
            program.fix(v, column, row, 0.0)
            program.fix(a, column, row, 0.0)
    # the triple integrator, each phase's intervals of equal length
    step = ca.repmat(ca.horzcat(*[ca.repmat(durations[i] / count, 1, count) for i, count in enumerate(counts)]), dof, 1)
    x0, v0, a0 = x[:, :-1], v[:, :-1], a[:, :-1]
    program.constrain(x[:, 1:] - (x0 + step * v0 + step**2 / 2 * a0 + step**3 / 6 * u), 0.0, 0.0)
    program.constrain(v[:, 1:] - (v0 + step * a0 + step**2 / 2 * u), 0.0, 0.0)
    program.constrain(a[:, 1:] - (a0 + step * u), 0.0, 0.0)
    # the tool within the tilt limit at every knot: the box upright wherever it is held, and on
    # every line (what the bound assumes)
    tilt = math.sin(cell.optimiser.tilt_aim * cell.motion.tilt_max)
    program.constrain(ca.sum1(tools.across.map(n + 1)(qx) ** 2), -math.inf, tilt**2)
    knots = list(range(n + 1)) if motion.held is not None else (
        list(range(n - ARRIVAL_SAMPLES, n + 1)) if motion.end.kind == "grasp" else [])
    if knots:
        limit_acceleration = (cell.motion.box_acceleration_max * aim) ** 2
        limit_jerk = (cell.motion.box_jerk_max * aim) ** 2
        box = tools.acceleration.map(len(knots))(qx[:, knots], qv[:, knots], qa[:, knots])
        program.constrain(ca.sum1(box**2), -math.inf, limit_acceleration)
        # the jerk changes at a knot: bounded with the interval before it and the one after
        for at, interval in (([k for k in knots if k > 0], -1), ([k for k in knots if k < n], 0)):
            box_jerk = tools.jerk.map(len(at))(qx[:, at], qv[:, at], qa[:, at], qu[:, [k + interval for k in at]])
            program.constrain(ca.sum1(box_jerk**2), -math.inf, limit_jerk)
    for kind, line_knots, rest_q in (("retreat", list(range(1, counts[0] + 1)), motion.start.q),
                                     ("approach", list(range(n - counts[-1], n)), motion.end.q)):
        if getattr(motion, kind) is not None:
            _line_rows(program, robot, cell, tools, x, qx, kind, line_knots, rest_q, kind in level)
    _level_rows(program, phases, level, x, v, a, u)
    _tube(program, cell, subspace, timed, checks, phases, x, tube)
    if avoid is not None:
        _avoidance_rows(program, phases, x, avoid)
    begin = timed if warm is None else warm
    guess = _guess(cell, subspace, begin, phases)
    for variable, name in ((x, "x"), (v, "v"), (a, "a"), (u, "u")):
        program.start(variable, np.array(guess[name]).T)
    program.start(durations, np.array([[next(s[2] - s[1] for s in begin.spans if s[0] == kind)] for kind, _ in phases]))
    # by L-BFGS the tilted program converges more slowly (at the default cell's 150 iterations
    # its laws came to 20.21 s, at 300 to 20.12 s, at 500 to 20.12 s): its own count; with the
    # exact Hessian a program converges in 30-60 or not at all (its iterations then slow, each
    # regularised again and again): exact_iterations. Each kind its own solvers
    tilted = not level >= {kind for kind, _ in phases}
    program_kind = f"{'free' if motion.held is None else 'held'} {'tilted' if tilted else 'level'}"
    hessian = "exact" if program_kind in cell.optimiser.exact_hessian else "limited-memory"
    iterations = (cell.optimiser.exact_iterations if hessian == "exact" else
                  cell.optimiser.tilt_iterations if tilted else cell.optimiser.iterations)
    shape = (tuple(phases), tuple(knots), iterations, avoid is not None, hessian)  # what makes every expression
    solution = program.solve(ca.sum1(durations), iterations, hessian, tools.solvers, shape)
    return _Knots(tuple(phases), tuple(float(d) for d in solution(durations).ravel()),
                  *(np.asarray(solution(value)).T for value in (x, v, a, u)))


@dataclass(frozen=True)
class _Knots:
    """A program's solution: its phases, each one's duration, the states (x, v, a) at the knots
    and the jerk u over each interval, in the program's coordinates."""

    phases: tuple[tuple[str, int], ...]
    durations: tuple[float, ...]
    x: np.ndarray  # (n + 1, 6)
    v: np.ndarray
    a: np.ndarray
    u: np.ndarray  # (n, 6)

    def slowed(self, factor: float) -> _Knots:
        """The same path with every instant `factor` times later: the speeds divided by it, the
        accelerations by its square, the jerks by its cube."""
        return replace(self, durations=tuple(d * factor for d in self.durations), v=self.v / factor,
                       a=self.a / factor**2, u=self.u / factor**3)


def _line_rows(program: _Program, robot: RobotModel, cell: Cell, tools: ToolExpressions, x: ca.MX, qx: ca.MX,
               kind: str, line_knots: list[int], rest_q: np.ndarray, level: bool) -> None:
    """A line's rows at its knots (the rest's own excluded): the tool tip near the vertical
    through the rest and the line long enough, A6 still. Tilting within the limit, the tool lets
    A1 and the arm begin (or end) their transit moves on the line, where holding them to the
    vertical costs them tens of ms (bounds.py's note)."""
    axis = a1_axis_xy(robot)
    rest_tip = tool_positions(robot, rest_q[None])[0]
    radius = float(np.linalg.norm(rest_tip[:2] - axis))
    # the motion's own values are parameters: one solver serves every motion of the shape
    rest = program.parameter(f"{kind} rest", rest_tip)
    outward = program.parameter(f"{kind} outward", (rest_tip[:2] - axis) / radius)
    tip = tools.position.map(len(line_knots))(qx[:, line_knots])
    # in rows IPOPT solves reliably: the tip at the rest's distance from A1's axis, and across
    # that radius within a share of the tolerance (on a level line, A1 within the turn that moves
    # the tip that far: a bound, which IPOPT holds more reliably than the row)
    program.constrain(ca.sum1((tip[:2, :] - ca.repmat(ca.DM(axis), 1, len(line_knots))) ** 2), radius**2, radius**2)
    near = cell.optimiser.line_knot_share * cell.motion.line_tolerance
    across = math.inf if level else near
    offset = tip[:2, :] - ca.repmat(rest[:2], 1, len(line_knots))
    program.constrain(ca.horzcat(-outward[1], outward[0]) @ offset, -across, across)
    if level:
        turn = near / radius
        for k in line_knots:
            program.bound_at(x, k, 0, rest_q[0] - turn, rest_q[0] + turn)
    top = len(line_knots) - 1 if kind == "retreat" else 0
    program.constrain(tip[2, top] - rest[2], cell.motion.approach_length + cell.optimiser.line_extra, math.inf)
    for k in line_knots:
        program.fix(x, k, 5, rest_q[5])  # A6 still: a box turning on its line would sweep into the next stack


def _level_rows(program: _Program, phases: list[tuple[str, int]], level: frozenset[str], x: ca.MX, v: ca.MX,
                a: ca.MX, u: ca.MX) -> None:
    """The phases in `level` in the level sub-space: A4 and the bend nil from the first knot of
    each run of them on, their jerks nil over it (no more: the integrator does the rest, and a
    value fixed twice over makes the program degenerate)."""
    first, previous = 0, False
    for kind, count in phases:
        if kind in level:
            if not previous:
                for variable in (x, v, a):
                    program.fix(variable, first, 3, 0.0)
                    program.fix(variable, first, 4, 0.0)
            for k in range(first, first + count):
                program.fix(u, k, 3, 0.0)
                program.fix(u, k, 4, 0.0)
        previous = kind in level
        first += count


def _joints(values, offset: float):
    """The joints (or their rates, offset 0) of the program's coordinates (_solve's note), a
    column each: CasADi values, or a numpy array (6, K)."""
    a5 = offset - values[1, :] - values[2, :] + values[4, :]
    if isinstance(values, np.ndarray):
        return np.vstack([values[:4, :], a5, values[5, :]])
    return ca.vertcat(values[:4, :], a5, values[5, :])


def _coordinates(q: np.ndarray, pitch_sum: float) -> np.ndarray:
    """(K, 6) joint values as the program's coordinates: A5 replaced by its bend off the level
    sub-space (A5 + A2 + A3 - c)."""
    out = np.array(q, dtype=float)
    out[:, 4] = q[:, 4] + q[:, 1] + q[:, 2] - pitch_sum
    return out


def _tube(program: _Program, cell: Cell, subspace: LevelSubspace, timed: TimedMotion, checks: OptimiserChecks,
          phases: list[tuple[str, int]], x: ca.MX, knots: tuple[int, ...]) -> None:
    """Each of these inner transit knots within the room (less a margin) of the law's state at
    the same fraction of its transit, in robot motion: free at those knots in the check's world.
    The rows are there for every inner knot, unbounded for the others, so that every round (and
    every motion of the same shape) is one program with other bounds."""
    first = phases[0][1] if phases[0][0] == "retreat" else 0
    count = next(c for kind, c in phases if kind == "transit")
    centres = _transit_states(cell, timed, count)  # (6, count - 1)
    room = np.full(count - 1, math.inf)
    for i in knots:
        room[i - 1] = checks.transit_room(centres[:, i - 1])
    centres = _coordinates(centres.T, subspace.pitch_sum).T
    radii = checks.radii
    weights = np.array([radii[0], radii[1] + radii[4], radii[2] + radii[4], radii[3], radii[4], radii[5]])
    # at least the margin itself: where the law runs at the edge of the world a knot held to it
    # exactly makes the program infeasible (the check of the law, not the tube, is the guarantee)
    room = np.maximum(room - cell.optimiser.tube_margin, cell.optimiser.tube_margin)
    slack = program.variable("S", centres.shape, lower=0.0)
    for i in range(1, count):
        if i not in knots:  # held far beyond any joint's range: rows that never bind (IPOPT drops fixed variables)
            program.fix(slack, i - 1, None, _FAR_RAD)
    program.start(slack, np.zeros(centres.shape))
    inner = x[:, first + 1:first + count]
    program.constrain(slack - inner, -centres, math.inf)  # slack >= |x - centre|, the centres in the bounds
    program.constrain(slack + inner, centres, math.inf)
    program.constrain(ca.DM(weights).T @ slack, -math.inf, room)


def _avoidance(cell: Cell, subspace: LevelSubspace, law: TimedMotion, checks: OptimiserChecks, count: int,
               knots: set[int], previous: np.ndarray | None) -> np.ndarray:
    """(count - 1, optimiser.avoid_pairs, 7): per inner transit knot (1 .. count - 1), rows
    g . x >= b in the program's coordinates x ([g, b]): the distances of the pairs nearest at the
    law's state at the knot's fraction of its transit, linear in the joints about that state
    (forward differences of the check's distances), at least the tube's margin. At the knots in
    `knots` the rows are made about this law; the others keep their previous rows (or none: nil
    and unbounded)."""
    pairs = cell.optimiser.avoid_pairs
    rows = np.zeros((count - 1, pairs, 7)) if previous is None else previous.copy()
    if previous is None:
        rows[:, :, 6] = -math.inf
    states = _transit_states(cell, law, count).T  # (count - 1, 6)
    step = cell.optimiser.avoid_step
    # the joints of the program's coordinates (_joints) are linear in them: dq/dx
    to_joints = _joints(np.eye(6), 0.0)
    for i in sorted(knots):
        q = states[i - 1]
        d0 = checks.transit_distances(q)
        nearest = np.argsort(d0, kind="stable")[:pairs]
        gradient = np.array([checks.transit_distances(q + step * unit)[nearest] - d0[nearest]
                             for unit in np.eye(6)]).T / step  # (pairs, 6): per joint
        g = gradient @ to_joints
        x0 = _coordinates(q[None], subspace.pitch_sum)[0]
        rows[i - 1, :len(nearest), :6] = g
        rows[i - 1, :len(nearest), 6] = cell.optimiser.tube_margin - d0[nearest] + g @ x0
    return rows


def _avoidance_rows(program: _Program, phases: list[tuple[str, int]], x: ca.MX, avoid: np.ndarray) -> None:
    """The rows of _avoidance at the inner transit knots, their coefficients parameters (nil and
    unbounded where there are none), so that one solver serves every round."""
    count = next(c for kind, c in phases if kind == "transit")
    first = phases[0][1] if phases[0][0] == "retreat" else 0
    inner = x[:, first + 1:first + count]  # (6, count - 1)
    for r in range(avoid.shape[1]):
        g = program.parameter(f"avoid {r}", avoid[:, r, :6].T.ravel(order="F"))  # (6 * (count - 1), 1)
        coefficients = ca.reshape(g, 6, count - 1)
        program.constrain(ca.sum1(coefficients * inner), avoid[:, r, 6], math.inf)


def _transit_states(cell: Cell, law: TimedMotion, count: int) -> np.ndarray:
    """The law's joint values at the inner transit knots' fractions of its transit, (6, count - 1)."""
    _, t0, t1 = next(span for span in law.spans if span[0] == "transit")
    times = np.arange(len(law.positions)) * cell.motion.sample_period
    at = t0 + (t1 - t0) * np.arange(1, count) / count
    return np.array([np.interp(at, times, joint) for joint in law.positions.T])


def _guess(cell: Cell, subspace: LevelSubspace, timed: TimedMotion, phases: list[tuple[str, int]]) -> dict:
    """The timing's law at the knots: each phase's knots evenly over its span."""
    spans = {kind: (t0, t1) for kind, t0, t1 in timed.spans}
    knot_times = [spans[phases[0][0]][0]]
    for kind, count in phases:
        knot_times += list(np.linspace(*spans[kind], count + 1)[1:])
    knot_times = np.array(knot_times)
    times = np.arange(len(timed.positions)) * cell.motion.sample_period

    def at(values: np.ndarray, offset: float) -> list[np.ndarray]:
        coordinates = _coordinates(values, offset)
        return list(np.column_stack([np.interp(knot_times, times, value) for value in coordinates.T]))

    a = at(timed.accelerations, 0.0)
    steps = np.diff(knot_times)
    u = [(a[k + 1] - a[k]) / max(steps[k], 1e-9) for k in range(len(steps))]
    return {"x": at(timed.positions, subspace.pitch_sum), "v": at(timed.velocities, 0.0), "a": a, "u": u}


def _sampled(cell: Cell, subspace: LevelSubspace, timed: TimedMotion, knots: _Knots) -> TimedMotion:
    """The program's law sampled every period: exact, the jerk is constant over each interval."""
    phases, durations = knots.phases, knots.durations
    steps = np.concatenate([np.full(count, duration / count) for (_, count), duration in zip(phases, durations)])
    starts = np.concatenate([[0.0], np.cumsum(steps)])
    total = float(starts[-1])
    period = cell.motion.sample_period
    times = np.arange(int(math.ceil(total / period - 1e-9)) + 1) * period
    index = np.clip(np.searchsorted(starts, times, side="right") - 1, 0, len(steps) - 1)
    d = np.minimum(times, total)[:, None] - starts[index][:, None]
    x, v, a, u = knots.x, knots.v, knots.a, knots.u
    q = x[index] + d * v[index] + d**2 / 2 * a[index] + d**3 / 6 * u[index]
    qd = v[index] + d * a[index] + d**2 / 2 * u[index]
    qdd = a[index] + d * u[index]
    past = times >= total
    q[past], qd[past], qdd[past] = x[-1], 0.0, 0.0
    spans, clock = [], 0.0
    for (kind, _), duration in zip(phases, durations):
        spans.append((kind, clock, clock + duration))
        clock += duration
    return replace(timed, positions=_joints(q.T, subspace.pitch_sum).T, velocities=_joints(qd.T, 0.0).T,
                   accelerations=_joints(qdd.T, 0.0).T, spans=tuple(spans), duration=total, peak_ratios={},
                   clocked=False, optimised=True)


def _verdict(robot: RobotModel, cell: Cell, motion: MotionPath, law: TimedMotion,
             checks: OptimiserChecks) -> tuple[str, np.ndarray, str | None]:
    """"ok", "limits" (a sample over a limit, or a line off its vertical), "short" (a line shorter
    than motion.approach_length_m on the samples) or "collides"; where it
    collides in the transit (fractions of its duration), or the line it collides on."""
    none = np.zeros(0)
    if np.any(law.positions < robot.lower) or np.any(law.positions > robot.upper):
        return "limits", none, None  # between the knots, where the program does not look
    ratios = motion_ratios(robot, cell, law.positions, motion)
    if max(float(np.max(values)) for values in ratios.values()) > 1.0:
        return "limits", none, None
    period = cell.motion.sample_period
    poses = tool_poses(robot, law.positions)
    tilted = -poses[:, 2, 2] < math.cos(cell.motion.tilt_max)
    for kind, t0, t1 in law.spans:
        first, last = int(math.floor(t0 / period)), min(len(law.positions) - 1, int(math.ceil(t1 / period)))
        states = law.positions[first:last + 1]
        if (motion.held is not None or kind != "transit") and np.any(tilted[first:last + 1]):
            return "limits", none, None
        if kind != "transit":
            rest = tool_positions(robot, (motion.start.q if kind == "retreat" else motion.end.q)[None])[0]
            tips = poses[first:last + 1, :3, 3]
            off = np.linalg.norm(tips[:, :2] - rest[:2], axis=1)
            if float(np.max(off)) > cell.optimiser.line_sample_share * cell.motion.line_tolerance:
                return "limits", none, None
            # the line's height as the validator measures it, on the samples (its top knot's height
            # is exact, but the samples need not reach it)
            end, direction = (0, 1) if kind == "retreat" else (len(law.positions) - 1, -1)
            if line_height(poses[:, :3, 3], end, direction, cell.motion.line_tolerance) < cell.motion.approach_length:
                return "short", none, None
            # the box's (or, less far across, the gripper's) lower edge above the rest's: a tilt
            # by t lowers it by at most the box's half diagonal times sin t, and the touch allowed
            # on the line is no overlap (half the validator's allowance: the knots' heights are
            # IPOPT's, within microns)
            lever = float(np.hypot(cell.box.size[0], cell.box.size[1])) / 2.0
            sines = np.linalg.norm(poses[first:last + 1, :2, 2], axis=1)
            if np.any(tips[:, 2] - rest[2] < lever * sines - cell.motion.touch_overlap_max / 2.0):
                return "collides", none, kind
        if checks.states_free(kind, subdivided(states, checks.max_step)):
            continue
        if kind != "transit":
            return "collides", none, kind
        hits = [k for k in range(len(states) - 1)
                if not all(checks.state_free(kind, q) for q in subdivided(states[k:k + 2], checks.max_step))]
        return "collides", ((first + np.array(hits)) * period - t0) / (t1 - t0), None
    return "ok", none, None


class _Program:
    """A nonlinear program over matrix variables with bounds and starts, and constraints with
    bounds; solved by IPOPT from the starts."""

    def __init__(self) -> None:
        self._variables: list[ca.MX] = []
        self._lower: list[np.ndarray] = []
        self._upper: list[np.ndarray] = []
        self._start: list[np.ndarray] = []
        self._constraints: list[ca.MX] = []
        self._low: list[np.ndarray] = []
        self._high: list[np.ndarray] = []
        self._parameters: list[tuple[ca.MX, np.ndarray]] = []

    def parameter(self, name: str, value: np.ndarray) -> ca.MX:
        """A value the program's expressions use that differs between programs of one shape."""
        value = np.asarray(value, dtype=float).reshape(-1, 1)
        symbol = ca.MX.sym(name, *value.shape)
        self._parameters.append((symbol, value))
        return symbol

    def variable(self, name: str, shape: tuple[int, int], lower: float = -math.inf) -> ca.MX:
        symbol = ca.MX.sym(name, *shape)
        self._variables.append(symbol)
        self._lower.append(np.full(shape, lower))
        self._upper.append(np.full(shape, math.inf))
        self._start.append(np.zeros(shape))
        return symbol

    def _index(self, symbol: ca.MX) -> int:
        return next(i for i, s in enumerate(self._variables) if s is symbol)

    def bound(self, symbol: ca.MX, lower: np.ndarray, upper: np.ndarray) -> None:
        """Row-wise bounds (one per row, every column)."""
        i = self._index(symbol)
        self._lower[i] = np.maximum(self._lower[i], np.asarray(lower)[:, None])
        self._upper[i] = np.minimum(self._upper[i], np.asarray(upper)[:, None])

    def fix(self, symbol: ca.MX, column: int, row: int | None, value) -> None:
        i = self._index(symbol)
        rows = slice(None) if row is None else row
        self._lower[i][rows, column] = value
        self._upper[i][rows, column] = value

    def bound_at(self, symbol: ca.MX, column: int, row: int, lower: float, upper: float) -> None:
        """Bounds on one entry, within those it has."""
        i = self._index(symbol)
        self._lower[i][row, column] = max(self._lower[i][row, column], lower)
        self._upper[i][row, column] = min(self._upper[i][row, column], upper)

    def start(self, symbol: ca.MX, value: np.ndarray) -> None:
        i = self._index(symbol)
        self._start[i] = np.clip(np.asarray(value, dtype=float), self._lower[i], self._upper[i])

    def constrain(self, expression: ca.MX, low, high) -> None:
        flat = ca.vec(expression)
        self._constraints.append(flat)
        self._low.append(np.broadcast_to(np.ravel(low, order="F"), flat.shape[:1]) if np.size(low) > 1
                         else np.full(flat.shape[0], float(low)))
        self._high.append(np.broadcast_to(np.ravel(high, order="F"), flat.shape[:1]) if np.size(high) > 1
                          else np.full(flat.shape[0], float(high)))

    def solve(self, objective: ca.MX, iterations: int, hessian: str, solvers: dict,
              shape: tuple) -> Callable[[ca.MX], np.ndarray]:
        """The values of the variables at IPOPT's last iterate (converged or not: the caller
        checks the law itself), with the Lagrangian's Hessian `hessian` (IPOPT's
        hessian_approximation). `solvers`: built ones by `shape`, which must fix every expression
        and the Hessian (only bounds, parameters and starts may differ)."""
        sizes = (sum(v.numel() for v in self._variables), sum(c.numel() for c in self._constraints))
        if shape in solvers:
            solver, built_sizes = solvers[shape]
            if built_sizes != sizes:
                raise AssertionError(f"a program of shape {shape} with other sizes: {sizes}, not {built_sizes}")
        else:
            solver = self._solver(objective, iterations, hessian)
            solvers[shape] = (solver, sizes)

        def flat(parts: list[np.ndarray]) -> np.ndarray:
            return np.concatenate([np.ravel(p, order="F") for p in parts])

        result = solver(x0=flat(self._start), lbx=flat(self._lower), ubx=flat(self._upper),
                        p=flat([value for _, value in self._parameters]) if self._parameters else [],
                        lbg=np.concatenate(self._low), ubg=np.concatenate(self._high))
        values = np.array(result["x"]).ravel()
        offsets = np.cumsum([0] + [v.numel() for v in self._variables])

        def value(symbol: ca.MX) -> np.ndarray:
            i = self._index(symbol)
            return values[offsets[i]:offsets[i + 1]].reshape(self._variables[i].shape, order="F")

        return value

    def _solver(self, objective: ca.MX, iterations: int, hessian: str) -> ca.Function:
        w = ca.vertcat(*(ca.vec(v) for v in self._variables))
        # expanded to scalar expressions: seconds to build, but every iteration several times quicker
        p = ca.vertcat(*(symbol for symbol, _ in self._parameters))
        return ca.nlpsol("law", "ipopt", {"x": w, "p": p, "f": objective, "g": ca.vertcat(*self._constraints)},
                           {"print_time": False, "error_on_fail": False, "expand": True,
                            "ipopt": {"print_level": 0, "max_iter": iterations, "tol": 1e-6, "sb": "yes",
                                      "warm_start_init_point": "yes", "mu_init": 1e-5, "bound_push": 1e-8,
                                      "warm_start_bound_push": 1e-8, "warm_start_mult_bound_push": 1e-8,
                                      "mu_strategy": "adaptive", "hessian_approximation": hessian}})
