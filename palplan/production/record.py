"""A planned shift as the files carry it: its events (arrivals, waits with their cause, grasps,
releases, swaps) and its report for the JSON, the MCAP and the replay page, and where every box
is whenever one moves (on the belt, held, on a station's pallet)."""

from __future__ import annotations

import numpy as np

from palplan.production.report import production_report
from palplan.production.timeline import WAIT, Timeline

_DIGITS = 6  # decimals of the times written


def shift_events(timeline: Timeline) -> list[dict]:
    """Every event of the shift in time order (arrivals before what else happens at their time):
    kind, time, the box and station concerned, a wait's cause and end, and a line of text."""
    events: list[tuple[float, int, dict]] = []

    def add(time_s: float, order: int, kind: str, text: str, **fields) -> None:
        events.append((time_s, order, {"kind": kind, "t": round(time_s, _DIGITS), **fields, "text": text}))

    for box in timeline.boxes:
        if box.arrival_s is not None:
            late = f", {box.delay_s:.3f} s late (the queue was full)" if box.delay_s > 0 else ""
            add(box.arrival_s, 0, "arrival", f"box {box.index + 1} arrives on the belt{late}", box=box.index)
        if box.grasp_s is not None:
            add(box.grasp_s, 2, "grasp", f"grasp box {box.index + 1}", box=box.index)
        if box.release_s is not None:
            add(box.release_s, 2, "release", f"release box {box.index + 1} on station {box.station + 1}, "
                f"slot {box.slot + 1}", box=box.index, station=box.station)
    for span in timeline.spans:
        if span.kind == WAIT:
            add(span.start_s, 1, "wait", f"wait ({span.what}) until {span.end_s:.3f} s", cause=span.what,
                until=round(span.end_s, _DIGITS), box=span.box, station=span.station)
    for swap in timeline.swaps:
        add(swap.start_s, 1, "swap start", f"station {swap.station + 1}: pallet {swap.pallet + 1} taken away",
            station=swap.station, pallet=swap.pallet)
        add(swap.end_s, 1, "swap end", f"station {swap.station + 1}: an empty pallet in place",
            station=swap.station, pallet=swap.pallet)
    return [event for _, _, event in sorted(events, key=lambda e: (e[0], e[1]))]


def shift_record(timeline: Timeline) -> dict:
    """The JSON's `production` part: the report, the events, the swaps and every box's times."""
    def t(value: float | None) -> float | None:
        return None if value is None else round(value, _DIGITS)

    return {
        "report": production_report(timeline),
        "events": shift_events(timeline),
        "swaps": [{"station": s.station, "pallet": s.pallet, "start_s": t(s.start_s), "end_s": t(s.end_s)}
                  for s in timeline.swaps],
        "boxes": [{"box": b.index, "pallet": b.pallet, "station": b.station, "slot": b.slot, "due_s": t(b.due_s),
                   "arrival_s": t(b.arrival_s), "grasp_s": t(b.grasp_s), "release_s": t(b.release_s)}
                  for b in timeline.boxes],
    }


def shift_box_snapshots(timeline: Timeline, queue_centers_m: np.ndarray, pick_pose: np.ndarray,
                        place_poses: list[np.ndarray], tool_frame: str, held_pose: np.ndarray, world: str
                        ) -> list[tuple[float, list[tuple[int, str, str, np.ndarray]]]]:
    """Whenever a box arrives, is grasped or released, or a pallet is taken away: (time, [(box,
    where, frame, pose in that frame)]) for every box in view: on the belt (the first at the pick,
    the others behind it in the queue's places), held (in the tool frame), on a station's pallet
    until that pallet's swap begins. place_poses: per box of the shift, its pose on its slot.
    While a box is carried the others wait from the first place behind the pick on."""
    # what changes when, in the order it is applied at one time: swaps, releases, grasps, arrivals
    changes: list[tuple[float, int, int]] = [(0.0, -1, -1)]
    for b in timeline.boxes:
        for order, time_s in ((1, b.release_s), (2, b.grasp_s), (3, b.arrival_s)):
            if time_s is not None:
                changes.append((time_s, order, b.index))
    changes += [(s.start_s, 0, k) for k, s in enumerate(timeline.swaps)]
    changes.sort()
    boxes = timeline.boxes
    belt: list[int] = []
    held: int | None = None
    placed: dict[tuple[int, int], list[int]] = {}  # (station, pallet) -> its boxes, released
    out = []
    for k, (time_s, order, index) in enumerate(changes):
        if order == 0:
            swap = timeline.swaps[index]
            placed.pop((swap.station, swap.pallet), None)
        elif order == 1:
            held = None
            placed.setdefault((boxes[index].station, boxes[index].pallet), []).append(index)
        elif order == 2:
            belt.remove(index)
            held = index
        elif order == 3:
            belt.append(index)
        if k + 1 < len(changes) and changes[k + 1][0] == time_s:
            continue  # the next change is at the same time: one snapshot of both
        seen: list[tuple[int, str, str, np.ndarray]] = []
        # the pick's place stays empty while its box is carried: the belt advances at the release
        first = 0 if held is None else 1
        for place, box in enumerate(belt[:len(queue_centers_m) - first], start=first):
            pose = pick_pose.copy()
            pose[:3, 3] = queue_centers_m[place]
            seen.append((box, "conveyor", world, pose))
        if held is not None:
            seen.append((held, "held", tool_frame, held_pose))
        seen += [(box, "pallet", world, place_poses[box]) for group in placed.values() for box in group]
        out.append((time_s, seen))
    return out
