"""The palletizing task from the cell: which box goes where, as poses (never typed setpoints).

A pallet's slots come from one of two forms of the cell file: the explicit stacks (the same
centres at every layer) or a generated pattern (rows x columns per layer, each layer turned or
mirrored as its arrangement says). Both give one list of slots in fill order, layer after layer.

Every box of one pallet lies along the pattern's frame (the pallet's frame turned by
pallet.yaw_deg), or a quarter turn from it: there each footprint is an axis-aligned rectangle,
and the overlaps and gaps between footprints below are exact.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from palplan.cellfile.schema import Cell, PalletSpec, PatternSpec, Slot
from palplan.geometry import pose_from_xyz_yaw

EXPLICIT_FIELD = "pallet.stacks_xy_m"
PATTERN_FIELD = "pallet.pattern"
QUARTER_TURN = math.pi / 2.0
# exact rotations by a whole number of quarter turns (cos and sin of pi/2 are not exact floats)
_QUARTER_TURNS = tuple(np.array(m, dtype=float) for m in
                       ([[1, 0], [0, 1]], [[0, -1], [1, 0]], [[-1, 0], [0, -1]], [[0, 1], [-1, 0]]))
_MIRRORS = {"none": np.array([1.0, 1.0]), "x": np.array([-1.0, 1.0]), "y": np.array([1.0, -1.0])}
OVERLAP_TOLERANCE_M = 1e-9  # m: footprints overlapping by no more than this only touch


@dataclass(frozen=True)
class BoxTask:
    """Box `index` (0-based, over the whole job) is picked at `pick_pose` and released at
    `place_pose` (box-centre poses, the slot's yaw in it): slot `slot` of pallet `pallet`."""

    index: int
    pallet: int  # 0-based: the pallet it goes on (an empty one replaces each full one)
    slot: int  # 0-based, in fill order
    stack: int  # 0-based: the explicit form's stack; a pattern's slot within its layer, in fill order
    layer: int  # 0-based
    pick_pose: np.ndarray  # 4x4, box centre
    place_pose: np.ndarray  # 4x4, box centre
    pick_support: str  # what the box stands on at the pick
    # what the box stands on at its slot: the pallet, or the box below that carries most of it
    # (the one under its centre, where one is; the first placed of equals)
    place_support: str
    row: int | None = None  # 0-based, a pattern's; None in the explicit form
    column: int | None = None  # 0-based, a pattern's; None in the explicit form
    # everything it stands on at its slot, place_support first: an interlocking box bridges two
    place_supports: tuple[str, ...] = ()
    station: int = 0  # 0-based: the pallet station it is placed on (a production shift's; else 0)
    named_station: bool = False  # whether its label names the station (a cell of two or more)

    @property
    def label(self) -> str:
        pallet = f"pallet {self.pallet + 1}, " if self.pallet else ""
        if self.named_station:
            pallet += f"station {self.station + 1}, "
        if self.row is None or self.column is None:
            return f"box {self.index + 1} ({pallet}stack {self.stack + 1}, layer {self.layer + 1})"
        return f"box {self.index + 1} ({pallet}layer {self.layer + 1}, row {self.row + 1}, column {self.column + 1})"


def placed_box_name(index: int) -> str:
    return f"placed_box_{index + 1}"


def boxes_per_pallet(cell: Cell) -> int:
    return len(cell.pallet.slots)


def pallets_in(box: np.ndarray, cell: Cell) -> int:
    """How many pallets a trajectory's box column fills (at least one)."""
    highest = int(np.max(box)) if len(box) else -1
    return max(1, highest // boxes_per_pallet(cell) + 1)


def explicit_slots(stacks_xy: np.ndarray, layers: int, yaw: float) -> tuple[Slot, ...]:
    """The explicit form's slots, as in the report: stack 1 layer 1, stack 2 layer 1, stack 1
    layer 2, ...; every box at the pallet's yaw."""
    return tuple(Slot(layer=layer, stack=stack, row=None, column=None, xy=np.asarray(xy, dtype=float), yaw=yaw,
                      field=f"{EXPLICIT_FIELD}[{stack}]")
                 for layer in range(layers) for stack, xy in enumerate(stacks_xy))


def fill_order_cells(rows: int, columns: int, order: str) -> list[tuple[int, int]]:
    """(row, column) of a layer's slots in fill order: row after row, column after column, or row
    after row with every second row run backwards (serpentine: the next slot always beside the last)."""
    if order == "columns":
        return [(row, column) for column in range(columns) for row in range(rows)]
    if order == "serpentine":
        return [(row, column if row % 2 == 0 else columns - 1 - column)
                for row in range(rows) for column in range(columns)]
    return [(row, column) for row in range(rows) for column in range(columns)]


def pattern_slots(pattern: PatternSpec, box_size: np.ndarray, yaw: float) -> tuple[Slot, ...]:
    """A generated pattern's slots, layer after layer, each layer in the fill order of its own grid.

    The grid, rows along y and columns along x, is centred on the pallet with its boxes lengthwise
    along x, `gap` between neighbours; the layer's arrangement turns it (the boxes with it), then
    mirrors it; all of it in the pattern's frame, which pallet.yaw_deg turns on the pallet."""
    pitch = np.asarray(box_size[:2], dtype=float) + pattern.gap
    to_pallet = _rotation(yaw)
    cells = fill_order_cells(pattern.rows, pattern.columns, pattern.fill_order)
    slots: list[Slot] = []
    for layer in range(pattern.layers):
        arrangement = pattern.arrangements[layer % len(pattern.arrangements)]
        quarters = round(arrangement.turn / QUARTER_TURN) % len(_QUARTER_TURNS)
        mirror = _MIRRORS[arrangement.mirror]
        heading = _mirrored_heading(quarters * QUARTER_TURN, arrangement.mirror)
        for stack, (row, column) in enumerate(cells):
            grid = np.array([(column - (pattern.columns - 1) / 2.0) * pitch[0],
                             (row - (pattern.rows - 1) / 2.0) * pitch[1]])
            xy = to_pallet @ (mirror * (_QUARTER_TURNS[quarters] @ grid))
            slots.append(Slot(layer=layer, stack=stack, row=row, column=column, xy=xy, yaw=yaw + heading,
                              field=PATTERN_FIELD))
    return tuple(slots)


def _mirrored_heading(turn: float, mirror: str) -> float:
    """The box's length direction in the pattern's frame, turned by `turn`, then mirrored: a
    mirror along x takes the direction (cos, sin) to (-cos, sin), along y to (cos, -sin)."""
    if mirror == "x":
        return math.pi - turn
    if mirror == "y":
        return -turn
    return turn


def _rotation(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s], [s, c]])


@dataclass(frozen=True)
class Footprints:
    """The slots' footprints as rectangles in the pattern's frame: centres and half sides (m)."""

    centres: np.ndarray  # (n, 2)
    halves: np.ndarray  # (n, 2)


def footprints(pallet: PalletSpec, box_size: np.ndarray) -> Footprints:
    """Every slot's footprint in the pattern's frame, where each is axis-aligned (each box lies
    along the frame or a quarter turn from it; for any other yaw, the rectangle around it)."""
    to_pattern = _rotation(-pallet.yaw)
    centres = np.array([to_pattern @ slot.xy for slot in pallet.slots]).reshape(-1, 2)
    halves = np.array([footprint_half(box_size, slot.yaw - pallet.yaw) for slot in pallet.slots]).reshape(-1, 2)
    return Footprints(centres, halves)


def footprint_half(size: np.ndarray, yaw: float) -> np.ndarray:
    """Half sides of the axis-aligned rectangle around a box's footprint turned by `yaw` (exact
    for quarter turns)."""
    c, s = abs(math.cos(yaw)), abs(math.sin(yaw))
    return np.array([c * size[0] + s * size[1], s * size[0] + c * size[1]]) / 2.0


def rectangle_gaps(centres: np.ndarray, halves: np.ndarray, centre: np.ndarray, half: np.ndarray) -> np.ndarray:
    """Distance from one axis-aligned rectangle to each of the others (negative: how deep they
    overlap, along the shallower side)."""
    apart = np.abs(centres - centre) - (halves + half)  # the gap along each axis
    outside = np.hypot(*np.maximum(apart, 0.0).T)
    return np.where(np.any(apart > 0.0, axis=1), outside, np.max(apart, axis=1))


def overlap_areas(centres: np.ndarray, halves: np.ndarray, centre: np.ndarray, half: np.ndarray) -> np.ndarray:
    """Area (m^2) that one axis-aligned rectangle shares with each of the others; widths within
    OVERLAP_TOLERANCE_M count as none (a touch along an edge)."""
    widths = np.minimum(centres + halves, centre + half) - np.maximum(centres - halves, centre - half)
    widths = np.where(widths > OVERLAP_TOLERANCE_M, widths, 0.0)
    return widths[:, 0] * widths[:, 1]


def slot_supports(pallet: PalletSpec, box_size: np.ndarray) -> list[tuple[int, ...]]:
    """Per slot, the slots of the layer below its footprint overlaps, the one sharing most of it
    first (the first in fill order of equals): what the box stands on. Empty on the first layer."""
    shapes = footprints(pallet, box_size)
    layers = np.array([slot.layer for slot in pallet.slots], dtype=int)
    supports: list[tuple[int, ...]] = []
    for index, slot in enumerate(pallet.slots):
        below = np.flatnonzero(layers == slot.layer - 1)
        if slot.layer == 0 or not len(below):
            supports.append(())
            continue
        areas = overlap_areas(shapes.centres[below], shapes.halves[below], shapes.centres[index], shapes.halves[index])
        touching = [int(k) for k in np.flatnonzero(areas > 0.0)]
        # areas differing by no more than a sliver of the tolerance's width are equal
        sliver = OVERLAP_TOLERANCE_M * float(np.max(box_size[:2]))
        most = next((k for k in touching if areas[k] >= float(np.max(areas)) - sliver), None)
        order = [most] + [k for k in touching if k != most] if most is not None else []
        supports.append(tuple(int(below[k]) for k in order))
    return supports


def station_obstacles(cell: Cell) -> tuple[str, ...]:
    """The pallet stations' obstacles, filled in turn: a production shift's, else the one pallet."""
    if cell.production is not None and cell.production.stations:
        return tuple(station.obstacle for station in cell.production.stations)
    return (cell.pallet.obstacle,)


def station_turns(cell: Cell) -> tuple[float, ...]:
    """Per station (station_obstacles), how its pattern is turned from the first's (rad)."""
    if cell.production is not None and cell.production.stations:
        return tuple(station.pattern_turn_rad for station in cell.production.stations)
    return (0.0,)


def box_tasks(cell: Cell, pallets: int = 1) -> list[BoxTask]:
    """The pallet's slots in fill order (cell.pallet.slots), pallet after pallet; pallet p stands
    on station p modulo the stations (station_obstacles), each slot where it is on that pallet."""
    stations = [cell.obstacle(name) for name in station_obstacles(cell)]
    turns = station_turns(cell)
    height = float(cell.box.size[2])
    pick_pose = pose_from_xyz_yaw(cell.pick.center, cell.pick.yaw)
    supports = slot_supports(cell.pallet, cell.box.size)
    tasks: list[BoxTask] = []
    for number in range(pallets):
        station = number % len(stations)
        pallet = stations[station]
        first = len(tasks)
        turn = _rotation(turns[station])
        for slot_index, slot in enumerate(cell.pallet.slots):
            xy = turn @ slot.xy
            centre = np.array([pallet.center[0] + xy[0], pallet.center[1] + xy[1],
                               pallet.top_z + slot.layer * height + height / 2.0])
            below = tuple(placed_box_name(first + k) for k in supports[slot_index]) or (pallet.name,)
            tasks.append(BoxTask(index=len(tasks), pallet=number, slot=slot_index, stack=slot.stack, layer=slot.layer,
                                 row=slot.row, column=slot.column, pick_pose=pick_pose,
                                 place_pose=pose_from_xyz_yaw(centre, slot.yaw + turns[station]),
                                 pick_support=cell.pick.support,
                                 place_support=below[0], place_supports=below, station=station,
                                 named_station=len(stations) > 1))
    return tasks
