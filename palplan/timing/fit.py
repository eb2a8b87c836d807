"""Time one candidate law of a motion within every limit: the lines' height laws and the transit's
Ruckig pieces under per-piece bounds, sampled on the export clock and measured by finite
differences; a piece with a sample over a limit gets lower bounds and the motion is timed again.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from palplan.cellfile.schema import Cell
from palplan.errors import RetimingError
from palplan.planning.subspace import FREE_JOINTS, LevelSubspace
from palplan.robot.kinematics import tool_jacobian, tool_positions
from palplan.robot.model import RobotModel
from palplan.timing.joins import JoinedTransit, JointBounds, State, join_vias, via_velocities
from palplan.timing.line import LineBounds, LineLaw, LineShape, line_bounds, line_law, line_shape, reachable_speed
from palplan.types import MotionPath, VerticalLine
from palplan.validate.derivatives import fd_acceleration, fd_jerk, fd_velocity

_MARGIN = 0.98  # aim a little under a limit when stretching a piece

# A candidate law: its transit ("planned" through the vias, "direct" from line top to line top),
# the speed fractions at the retreat's and the approach's tops, the via speed fraction (one for
# every via, or one per via), and the acceleration fractions at the two tops (of the line's bound;
# + brakes the line's motion there).
Candidate = tuple[str, tuple[float, float], float | tuple[float, ...], tuple[float, float]]


@dataclass(frozen=True)
class TimedMotion:
    """Samples every period from the start (at rest) to the end (at rest, the last sample)."""

    positions: np.ndarray  # (K, 6)
    velocities: np.ndarray
    accelerations: np.ndarray
    spans: tuple[tuple[str, float, float], ...]  # (retreat | transit | approach, start s, end s)
    duration: float  # exact end of the motion (s); the last sample is at or after it
    candidate: Candidate
    attempts: int
    peak_ratios: dict[str, float]
    clocked: bool = False  # run on the new clock along its path (timing/warp.py), not as fitted
    clock_reach: float = math.inf  # s: about what the new clock can make of it (clock_reach)
    optimised: bool = False  # its path and law from the nonlinear program (timing/optimiser/)


def peak_ratios(robot: RobotModel, cell: Cell, q: np.ndarray, holding: bool) -> dict[str, np.ndarray]:
    """|value| / limit per sample (worst joint) of each finite-difference quantity (their orders,
    1 speed, 2 acceleration, 3 jerk, in QUANTITY_ORDER). Jerk values sit between samples (k - 1/2)."""
    h = cell.motion.sample_period
    ratios = {
        "joint velocity": np.max(np.abs(fd_velocity(q, h)) / robot.velocity_limit, axis=1),
        "joint acceleration": np.max(np.abs(fd_acceleration(q, h)) / robot.acceleration_limit, axis=1),
        "joint jerk": np.max(np.abs(fd_jerk(q, h)) / robot.jerk_limit, axis=1),
    }
    if holding:
        tip = tool_positions(robot, q)
        ratios["box acceleration"] = np.linalg.norm(fd_acceleration(tip, h), axis=1) / cell.motion.box_acceleration_max
        ratios["box jerk"] = np.linalg.norm(fd_jerk(tip, h), axis=1) / cell.motion.box_jerk_max
    return ratios


QUANTITY_ORDER = {"joint velocity": 1, "joint acceleration": 2, "joint jerk": 3, "box acceleration": 2, "box jerk": 3}
ARRIVAL_SAMPLES = 3  # the last samples of a motion ending in a grasp whose differences count for the box


def motion_ratios(robot: RobotModel, cell: Cell, q: np.ndarray, motion: MotionPath) -> dict[str, np.ndarray]:
    """peak_ratios as the validator counts them for this motion: the box's wherever it is held,
    and over the last samples of a motion that ends in a grasp (the box counts from the arrival
    sample on, and the differences reaching it are counted)."""
    holding = motion.held is not None
    ratios = peak_ratios(robot, cell, q, holding)
    if motion.end.kind == "grasp" and not holding:
        # the box's differences over the last samples only: from the tail, whose own first values
        # (the rest padded before it) are not used (a jerk reaches 3 samples back)
        tail = peak_ratios(robot, cell, q[-(ARRIVAL_SAMPLES + 3):], True)
        for name in ("box acceleration", "box jerk"):
            values = np.zeros(len(ratios["joint jerk" if name == "box jerk" else "joint acceleration"]))
            count = min(ARRIVAL_SAMPLES, len(values), len(tail[name]))
            values[len(values) - count:] = tail[name][len(tail[name]) - count:]
            ratios[name] = values
    return ratios


@dataclass(frozen=True)
class _Pieces:
    retreat: LineBounds | None
    transit: list[JointBounds]
    approach: LineBounds | None


@dataclass(frozen=True)
class CandidateSetup:
    """What every candidate of one motion shares: the lines' shapes and the starting bounds."""

    shapes: dict[str, LineShape]
    lines: dict[str, LineBounds]
    transit: JointBounds  # the transit pieces' starting bounds: the joints', and a held box's


def transit_bounds(robot: RobotModel, cell: Cell, tops: tuple[np.ndarray, np.ndarray], holding: bool) -> JointBounds:
    """The transit pieces' starting bounds (free joints): the joints' limits scaled, and with a box
    held, each joint bounded where, moving alone, it would give the tool tip the box's
    acceleration or jerk at either end of the transit (tops: its two 6-D configurations)."""
    scale = cell.timing.limit_scale
    free = list(FREE_JOINTS)
    joint = JointBounds(robot.velocity_limit[free] * scale, robot.acceleration_limit[free] * scale,
                        robot.jerk_limit[free] * scale)
    if not holding:
        return joint
    # the fit then measures the box itself (from the joints' limits alone, a held candidate
    # would start too quick for the box and be slowed, fit after fit)
    lever = _tip_levers(robot, tops)
    return JointBounds(joint.velocity, np.minimum(joint.acceleration, cell.motion.box_acceleration_max * scale / lever),
                       np.minimum(joint.jerk, cell.motion.box_jerk_max * scale / lever))


def setup_candidates(robot: RobotModel, cell: Cell, motion: MotionPath) -> CandidateSetup:
    holding = motion.held is not None
    scale = cell.timing.limit_scale
    box_acc = cell.motion.box_acceleration_max * scale if holding else None
    box_jerk = cell.motion.box_jerk_max * scale if holding else None
    tops = tuple(line.points[-1] if line is not None else rest
                 for line, rest in ((motion.retreat, motion.start.q), (motion.approach, motion.end.q)))
    transit = transit_bounds(robot, cell, tops, holding)
    shapes, lines = {}, {}
    for name, line in (("retreat", motion.retreat), ("approach", motion.approach)):
        if line is not None:
            shapes[name] = line_shape(line.heights, line.points)
            lines[name] = line_bounds(shapes[name], line.length, robot.velocity_limit * scale,
                                      robot.acceleration_limit * scale, robot.jerk_limit * scale, box_acc, box_jerk)
    return CandidateSetup(shapes, lines, transit)


def _tip_levers(robot: RobotModel, tops: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
    """Per free joint (A1, A2, A3, A6), the tool tip's speed per unit joint speed in the level
    sub-space (A5 follows -(A2 + A3)): the larger at the two line tops (m/rad)."""
    levers = np.full(len(FREE_JOINTS), 1e-9)
    for top in tops:
        linear = tool_jacobian(robot, top)[:3]
        reduced = linear[:, list(FREE_JOINTS)] - np.outer(linear[:, 4], [0.0, 1.0, 1.0, 0.0])
        levers = np.maximum(levers, np.linalg.norm(reduced, axis=0))
    return levers


def fit_limits(robot: RobotModel, cell: Cell, subspace: LevelSubspace, motion: MotionPath, vias: np.ndarray,
                candidate: Candidate, setup: CandidateSetup, give_up_after: float = math.inf,
                first: MotionLaw | None = None) -> tuple[TimedMotion, MotionLaw] | None:
    """The candidate's law with every sampled peak within its limit, or None once it is no quicker
    than give_up_after (slowing pieces down only makes it longer). `first`: its first_law, if
    already built."""
    bounds = _initial_bounds(setup, vias)
    h = cell.motion.sample_period
    worst: dict[str, float] = {}
    for attempt in range(1, cell.timing.max_attempts + 1):
        if attempt == 1 and first is not None:
            law = first
        else:
            law = _law(subspace, *_build(subspace, motion, vias, candidate, setup, bounds))
        if law.duration >= give_up_after:
            return None
        times, q, qd, qdd, piece_index = _sample(law, h)
        ratios = motion_ratios(robot, cell, q, motion)
        worst = {k: float(np.max(v)) for k, v in ratios.items()}
        if max(worst.values()) <= 1.0:
            timed = TimedMotion(positions=q, velocities=qd, accelerations=qdd, spans=law.spans,
                                duration=law.duration, candidate=candidate, attempts=attempt, peak_ratios=worst,
                                clock_reach=clock_reach(cell, ratios, len(q)))
            return timed, law
        bounds = _stretch(bounds, ratios, piece_index, times, _MARGIN - 0.02 * attempt,
                          whole=attempt > cell.timing.max_attempts // 2)
    detail = ", ".join(f"{k} {v:.3f}" for k, v in worst.items())
    raise RetimingError(f"{motion.label}: limits still exceeded after {cell.timing.max_attempts} attempts "
                        f"(peak / limit: {detail})")


def clock_reach(cell: Cell, ratios: dict[str, np.ndarray], count: int) -> float:
    """About the duration the new clock (timing/warp.py) can give a law, from its samples' ratios
    to their limits: every sample sped up until its most binding quantity meets the clock's aim
    (a quantity of order n grows with the n-th power of the rate), within the clock's range. It
    ignores that the rate must change smoothly: a guide to choose a law by, not a bound."""
    slowness = np.zeros(count)  # per sample, the least time per unit of old time
    for name, values in ratios.items():
        order = QUANTITY_ORDER[name]
        per_sample = np.zeros(count)
        per_sample[:min(count, len(values))] = np.abs(values[:count])
        slowness = np.maximum(slowness, (per_sample / cell.timing.clock_aim) ** (1.0 / order))
    low, high = cell.timing.clock_rate_range
    return float(np.sum(np.clip(slowness, 1.0 / high, 1.0 / low)) * cell.motion.sample_period)


def _initial_bounds(setup: CandidateSetup, vias: np.ndarray) -> _Pieces:
    return _Pieces(setup.lines.get("retreat"), [setup.transit] * (len(vias) - 1), setup.lines.get("approach"))


def _build(subspace: LevelSubspace, motion: MotionPath, vias: np.ndarray, candidate: Candidate,
           setup: CandidateSetup, bounds: _Pieces) -> tuple[dict[str, LineLaw], JoinedTransit]:
    """The lines' and the transit's laws under the pieces' bounds."""
    _, top_fraction, via_fraction, top_acceleration = candidate
    lines: dict[str, LineLaw] = {}
    for name, line in (("retreat", motion.retreat), ("approach", motion.approach)):
        if line is None:
            continue
        line_bounds_now = bounds.retreat if name == "retreat" else bounds.approach
        piece = bounds.transit[0] if name == "retreat" else bounds.transit[-1]
        end = 1 if name == "approach" else 0
        lines[name] = _line(setup.shapes[name], line, line_bounds_now, piece, top_fraction[end],
                            top_acceleration[end], name == "approach", f"{motion.label} {name}")
    start = _top_state(subspace, lines.get("retreat"), motion.start.q)
    end = _top_state(subspace, lines.get("approach"), motion.end.q)
    velocities = via_velocities(vias, setup.transit, via_fraction)
    return lines, join_vias(start, end, vias, velocities, bounds.transit, motion.label)


def first_law(subspace: LevelSubspace, motion: MotionPath, vias: np.ndarray, candidate: Candidate,
              setup: CandidateSetup) -> MotionLaw:
    """The candidate's law under the starting bounds (fit_limits' first attempt); slowing pieces
    only lengthens it, so its duration is a lower bound on the final one."""
    return _law(subspace, *_build(subspace, motion, vias, candidate, setup, _initial_bounds(setup, vias)))


def _line(shape, line: VerticalLine, bounds: LineBounds, transit: JointBounds, fraction: float,
          acceleration: float, reversed_: bool, label: str) -> LineLaw:
    """The line's law; its top speed within reach, and within what the transit piece it joins
    allows; its top acceleration `acceleration` of its bound, braking the line's motion (the rise's,
    or run backwards the descent's) where positive."""
    slope = np.abs(shape.top[1])[list(FREE_JOINTS)] + 1e-12
    bend = np.abs(shape.top[2])[list(FREE_JOINTS)] + 1e-12
    # the transit takes over q' = q_h h' and q'' = q_hh h'^2: both within its piece's bounds
    cap = min(float(np.min(transit.velocity / slope)), float(np.sqrt(np.min(0.9 * transit.acceleration / bend))))
    speed = min(bounds.speed, cap, 0.98 * reachable_speed(line.length, bounds.acceleration, bounds.jerk))
    # in the law's own (rising) time, braking the descent of an approach is a rising acceleration
    top_acceleration = (1.0 if reversed_ else -1.0) * acceleration * bounds.acceleration
    return line_law(shape, line.length, bounds, fraction * speed, reversed_, label, top_acceleration)


def _top_state(subspace: LevelSubspace, line: LineLaw | None, rest: np.ndarray) -> State:
    if line is None:
        x = subspace.reduced(rest)
        return State(x, np.zeros_like(x), np.zeros_like(x))
    q, qd, qdd = line.top_state()
    return State(subspace.reduced(q), subspace.reduced(qd), subspace.reduced(qdd))


@dataclass(frozen=True)
class MotionLaw:
    """One candidate's time law, whole: retreat, transit and approach one after the other."""

    subspace: LevelSubspace
    lines: dict[str, LineLaw]
    transit: JoinedTransit
    spans: tuple[tuple[str, float, float], ...]

    @property
    def duration(self) -> float:
        return self.spans[-1][2]

    def states(self, times: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """q, q', q'' at any times, and the piece of each (0 retreat, 1.. the transit pieces, then
        the approach); past the end, the final rest."""
        count = len(times)
        q, qd, qdd = np.zeros((count, 6)), np.zeros((count, 6)), np.zeros((count, 6))
        piece = np.zeros(count, dtype=int)
        last = self.spans[-1][0]
        for kind, t0, t1 in self.spans:
            # the last part also covers the times past its end: they hold its final state (at rest)
            mask = (times >= t0) & ((times < t1) | (kind == last))
            if kind == "transit":
                x, xd, xdd = self.transit.states(times[mask] - t0)
                q[mask] = self.subspace.full_many(x)
                qd[mask], qdd[mask] = self.subspace.full_rates(xd), self.subspace.full_rates(xdd)
                piece[mask] = 1 + self.transit.piece_of(times[mask] - t0)
            else:
                q[mask], qd[mask], qdd[mask] = self.lines[kind].states(times[mask] - t0)
                piece[mask] = 0 if kind == "retreat" else len(self.transit.pieces) + 1
        tail = times > self.duration
        qd[tail] = 0.0
        qdd[tail] = 0.0
        return q, qd, qdd, piece


def _law(subspace: LevelSubspace, lines: dict[str, LineLaw], transit: JoinedTransit) -> MotionLaw:
    parts: list[tuple[str, float, float]] = []
    clock = 0.0
    for kind in ("retreat", "transit", "approach"):
        if kind == "transit":
            length = transit.duration
        elif kind in lines:
            length = lines[kind].duration
        else:
            continue
        parts.append((kind, clock, clock + length))
        clock += length
    return MotionLaw(subspace, lines, transit, tuple(parts))


def _sample(law: MotionLaw, h: float):
    """Samples of the law at k h and the piece of each sample."""
    times = np.arange(int(math.ceil(law.duration / h - 1e-9)) + 1) * h
    q, qd, qdd, piece = law.states(times)
    return times, q, qd, qdd, piece


def _stretch(bounds: _Pieces, ratios: dict[str, np.ndarray], piece: np.ndarray, times: np.ndarray,
             margin: float, whole: bool) -> _Pieces:
    """Lower the bounds of every piece with a sample over a limit, by ratio / margin: the bound
    of that quantity (a joint's speed, acceleration or jerk), both speed and acceleration for the
    box's acceleration (k^2 and k of a time stretch), all three for its jerk; with `whole`, the
    whole piece runs slower (k = (ratio / margin)^(1/order)). The margin grows with every
    attempt, for peaks that slowing one piece moves to the next."""
    count = len(bounds.transit) + 2
    factors = np.ones((count, 3))  # divisors of speed, acceleration, jerk
    for name, values in ratios.items():
        order = QUANTITY_ORDER[name]
        over = np.flatnonzero(values > 1.0)
        if len(over) == 0:
            continue
        # jerk values sit between samples k-1 and k: charged to sample k-1
        at = np.clip(over - 1, 0, len(times) - 1) if len(values) == len(times) + 1 else over
        excess = np.zeros(count)
        np.maximum.at(excess, piece[at], values[over] / margin)  # the worst excess of each piece
        for p in np.flatnonzero(excess > 0.0):
            if whole:
                k = excess[p] ** (1.0 / order)
                wanted = np.array([k, k * k, k**3])
            elif name == "box jerk":
                wanted = np.array([1.0, 1.0, excess[p]])
            elif name == "box acceleration":
                wanted = np.array([np.sqrt(excess[p]), excess[p], 1.0])
            else:
                wanted = np.ones(3)
                wanted[order - 1] = excess[p]
            factors[p] = np.maximum(factors[p], wanted)

    def lowered(b, f):
        return b if b is None or np.all(f <= 1.0) else b.divided(*f)

    transit = [lowered(b, f) for b, f in zip(bounds.transit, factors[1:-1])]
    return _Pieces(lowered(bounds.retreat, factors[0]), transit, lowered(bounds.approach, factors[-1]))
