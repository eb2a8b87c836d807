"""A scenario's shift rules for the scheduler: its arrivals made into times."""

from __future__ import annotations

from palplan.production.arrivals import arrival_times_s, beats_until
from palplan.production.inputs import ShiftRules
from palplan.production.scenario import ListedArrivals, ProductionScenario


def shift_rules(scenario: ProductionScenario, slot_layers: tuple[int, ...]) -> ShiftRules:
    """The rules of the scenario's shift; slot_layers: per slot of a pallet in fill order, its
    layer (from the pattern: palplan/cellfile/pattern.py's BoxTask.layer).

    The shift's boxes: for a shift of pallets, the boxes it stacks and as many more as the belt
    holds (no later box can arrive before the shift's end: the belt would be over full); for a
    shift of a duration, every box due by its end."""
    return ShiftRules(arrivals_s=shift_arrivals(scenario, len(slot_layers)), queue_max=scenario.queue_max,
                      stations=len(scenario.stations), slot_layers=slot_layers, sheet_s=scenario.sheet_s,
                      swap_s=scenario.swap_s, shift_pallets=scenario.shift_pallets, shift_s=scenario.shift_s)


def shift_arrivals(scenario: ProductionScenario, boxes_per_pallet: int) -> tuple[float, ...]:
    """When each of the shift's boxes is due at the belt (ShiftRules.arrivals_s)."""
    arrivals = scenario.arrivals
    if scenario.shift_pallets is not None:
        return arrival_times_s(arrivals, scenario.shift_pallets * boxes_per_pallet + scenario.queue_max)
    end_s = scenario.shift_s or 0.0
    count = len(arrivals.times_s) if isinstance(arrivals, ListedArrivals) else beats_until(arrivals, end_s)
    return tuple(t for t in arrival_times_s(arrivals, count) if t <= end_s)
