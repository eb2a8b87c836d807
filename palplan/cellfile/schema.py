"""Plain, frozen data for a loaded cell, in SI units (metres, radians, seconds)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from palplan.production.scenario import ProductionScenario


@dataclass(frozen=True)
class Obstacle:
    name: str
    shape: str  # "box" or "cylinder"
    center: np.ndarray  # (3,)
    size: np.ndarray  # box: full side lengths (3,); cylinder: (radius, radius, length)

    @property
    def top_z(self) -> float:
        return float(self.center[2] + self.size[2] / 2.0)


@dataclass(frozen=True)
class RobotSpec:
    urdf_path: str
    urdf_text: str
    base_xyz: np.ndarray
    joints: tuple[str, ...]
    tool_frame: str
    home: np.ndarray  # rad
    acceleration_limit: np.ndarray  # rad/s^2
    jerk_limit: np.ndarray  # rad/s^3
    allowed_self_pairs: frozenset[frozenset[str]]
    payload: float  # kg: the most the robot carries at its flange (the gripper's box with it)


@dataclass(frozen=True)
class BoxSpec:
    size: np.ndarray  # length, width, height
    mass: float
    symmetric_yaw: bool

    @property
    def reach_from_tool(self) -> float:
        """How far a point of a held box can be from the tool frame (m): the box hangs from its top
        face's centre, so its centre is half its height below and a corner half its diagonal
        further."""
        return float(np.linalg.norm(self.size) / 2.0 + self.size[2] / 2.0)


@dataclass(frozen=True)
class PickSpec:
    center: np.ndarray
    yaw: float
    support: str


MIRRORS = ("none", "x", "y")  # a layer as it is, or mirrored along the pattern's x or y axis
FILL_ORDERS = ("rows", "columns", "serpentine")  # the order of a layer's slots


@dataclass(frozen=True)
class LayerArrangement:
    """How one layer of a generated pattern lies: its grid turned about the pallet's centre (the
    boxes with it), then mirrored."""

    turn: float  # rad: a quarter turn, 0, 90, 180 or 270 deg
    mirror: str  # one of MIRRORS: "x" takes x to -x in the pattern's frame


@dataclass(frozen=True)
class PatternSpec:
    """A generated pattern: rows x columns boxes per layer, `gap` apart, centred on the pallet."""

    rows: int  # along the pattern's y (row 1 at the lowest y before the layer's turn)
    columns: int  # along the pattern's x (column 1 at the lowest x)
    gap: float  # m: between neighbouring boxes of a layer
    layers: int
    arrangements: tuple[LayerArrangement, ...]  # layer k (0-based) lies as entry k mod their number
    fill_order: str  # one of FILL_ORDERS, within each layer; layer after layer


@dataclass(frozen=True)
class Slot:
    """One place for a box on the pallet, in fill order: where its centre stands on the pallet's
    top face, a whole number of box heights up, and its yaw."""

    layer: int  # 0-based
    stack: int  # 0-based: the explicit form's stack; a pattern's slot within its layer, in fill order
    row: int | None  # 0-based, a pattern's; None in the explicit form
    column: int | None  # 0-based, a pattern's; None in the explicit form
    xy: np.ndarray  # m: the box centre in the pallet's top-face frame
    yaw: float  # rad: the box's yaw in the world
    field: str  # the cell-file field that places it, for errors

    @property
    def name(self) -> str:
        """The slot as errors and labels name it, 1-based."""
        if self.row is None or self.column is None:
            return f"stack {self.stack + 1}, layer {self.layer + 1}"
        return f"layer {self.layer + 1}, row {self.row + 1}, column {self.column + 1}"


@dataclass(frozen=True)
class PalletSpec:
    obstacle: str
    # (n, 2) m in the pallet frame: the explicit form's stack centres; for a pattern its first
    # layer's slot centres (every layer has as many slots)
    stacks_xy: np.ndarray
    layers: int
    yaw: float  # rad: the boxes' yaw (the explicit form), the pattern's frame (a pattern)
    pattern: PatternSpec | None = None  # None: the explicit form, stacks_xy at every layer
    slots: tuple[Slot, ...] = ()  # every slot of one pallet, in fill order

    @property
    def boxes_per_layer(self) -> int:
        return len(self.stacks_xy)


@dataclass(frozen=True)
class MotionRules:
    tilt_max: float  # rad
    box_acceleration_max: float
    box_jerk_max: float
    clearance_min: float
    approach_length: float
    line_tolerance: float  # m: the tool tip's greatest distance from the vertical through the pose, along a line
    touch_overlap_max: float  # m: how far an allowed touch may overlap (the poses' numerical error)
    dwell: float
    sample_period: float


@dataclass(frozen=True)
class IKSettings:
    gain: float
    tolerance: float
    damping: float
    step: float
    max_iterations: int
    converged_residual: float
    position_tolerance: float
    orientation_tolerance: float  # rad


@dataclass(frozen=True)
class PlannerSettings:
    seed: int
    algorithm: str
    time_budget: float
    max_state_checks: int
    range: float
    padding: float
    check_step: float
    coarse_steps: tuple[int, ...]  # check steps of extra margin of each coarse level, widest first
    screen_every: int  # states between the sparse screen's checks along a row (0: none)
    witnesses: int  # states last found not free, tried first on a row passing near one
    witness_radius: float  # rad: how near (joint space, 2-norm)
    line_point_spacing: float
    lift_heights: tuple[float, ...]  # m: transits tried over the line tops raised this much, before OMPL
    a1_margin: float  # rad: OMPL's A1 range, past the span of the transit's two ends
    a6_margin: float  # rad: OMPL's A6 range, past the span of the transit's two ends
    shortcut_tries: int  # random shortcuts tried on OMPL's path
    via_samples: int  # points along OMPL's path tried as the only via or two
    smoothing_rounds: int  # rounds of a searched path's vias pulled towards their neighbours' line
    smoothing_steps: tuple[float, ...]  # fractions of the way to that line tried per via
    shortcut_room: float  # m: kept beyond the planner's margin by the shortcuts, where they can
    roomy_state_checks: int  # OMPL's budget for a path with the shortcuts' room to spare (0: none tried)
    shortcut_via_speed: float  # of the top speed: through each via, in the shortcuts' measure of time


@dataclass(frozen=True)
class TimingSettings:
    limit_scale: float
    max_attempts: int
    line_top_fractions: tuple[float, ...]  # of the highest speed at a vertical line's top, tried
    via_fractions: tuple[float, ...]  # of the corner speed at a transit's vias, tried
    via_raise_fractions: tuple[float, ...]  # then each via's own speed raised to these, in turn
    line_extensions: tuple[float, ...]  # m: vertical lines also tried this much longer, straight across between them
    extended_top_fractions: tuple[float, ...]  # top speeds tried for a line made longer (it is for a quick end)
    # of a line's acceleration bound at its top, tried around the law with the most slack for the clock
    line_top_accelerations: tuple[float, ...]
    clock_aim: float  # fraction of every limit the new clock on the kept law's path aims at
    clock_knot_spacing: float  # s: between the knots of the new clock's spline
    clock_rate_range: tuple[float, float]  # the new clock's rate (old time per new time), lowest and highest
    clock_trust: float  # each linear program's b within this factor of the last one's
    clock_iterations: int  # linear programs per clock
    clock_attempts: int  # clocks tried, the aim lowered around every measured peak over a limit


# the optimiser's programs by the motion (a box held or not) and the tool (level or free to tilt)
PROGRAMS = ("free level", "free tilted", "held level", "held tilted")


@dataclass(frozen=True)
class OptimiserSettings:
    enabled: bool  # each motion's law then optimised in joint space (timing/optimiser/)
    tilt: bool  # a second program per motion, the tool free to tilt within the limit
    knots: tuple[int, int, int]  # intervals of the retreat, the transit and the approach
    aim: float  # fraction of every limit the program aims at
    tilt_aim: float  # fraction of the tilt limit it aims at (the tool tilts further between the knots)
    iterations: int  # IPOPT's iterations at most, per program
    tilt_iterations: int  # the same for the programs where the tool may tilt
    exact_hessian: frozenset[str]  # the programs (of PROGRAMS) IPOPT solves with the exact Hessian, not L-BFGS
    exact_iterations: int  # IPOPT's iterations at most in those
    tube_margin: float  # m: kept from the room inside the tube around the timing's law
    tube_window_knots: int  # the tube around the collisions: the knots this near one
    tube_rounds: int  # programs solved again, each with the tube around its predecessor's collisions too
    avoid_pairs: int  # where a law collides in the transit: this many pairs' distances kept apart, per knot near it
    avoid_step: float  # rad: the forward differences' step of those distances
    line_extra: float  # m: the program's lines this much longer than the spec's
    padding: float  # m: added to the clearance in the world its laws are checked in
    check_step: float  # m: the most any robot point moves between two of their checked states
    line_knot_share: float  # of the line tolerance: how far a line's knots may lie across the vertical
    line_sample_share: float  # of it: how far a line's samples may lie from the vertical
    range_inset: float  # rad: the knots this far inside the joints' ranges
    shortest_phase: float  # s: each phase at least this long
    wrist_tilts: float  # A4 and the bend within this many tilt limits in the tilted programs


@dataclass(frozen=True)
class Cell:
    path: str
    sha256: str
    name: str
    description: str
    robot: RobotSpec
    obstacles: tuple[Obstacle, ...]
    box: BoxSpec
    pick: PickSpec
    pallet: PalletSpec
    motion: MotionRules
    ik: IKSettings
    planner: PlannerSettings
    timing: TimingSettings
    optimiser: OptimiserSettings
    edits: tuple[tuple[str, Any], ...] = ()  # fields set to other values than the file's (load_cell), sorted
    production: ProductionScenario | None = None  # the [production] part (a shift), None: plan as without one

    def obstacle(self, name: str) -> Obstacle:
        for obstacle in self.obstacles:
            if obstacle.name == name:
                return obstacle
        raise KeyError(name)
