"""Read the optional `[production]` part of a cell file into a checked ProductionScenario.

Every field has its unit in its name and is checked like the rest of the cell: an error names
the file, the field and the reason (exit 2). docs/production.md lists the fields.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from palplan.cellfile.reader import TomlReader, check_number, shown
from palplan.cellfile.schema import BoxSpec, MotionRules, Obstacle, PalletSpec, PickSpec
from palplan.production.arrivals import beats_until, last_arrival_bound_s
from palplan.production.layout import (
    box_bounds_m,
    footprint_corners_xy,
    keep_out_bounds_m,
    overlap_depth_m,
    queue_centers_m,
    rests_on,
)
from palplan.production.scenario import Arrivals, ListedArrivals, ProductionScenario, RateArrivals, Station
from palplan.work_limits import MAX_BOXES, MAX_CELL_EXTENT_M, MAX_PALLETS, MAX_QUEUE_BOXES, MAX_SAMPLES

_TABLE = "production"
# fields a file may leave out, which --set may add
OPTIONAL_FIELDS = frozenset({f"{_TABLE}.ready_above_pick_m", f"{_TABLE}.sheet_s"})
# one of two ways to give a thing: --set of one takes the place of the other (and its partners)
REPLACES = {
    f"{_TABLE}.shift_s": (f"{_TABLE}.shift_pallets",),
    f"{_TABLE}.shift_pallets": (f"{_TABLE}.shift_s",),
    f"{_TABLE}.arrivals_s": (f"{_TABLE}.rate_per_min", f"{_TABLE}.jitter_s", f"{_TABLE}.seed"),
    f"{_TABLE}.rate_per_min": (f"{_TABLE}.arrivals_s",),
}
_SIZE_TOLERANCE_M = 1e-9  # two sizes this near are the same
_OVERLAP_TOLERANCE_M = 1e-9  # volumes reaching no deeper into each other than this only touch
_STATION_TURNS_DEG = (0.0, 180.0)  # a station's pattern as the first's, or turned half a turn
# the ready pose's tool this far above the approach line's top, unless the file says: clear of a
# box arriving under it and a short move from the line's top
DEFAULT_READY_ABOVE_LINE_M = 0.05


def read_production(reader: TomlReader, obstacles: tuple[Obstacle, ...], box: BoxSpec, pick: PickSpec,
                    pallet: PalletSpec, motion: MotionRules) -> ProductionScenario | None:
    """The cell's production scenario, or None if the file has no [production] table (palplan
    then plans as without one)."""
    if not reader.has(_TABLE):
        return None
    reader.table(_TABLE)
    # the longest shift one trajectory holds: every time and count of the shift is bounded by it
    longest_s = MAX_SAMPLES * motion.sample_period
    layers = pallet.layers
    per_pallet = layers * len(pallet.stacks_xy)
    shift_pallets, shift_s = _shift(reader, per_pallet, longest_s, motion)
    queue_max = reader.integer(f"{_TABLE}.queue_max", min_value=1, max_value=MAX_QUEUE_BOXES)
    arrivals = _arrivals(reader, longest_s, shift_pallets, shift_s, per_pallet, queue_max)
    gap = reader.number(f"{_TABLE}.queue_gap_m", min_value=0.0, max_value=MAX_CELL_EXTENT_M)
    upstream = math.radians(reader.number(f"{_TABLE}.queue_upstream_yaw_deg"))
    swap = _seconds(reader, f"{_TABLE}.swap_s", longest_s, motion)
    load_height = layers * float(box.size[2])
    keep_out = reader.number(f"{_TABLE}.swap_keep_out_height_m", positive=True, max_value=MAX_CELL_EXTENT_M)
    if keep_out < load_height - _SIZE_TOLERANCE_M:
        raise reader.fail(f"{_TABLE}.swap_keep_out_height_m",
                          f"{keep_out:g} m does not hold a full pallet's load ({layers} layers of "
                          f"{box.size[2]:g} m: {load_height:g} m above the pallet)")
    sheets = _sheets(reader, layers, longest_s, motion)
    ready = _ready_height(reader, motion)
    stations = _stations(reader, obstacles, pallet, keep_out)
    centers = queue_centers_m(pick.center, pick.yaw, box.size, gap, upstream, queue_max)
    _check_queue(reader, obstacles, box, pick, centers, stations)
    return ProductionScenario(arrivals=arrivals, queue_max=queue_max, queue_gap_m=gap,
                              queue_upstream_yaw_rad=upstream, queue_centers_m=centers,
                              shift_pallets=shift_pallets, shift_s=shift_s, swap_s=swap,
                              swap_keep_out_height_m=keep_out, sheet_s=sheets, stations=stations,
                              ready_above_pick_m=ready)


def _either(reader: TomlReader, first: str, second: str, what: str) -> bool:
    """Whether the file gives `first` (True) or `second` (False): exactly one of them."""
    has_first, has_second = reader.has(f"{_TABLE}.{first}"), reader.has(f"{_TABLE}.{second}")
    if has_first and has_second:
        raise reader.fail(f"{_TABLE}.{first}", f"give either {first} or {second} ({what}), not both")
    if not has_first and not has_second:
        raise reader.fail(f"{_TABLE}.{first}", f"missing: give {first} or {second} ({what})")
    return has_first


def _seconds(reader: TomlReader, field: str, longest_s: float, motion: MotionRules, value: Any = None) -> float:
    """A time >= 0 no longer than the longest shift (the field's value, or `value` if given)."""
    seconds = check_number(reader, field, reader._lookup(field) if value is None else value, False, 0.0, None)
    if seconds > longest_s:
        raise reader.fail(field, _too_long(seconds, longest_s, motion))
    return seconds


def _too_long(seconds: float, longest_s: float, motion: MotionRules) -> str:
    return (f"{seconds:g} s is longer than the longest shift palplan plans, {longest_s:g} s "
            f"({MAX_SAMPLES} samples of {motion.sample_period:g} s, motion.sample_period_s)")


def _shift(reader: TomlReader, per_pallet: int, longest_s: float,
           motion: MotionRules) -> tuple[int | None, float | None]:
    """(shift_pallets, None) or (None, shift_s)."""
    if _either(reader, "shift_pallets", "shift_s", "a number of pallets or a duration"):
        pallets = reader.integer(f"{_TABLE}.shift_pallets", min_value=1, max_value=MAX_PALLETS)
        if pallets * per_pallet > MAX_BOXES:
            raise reader.fail(f"{_TABLE}.shift_pallets", f"the shift would stack {pallets * per_pallet} boxes "
                              f"({pallets} pallets of {per_pallet}), palplan plans at most {MAX_BOXES}")
        return pallets, None
    field = f"{_TABLE}.shift_s"
    seconds = reader.number(field, positive=True)
    if seconds > longest_s:
        raise reader.fail(field, _too_long(seconds, longest_s, motion))
    return None, seconds


def _arrivals(reader: TomlReader, longest_s: float, shift_pallets: int | None, shift_s: float | None,
              per_pallet: int, queue_max: int) -> Arrivals:
    if _either(reader, "arrivals_s", "rate_per_min", "with jitter_s and seed"):
        for partner in ("jitter_s", "seed"):
            if reader.has(f"{_TABLE}.{partner}"):
                raise reader.fail(f"{_TABLE}.{partner}", "goes with rate_per_min, not with arrivals_s")
        arrivals: Arrivals = _listed(reader, longest_s)
    else:
        arrivals = _rate(reader)
    if shift_pallets is not None:
        needed = shift_pallets * per_pallet
        if isinstance(arrivals, ListedArrivals) and len(arrivals.times_s) < needed:
            raise reader.fail(f"{_TABLE}.arrivals_s", f"{len(arrivals.times_s)} arrivals, the shift of "
                              f"{shift_pallets} pallets ({_TABLE}.shift_pallets) stacks {needed} boxes")
        last = last_arrival_bound_s(arrivals, needed + queue_max)
        if isinstance(arrivals, RateArrivals) and last > longest_s:
            raise reader.fail(f"{_TABLE}.rate_per_min", f"the shift's boxes would arrive until {last:g} s, "
                              f"longer than the longest shift palplan plans, {longest_s:g} s")
    elif isinstance(arrivals, RateArrivals) and beats_until(arrivals, shift_s or 0.0) > MAX_BOXES:
        raise reader.fail(f"{_TABLE}.rate_per_min", f"{beats_until(arrivals, shift_s or 0.0)} boxes would arrive "
                          f"in the shift ({_TABLE}.shift_s), palplan plans at most {MAX_BOXES}")
    return arrivals


def _listed(reader: TomlReader, longest_s: float) -> ListedArrivals:
    field = f"{_TABLE}.arrivals_s"
    value = reader._lookup(field)
    if not isinstance(value, list) or not value:
        raise reader.fail(field, f"must be a non-empty list of times in s, got {shown(value)}")
    if len(value) > MAX_BOXES:
        raise reader.fail(field, f"{len(value)} arrivals, palplan plans at most {MAX_BOXES} boxes")
    times: list[float] = []
    for i, item in enumerate(value):
        seconds = check_number(reader, f"{field}[{i}]", item, False, 0.0, None)
        if seconds > longest_s:
            raise reader.fail(f"{field}[{i}]", f"{seconds:g} s is after the longest shift palplan plans, "
                                               f"{longest_s:g} s")
        if times and seconds <= times[-1]:
            raise reader.fail(f"{field}[{i}]", f"{seconds:g} s is not after the arrival before it "
                                               f"({times[-1]:g} s): arrivals must increase")
        times.append(seconds)
    return ListedArrivals(times_s=tuple(times))


def _rate(reader: TomlReader) -> RateArrivals:
    rate = reader.number(f"{_TABLE}.rate_per_min", positive=True)
    jitter = reader.number(f"{_TABLE}.jitter_s", min_value=0.0)
    gap = 60.0 / rate
    if jitter >= gap:
        raise reader.fail(f"{_TABLE}.jitter_s", f"{jitter:g} s is not under the gap between arrivals "
                          f"(60 / rate_per_min = {gap:g} s): a box could arrive before the one ahead of it")
    return RateArrivals(rate_per_min=rate, jitter_s=jitter, seed=reader.integer(f"{_TABLE}.seed"))


def _ready_height(reader: TomlReader, motion: MotionRules) -> float:
    """How far above its grasp pose the tool waits at the ready pose: above the approach line's
    top, so that the ready pose is a rest of its own."""
    field = f"{_TABLE}.ready_above_pick_m"
    if not reader.has(field):
        return motion.approach_length + DEFAULT_READY_ABOVE_LINE_M
    height = reader.number(field, positive=True, max_value=MAX_CELL_EXTENT_M)
    if height <= motion.approach_length:
        raise reader.fail(field, f"{height:g} m is not above the approach line's top (motion.approach_length_m = "
                                 f"{motion.approach_length:g} m): the ready pose is a rest above it")
    return height


def _sheets(reader: TomlReader, layers: int, longest_s: float, motion: MotionRules) -> tuple[float, ...]:
    """Per layer, the slip sheet's wait after it: a number for every layer, or one per layer."""
    field = f"{_TABLE}.sheet_s"
    if not reader.has(field):
        return (0.0,) * layers
    value = reader._lookup(field)
    if not isinstance(value, list):
        return (_seconds(reader, field, longest_s, motion),) * layers
    if len(value) != layers:
        raise reader.fail(field, f"must give one time per layer of the pallet ({layers}) or one number for "
                                 f"every layer, got {shown(value)}")
    return tuple(_seconds(reader, f"{field}[{i}]", longest_s, motion, v) for i, v in enumerate(value))


def _stations(reader: TomlReader, obstacles: tuple[Obstacle, ...], pallet: PalletSpec,
              keep_out_m: float) -> tuple[Station, ...]:
    """The stations the file lists, or the cell's pallet alone; each the pallet's size (it holds
    the same pattern), its keep-out clear of every other obstacle."""
    field = f"{_TABLE}.stations"
    by_name = {o.name: o for o in obstacles}
    if reader.has(field):
        raw = reader._lookup(field)
        if not isinstance(raw, list) or not raw:
            raise reader.fail(field, "must be a non-empty array of tables ([[production.stations]])")
        names = []
        for i in range(len(raw)):
            reader.table(f"{field}[{i}]")
            names.append((f"{field}[{i}].obstacle", reader.string(f"{field}[{i}].obstacle"),
                          _station_turn(reader, f"{field}[{i}].turn_deg")))
    else:
        names = [("pallet.obstacle", pallet.obstacle, 0.0)]
    reference = by_name.get(pallet.obstacle)
    stations: list[Station] = []
    for name_field, name, turn in names:
        if name not in by_name:
            raise reader.fail(name_field, f"names no obstacle (known: {sorted(by_name)})")
        if any(s.obstacle == name for s in stations):
            raise reader.fail(name_field, f"{name!r} is already a station")
        obstacle = by_name[name]
        if obstacle.shape != "box":
            raise reader.fail(name_field, f"{name!r} is a {obstacle.shape}: a station is a box obstacle")
        if reference is not None and not np.allclose(obstacle.size, reference.size, atol=_SIZE_TOLERANCE_M):
            raise reader.fail(name_field, f"{name!r} is {_size(obstacle)}, the pallet ({pallet.obstacle}, "
                              f"pallet.obstacle) {_size(reference)}: every station holds the pallet's pattern")
        low, high = keep_out_bounds_m(obstacle, keep_out_m)
        for other in obstacles:
            depth = overlap_depth_m(low, high, other) if other.name != name else 0.0
            if depth > _OVERLAP_TOLERANCE_M:
                raise reader.fail(name_field, f"the keep-out of {name!r} during a swap (its footprint up to "
                                  f"{keep_out_m:g} m above it, {_TABLE}.swap_keep_out_height_m) reaches "
                                  f"{depth * 1000:.1f} mm into {other.name}")
        stations.append(Station(obstacle=name, keep_out_min_m=low, keep_out_max_m=high, pattern_turn_rad=turn))
    return tuple(stations)


def _station_turn(reader: TomlReader, field: str) -> float:
    """How the station's pattern is turned from the first's (rad): none, or half a turn (a
    mirrored dual station builds both pallets from the robot's side)."""
    if not reader.has(field):
        return 0.0
    turn = reader.number(field)
    if turn not in _STATION_TURNS_DEG:
        turns = ", ".join(f"{t:g}" for t in _STATION_TURNS_DEG)
        raise reader.fail(field, f"{turn:g} deg: a station's pattern is turned by one of {turns} deg "
                                 "(its slots still fit the pallet)")
    return math.radians(turn)


def _check_queue(reader: TomlReader, obstacles: tuple[Obstacle, ...], box: BoxSpec, pick: PickSpec,
                 centers: np.ndarray, stations: tuple[Station, ...]) -> None:
    """Every place on the belt where a box waits rests on the pick's support, inside no other
    obstacle and no station's keep-out (the box at the pick: no keep-out; the rest of it is the
    cell's own check)."""
    support = next((o for o in obstacles if o.name == pick.support), None)
    for k, center in enumerate(centers):
        low, high = box_bounds_m(center, box.size, pick.yaw)
        where = f"waiting place {k} behind the pick (box centre at {_xyz(center)})"
        if k and support is not None and not rests_on(footprint_corners_xy(center, box.size, pick.yaw), support,
                                                      _OVERLAP_TOLERANCE_M):
            raise reader.fail(f"{_TABLE}.queue_max", f"{where} is not wholly on {support.name} (pick.support): "
                              f"a shorter queue, a smaller gap or another queue_upstream_yaw_deg")
        for other in obstacles if k else ():
            depth = overlap_depth_m(low, high, other) if other.name != pick.support else 0.0
            if depth > _OVERLAP_TOLERANCE_M:
                raise reader.fail(f"{_TABLE}.queue_max", f"{where} reaches {depth * 1000:.1f} mm into {other.name}")
        for i, station in enumerate(stations):
            depth = float(np.min(np.minimum(high, station.keep_out_max_m) - np.maximum(low, station.keep_out_min_m)))
            if depth > _OVERLAP_TOLERANCE_M:
                what = "the box at the pick" if k == 0 else where
                raise reader.fail(f"{_TABLE}.stations[{i}].obstacle" if reader.has(f"{_TABLE}.stations")
                                  else "pallet.obstacle",
                                  f"{what} is {depth * 1000:.1f} mm inside the keep-out of {station.obstacle!r}")


def _size(obstacle: Obstacle) -> str:
    return " x ".join(f"{v:g}" for v in obstacle.size) + " m"


def _xyz(point: np.ndarray) -> str:
    return "[" + ", ".join(f"{v:.3f}" for v in point) + "] m"
