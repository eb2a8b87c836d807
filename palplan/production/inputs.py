"""What the scheduler is given, as plain data: the shift's rules and the cycle's motion times.

The motion times come from the plan: each slot's motions are planned and timed once and reused on
every pallet, so a table of durations per station and slot is the whole of what the scheduler
needs to know about the robot. Tests give it made-up durations.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class ShiftRules:
    """A shift's rules. Exactly one of shift_pallets and shift_s is set.

    Box b (0-based, in the order they arrive) goes on pallet b // boxes per pallet, in slot
    b % boxes per pallet; pallet p stands on station p % stations."""

    arrivals_s: tuple[float, ...]  # when each of the shift's boxes is due at the belt, increasing
    queue_max: int  # boxes on the belt at most, the one at the pick included
    stations: int  # pallet stations, filled in turn
    slot_layers: tuple[int, ...]  # per slot of a pallet (fill order), its layer (0-based), never decreasing
    sheet_s: tuple[float, ...]  # per layer: the slip sheet's wait once the layer is done (0: none)
    swap_s: float  # exchanging a full pallet for an empty one
    shift_pallets: int | None = None  # the shift ends when this many pallets are full
    shift_s: float | None = None  # or no box is taken after this long

    @property
    def boxes_per_pallet(self) -> int:
        return len(self.slot_layers)


@dataclass(frozen=True)
class SlotMotions:
    """The robot's three motions at one slot of one station, timed by the plan (s)."""

    carry_s: float  # grasp at the pick -> release at this slot, the box held (retreat, transit, approach)
    release_to_grasp_s: float  # release here -> the next grasp at the pick, straight on
    release_to_ready_s: float  # release here -> the ready pose, to wait there


@dataclass(frozen=True)
class CycleTimes:
    """The cycle's motions and rests (s). The robot starts and ends the shift at the ready pose
    (above the pick is quickest), or at home by way of it, and waits only there, holding no box."""

    ready_to_grasp_s: float  # the ready pose -> the grasp at the pick
    dwell_s: float  # at rest at every grasp and every release
    slots: tuple[tuple[SlotMotions, ...], ...]  # [station][slot]: every station's every slot, fill order
    sample_period_s: float = 0.0  # > 0: every wait ends on this clock (the trajectory's); 0: on none
    # > 0: the shift starts at home, the robot reaching the ready pose after this long, and ends
    # back at home after ready_to_home_s (a trajectory's); 0: it starts and ends at the ready pose
    home_to_ready_s: float = 0.0
    ready_to_home_s: float = 0.0


def check_inputs(rules: ShiftRules, cycle: CycleTimes) -> None:
    """ValueError naming the first input the scheduler cannot use."""
    problems: list[str] = []
    if rules.queue_max < 1:
        problems.append(f"queue_max is {rules.queue_max}, at least 1 box fits on the belt")
    if rules.stations < 1 or len(cycle.slots) != rules.stations:
        problems.append(f"{rules.stations} stations, {len(cycle.slots)} in the cycle's table")
    if not rules.slot_layers or any(b < a for a, b in zip(rules.slot_layers, rules.slot_layers[1:])):
        problems.append("slot_layers must be a non-empty list of layers in fill order, never decreasing")
    elif rules.slot_layers[0] < 0 or rules.slot_layers[-1] >= len(rules.sheet_s):
        problems.append(f"sheet_s gives {len(rules.sheet_s)} layers, slot_layers runs to {rules.slot_layers[-1]}")
    if any(len(row) != rules.boxes_per_pallet for row in cycle.slots):
        problems.append(f"every station's row of the cycle's table must have {rules.boxes_per_pallet} slots")
    if (rules.shift_pallets is None) == (rules.shift_s is None):
        problems.append("exactly one of shift_pallets and shift_s must be set")
    if any(b <= a for a, b in zip(rules.arrivals_s, rules.arrivals_s[1:])) or any(t < 0 for t in rules.arrivals_s):
        problems.append("arrivals_s must be times >= 0, increasing")
    times = [rules.swap_s, *rules.sheet_s, cycle.ready_to_grasp_s, cycle.dwell_s, cycle.sample_period_s,
             cycle.home_to_ready_s, cycle.ready_to_home_s,
             *(v for row in cycle.slots for m in row for v in (m.carry_s, m.release_to_grasp_s, m.release_to_ready_s))]
    if not all(math.isfinite(t) and t >= 0.0 for t in times):
        problems.append("every duration must be finite and >= 0")
    if problems:
        raise ValueError("; ".join(problems))
