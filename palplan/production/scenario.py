"""The `[production]` part of a cell file as frozen data in SI units (docs/production.md).

Read and checked by palplan/cellfile/production.py; this module imports nothing of palplan's, so
the cell's schema can hold a scenario without an import cycle.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class ListedArrivals:
    """Each box's arrival at the belt, given one by one."""

    times_s: tuple[float, ...]  # from the shift's start, increasing


@dataclass(frozen=True)
class RateArrivals:
    """Boxes at a steady rate, each on its beat or up to `jitter_s` after it (uniform, seeded):
    box k (0-based) arrives at k * 60 / rate_per_min + u_k, u_k in [0, jitter_s)."""

    rate_per_min: float  # boxes per minute
    jitter_s: float  # under the gap between beats, so that no box overtakes the one before it
    seed: int  # numpy's default_rng(seed) draws the u_k, box after box

    @property
    def gap_s(self) -> float:
        """The time between two beats."""
        return 60.0 / self.rate_per_min


Arrivals = ListedArrivals | RateArrivals


@dataclass(frozen=True)
class Station:
    """A pallet station: a pallet obstacle of the cell, holding the cell's pattern. While its
    full pallet is exchanged, the box from `keep_out_min_m` to `keep_out_max_m` (its footprint,
    from its bottom up to the keep-out height above its top face) is closed to the robot, the
    tool and the box."""

    obstacle: str  # the obstacle's name
    keep_out_min_m: np.ndarray  # (3,) world corner, lowest x, y, z
    keep_out_max_m: np.ndarray  # (3,) world corner, highest x, y, z
    pattern_turn_rad: float = 0.0  # its pattern turned about the pallet's centre from the first station's


@dataclass(frozen=True)
class ProductionScenario:
    """A production shift: arrivals, the belt's queue, the stations and when the shift ends.
    Exactly one of shift_pallets and shift_s is set."""

    arrivals: Arrivals
    queue_max: int  # boxes on the belt at most, the one at the pick included
    queue_gap_m: float  # between two boxes waiting one behind the other
    queue_upstream_yaw_rad: float  # world direction from the pick towards the boxes behind it
    queue_centers_m: np.ndarray  # (queue_max, 3): the pick's box centre, then each waiting place behind it
    shift_pallets: int | None  # the shift ends when this many pallets are full
    shift_s: float | None  # or after this long
    swap_s: float  # exchanging a full pallet for an empty one
    swap_keep_out_height_m: float  # the keep-out's top above a station's top face, during a swap
    sheet_s: tuple[float, ...]  # per layer (0-based, fill order): the slip sheet's wait once it is done
    stations: tuple[Station, ...]  # pallets are filled on them in turn: 1, 2, ..., 1, 2, ...
    ready_above_pick_m: float  # the ready pose: the tool this far above its pose at the grasp
