"""Read a cell TOML file into a validated `Cell`; every error names file, field and reason."""

from __future__ import annotations

import hashlib
import math
import tomllib
from pathlib import Path
from typing import Any

import numpy as np

from palplan.cellfile.schema import (
    PROGRAMS,
    BoxSpec,
    Cell,
    IKSettings,
    MotionRules,
    Obstacle,
    OptimiserSettings,
    PalletSpec,
    PickSpec,
    PlannerSettings,
    RobotSpec,
    TimingSettings,
)
from palplan.errors import CellError

_ALGORITHMS = ("RRTConnect", "RRT", "BKPIECE1", "KPIECE1", "LBKPIECE1", "PRM")


class TomlReader:
    """Typed access to one TOML document, raising CellError with the dotted field name."""

    def __init__(self, path: str, data: dict[str, Any]) -> None:
        self.path = path
        self.data = data

    def fail(self, field: str, reason: str) -> CellError:
        return CellError(self.path, field, reason)

    def table(self, field: str) -> dict[str, Any]:
        value = self._lookup(field)
        if not isinstance(value, dict):
            raise self.fail(field, "must be a table")
        return value

    def _lookup(self, field: str) -> Any:
        node: Any = self.data
        for part in field.split("."):
            if not isinstance(node, dict) or part not in node:
                raise self.fail(field, "missing")
            node = node[part]
        return node

    def has(self, field: str) -> bool:
        try:
            self._lookup(field)
        except CellError:
            return False
        return True

    def string(self, field: str) -> str:
        value = self._lookup(field)
        if not isinstance(value, str) or not value:
            raise self.fail(field, f"must be a non-empty string, got {value!r}")
        return value

    def subset(self, field: str, allowed: tuple[str, ...]) -> frozenset[str]:
        value = self._lookup(field)
        if not isinstance(value, list) or any(v not in allowed for v in value) or len(set(value)) != len(value):
            raise self.fail(field, f"must be a list of distinct names among {', '.join(repr(a) for a in allowed)}, "
                                   f"got {value!r}")
        return frozenset(value)

    def boolean(self, field: str) -> bool:
        value = self._lookup(field)
        if not isinstance(value, bool):
            raise self.fail(field, f"must be true or false, got {value!r}")
        return value

    def number(self, field: str, *, positive: bool = False, min_value: float | None = None,
               max_value: float | None = None) -> float:
        value = self._lookup(field)
        return _check_number(self, field, value, positive, min_value, max_value)

    def integer(self, field: str, *, min_value: int = 0) -> int:
        value = self._lookup(field)
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.fail(field, f"must be an integer, got {value!r}")
        if value < min_value:
            raise self.fail(field, f"must be at least {min_value}, got {value}")
        return value

    def vector(self, field: str, length: int, *, positive: bool = False) -> np.ndarray:
        value = self._lookup(field)
        if not isinstance(value, list) or len(value) != length:
            raise self.fail(field, f"must be a list of {length} numbers, got {value!r}")
        return np.array([_check_number(self, f"{field}[{i}]", v, positive, None, None)
                         for i, v in enumerate(value)], dtype=float)


def _fractions(reader: TomlReader, field: str) -> tuple[float, ...]:
    value = reader._lookup(field)
    if not isinstance(value, list) or not value:
        raise reader.fail(field, f"must be a non-empty list of numbers in (0, 1], got {value!r}")
    return tuple(_check_number(reader, f"{field}[{i}]", v, True, None, 1.0) for i, v in enumerate(value))


def _signed_fractions(reader: TomlReader, field: str) -> tuple[float, ...]:
    """A list (maybe empty) of non-zero numbers in [-1, 1]: zero is always tried."""
    value = reader._lookup(field)
    if not isinstance(value, list):
        raise reader.fail(field, f"must be a list of numbers in [-1, 1], got {value!r}")
    numbers = tuple(_check_number(reader, f"{field}[{i}]", v, False, -1.0, 1.0) for i, v in enumerate(value))
    if any(n == 0.0 for n in numbers):
        raise reader.fail(field, "must not list 0 (a line's top without acceleration is always tried)")
    return numbers


def _increasing_positive(reader: TomlReader, field: str) -> tuple[float, ...]:
    value = reader._lookup(field)
    if not isinstance(value, list):
        raise reader.fail(field, f"must be a list of numbers, got {value!r}")
    numbers = [_check_number(reader, f"{field}[{i}]", v, True, None, None) for i, v in enumerate(value)]
    if any(b <= a for a, b in zip(numbers, numbers[1:])):
        raise reader.fail(field, f"must increase, got {value!r}")
    return tuple(numbers)


def _rate_range(reader: TomlReader, field: str) -> tuple[float, float]:
    """[lowest, highest]: 0 < lowest <= 1 <= highest (the old clock, rate 1, must lie within)."""
    value = reader._lookup(field)
    if not isinstance(value, list) or len(value) != 2:
        raise reader.fail(field, f"must be [lowest, highest], got {value!r}")
    lowest = _check_number(reader, f"{field}[0]", value[0], True, None, 1.0)
    highest = _check_number(reader, f"{field}[1]", value[1], True, 1.0, None)
    return lowest, highest


def _check_number(reader: TomlReader, field: str, value: Any, positive: bool,
                  min_value: float | None, max_value: float | None) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise reader.fail(field, f"must be a number, got {value!r}")
    number = float(value)
    if not math.isfinite(number):
        raise reader.fail(field, f"must be finite, got {value!r}")
    if positive and number <= 0.0:
        raise reader.fail(field, f"must be positive, got {value!r}")
    if min_value is not None and number < min_value:
        raise reader.fail(field, f"must be at least {min_value}, got {value!r}")
    if max_value is not None and number > max_value:
        raise reader.fail(field, f"must be at most {max_value}, got {value!r}")
    return number


def read_toml(path: str | Path) -> tuple[bytes, dict[str, Any]]:
    """A TOML file's bytes and its data; CellError naming the file if it cannot be read or parsed."""
    shown = str(path)
    try:
        raw = Path(path).read_bytes()
    except OSError as exc:
        raise CellError(shown, "(file)", f"cannot be read: {exc.strerror or exc}") from None
    try:
        return raw, tomllib.loads(raw.decode("utf-8"))
    except (UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise CellError(shown, "(file)", f"is not valid TOML: {exc}") from None


def load_cell(path: str | Path, edits: dict[str, Any] | None = None) -> Cell:
    """Load and validate a cell file. Raises CellError naming the file, the field and the reason.
    edits: field -> value, set in the file's data before it is read (fields as the errors name
    them, e.g. "pick.center_m", "obstacles[3].center_m"); the cell's hash covers them too."""
    file_path = Path(path)
    shown = str(path)
    raw, data = read_toml(path)
    if edits:
        for field, value in edits.items():
            _set_field(shown, data, field, value)
        raw += repr(sorted(edits.items())).encode()
    reader = TomlReader(shown, data)

    robot = _robot(reader, file_path.parent)
    obstacles = _obstacles(reader)
    names = {o.name for o in obstacles}
    box = BoxSpec(size=reader.vector("box.size_m", 3, positive=True),
                  mass=reader.number("box.mass_kg", positive=True),
                  symmetric_yaw=reader.boolean("box.symmetric_yaw"))
    pick = PickSpec(center=reader.vector("pick.center_m", 3),
                    yaw=math.radians(reader.number("pick.yaw_deg")),
                    support=reader.string("pick.support"))
    if pick.support not in names:
        raise reader.fail("pick.support", f"names no obstacle (known: {sorted(names)})")
    pallet = _pallet(reader, names)
    motion = _motion(reader)
    ik = _ik(reader)
    planner = _planner(reader)
    timing = TimingSettings(limit_scale=reader.number("timing.limit_scale", positive=True, max_value=1.0),
                            max_attempts=reader.integer("timing.max_attempts", min_value=1),
                            line_top_fractions=_fractions(reader, "timing.line_top_fractions"),
                            via_fractions=_fractions(reader, "timing.via_fractions"),
                            line_extensions=_increasing_positive(reader, "timing.line_extensions_m"),
                            extended_top_fractions=_fractions(reader, "timing.extended_top_fractions"),
                            line_top_accelerations=_signed_fractions(reader, "timing.line_top_accelerations"),
                            clock_aim=reader.number("timing.clock_aim", positive=True, max_value=1.0),
                            clock_knot_spacing=reader.number("timing.clock_knot_spacing_s", positive=True),
                            clock_rate_range=_rate_range(reader, "timing.clock_rate_range"),
                            clock_trust=reader.number("timing.clock_trust", min_value=1.0),
                            clock_iterations=reader.integer("timing.clock_iterations", min_value=1),
                            clock_attempts=reader.integer("timing.clock_attempts", min_value=1))
    cell = Cell(path=shown, sha256=hashlib.sha256(raw).hexdigest(),
                name=reader.string("cell.name"),
                description=reader.string("cell.description") if reader.has("cell.description") else "",
                robot=robot, obstacles=obstacles, box=box, pick=pick, pallet=pallet,
                motion=motion, ik=ik, planner=planner, timing=timing, optimiser=_optimiser(reader),
                edits=tuple(sorted((edits or {}).items())))
    _check_consistency(reader, cell)
    return cell


def _optimiser(reader: TomlReader) -> OptimiserSettings:
    field = "optimiser.knots"
    knots = reader._lookup(field)
    if (not isinstance(knots, list) or len(knots) != 3
            or any(isinstance(k, bool) or not isinstance(k, int) or k < 2 for k in knots)):
        raise reader.fail(field, f"must be 3 integers of at least 2 (retreat, transit, approach), got {knots!r}")
    return OptimiserSettings(enabled=reader.boolean("optimiser.enabled"), tilt=reader.boolean("optimiser.tilt"),
                             knots=(knots[0], knots[1], knots[2]),
                             aim=reader.number("optimiser.aim", positive=True, max_value=1.0),
                             tilt_aim=reader.number("optimiser.tilt_aim", positive=True, max_value=1.0),
                             iterations=reader.integer("optimiser.iterations", min_value=1),
                             tilt_iterations=reader.integer("optimiser.tilt_iterations", min_value=1),
                             exact_hessian=reader.subset("optimiser.exact_hessian", PROGRAMS),
                             exact_iterations=reader.integer("optimiser.exact_iterations", min_value=1),
                             tube_margin=reader.number("optimiser.tube_margin_m", min_value=0.0),
                             tube_window_knots=reader.integer("optimiser.tube_window_knots", min_value=1),
                             tube_rounds=reader.integer("optimiser.tube_rounds", min_value=0),
                             avoid_pairs=reader.integer("optimiser.avoid_pairs", min_value=0),
                             avoid_step=reader.number("optimiser.avoid_step_rad", positive=True, max_value=0.01),
                             line_extra=reader.number("optimiser.line_extra_m", min_value=0.0),
                             padding=reader.number("optimiser.padding_m", min_value=0.0),
                             check_step=reader.number("optimiser.check_step_m", positive=True),
                             line_knot_share=reader.number("optimiser.line_knot_share", positive=True, max_value=1.0),
                             line_sample_share=reader.number("optimiser.line_sample_share", positive=True,
                                                             max_value=1.0),
                             range_inset=reader.number("optimiser.range_inset_rad", min_value=0.0),
                             shortest_phase=reader.number("optimiser.shortest_phase_s", positive=True),
                             wrist_tilts=reader.number("optimiser.wrist_tilts", min_value=1.0))


def _set_field(shown: str, data: dict[str, Any], field: str, value: Any) -> None:
    """Set one existing field ("table.key", "array[i].key") of the parsed file to value."""
    node: Any = data
    parts = field.split(".")
    for depth, part in enumerate(parts):
        name, _, index = part.partition("[")
        index = index.removesuffix("]")
        last = depth == len(parts) - 1
        if not isinstance(node, dict) or name not in node:
            raise CellError(shown, field, "cannot be edited: no such field in the file")
        if index:
            items = node[name]
            i = int(index) if index.isdigit() else -1
            if not isinstance(items, list) or not 0 <= i < len(items):
                raise CellError(shown, field, "cannot be edited: no such item in the file")
            if last:
                items[i] = value
            node = items[i]
        elif last:
            node[name] = value
        else:
            node = node[name]


def _robot(reader: TomlReader, base_dir: Path) -> RobotSpec:
    urdf_name = reader.string("robot.urdf")
    urdf_path = (base_dir / urdf_name).resolve()
    try:
        urdf_text = urdf_path.read_text(encoding="utf-8")
    except OSError as exc:
        raise reader.fail("robot.urdf", f"cannot read {urdf_path}: {exc.strerror or exc}") from None
    joints_raw = reader._lookup("robot.joints")
    if not isinstance(joints_raw, list) or len(joints_raw) != 6 or not all(
            isinstance(j, str) for j in joints_raw):
        raise reader.fail("robot.joints", "must list the 6 joint names A1..A6 in order")
    pairs_raw = reader._lookup("robot.allowed_self_pairs")
    if not isinstance(pairs_raw, list) or not all(
            isinstance(p, list) and len(p) == 2 and all(isinstance(n, str) for n in p) for p in pairs_raw):
        raise reader.fail("robot.allowed_self_pairs", "must be a list of [link, link] name pairs")
    return RobotSpec(
        urdf_path=str(urdf_path), urdf_text=urdf_text,
        base_xyz=reader.vector("robot.base_xyz_m", 3),
        joints=tuple(joints_raw), tool_frame=reader.string("robot.tool_frame"),
        home=np.radians(reader.vector("robot.home_deg", 6)),
        acceleration_limit=reader.vector("robot.acceleration_limit_rad_s2", 6, positive=True),
        jerk_limit=reader.vector("robot.jerk_limit_rad_s3", 6, positive=True),
        allowed_self_pairs=frozenset(frozenset(p) for p in pairs_raw),
    )


def _obstacles(reader: TomlReader) -> tuple[Obstacle, ...]:
    raw = reader._lookup("obstacles")
    if not isinstance(raw, list) or not raw:
        raise reader.fail("obstacles", "must be a non-empty array of tables ([[obstacles]])")
    result: list[Obstacle] = []
    for i, item in enumerate(raw):
        field = f"obstacles[{i}]"
        sub = TomlReader(reader.path, {"o": item})
        try:
            name = sub.string("o.name")
            shape = sub.string("o.shape")
            center = sub.vector("o.center_m", 3)
            if shape == "box":
                size = sub.vector("o.size_m", 3, positive=True)
            elif shape == "cylinder":
                radius = sub.number("o.radius_m", positive=True)
                size = np.array([radius, radius, sub.number("o.length_m", positive=True)])
            else:
                raise sub.fail("o.shape", f"must be \"box\" or \"cylinder\", got {shape!r}")
        except CellError as exc:
            raise reader.fail(exc.field.replace("o", field, 1), exc.reason) from None
        if any(o.name == name for o in result):
            raise reader.fail(f"{field}.name", f"duplicate obstacle name {name!r}")
        result.append(Obstacle(name=name, shape=shape, center=center, size=size))
    return tuple(result)


def _pallet(reader: TomlReader, names: set[str]) -> PalletSpec:
    obstacle = reader.string("pallet.obstacle")
    if obstacle not in names:
        raise reader.fail("pallet.obstacle", f"names no obstacle (known: {sorted(names)})")
    stacks = reader._lookup("pallet.stacks_xy_m")
    if not isinstance(stacks, list) or not stacks:
        raise reader.fail("pallet.stacks_xy_m", "must be a non-empty list of [x, y] pairs")
    xy = np.array([_pair(reader, stack, f"pallet.stacks_xy_m[{i}]") for i, stack in enumerate(stacks)])
    return PalletSpec(obstacle=obstacle, stacks_xy=xy, layers=reader.integer("pallet.layers", min_value=1),
                      yaw=math.radians(reader.number("pallet.yaw_deg")))


def _pair(reader: TomlReader, value: Any, field: str) -> np.ndarray:
    if not isinstance(value, list) or len(value) != 2:
        raise reader.fail(field, f"must be [x, y], got {value!r}")
    return np.array([_check_number(reader, f"{field}[{k}]", v, False, None, None)
                     for k, v in enumerate(value)])


def _motion(reader: TomlReader) -> MotionRules:
    return MotionRules(
        tilt_max=math.radians(reader.number("motion.tilt_max_deg", positive=True, max_value=90.0)),
        box_acceleration_max=reader.number("motion.box_acceleration_max_m_s2", positive=True),
        box_jerk_max=reader.number("motion.box_jerk_max_m_s3", positive=True),
        clearance_min=reader.number("motion.clearance_min_m", min_value=0.0),
        approach_length=reader.number("motion.approach_length_m", positive=True),
        line_tolerance=reader.number("motion.line_tolerance_m", positive=True, max_value=0.01),
        touch_overlap_max=reader.number("motion.touch_overlap_max_m", min_value=0.0, max_value=0.01),
        dwell=reader.number("motion.dwell_s", min_value=0.0),
        sample_period=reader.number("motion.sample_period_s", positive=True, max_value=0.1),
    )


def _ik(reader: TomlReader) -> IKSettings:
    return IKSettings(
        gain=reader.number("ik.gain", positive=True),
        tolerance=reader.number("ik.tolerance", positive=True),
        damping=reader.number("ik.damping", min_value=0.0),
        step=reader.number("ik.step_s", positive=True),
        max_iterations=reader.integer("ik.max_iterations", min_value=1),
        converged_residual=reader.number("ik.converged_residual", positive=True),
        position_tolerance=reader.number("ik.position_tolerance_m", positive=True),
        orientation_tolerance=math.radians(reader.number("ik.orientation_tolerance_deg", positive=True)),
    )


def _planner(reader: TomlReader) -> PlannerSettings:
    algorithm = reader.string("planner.algorithm")
    if algorithm not in _ALGORITHMS:
        raise reader.fail("planner.algorithm", f"must be one of {list(_ALGORITHMS)}, got {algorithm!r}")
    return PlannerSettings(
        seed=reader.integer("planner.seed", min_value=0),
        algorithm=algorithm,
        time_budget=reader.number("planner.time_budget_s", positive=True),
        max_state_checks=reader.integer("planner.max_state_checks", min_value=1),
        range=reader.number("planner.range_rad", positive=True),
        padding=reader.number("planner.padding_m", min_value=0.0),
        check_step=reader.number("planner.check_step_m", positive=True),
        line_point_spacing=reader.number("planner.line_point_spacing_m", positive=True),
        lift_heights=_increasing_positive(reader, "planner.lift_heights_m"),
    )


def _check_consistency(reader: TomlReader, cell: Cell) -> None:
    """Cross-field checks that a single field's type check cannot see."""
    for table, settings in (("planner", cell.planner), ("optimiser", cell.optimiser)):
        if settings.check_step > settings.padding:
            raise reader.fail(f"{table}.check_step_m",
                              "must not exceed padding_m, or motions between checked states could come "
                              "closer than clearance_min_m")
    pallet = cell.obstacle(cell.pallet.obstacle)
    if pallet.shape != "box":
        raise reader.fail("pallet.obstacle", "the pallet must be a box obstacle")
    half = pallet.size[:2] / 2.0
    footprint = _box_footprint_half(cell.box.size, cell.pallet.yaw)
    for i, (x, y) in enumerate(cell.pallet.stacks_xy):
        if abs(x) + footprint[0] > half[0] + 1e-9 or abs(y) + footprint[1] > half[1] + 1e-9:
            raise reader.fail(f"pallet.stacks_xy_m[{i}]", "a box in this stack overhangs the pallet")
    support = cell.obstacle(cell.pick.support)
    if abs(cell.pick.center[2] - cell.box.size[2] / 2.0 - support.top_z) > 1e-3:
        raise reader.fail("pick.center_m", f"the box bottom (z = {cell.pick.center[2] - cell.box.size[2] / 2:.4f}) "
                          f"does not rest on {support.name} (top z = {support.top_z:.4f})")


def _box_footprint_half(size: np.ndarray, yaw: float) -> np.ndarray:
    c, s = abs(math.cos(yaw)), abs(math.sin(yaw))
    return np.array([c * size[0] + s * size[1], s * size[0] + c * size[1]]) / 2.0
