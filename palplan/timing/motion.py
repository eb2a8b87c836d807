"""Time one motion: the vertical lines by a jerk-limited height law, the transit by Ruckig through
its vias, joined without a stop; the quickest candidate law whose transit is collision-free.

The lines end (and begin) at a speed, so the transit bends away from them rather than stopping;
how fast is a choice between a quicker motion and a wider bulge away from the planned polyline.
The plain law (lines at rest at their tops, transit stopping at every via) lies exactly on the
collision-checked polyline; every other candidate must be quicker and collision-free. Each
candidate is timed within every limit by timing/fit.py; the one kept is then run on a quicker clock
along the same path, from linear programs, by timing/warp.py.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import NamedTuple

import numpy as np

from palplan.cellfile.schema import Cell
from palplan.errors import RetimingError
from palplan.planning.subspace import FREE_JOINTS, LevelSubspace
from palplan.planning.transit import subdivided
from palplan.robot.model import RobotModel
from palplan.timing.fit import (
    Candidate,
    CandidateSetup,
    MotionLaw,
    TimedMotion,
    first_law,
    fit_limits,
    setup_candidates,
)
from palplan.timing.joins import JoinedTransit
from palplan.timing.sampled import states_at
from palplan.timing.warp import warped
from palplan.types import MotionPath, VerticalLine


def time_motion(robot: RobotModel, cell: Cell, subspace: LevelSubspace, motion: MotionPath,
                transit_free: Callable[[np.ndarray], bool], max_step: float) -> TimedMotion:
    """Time one motion rest to rest, every limit met by the samples and the transit collision-free
    (transit_free checks (K, 6) configurations no further than max_step apart in the sub-space).

    The plain law comes first: it stops at every via, so it lies on the planned polyline, which
    the planner has checked, and it needs no check of its own. Every other candidate (each
    line's top speed, via speed; through the planned vias, or straight from line top to line top,
    where the line tops' speeds bend the path away from the straight segment, also with the lines
    continued up) is kept when it is quicker and its transit is collision-free. Of the laws kept
    in turn, the quickest through the planned vias is tried with each via's own speed raised, one
    via at a time; the one with the most slack for the new clock (fit.clock_reach) is tried with each
    line's top acceleration too; the one of all with the most slack then runs on the new clock.
    """
    search = _Search(robot, cell, subspace, transit_free, max_step)
    planned = motion.transit
    setup = setup_candidates(robot, cell, motion)
    still = (0.0, 0.0)
    plain = Option(motion, setup, "planned", planned, still, 0.0, still)
    timed, law = fit_limits(robot, cell, subspace, motion, planned, _candidate(plain), setup)
    deviation = _polyline_deviation(law.transit, planned)
    if deviation > 1e-6:
        raise RetimingError(f"{motion.label}: the transit stopping at every via leaves the planned "
                            f"polyline by {deviation:.2e} rad")
    # each line's top speed chosen on its own: a slow approach often pays after a quick retreat
    tops = [(up, down) for up in cell.timing.line_top_fractions for down in cell.timing.line_top_fractions]
    options = [Option(motion, setup, "planned", planned, top, via, still)
               for top in tops for via in cell.timing.via_fractions]
    if len(planned) > 2:
        options += [Option(motion, setup, "direct", planned[[0, -1]], top, 0.0, still) for top in tops]
    fractions, quick = cell.timing.line_top_fractions, cell.timing.extended_top_fractions
    for longer, (up, down) in _extended(robot, cell, subspace, motion, transit_free, max_step):
        longer_setup = setup_candidates(robot, cell, longer)
        ends = np.array([_line_top(subspace, longer.retreat, longer.start.q),
                         _line_top(subspace, longer.approach, longer.end.q)])
        name = f"direct, lines +{up:.2f}/+{down:.2f} m"
        options += [Option(longer, longer_setup, name, ends, (a, b), 0.0, still)
                    for a in (quick if up else fractions) for b in (quick if down else fractions)]
    first_kept = _Kept(timed, law, plain)
    search.quickest(options, first_kept)
    through_vias = [k for k in (first_kept, *search.found) if k.option.name == "planned"]
    _raise_each_via(search, min(through_vias, key=lambda k: k.timed.duration), cell.timing.via_raise_fractions)
    # then, around the law with the most slack for the new clock (fit.clock_reach), each line's
    # top acceleration: a line that brakes its motion before the top (or still speeds it there)
    # hands the transit a state it turns from sooner
    kept = min([first_kept, *search.found], key=lambda k: k.timed.clock_reach)
    top, pulls = kept.option.top, (0.0,) + cell.timing.line_top_accelerations
    ups = pulls if kept.option.path.retreat is not None and top[0] > 0.0 else (0.0,)
    downs = pulls if kept.option.path.approach is not None and top[1] > 0.0 else (0.0,)
    search.quickest([kept.option._replace(pull=(a, b)) for a in ups for b in downs if a or b], kept)
    # the new clock runs the same path quicker where the law has slack: of all the laws kept, the
    # one it can make quickest
    laws = [first_kept, *search.found]
    chosen = min(laws, key=lambda k: k.timed.clock_reach)
    result = warped(robot, cell, motion, chosen.law, chosen.timed)
    fastest = min(laws, key=lambda k: k.timed.duration)
    if not result.clocked and fastest is not chosen:  # no clock for it: the quickest as fitted, then
        result = min(result, warped(robot, cell, motion, fastest.law, fastest.timed), key=lambda t: t.duration)
    return result


class Option(NamedTuple):
    """A candidate with what it is timed on."""

    path: MotionPath  # the motion, or the motion with longer lines
    setup: CandidateSetup  # that path's
    name: str  # the transit's: "planned" (through its vias), "direct", ...
    vias: np.ndarray  # the transit's, reduced
    top: tuple[float, float]  # the tops' speed fractions
    via: float | tuple[float, ...]  # the via speed fraction: one for every via, or one per via
    pull: tuple[float, float]  # the tops' acceleration fractions


def _candidate(option: Option) -> Candidate:
    _, _, name, _, top, via, pull = option
    return (name, top, via, pull)


class _Kept(NamedTuple):
    timed: TimedMotion
    law: MotionLaw
    option: Option


@dataclass
class _Search:
    """The candidates' search of one motion, and every law it has kept."""

    robot: RobotModel
    cell: Cell
    subspace: LevelSubspace
    transit_free: Callable[[np.ndarray], bool]
    max_step: float
    found: list[_Kept] = field(default_factory=list)  # every law kept, in turn

    def quickest(self, options: list[Option], kept: _Kept) -> _Kept:
        """The quickest of `options`, fitted within every limit and collision-free, if quicker
        than `kept`; else `kept`. Quickest first by the duration before any slowing (a lower
        bound): once that is no quicker than the best law found, no later candidate can be."""
        ranked = []
        for order, option in enumerate(options):
            path, path_setup, _, vias, *_ = option
            try:
                first = first_law(self.subspace, path, vias, _candidate(option), path_setup)
                ranked.append((first.duration, order, option, first))
            except RetimingError:
                continue  # this candidate cannot be timed; the plain law can
        ranked.sort(key=lambda entry: entry[:2])
        acceleration = self.robot.acceleration_limit[list(FREE_JOINTS)]
        for bound, _, option, first in ranked:
            if bound >= kept.timed.duration:
                break
            path, path_setup, _, vias, *_ = option
            try:
                fitted = fit_limits(self.robot, self.cell, self.subspace, path, vias, _candidate(option), path_setup,
                                    give_up_after=kept.timed.duration, first=first)
            except RetimingError:
                continue
            if fitted is None:
                continue
            timed, law = fitted
            if timed.duration < kept.timed.duration and self.transit_free(
                    _dense_transit(self.subspace, timed, self.cell.motion.sample_period, self.max_step, acceleration)):
                kept = _Kept(timed, law, option)
                self.found.append(kept)
        return kept


def _raise_each_via(search: _Search, kept: _Kept, fractions: tuple[float, ...]) -> None:
    """From a law through the planned vias, each via's speed raised on its own to one of
    `fractions`, the quickest such change kept in turn while one is quicker and collision-free:
    a via by an obstacle need not slow the others. The laws kept go to search.found."""
    count = len(kept.option.vias) - 2
    if count < 1:
        return
    via = kept.option.via
    current = list(via) if isinstance(via, tuple) else [via] * count
    while True:
        options = [kept.option._replace(via=tuple(current[:i] + [f] + current[i + 1:]))
                   for i in range(count) for f in fractions if f > current[i]]
        better = search.quickest(options, kept)
        if better is kept:
            return
        kept = better
        current = list(kept.option.via)


def _line_top(subspace: LevelSubspace, line: VerticalLine | None, rest: np.ndarray) -> np.ndarray:
    return subspace.reduced(line.points[-1] if line is not None else rest)


def _extended(robot: RobotModel, cell: Cell, subspace: LevelSubspace, motion: MotionPath,
              transit_free: Callable[[np.ndarray], bool], max_step: float) -> list[tuple[MotionPath, tuple]]:
    """The motion with its lines continued up (motion.longer_lines: one line, the other or both),
    where reachable and collision-free, with the extensions (up, down): a quick arrival needs its
    run-up, on the vertical rather than in a bulge of the transit. The extensions are checked as
    the transit is (no allowed touch above the spec's line)."""
    def free(line: VerticalLine | None, base: VerticalLine) -> VerticalLine | None:
        if line is None:
            return None
        above = subspace.reduced_many(line.points[len(base.points) - 1:])
        return line if transit_free(subspace.full_many(subdivided(above, max_step))) else None

    longer = motion.longer_lines
    retreats = {0.0: motion.retreat} | {e: free(line, motion.retreat) for e, line in longer.get("retreat", {}).items()}
    approaches = {0.0: motion.approach} | {e: free(line, motion.approach)
                                           for e, line in longer.get("approach", {}).items()}
    return [(replace(motion, retreat=retreat, approach=approach), (up, down))
            for up, retreat in retreats.items() for down, approach in approaches.items()
            if (up or down) and (retreat is not None or not up) and (approach is not None or not down)]


def _polyline_deviation(transit: JoinedTransit, vias: np.ndarray) -> float:
    """Largest distance of the transit's samples from the straight segment of their piece."""
    worst = 0.0
    for i, piece in enumerate(transit.pieces):
        a, b = vias[i], vias[i + 1]
        x = states_at(piece, np.linspace(0.0, piece.duration, 50))[0]
        u = np.clip((x - a) @ (b - a) / max(float((b - a) @ (b - a)), 1e-18), 0.0, 1.0)
        worst = max(worst, float(np.max(np.linalg.norm(x - (a + np.outer(u, b - a)), axis=1))))
    return worst


def _dense_transit(subspace: LevelSubspace, timed: TimedMotion, period: float, max_step: float,
                   acceleration: np.ndarray) -> np.ndarray:
    """Configurations along the transit, no more than max_step of path (reduced 2-norm) apart: its
    samples, with straight subdivisions where they are further apart. The path leaves the chord
    between two samples by at most |a| h^2 / 8, so the step is shortened by twice that."""
    _, t0, t1 = next(span for span in timed.spans if span[0] == "transit")
    first, last = int(math.floor(t0 / period)), min(len(timed.positions) - 1, int(math.ceil(t1 / period)))
    x = subspace.reduced_many(timed.positions[first:last + 1])
    step = max_step - 2.0 * float(np.linalg.norm(acceleration)) * period**2 / 8.0
    return subspace.full_many(subdivided(x, step))
