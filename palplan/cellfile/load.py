"""Read a cell TOML file into a validated `Cell`; every error names file, field and reason."""

from __future__ import annotations

import hashlib
import math
import re
from pathlib import Path
from typing import Any

import numpy as np

from palplan.bounded_read import UnreadableFile, read_bounded
from palplan.cellfile.pattern import (
    EXPLICIT_FIELD,
    PATTERN_FIELD,
    explicit_slots,
    footprint_half,
    footprints,
    overlap_areas,
    pattern_slots,
    rectangle_gaps,
)
from palplan.cellfile.production import OPTIONAL_FIELDS, REPLACES, read_production
from palplan.cellfile.reader import (
    TomlReader,
    check_number,
    field_path,
    near_miss,
    read_toml,
    shown,
)
from palplan.cellfile.schema import (
    FILL_ORDERS,
    MIRRORS,
    BoxSpec,
    Cell,
    IKSettings,
    LayerArrangement,
    MotionRules,
    Obstacle,
    OptimiserSettings,
    PalletSpec,
    PatternSpec,
    PickSpec,
    PlannerSettings,
    RobotSpec,
    TimingSettings,
)
from palplan.cellfile.settings import BY_FIELD, read_settings
from palplan.cellfile.urdf import check_urdf
from palplan.errors import CellError
from palplan.work_limits import (
    MAX_BOX_ACCELERATION_M_S2,
    MAX_BOX_JERK_M_S3,
    MAX_CELL_BYTES,
    MAX_CELL_EXTENT_M,
    MAX_JOINT_ACCELERATION_RAD_S2,
    MAX_JOINT_JERK_RAD_S3,
    MAX_LINE_LENGTH_M,
    MAX_MOTION_S,
    MAX_OBSTACLES,
    MAX_SLOTS_PER_PALLET,
    MIN_SAMPLE_PERIOD_S,
)

_FOLDER_NAME_LENGTH = 100  # characters of a cell name, which names the output folder
_FOLDER_NAME = re.compile(rf"[A-Za-z0-9][A-Za-z0-9._-]{{0,{_FOLDER_NAME_LENGTH - 1}}}")
_GEOMETRY_TOLERANCE_M = 1e-9  # m: two lengths this near are taken as equal
_EXPLICIT_FIELDS = (EXPLICIT_FIELD, "pallet.layers")  # the explicit stacks' fields
_QUARTER_TURN_DEG = 90.0
_QUARTERS_PER_TURN = 4
_TURN_TOLERANCE_DEG = 1e-9  # deg: a layer's turn this near a quarter turn is that quarter turn
SUPPORTED_SHARE_MIN = 0.5  # of a box's footprint: what must rest on the layer below


def load_cell(path: str | Path, edits: dict[str, Any] | None = None) -> Cell:
    """Load and validate a cell file. Raises CellError naming the file, the field and the reason.
    edits: field -> value, set in the file's data before it is read (fields as the errors name
    them, e.g. "pick.center_m", "obstacles[3].center_m"); the cell's hash covers them too."""
    file_path = Path(path)
    shown = str(path)
    raw, data = read_toml(path)
    for field, value in (edits or {}).items():
        clash = [other for other in REPLACES.get(field, ()) if other in (edits or {})]
        if clash:
            raise CellError(shown, field, f"cannot be edited together with {clash[0]}: give either, not both")
        _set_field(shown, data, field, value)
    reader = TomlReader(shown, data)

    robot = _robot(reader, file_path.parent)
    obstacles = _obstacles(reader)
    names = {o.name for o in obstacles}
    box = BoxSpec(size=reader.sizes("box.size_m"),
                  mass=_box_mass(reader, robot),
                  symmetric_yaw=reader.boolean("box.symmetric_yaw"))
    pick = PickSpec(center=reader.point("pick.center_m"),
                    yaw=math.radians(reader.number("pick.yaw_deg")),
                    support=reader.string("pick.support"))
    if pick.support not in names:
        raise reader.fail("pick.support", f"names no obstacle (known: {sorted(names)})")
    pallet = _pallet(reader, names, box.size)
    motion = _motion(reader)
    ik = IKSettings(**read_settings(reader, "ik"))
    planner = PlannerSettings(**read_settings(reader, "planner"))
    timing = TimingSettings(**read_settings(reader, "timing"))
    optimiser = OptimiserSettings(**read_settings(reader, "optimiser"))
    cell = Cell(path=shown, sha256=cell_sha256(raw, edits or {}),
                name=_cell_name(reader),
                description=reader.string("cell.description") if reader.has("cell.description") else "",
                robot=robot, obstacles=obstacles, box=box, pick=pick, pallet=pallet,
                motion=motion, ik=ik, planner=planner, timing=timing, optimiser=optimiser,
                production=read_production(reader, obstacles, box, pick, pallet, motion),
                edits=tuple(sorted((edits or {}).items())))
    unknown = reader.unknown_fields()
    if unknown:
        first, _, reason = unknown[0].partition(": ")
        others = f"; also {', '.join(u.partition(':')[0] for u in unknown[1:])}" if len(unknown) > 1 else ""
        raise reader.fail(first, reason + others)
    _check_consistency(reader, cell)
    return cell


def cell_sha256(raw: bytes, edits: dict[str, Any]) -> str:
    """A cell's hash: its file's bytes, then its edits (sorted, as repr) when there are any."""
    return hashlib.sha256(raw + (repr(sorted(edits.items())).encode() if edits else b"")).hexdigest()


def _cell_name(reader: TomlReader) -> str:
    """The cell's name, which names its output folder: a plain folder name, never a path."""
    name = reader.string("cell.name")
    if not _FOLDER_NAME.fullmatch(name):
        raise reader.fail("cell.name", "must be a folder name of at most "
                          f"{_FOLDER_NAME_LENGTH} letters, digits, '.', '_' or '-', beginning with a letter or "
                          f"digit (it names the output folder), got {shown(name)}")
    return name


def _box_mass(reader: TomlReader, robot: RobotSpec) -> float:
    mass = reader.number("box.mass_kg", positive=True)
    if mass > robot.payload:
        raise reader.fail("box.mass_kg", f"{mass:g} kg is over the robot's payload of {robot.payload:g} kg "
                                         "(robot.payload_kg)")
    return mass


def _set_field(shown: str, data: dict[str, Any], field: str, value: Any) -> None:
    """Set one field of the parsed file ("table.key", "array[i].key"), one it has or a setting, to value."""
    try:
        path = field_path(field)
    except ValueError as exc:
        raise CellError(shown, field, f"cannot be edited: {exc}") from None
    node: Any = data
    for depth, part in enumerate(path):
        last = depth == len(path) - 1
        if isinstance(part, int):
            if not isinstance(node, list) or part >= len(node):
                raise CellError(shown, field, "cannot be edited: no such item in the file")
        elif isinstance(node, dict) and part not in node and (field in BY_FIELD or field in OPTIONAL_FIELDS):
            node[part] = {} if not last else None  # a setting or optional field the file leaves out
        elif last and isinstance(node, dict) and part not in node and field in REPLACES and any(
                other.rsplit(".", 1)[-1] in node for other in REPLACES[field]):
            for other in REPLACES[field]:  # the other way of giving it, which this takes the place of
                node.pop(other.rsplit(".", 1)[-1], None)
        elif not isinstance(node, dict) or part not in node:
            near = near_miss(part, node, path[:depth]) if isinstance(node, dict) else ""
            raise CellError(shown, field, f"cannot be edited: no such field in the file or setting{near}")
        if last:
            node[part] = value
        else:
            node = node[part]


def _robot(reader: TomlReader, base_dir: Path) -> RobotSpec:
    urdf_name = reader.string("robot.urdf")
    urdf_path = (base_dir / urdf_name).resolve()
    try:
        urdf_text = read_bounded(urdf_path, MAX_CELL_BYTES).decode("utf-8")
    except UnreadableFile as exc:
        raise reader.fail("robot.urdf", f"{urdf_path} {exc}") from None
    except UnicodeDecodeError as exc:
        raise reader.fail("robot.urdf", f"{urdf_path} is not UTF-8 text (byte {exc.start})") from None
    check_urdf(str(urdf_path), urdf_text)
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
        base_xyz=reader.point("robot.base_xyz_m"),
        joints=tuple(joints_raw), tool_frame=reader.string("robot.tool_frame"),
        home=np.radians(reader.vector("robot.home_deg", 6)),
        acceleration_limit=reader.vector("robot.acceleration_limit_rad_s2", 6, positive=True,
                                         max_value=MAX_JOINT_ACCELERATION_RAD_S2),
        jerk_limit=reader.vector("robot.jerk_limit_rad_s3", 6, positive=True, max_value=MAX_JOINT_JERK_RAD_S3),
        allowed_self_pairs=frozenset(frozenset(p) for p in pairs_raw),
        payload=reader.number("robot.payload_kg", positive=True),
    )


def _obstacles(reader: TomlReader) -> tuple[Obstacle, ...]:
    raw = reader._lookup("obstacles")
    if not isinstance(raw, list) or not raw:
        raise reader.fail("obstacles", "must be a non-empty array of tables ([[obstacles]])")
    if len(raw) > MAX_OBSTACLES:
        raise reader.fail("obstacles", f"{len(raw)} obstacles, palplan plans cells of at most {MAX_OBSTACLES}")
    result: list[Obstacle] = []
    for i in range(len(raw)):
        field = f"obstacles[{i}]"
        reader.table(field)
        name = reader.string(f"{field}.name")
        shape = reader.string(f"{field}.shape")
        center = reader.point(f"{field}.center_m")
        if shape == "box":
            size = reader.sizes(f"{field}.size_m")
        elif shape == "cylinder":
            radius = reader.number(f"{field}.radius_m", positive=True, max_value=MAX_CELL_EXTENT_M)
            length = reader.number(f"{field}.length_m", positive=True, max_value=MAX_CELL_EXTENT_M)
            size = np.array([radius, radius, length])
        else:
            raise reader.fail(f"{field}.shape", f"must be \"box\" or \"cylinder\", got {shown(shape)}")
        if any(o.name == name for o in result):
            raise reader.fail(f"{field}.name", f"duplicate obstacle name {name!r}")
        result.append(Obstacle(name=name, shape=shape, center=center, size=size))
    return tuple(result)


def _pallet(reader: TomlReader, names: set[str], box_size: np.ndarray) -> PalletSpec:
    """The pallet and its slots: the explicit stacks (pallet.stacks_xy_m, pallet.layers) or a
    generated pattern ([pallet.pattern]), exactly one of the two."""
    obstacle = reader.string("pallet.obstacle")
    if obstacle not in names:
        raise reader.fail("pallet.obstacle", f"names no obstacle (known: {sorted(names)})")
    yaw = math.radians(reader.number("pallet.yaw_deg"))
    explicit = [field for field in _EXPLICIT_FIELDS if reader.has(field)]
    if reader.has(PATTERN_FIELD):
        if explicit:
            raise reader.fail(PATTERN_FIELD, f"give either {PATTERN_FIELD} or the explicit stacks "
                              f"({' and '.join(_EXPLICIT_FIELDS)}), not both: the file also has "
                              f"{' and '.join(explicit)}")
        pattern = _pattern(reader)
        slots = pattern_slots(pattern, box_size, yaw)
        return PalletSpec(obstacle=obstacle, stacks_xy=np.array([s.xy for s in slots if s.layer == 0]),
                          layers=pattern.layers, yaw=yaw, pattern=pattern, slots=slots)
    if not explicit:
        raise reader.fail(EXPLICIT_FIELD, f"missing: give the stacks ({' and '.join(_EXPLICIT_FIELDS)}) or a "
                          f"generated pattern ([{PATTERN_FIELD}])")
    stacks = reader._lookup(EXPLICIT_FIELD)
    if not isinstance(stacks, list) or not stacks:
        raise reader.fail(EXPLICIT_FIELD, "must be a non-empty list of [x, y] pairs")
    xy = np.array([_pair(reader, stack, f"{EXPLICIT_FIELD}[{i}]") for i, stack in enumerate(stacks)])
    if len(xy) > MAX_SLOTS_PER_PALLET:
        raise reader.fail(EXPLICIT_FIELD, f"{len(xy)} stacks, palplan plans at most {MAX_SLOTS_PER_PALLET} "
                                          "slots per pallet")
    layers = reader.integer("pallet.layers", min_value=1, max_value=MAX_SLOTS_PER_PALLET // len(xy))
    return PalletSpec(obstacle=obstacle, stacks_xy=xy, layers=layers, yaw=yaw,
                      slots=explicit_slots(xy, layers, yaw))


def _pattern(reader: TomlReader) -> PatternSpec:
    """[pallet.pattern]: rows x columns boxes per layer, gap_m apart, layers, fill_order, and the
    layers' arrangements ([[pallet.pattern.layer]], optional: every layer as it is)."""
    reader.table(PATTERN_FIELD)
    rows = reader.integer(f"{PATTERN_FIELD}.rows", min_value=1, max_value=MAX_SLOTS_PER_PALLET)
    columns = reader.integer(f"{PATTERN_FIELD}.columns", min_value=1, max_value=MAX_SLOTS_PER_PALLET)
    layers = reader.integer(f"{PATTERN_FIELD}.layers", min_value=1, max_value=MAX_SLOTS_PER_PALLET)
    if rows * columns * layers > MAX_SLOTS_PER_PALLET:
        raise reader.fail(f"{PATTERN_FIELD}.layers", f"{rows} rows x {columns} columns x {layers} layers make "
                          f"{rows * columns * layers} slots, palplan plans at most {MAX_SLOTS_PER_PALLET} per pallet")
    gap = reader.number(f"{PATTERN_FIELD}.gap_m", min_value=0.0, max_value=MAX_CELL_EXTENT_M)
    fill_order = reader.string(f"{PATTERN_FIELD}.fill_order")
    if fill_order not in FILL_ORDERS:
        raise reader.fail(f"{PATTERN_FIELD}.fill_order", f"must be one of {', '.join(map(repr, FILL_ORDERS))}, "
                                                         f"got {shown(fill_order)}")
    return PatternSpec(rows=rows, columns=columns, gap=gap, layers=layers,
                       arrangements=_arrangements(reader, layers), fill_order=fill_order)


def _arrangements(reader: TomlReader, layers: int) -> tuple[LayerArrangement, ...]:
    """[[pallet.pattern.layer]]: turn_deg (a quarter turn, 0 if left out) and mirror ("none" if
    left out) per entry, cycled over the layers; no more entries than layers."""
    field = f"{PATTERN_FIELD}.layer"
    if not reader.has(field):
        return (LayerArrangement(turn=0.0, mirror="none"),)
    raw = reader._lookup(field)
    if not isinstance(raw, list) or not raw:
        raise reader.fail(field, "must be a non-empty array of tables ([[pallet.pattern.layer]])")
    if len(raw) > layers:
        raise reader.fail(field, f"{len(raw)} arrangements for {layers} layers ({PATTERN_FIELD}.layers): "
                                 "the ones past the last layer would never be used")
    found: list[LayerArrangement] = []
    for i in range(len(raw)):
        entry = f"{field}[{i}]"
        reader.table(entry)
        turn = reader.number(f"{entry}.turn_deg") if reader.has(f"{entry}.turn_deg") else 0.0
        quarters = turn / _QUARTER_TURN_DEG
        if abs(quarters - round(quarters)) > _TURN_TOLERANCE_DEG / _QUARTER_TURN_DEG:
            raise reader.fail(f"{entry}.turn_deg", f"must be a quarter turn (0, 90, 180 or 270 deg: the layer's "
                                                   f"grid turned with its boxes), got {shown(turn)}")
        mirror = reader.string(f"{entry}.mirror") if reader.has(f"{entry}.mirror") else "none"
        if mirror not in MIRRORS:
            raise reader.fail(f"{entry}.mirror", f"must be one of {', '.join(map(repr, MIRRORS))}, got {shown(mirror)}")
        turn_deg = round(quarters) % _QUARTERS_PER_TURN * _QUARTER_TURN_DEG
        found.append(LayerArrangement(turn=math.radians(turn_deg), mirror=mirror))
    return tuple(found)


def _pair(reader: TomlReader, value: Any, field: str) -> np.ndarray:
    if not isinstance(value, list) or len(value) != 2:
        raise reader.fail(field, f"must be [x, y], got {shown(value)}")
    return np.array([check_number(reader, f"{field}[{k}]", v, False, -MAX_CELL_EXTENT_M, MAX_CELL_EXTENT_M)
                     for k, v in enumerate(value)])


def _motion(reader: TomlReader) -> MotionRules:
    return MotionRules(
        tilt_max=math.radians(reader.number("motion.tilt_max_deg", positive=True, max_value=90.0)),
        box_acceleration_max=reader.number("motion.box_acceleration_max_m_s2", positive=True,
                                           max_value=MAX_BOX_ACCELERATION_M_S2),
        box_jerk_max=reader.number("motion.box_jerk_max_m_s3", positive=True, max_value=MAX_BOX_JERK_M_S3),
        clearance_min=reader.number("motion.clearance_min_m", min_value=0.0, max_value=MAX_CELL_EXTENT_M),
        approach_length=reader.number("motion.approach_length_m", positive=True, max_value=MAX_LINE_LENGTH_M),
        line_tolerance=reader.number("motion.line_tolerance_m", positive=True, max_value=0.01),
        touch_overlap_max=reader.number("motion.touch_overlap_max_m", min_value=0.0, max_value=0.01),
        dwell=reader.number("motion.dwell_s", min_value=0.0, max_value=MAX_MOTION_S),
        sample_period=reader.number("motion.sample_period_s", min_value=MIN_SAMPLE_PERIOD_S, max_value=0.1),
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
    if cell.pallet.pattern is None:
        half = pallet.size[:2] / 2.0
        footprint = _box_footprint_half(cell.box.size, cell.pallet.yaw)
        for i, (x, y) in enumerate(cell.pallet.stacks_xy):
            if abs(x) + footprint[0] > half[0] + 1e-9 or abs(y) + footprint[1] > half[1] + 1e-9:
                raise reader.fail(f"pallet.stacks_xy_m[{i}]", "a box in this stack overhangs the pallet")
        _check_stacks_apart(reader, cell, footprint)
    else:
        _check_pattern_on_pallet(reader, cell, pallet)
        _check_pattern_apart(reader, cell)
        _check_pattern_supported(reader, cell)
    support = cell.obstacle(cell.pick.support)
    if abs(cell.pick.center[2] - cell.box.size[2] / 2.0 - support.top_z) > 1e-3:
        raise reader.fail("pick.center_m", f"the box bottom (z = {cell.pick.center[2] - cell.box.size[2] / 2:.4f}) "
                          f"does not rest on {support.name} (top z = {support.top_z:.4f})")


def _check_stacks_apart(reader: TomlReader, cell: Cell, footprint: np.ndarray) -> None:
    """Boxes in two stacks stand side by side at every layer: they must not overlap, and the box
    set down beside another must keep the clearance from it."""
    size = cell.box.size[:2]
    turn = np.array([[math.cos(cell.pallet.yaw), math.sin(cell.pallet.yaw)],
                     [-math.sin(cell.pallet.yaw), math.cos(cell.pallet.yaw)]])  # pallet frame -> box frame
    stacks = cell.pallet.stacks_xy
    clearance = cell.motion.clearance_min
    for i in range(len(stacks)):
        for j in range(i):
            apart = np.abs(turn @ (stacks[i] - stacks[j])) - size  # the gap along each of the box's sides
            gap = float(np.hypot(*np.maximum(apart, 0.0))) if np.any(apart > 0) else float(np.max(apart))
            if gap < clearance - _GEOMETRY_TOLERANCE_M:
                how = (f"overlap stack {j + 1} by {-gap * 1000:.1f} mm" if gap < 0
                       else f"are {gap * 1000:.1f} mm from stack {j + 1}, under the clearance of "
                            f"{clearance * 1000:.0f} mm (motion.clearance_min_m)")
                raise reader.fail(f"pallet.stacks_xy_m[{i}]", f"the boxes of stack {i + 1} {how}")


def _box_footprint_half(size: np.ndarray, yaw: float) -> np.ndarray:
    return footprint_half(size, yaw)


def _check_pattern_on_pallet(reader: TomlReader, cell: Cell, pallet: Obstacle) -> None:
    """No box of a generated pattern overhangs the pallet's top face."""
    half = pallet.size[:2] / 2.0
    overhangs = [(slot, float(np.max(np.abs(slot.xy) + footprint_half(cell.box.size, slot.yaw) - half)))
                 for slot in cell.pallet.slots]
    over = [(slot, depth) for slot, depth in overhangs if depth > _GEOMETRY_TOLERANCE_M]
    if over:
        slot, depth = over[0]
        raise reader.fail(PATTERN_FIELD, f"the box of {slot.name} overhangs the pallet ({pallet.name}, "
                          f"{pallet.size[0]:g} x {pallet.size[1]:g} m) by {depth * 1000:.1f} mm"
                          f"{_others(over)}")


def _check_pattern_apart(reader: TomlReader, cell: Cell) -> None:
    """Boxes of one layer of a generated pattern stand side by side: they must not overlap, and
    each must keep the clearance from its neighbours (a gap of exactly the clearance is enough)."""
    shapes = footprints(cell.pallet, cell.box.size)
    clearance = cell.motion.clearance_min
    slots = cell.pallet.slots
    layers = np.array([slot.layer for slot in slots], dtype=int)
    for index, slot in enumerate(slots):
        before = np.flatnonzero(layers[:index] == slot.layer)  # its layer's slots before it
        if not len(before):
            continue
        gaps = rectangle_gaps(shapes.centres[before], shapes.halves[before], shapes.centres[index],
                              shapes.halves[index])
        nearest = int(np.argmin(gaps))
        gap = float(gaps[nearest])
        if gap < clearance - _GEOMETRY_TOLERANCE_M:
            other = slots[int(before[nearest])]
            how = (f"overlaps the box of {other.name} by {-gap * 1000:.1f} mm" if gap < -_GEOMETRY_TOLERANCE_M else
                   f"touches the box of {other.name}" if gap <= _GEOMETRY_TOLERANCE_M else
                   f"is {gap * 1000:.1f} mm from the box of {other.name}")
            raise reader.fail(f"{PATTERN_FIELD}.gap_m", f"the box of {slot.name} {how}, under the clearance of "
                              f"{clearance * 1000:g} mm (motion.clearance_min_m)")


def _check_pattern_supported(reader: TomlReader, cell: Cell) -> None:
    """Every box above the first layer rests on the layer below over at least SUPPORTED_SHARE_MIN
    of its footprint (boxes of one layer do not overlap, so their shares add up)."""
    shapes = footprints(cell.pallet, cell.box.size)
    slots = cell.pallet.slots
    layers = np.array([slot.layer for slot in slots], dtype=int)
    area = float(cell.box.size[0] * cell.box.size[1])
    unsupported = []
    for index, slot in enumerate(slots):
        below = np.flatnonzero(layers == slot.layer - 1)
        if slot.layer == 0:
            continue
        share = float(np.sum(overlap_areas(shapes.centres[below], shapes.halves[below], shapes.centres[index],
                                           shapes.halves[index]))) / area
        if share < SUPPORTED_SHARE_MIN - _GEOMETRY_TOLERANCE_M:
            unsupported.append((slot, share))
    if unsupported:
        slot, share = unsupported[0]
        raise reader.fail(PATTERN_FIELD, f"the box of {slot.name} rests on the layer below over {share * 100:.0f} % "
                          f"of its footprint, under the {SUPPORTED_SHARE_MIN * 100:.0f} % it needs not to tip"
                          f"{_others(unsupported)}")


def _others(found: list) -> str:
    """'; so do N other slots' when there are others than the first named."""
    others = len(found) - 1
    return f"; so do {others} other slot{'s' if others > 1 else ''}" if others else ""
