"""A motion's minimum-time law in joint space, by a nonlinear program (IPOPT through CasADi).

The timing (timing/motion.py) picks the quickest of a family of laws and re-clocks it along its
own path. This stage, when `optimiser.enabled`, lets the path itself change: the free joints
(A1, A2, A3, A6 of the level sub-space, so the box cannot tilt) as a jerk-controlled triple
integrator over three phases, retreat, transit and approach, each of its own duration, the total
minimised, with:
- the joints' positions within their ranges, and their speed, acceleration and jerk within `aim`
  of their limits, at every knot (A5 = c - A2 - A3 too), the jerk exactly (it is piecewise
  constant);
- the box's acceleration and jerk (their norms) at every knot where it counts (held, or the last
  knots before a grasp: fit.motion_ratios);
- on the lines, the tool at the rest pose's distance from A1's axis, A1 within the turn that
  moves it a fifth of the line tolerance off the vertical, and A6 still, at every knot (a box
  turning on its line would sweep into the next stack), the line at least the spec's length plus
  2 mm; a jerk-limited A1 held still on a line could only begin its turn at the line's top;
- A5 where the wrist clears the forearm in the check's world, less the tube's margin
  (collision/wrist.py: in the level sub-space a joint bound, whatever the arm's posture).
Other collisions are not in the program: the result is checked like any transit (the planner's
inflated world, states no further apart than its step, each phase in its scene). Where it
collides in the transit, the program is solved again with the transit knots near each collision
held in a tube around the timing's law: each no further (in robot motion, displacement_bounds)
from the law's state at the same fraction of the transit than that state's room in the check's
world, less a margin; round after round, each adding the knots near its own collisions. A law
over a limit (IPOPT's last iterate, most often where it ran out of iterations) is solved once
more from itself. The law is kept only if it is quicker and its samples pass the fit's own
measures (every limit) and the checks; else the timing's law stays, so this stage can only
shorten a plan. The start is the timing's law, and the same program from the same start gives
the same law (a test solves one twice).

The tool point is a CasADi expression of the joint placements and axes of the pinocchio model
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
from palplan.planning.subspace import FREE_JOINTS, LevelSubspace
from palplan.planning.transit import subdivided
from palplan.robot.kinematics import a1_axis_xy, tool_positions
from palplan.robot.model import RobotModel
from palplan.timing.fit import ARRIVAL_SAMPLES, TimedMotion, motion_ratios
from palplan.types import MotionPath

_LINE_EXTRA_M = 0.002  # the lines a little longer than the spec's minimum: the knots' heights are exact
_LINE_TURN_SHARE = 0.2  # of the cell's line tolerance: how far A1 may turn the tool off the vertical at a line's knots
_LINE_XY_SHARE = 0.8  # of it: how near the vertical through the rest a line's samples stay (between the knots too)
_RANGE_INSET_RAD = 1e-3  # the knots this far inside the joints' ranges: IPOPT holds its bounds to 1e-4,
# and the samples between the knots go a little beyond them where a range binds
_SHORTEST_PHASE_S = 0.05
_FAR_RAD = 100.0  # a tube slack no joint displacement reaches


@dataclass(frozen=True)
class ToolExpressions:
    """The tool point and its time derivatives as functions of the free joints' state."""

    position: ca.Function  # (x) -> p
    acceleration: ca.Function  # (x, v, a) -> p''
    jerk: ca.Function  # (x, v, a, u) -> p'''
    # IPOPT solvers by the program's structure: everything a motion adds is in its bounds and
    # starts, so one solver serves every motion of the same shape (building one takes seconds)
    solvers: dict = field(default_factory=dict, compare=False)


def tool_expressions(robot: RobotModel, subspace: LevelSubspace) -> ToolExpressions:
    x, v, a, u = (ca.SX.sym(name, len(FREE_JOINTS)) for name in "xvau")
    q = ca.vertcat(x[0], x[1], x[2], 0.0, subspace.pitch_sum - x[1] - x[2], x[3])
    p = symbolic_tool_position(robot, q)
    velocity = ca.jtimes(p, x, v)
    acceleration = ca.jtimes(velocity, ca.vertcat(x, v), ca.vertcat(v, a))
    jerk = ca.jtimes(acceleration, ca.vertcat(x, v, a), ca.vertcat(v, a, u))
    return ToolExpressions(ca.Function("p", [x], [p]), ca.Function("pdd", [x, v, a], [acceleration]),
                           ca.Function("pddd", [x, v, a, u], [jerk]))


def symbolic_tool_position(robot: RobotModel, q) -> ca.SX:
    """World position of the tool frame for the 6 joint values q (CasADi), from the model's joint
    placements, joint axes and the tool frame's placement."""
    model = robot.model
    rotation, position = ca.SX.eye(3), ca.SX.zeros(3)
    for joint in range(1, model.njoints):
        placement = model.jointPlacements[joint]
        position = position + rotation @ ca.DM(placement.translation)
        rotation = rotation @ ca.DM(placement.rotation) @ _rotation(_axis(model.joints[joint]), q[joint - 1])
    frame = model.frames[robot.tool_frame_id]
    if frame.parentJoint != model.njoints - 1:
        raise ValueError("the tool frame must hang on the last joint")
    return position + rotation @ ca.DM(frame.placement.translation) + ca.DM(robot.base_translation)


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
    """What the optimised law is checked with: per scene kind, the planner's collision check of
    (K, 6) states (its world inflated); the room of one transit state, how far (m) any robot
    point may move from there and stay free in that world (its exact clearance less the
    inflation); the robot motion per unit joint displacement (displacement_bounds, no inflation)
    and the checks' step; and the wrist's room from the forearm over A5 (collision/wrist.py), in
    the same terms as a transit state's."""

    states_free: Callable[[str, np.ndarray], bool]
    state_free: Callable[[str, np.ndarray], bool]  # one state, in the same world
    transit_room: Callable[[np.ndarray], float]
    radii: np.ndarray  # (6,) m/rad
    max_step: float  # rad, reduced 2-norm
    wrist_room: tuple[np.ndarray, np.ndarray] | None = None  # (A5 values, room there), m


def optimised(robot: RobotModel, cell: Cell, subspace: LevelSubspace, motion: MotionPath, timed: TimedMotion,
              tools: ToolExpressions, checks: OptimiserChecks) -> TimedMotion:
    """The optimised law if it is quicker than `timed` and passes every check, else `timed`.
    Where the program's law collides in the transit, it is solved again with the knots within
    optimiser.tube_window_knots of each collision held in the tube, those of earlier rounds too,
    for up to optimiser.tube_rounds rounds; where it is over a limit, once more from itself."""
    count = next(c for kind, c in _phases(cell, motion) if kind == "transit")
    tube: tuple[int, ...] = ()
    for _ in range(1 + cell.optimiser.tube_rounds):
        law = _solve(robot, cell, subspace, motion, timed, tools, checks, tube)
        verdict, where = _verdict(robot, cell, subspace, motion, law, checks)
        if verdict == "limits":
            # IPOPT's last iterate, most often where it ran out of iterations, a little over a
            # limit: the same program once more, from there
            law = _solve(robot, cell, subspace, motion, timed, tools, checks, tube, warm=law)
            verdict, where = _verdict(robot, cell, subspace, motion, law, checks)
        if verdict == "ok":
            return law if law.duration < timed.duration - 1e-9 else timed
        if verdict != "collides" or len(where) == 0:
            return timed  # the tube only answers a collision in the transit
        window = cell.optimiser.tube_window_knots / count
        wider = tuple(sorted(set(tube) | {i for i in range(1, count) if np.any(np.abs(i / count - where) <= window)}))
        if wider == tube:
            return timed  # it collides between the knots already held
        tube = wider
    return timed


def _phases(cell: Cell, motion: MotionPath) -> list[tuple[str, int]]:
    retreat, transit, approach = cell.optimiser.knots
    return ([("retreat", retreat)] if motion.retreat is not None else []) + [("transit", transit)] + (
        [("approach", approach)] if motion.approach is not None else [])


def _solve(robot: RobotModel, cell: Cell, subspace: LevelSubspace, motion: MotionPath, timed: TimedMotion,
           tools: ToolExpressions, checks: OptimiserChecks, tube: tuple[int, ...],
           warm: TimedMotion | None = None) -> TimedMotion:
    """The program's law; `tube`: the inner transit knots (1 .. count - 1) held in the tube
    around `timed`; started from `timed`, or from `warm`."""
    phases = _phases(cell, motion)
    counts = [count for _, count in phases]
    n, dof = sum(counts), len(FREE_JOINTS)
    program = _Program()
    durations = program.variable("T", (len(phases), 1), lower=_SHORTEST_PHASE_S)
    x, v, a = (program.variable(name, (dof, n + 1)) for name in ("X", "V", "A"))
    u = program.variable("U", (dof, n))
    aim, free = cell.optimiser.aim, list(FREE_JOINTS)
    velocity, acceleration, jerk = (limit * aim for limit in
                                    (robot.velocity_limit, robot.acceleration_limit, robot.jerk_limit))
    start, end = subspace.reduced(motion.start.q), subspace.reduced(motion.end.q)
    # the joints' ranges at the knots (the samples between them are measured by the verdict), and
    # the rest states' values, held exactly, where they lie in the inset
    rests = np.array([motion.start.q, motion.end.q])
    lower = np.minimum(robot.lower + _RANGE_INSET_RAD, rests.min(axis=0))
    upper = np.maximum(robot.upper - _RANGE_INSET_RAD, rests.max(axis=0))
    program.bound(x, lower[free], upper[free])
    program.bound(v, -velocity[free], velocity[free])
    program.bound(a, -acceleration[free], acceleration[free])
    program.bound(u, -jerk[free], jerk[free])
    for column, rest in ((0, start), (n, end)):  # at rest at both ends
        program.fix(x, column, None, rest)
        program.fix(v, column, None, 0.0)
        program.fix(a, column, None, 0.0)
    # A5 = c - A2 - A3 within its range, and where the wrist clears the forearm (a bend that
    # folds the gripper onto link_4 is a joint bound, not a place: no tube answers it well); its
    # rates are minus the sum of A2's and A3's
    a5_range = (lower[4], upper[4])
    if checks.wrist_room is not None:
        a5, room = checks.wrist_room
        a5_range = clear_range(a5, room - cell.optimiser.tube_margin, list(rests[:, 4]), *a5_range)
    program.constrain(subspace.pitch_sum - x[1, :] - x[2, :], *a5_range)
    for values, limit in ((v, velocity[4]), (a, acceleration[4]), (u, jerk[4])):
        program.constrain(-(values[1, :] + values[2, :]), -limit, limit)
    # the triple integrator, each phase's intervals of equal length
    step = ca.repmat(ca.horzcat(*[ca.repmat(durations[i] / count, 1, count) for i, count in enumerate(counts)]), dof, 1)
    x0, v0, a0 = x[:, :-1], v[:, :-1], a[:, :-1]
    program.constrain(x[:, 1:] - (x0 + step * v0 + step**2 / 2 * a0 + step**3 / 6 * u), 0.0, 0.0)
    program.constrain(v[:, 1:] - (v0 + step * a0 + step**2 / 2 * u), 0.0, 0.0)
    program.constrain(a[:, 1:] - (a0 + step * u), 0.0, 0.0)
    knots = list(range(n + 1)) if motion.held is not None else (
        list(range(n - ARRIVAL_SAMPLES, n + 1)) if motion.end.kind == "grasp" else [])
    if knots:
        limit_acceleration = (cell.motion.box_acceleration_max * aim) ** 2
        limit_jerk = (cell.motion.box_jerk_max * aim) ** 2
        box = tools.acceleration.map(len(knots))(x[:, knots], v[:, knots], a[:, knots])
        program.constrain(ca.sum1(box**2), -math.inf, limit_acceleration)
        # the jerk changes at a knot: bounded with the interval before it and the one after
        for at, interval in (([k for k in knots if k > 0], -1), ([k for k in knots if k < n], 0)):
            box_jerk = tools.jerk.map(len(at))(x[:, at], v[:, at], a[:, at], u[:, [k + interval for k in at]])
            program.constrain(ca.sum1(box_jerk**2), -math.inf, limit_jerk)
    length = cell.motion.approach_length + _LINE_EXTRA_M
    axis = a1_axis_xy(robot)
    for kind, line_knots, rest_q, rest_x in (("retreat", list(range(0, counts[0] + 1)), motion.start.q, start),
                                             ("approach", list(range(n - counts[-1], n + 1)), motion.end.q, end)):
        if getattr(motion, kind) is None:
            continue
        rest = tool_positions(robot, rest_q[None])[0]
        tip = tools.position.map(len(line_knots))(x[:, line_knots])
        # the tool at the rest's distance from A1's axis, and A1 within the turn that moves it a
        # share of the line tolerance off the vertical: a jerk-limited A1 then begins (or ends) its
        # turn on the line, where holding it still costs it tens of ms (bounds.py's note)
        radius = float(np.hypot(*(rest[:2] - axis)))
        program.constrain(ca.sum1((tip[:2, :] - ca.repmat(ca.DM(axis), 1, len(line_knots))) ** 2),
                          radius**2, radius**2)
        turn = _LINE_TURN_SHARE * cell.motion.line_tolerance / radius
        for k in line_knots:  # (the rest state's own knot stays fixed: it is within these)
            program.bound_at(x, k, 0, rest_x[0] - turn, rest_x[0] + turn)
        top = len(line_knots) - 1 if kind == "retreat" else 0
        program.constrain(tip[2, top], rest[2] + length, math.inf)
        for k in line_knots:
            program.fix(x, k, 3, rest_x[3])
    _tube(program, cell, subspace, timed, checks, phases, x, tube)
    begin = timed if warm is None else warm
    guess = _guess(cell, subspace, begin, phases)
    for variable, name in ((x, "x"), (v, "v"), (a, "a"), (u, "u")):
        program.start(variable, np.array(guess[name]).T)
    program.start(durations, np.array([[next(s[2] - s[1] for s in begin.spans if s[0] == kind)] for kind, _ in phases]))
    shape = (tuple(phases), tuple(knots), cell.optimiser.iterations)  # what makes every expression
    solution = program.solve(ca.sum1(durations), cell.optimiser.iterations, tools.solvers, shape)
    return _sampled(cell, subspace, timed, phases, list(solution(durations).ravel()),
                    *(list(solution(value).T) for value in (x, v, a, u)))


def _tube(program: _Program, cell: Cell, subspace: LevelSubspace, timed: TimedMotion, checks: OptimiserChecks,
          phases: list[tuple[str, int]], x: ca.MX, knots: tuple[int, ...]) -> None:
    """Each of these inner transit knots within the room (less a margin) of the law's state at
    the same fraction of its transit, in robot motion: free at those knots in the check's world.
    The rows are there for every inner knot, unbounded for the others, so that every round (and
    every motion of the same shape) is one program with other bounds."""
    radii = checks.radii
    weights = np.array([radii[0], radii[1] + radii[4], radii[2] + radii[4], radii[5]])  # A5 moves with A2 + A3
    _, t0, t1 = next(s for s in timed.spans if s[0] == "transit")
    first = phases[0][1] if phases[0][0] == "retreat" else 0
    count = next(c for kind, c in phases if kind == "transit")
    times = np.arange(len(timed.positions)) * cell.motion.sample_period
    at = t0 + (t1 - t0) * np.arange(1, count) / count
    centres = np.array([np.interp(at, times, timed.positions[:, j]) for j in FREE_JOINTS])  # (4, count - 1)
    room = np.full(count - 1, math.inf)
    for i in knots:
        room[i - 1] = checks.transit_room(subspace.full(centres[:, i - 1]))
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


def _guess(cell: Cell, subspace: LevelSubspace, timed: TimedMotion, phases: list[tuple[str, int]]) -> dict:
    """The timing's law at the knots: each phase's knots evenly over its span."""
    spans = {kind: (t0, t1) for kind, t0, t1 in timed.spans}
    knot_times = [spans[phases[0][0]][0]]
    for kind, count in phases:
        knot_times += list(np.linspace(*spans[kind], count + 1)[1:])
    knot_times = np.array(knot_times)
    times = np.arange(len(timed.positions)) * cell.motion.sample_period

    def at(values: np.ndarray) -> list[np.ndarray]:
        reduced = subspace.reduced_many(values)
        return list(np.column_stack([np.interp(knot_times, times, reduced[:, j]) for j in range(reduced.shape[1])]))

    a = at(timed.accelerations)
    steps = np.diff(knot_times)
    u = [(a[k + 1] - a[k]) / max(steps[k], 1e-9) for k in range(len(steps))]
    return {"x": at(timed.positions), "v": at(timed.velocities), "a": a, "u": u}


def _sampled(cell: Cell, subspace: LevelSubspace, timed: TimedMotion, phases: list[tuple[str, int]],
             durations: list[float], x: list, v: list, a: list, u: list) -> TimedMotion:
    """The program's law sampled every period: exact, the jerk is constant over each interval."""
    steps = np.concatenate([np.full(count, duration / count) for (_, count), duration in zip(phases, durations)])
    starts = np.concatenate([[0.0], np.cumsum(steps)])
    total = float(starts[-1])
    period = cell.motion.sample_period
    times = np.arange(int(math.ceil(total / period - 1e-9)) + 1) * period
    index = np.clip(np.searchsorted(starts, times, side="right") - 1, 0, len(steps) - 1)
    d = np.minimum(times, total)[:, None] - starts[index][:, None]
    x, v, a, u = np.array(x), np.array(v), np.array(a), np.array(u)
    q = x[index] + d * v[index] + d**2 / 2 * a[index] + d**3 / 6 * u[index]
    qd = v[index] + d * a[index] + d**2 / 2 * u[index]
    qdd = a[index] + d * u[index]
    past = times >= total
    q[past], qd[past], qdd[past] = x[-1], 0.0, 0.0
    spans, clock = [], 0.0
    for (kind, _), duration in zip(phases, durations):
        spans.append((kind, clock, clock + duration))
        clock += duration
    return replace(timed, positions=subspace.full_many(q), velocities=subspace.full_rates(qd),
                   accelerations=subspace.full_rates(qdd), spans=tuple(spans), duration=total, peak_ratios={},
                   clocked=False, optimised=True)


def _verdict(robot: RobotModel, cell: Cell, subspace: LevelSubspace, motion: MotionPath, law: TimedMotion,
             checks: OptimiserChecks) -> tuple[str, np.ndarray]:
    """"ok", "limits" (a sample over a limit, or a line off its vertical) or "collides"; and
    where it collides in the transit (fractions of its duration; none elsewhere)."""
    none = np.zeros(0)
    if np.any(law.positions < robot.lower) or np.any(law.positions > robot.upper):
        return "limits", none  # between the knots, where the program does not look
    ratios = motion_ratios(robot, cell, law.positions, motion)
    if max(float(np.max(values)) for values in ratios.values()) > 1.0:
        return "limits", none
    period = cell.motion.sample_period
    for kind, t0, t1 in law.spans:
        first, last = int(math.floor(t0 / period)), min(len(law.positions) - 1, int(math.ceil(t1 / period)))
        states = law.positions[first:last + 1]
        if kind != "transit":
            rest = motion.start.q if kind == "retreat" else motion.end.q
            off = tool_positions(robot, states)[:, :2] - tool_positions(robot, rest[None])[0, :2]
            if float(np.max(np.linalg.norm(off, axis=1))) > _LINE_XY_SHARE * cell.motion.line_tolerance:
                return "limits", none
        reduced = subspace.reduced_many(states)
        if checks.states_free(kind, subspace.full_many(subdivided(reduced, checks.max_step))):
            continue
        if kind != "transit":
            return "collides", none
        hits = [k for k in range(len(reduced) - 1)
                if not all(checks.state_free(kind, q)
                           for q in subspace.full_many(subdivided(reduced[k:k + 2], checks.max_step)))]
        return "collides", ((first + np.array(hits)) * period - t0) / (t1 - t0)
    return "ok", none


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

    def solve(self, objective: ca.MX, iterations: int, solvers: dict, shape: tuple) -> Callable[[ca.MX], np.ndarray]:
        """The values of the variables at IPOPT's last iterate (converged or not: the caller
        checks the law itself). `solvers`: built ones by `shape`, which must fix every expression
        (only bounds and starts may differ)."""
        sizes = (sum(v.numel() for v in self._variables), sum(c.numel() for c in self._constraints))
        if shape in solvers:
            solver, built_sizes = solvers[shape]
            if built_sizes != sizes:
                raise AssertionError(f"a program of shape {shape} with other sizes: {sizes}, not {built_sizes}")
        else:
            solver = self._solver(objective, iterations)
            solvers[shape] = (solver, sizes)

        def flat(parts: list[np.ndarray]) -> np.ndarray:
            return np.concatenate([np.ravel(p, order="F") for p in parts])

        result = solver(x0=flat(self._start), lbx=flat(self._lower), ubx=flat(self._upper),
                        lbg=np.concatenate(self._low), ubg=np.concatenate(self._high))
        values = np.array(result["x"]).ravel()
        offsets = np.cumsum([0] + [v.numel() for v in self._variables])

        def value(symbol: ca.MX) -> np.ndarray:
            i = self._index(symbol)
            return values[offsets[i]:offsets[i + 1]].reshape(self._variables[i].shape, order="F")

        return value

    def _solver(self, objective: ca.MX, iterations: int) -> ca.Function:
        w = ca.vertcat(*(ca.vec(v) for v in self._variables))
        # expanded to scalar expressions: seconds to build, but every iteration several times quicker
        return ca.nlpsol("law", "ipopt", {"x": w, "f": objective, "g": ca.vertcat(*self._constraints)},
                           {"print_time": False, "error_on_fail": False, "expand": True,
                            "ipopt": {"print_level": 0, "max_iter": iterations, "tol": 1e-6, "sb": "yes",
                                      "warm_start_init_point": "yes", "mu_init": 1e-5, "bound_push": 1e-8,
                                      "warm_start_bound_push": 1e-8, "warm_start_mult_bound_push": 1e-8,
                                      "mu_strategy": "adaptive", "hessian_approximation": "limited-memory"}})
