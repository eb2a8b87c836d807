"""The solver settings: one schema with each setting's default, unit, bounds and meaning.

A cell file describes the cell (robot, obstacles, box, pick, pallet, motion rules); the settings
of the solvers ([ik], [planner], [timing], [optimiser]) have their defaults here, and a cell file
may override any of them in its own table of that name (or `--set` may, for one plan). Every
value, given or default, is read and checked by the same kind.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from palplan.cellfile.reader import (
    TomlReader,
    field_path,
    fractions,
    increasing_positive,
    rate_range,
    shown,
    signed_fractions,
)
from palplan.cellfile.schema import PROGRAMS
from palplan.work_limits import MAX_COUNT, MAX_ITERATIONS, MAX_LINE_LENGTH_M, MIN_SAMPLE_PERIOD_S, MIN_STEP_M

# single-threaded planners only: OMPL grows PRM's roadmap in a second thread, so its result would
# depend on the machine's timing
ALGORITHMS = ("RRTConnect", "RRT", "BKPIECE1", "KPIECE1", "LBKPIECE1")
TABLES = ("ik", "planner", "timing", "optimiser")
_UNIT_SUFFIXES = {"m": "_m", "s": "_s", "rad": "_rad", "deg": "_deg"}  # unit -> the key's suffix


@dataclass(frozen=True)
class Kind:
    """How a setting's value is read and checked, and its bounds in words."""

    read: Callable[[TomlReader, str], Any]
    bounds: str


def number(*, positive: bool = False, min_value: float | None = None, max_value: float | None = None) -> Kind:
    low = "> 0" if positive else f">= {min_value:g}" if min_value is not None else ""
    high = f"<= {max_value:g}" if max_value is not None else ""
    return Kind(lambda r, f: r.number(f, positive=positive, min_value=min_value, max_value=max_value),
                ", ".join(b for b in (low, high) if b) or "any number")


def integer(min_value: int = 0, max_value: int = MAX_COUNT) -> Kind:
    return Kind(lambda r, f: r.integer(f, min_value=min_value, max_value=max_value),
                f"integer >= {min_value}" + (f", <= {max_value}" if max_value != MAX_COUNT else ""))


def rounds(min_value: int = 1) -> Kind:
    """A count of iterations, attempts or rounds: bounded, so that no setting can ask for endless work."""
    return integer(min_value, MAX_ITERATIONS)


def _choice(options: tuple[str, ...]) -> Kind:
    def read(reader: TomlReader, field: str) -> str:
        value = reader.string(field)
        if value not in options:
            raise reader.fail(field, f"must be one of {list(options)}, got {shown(value)}")
        return value
    return Kind(read, "one of " + ", ".join(options))


def _knots(reader: TomlReader, field: str) -> tuple[int, int, int]:
    knots = reader._lookup(field)
    if (not isinstance(knots, list) or len(knots) != 3
            or any(isinstance(k, bool) or not isinstance(k, int) or not 2 <= k <= _MOST_KNOTS for k in knots)):
        raise reader.fail(field, f"must be 3 integers from 2 to {_MOST_KNOTS} (retreat, transit, approach), "
                                 f"got {shown(knots)}")
    return knots[0], knots[1], knots[2]


_MOST_KNOTS = 10_000  # intervals of one phase of an optimiser's program
BOOLEAN = Kind(lambda r, f: r.boolean(f), "true or false")
FRACTIONS = Kind(fractions, "non-empty list, each in (0, 1]")
FRACTIONS_OR_NONE = Kind(lambda r, f: fractions(r, f, may_be_empty=True), "list, each in (0, 1]")
SIGNED_FRACTIONS = Kind(signed_fractions, "list, each in [-1, 1] and not 0")
def _lengths(reader: TomlReader, field: str) -> tuple[float, ...]:
    lengths = increasing_positive(reader, field)
    if lengths and lengths[-1] > MAX_LINE_LENGTH_M:
        raise reader.fail(field, f"must be at most {MAX_LINE_LENGTH_M:g} m each, got {lengths[-1]:g}")
    return lengths


LENGTHS = Kind(_lengths, f"list of positive lengths, increasing, each <= {MAX_LINE_LENGTH_M:g}")


def _steps(reader: TomlReader, field: str) -> tuple[int, ...]:
    steps = reader._lookup(field)
    if (not isinstance(steps, list) or not steps
            or any(isinstance(k, bool) or not isinstance(k, int) or not 1 <= k <= _MOST_STEPS for k in steps)
            or any(a <= b for a, b in zip(steps, steps[1:]))):
        raise reader.fail(field, f"must be a non-empty list of integers from 1 to {_MOST_STEPS}, decreasing, "
                                 f"got {shown(steps)}")
    return tuple(steps)


_MOST_STEPS = 1000  # check steps one coarse check may prove on each side
_MOST_WITNESSES = 64  # states each row is measured against: more cost more than they save
STEP_LEVELS = Kind(_steps, f"non-empty list of integers in [1, {_MOST_STEPS}], decreasing")
RATE_RANGE = Kind(rate_range, "[lowest, highest], 0 < lowest <= 1 <= highest")
KNOTS = Kind(_knots, "3 integers >= 2")
PROGRAM_SUBSET = Kind(lambda r, f: r.subset(f, PROGRAMS), "distinct names among " + ", ".join(PROGRAMS))


@dataclass(frozen=True)
class Setting:
    field: str  # "table.key", as the cell file and --set name it
    default: Any  # as a cell file would write it
    unit: str  # "" for a pure number; the key ends with it (_m, _s, _rad, _deg)
    kind: Kind
    meaning: str

    @property
    def table(self) -> str:
        return self.field.partition(".")[0]

    @property
    def attribute(self) -> str:
        """The settings dataclass's field: the key without its unit."""
        key = self.field.partition(".")[2]
        return key.removesuffix(_UNIT_SUFFIXES.get(self.unit, "\0"))

    def value(self, reader: TomlReader) -> Any:
        """The cell file's value, or the default, read and checked the same way; degrees as radians."""
        if reader.has(self.field):
            value = self.kind.read(reader, self.field)
        else:
            value = self.kind.read(TomlReader(f"(the default of {self.field})", _nested(self.field, self.default)),
                                   self.field)
        return math.radians(value) if self.unit == "deg" else value


def _nested(field: str, value: Any) -> dict[str, Any]:
    table, key = field_path(field)
    return {table: {key: value}}


S = Setting
SETTINGS: tuple[Setting, ...] = (
    # the report's task-function iteration, used as the IK solver
    S("ik.gain", 0.25, "", number(positive=True), "A of the saturating control function"),
    S("ik.tolerance", 0.01, "", number(positive=True), "w_tol of the control function"),
    S("ik.damping", 0.001, "", number(min_value=0.0), "damping of the pseudo-inverse"),
    S("ik.step_s", 0.04, "s", number(positive=True), "integration step of the iteration"),
    S("ik.max_iterations", 400, "", rounds(1), "iterations at most per run"),
    S("ik.converged_residual", 1.0e-12, "", number(positive=True), "converged when every component of r is below"),
    S("ik.position_tolerance_m", 1.0e-6, "m", number(positive=True), "accepted position error of a solution"),
    S("ik.orientation_tolerance_deg", 0.01, "deg", number(positive=True), "accepted orientation error of a solution"),
    # OMPL's transits, checked in a world inflated by the clearance plus the padding
    S("planner.seed", 1, "", integer(1), "seed of the sampling planner (motion k uses seed + k; OMPL ignores 0)"),
    S("planner.algorithm", "RRTConnect", "", _choice(ALGORITHMS), "OMPL planner"),
    S("planner.time_budget_s", 10.0, "s", number(positive=True), "wall time at most per transit query"),
    S("planner.max_state_checks", 200000, "", integer(1), "state checks at most per transit query (deterministic)"),
    S("planner.range_rad", 0.5, "rad", number(positive=True), "longest tree edge of the sampling planner"),
    S("planner.padding_m", 0.008, "m", number(min_value=0.0), "added to motion.clearance_min_m while planning"),
    S("planner.check_step_m", 0.008, "m", number(min_value=MIN_STEP_M),
      "most any robot point moves between two checked states (at most padding_m)"),
    S("planner.coarse_steps", [8, 2], "", STEP_LEVELS,
      "a state free with this many check steps more margin proves as many neighbours each side (widest first)"),
    S("planner.screen_every", 32, "", integer(0, _MOST_STEPS),
      "a row of states is first checked every this many states: most that collide stop there (0: no screen)"),
    S("planner.witnesses", 4, "", integer(0, _MOST_WITNESSES),
      "states last found not free kept per path checker: a row passing near one checks there first (0: none)"),
    S("planner.witness_radius_rad", 0.5, "rad", number(min_value=0.0),
      "a row checks its state nearest a witness first when this near it (the six joints, 2-norm)"),
    S("planner.line_point_spacing_m", 0.01, "m", number(min_value=MIN_STEP_M), "IK points along the vertical lines"),
    S("planner.lift_heights_m", [0.05, 0.10, 0.20], "m", LENGTHS,
      "transits tried before OMPL: across at the higher line top plus each; similar transits from this above an end, "
      "or their vias this much higher"),
    S("planner.a1_margin_deg", 60.0, "deg", number(min_value=0.0, max_value=360.0),
      "OMPL samples A1 within the transit's two ends widened by this (and A1's limits)"),
    S("planner.a6_margin_deg", 0.0, "deg", number(min_value=0.0, max_value=360.0),
      "OMPL samples A6 within the transit's two ends widened by this: A6's turn is the box's"),
    S("planner.via_samples", 8, "", rounds(0),
      "points along OMPL's path tried as the shortened path's only via, or two (cheapest first)"),
    S("planner.shortcut_tries", 12, "", rounds(0), "random shortcuts tried on OMPL's path, each checked whole"),
    S("planner.smoothing_rounds", 1, "", rounds(0),
      "rounds of a searched path's vias pulled towards their neighbours' straight line (0: none)"),
    S("planner.smoothing_steps", [0.5, 0.25], "", FRACTIONS,
      "fractions of the way to that line tried for each via, in this order"),
    S("planner.shortcut_room_m", 0.06, "m", number(min_value=0.0),
      "the shortcuts keep this much more than the planner's margin where they can: room for the law's bow"),
    S("planner.roomy_state_checks", 20000, "", integer(0),
      "OMPL first looks this long for a transit with planner.shortcut_room_m to spare (0: never)"),
    S("planner.shortcut_via_speed", 0.6, "", number(min_value=0.0, max_value=1.0),
      "a shortcut is kept when quicker with each via passed at this fraction of the top speed (0: stops)"),
    # the time laws along the planned paths
    S("timing.limit_scale", 0.95, "", number(positive=True, max_value=1.0), "fraction of every limit aimed at first"),
    S("timing.max_attempts", 12, "", rounds(1), "retries with the offending piece slowed"),
    S("timing.line_top_fractions", [1.0, 0.75, 0.5, 0.25], "", FRACTIONS,
      "speeds tried where a vertical line meets the transit, of the highest (each line its own)"),
    S("timing.via_fractions", [0.6, 0.3, 0.15], "", FRACTIONS,
      "speeds tried through a transit's corner, of the highest in its direction"),
    S("timing.via_raise_fractions", [0.9, 0.75, 0.6, 0.45, 0.3, 0.15], "", FRACTIONS_OR_NONE,
      "then each via's own speed raised to these, in turn, while quicker and free ([]: none)"),
    S("timing.line_extensions_m", [0.05, 0.10], "m", LENGTHS,
      "the lines also tried this much longer, straight across between them ([]: none)"),
    S("timing.extended_top_fractions", [1.0, 0.75], "", FRACTIONS, "top speeds tried for a line made longer"),
    S("timing.line_top_accelerations", [0.3, -0.3], "", SIGNED_FRACTIONS,
      "each line's acceleration at its top, of the line's bound, tried around the law with the most slack "
      "(+ brakes the line's motion, - speeds it; 0 is always tried)"),
    S("timing.clock_aim", 0.99, "", number(positive=True, max_value=1.0),
      "fraction of every limit the new clock on the kept law's path aims at"),
    S("timing.clock_knot_spacing_s", 0.02, "s", number(min_value=MIN_SAMPLE_PERIOD_S),
      "knot spacing of the new clock's spline"),
    S("timing.clock_rate_range", [0.5, 2.0], "", RATE_RANGE, "the new clock's rate (old time per new time)"),
    S("timing.clock_trust", 1.6, "", number(min_value=1.0),
      "each linear program's squared rate within this factor of the last one's"),
    S("timing.clock_iterations", 2, "", rounds(1), "linear programs per clock"),
    S("timing.clock_attempts", 4, "", rounds(1), "clocks tried, the aim lowered around each peak over a limit"),
    # the optimiser: each motion's law also solved in joint space (IPOPT), kept where quicker
    S("optimiser.enabled", False, "", BOOLEAN, "optimise each motion's law in joint space (--optimise)"),
    S("optimiser.tilt", True, "", BOOLEAN, "a second program per motion, the tool free to tilt within the limit"),
    S("optimiser.knots", [12, 60, 12], "", KNOTS, "intervals of the retreat, the transit and the approach"),
    S("optimiser.aim", 0.99, "", number(positive=True, max_value=1.0),
      "fraction of every limit the program aims at, at its knots"),
    S("optimiser.tilt_aim", 0.95, "", number(positive=True, max_value=1.0),
      "fraction of the tilt limit aimed at, at the knots"),
    S("optimiser.iterations", 150, "", rounds(1), "IPOPT's iterations at most in the level programs"),
    S("optimiser.tilt_iterations", 300, "", rounds(1), "IPOPT's iterations at most in the tilted programs"),
    S("optimiser.exact_hessian", ["free tilted"], "", PROGRAM_SUBSET,
      "programs solved with the exact Hessian, the others with L-BFGS"),
    S("optimiser.exact_iterations", 100, "", rounds(1), "IPOPT's iterations at most in those"),
    S("optimiser.tube_margin_m", 0.003, "m", number(min_value=0.0),
      "kept from each state's room in the tube around the timing's law"),
    S("optimiser.tube_window_knots", 6, "", rounds(1), "transit knots this near a collision held in the tube"),
    S("optimiser.tube_rounds", 3, "", rounds(0), "rounds, each adding the tube around the last one's collisions"),
    S("optimiser.avoid_pairs", 3, "", rounds(0),
      "where a law collides in the transit: this many nearest pairs kept apart at each knot near it (0: none)"),
    S("optimiser.avoid_step_rad", 0.00001, "rad", number(positive=True, max_value=0.01),
      "forward-difference step of those distances"),
    S("optimiser.line_extra_m", 0.002, "m", number(min_value=0.0),
      "the program's lines this much longer than motion.approach_length_m"),
    S("optimiser.padding_m", 0.003, "m", number(min_value=0.0),
      "added to motion.clearance_min_m in the world the laws are checked in"),
    S("optimiser.check_step_m", 0.003, "m", number(min_value=MIN_STEP_M),
      "most any robot point moves between two checked states of a law (at most padding_m)"),
    S("optimiser.line_knot_share", 0.2, "", number(positive=True, max_value=1.0),
      "of motion.line_tolerance_m: how far a line's knots may lie across the vertical"),
    S("optimiser.line_sample_share", 0.8, "", number(positive=True, max_value=1.0),
      "of motion.line_tolerance_m: how far any line sample may lie from the vertical"),
    S("optimiser.range_inset_rad", 0.001, "rad", number(min_value=0.0), "the knots this far inside the joints' ranges"),
    S("optimiser.shortest_phase_s", 0.05, "s", number(positive=True), "each phase lasts at least this long"),
    S("optimiser.wrist_tilts", 2.0, "", number(min_value=1.0),
      "A4 and A5's bend off the level sub-space within this many tilt limits, in the tilted programs"),
)
BY_FIELD = {s.field: s for s in SETTINGS}


def read_settings(reader: TomlReader, table: str) -> dict[str, Any]:
    """Attribute -> value for one table's settings (the settings dataclass's keyword arguments)."""
    return {s.attribute: s.value(reader) for s in SETTINGS if s.table == table}


def settings_markdown() -> str:
    """The schema as Markdown tables, one per table (docs/cell-file.md's settings part)."""
    out: list[str] = []
    for table in TABLES:
        out += [f"### `[{table}]`", "", "| field | default | unit | bounds | meaning |",
                "| --- | --- | --- | --- | --- |"]
        for s in SETTINGS:
            if s.table == table:
                out.append(f"| `{s.field}` | `{_toml(s.default)}` | {s.unit or '-'} | {s.kind.bounds} | {s.meaning} |")
        out.append("")
    return "\n".join(out)


def settings_text() -> str:
    """The schema as plain lines (palplan settings)."""
    width = max(len(s.field) for s in SETTINGS)
    return "\n".join(f"{s.field:{width}}  {_toml(s.default):24} {s.unit or '-':4} {s.meaning} ({s.kind.bounds})"
                     for s in SETTINGS)


def _toml(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return f'"{value}"'
    if isinstance(value, list):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    return repr(value)
