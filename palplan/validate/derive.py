"""What a trajectory does, derived from its samples and the cell alone (never from its own claims):
grasp and release events from the box column, and the scene (placed boxes, the box waiting on the
conveyor, allowed touches) at every sample.

A touch is allowed only inside the vertical tube above a grasp or release pose, up to the
approach length: the gripper on the box it takes or leaves, the held box on what it stands on.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from palplan.cellfile.pattern import BoxTask, placed_box_name
from palplan.cellfile.schema import Cell
from palplan.collision.world import CONVEYOR_BOX, HELD_BOX, Scene, box_in_tool_frame
from palplan.robot.kinematics import tool_pose, tool_poses
from palplan.robot.model import RobotModel
from palplan.types import Event, Segment

TUBE_RADIUS_M = 0.001


def events_from_box_column(robot: RobotModel, cell: Cell, times: np.ndarray, positions: np.ndarray,
                           box: np.ndarray) -> list[Event]:
    offset = box_in_tool_frame(cell)
    events: list[Event] = []
    for k in range(1, len(box)):
        before, after = int(box[k - 1]), int(box[k])
        if before == after:
            continue
        pose = tool_pose(robot, positions[k]) @ offset
        if before >= 0:
            events.append(Event("release", float(times[k]), before, pose))
        if after >= 0:
            events.append(Event("grasp", float(times[k]), after, pose))
    return events


def _in_tube_many(tips: np.ndarray, rest_tool: np.ndarray, height: float) -> np.ndarray:
    """Per tip: within the thin vertical tube above the rest pose, up to `height`."""
    offset = tips - rest_tool[:3, 3]
    return ((np.hypot(offset[:, 0], offset[:, 1]) <= TUBE_RADIUS_M)
            & (-TUBE_RADIUS_M <= offset[:, 2]) & (offset[:, 2] <= height))


@dataclass(frozen=True)
class BoxState:
    """Where the boxes are at one sample, read from the box column alone."""

    held: int | None
    placed: tuple[int, ...]  # in the order they were released
    waiting: int | None  # the next box on the conveyor, while none is held


def box_states(box: np.ndarray, tasks: list[BoxTask]) -> list[BoxState]:
    """Per sample: a box is placed once the column leaves it, the next ungrasped box waits while
    the gripper is empty; a full pallet gives way to an empty one when the first box for the next
    pallet is grasped. Indices outside the job's boxes are ignored (the checks report them)."""
    count = len(tasks)
    placed: list[int] = []
    grasped: set[int] = set()
    states: list[BoxState] = []
    previous = -1
    # the state changes only where the column does: one state per run of equal values
    starts = np.concatenate([[0], np.flatnonzero(np.diff(box)) + 1]) if len(box) else np.array([], dtype=int)
    ends = np.concatenate([starts[1:], [len(box)]])
    for start, end in zip(starts.tolist(), ends.tolist()):
        held = int(box[start])
        if 0 <= previous < count and held != previous:
            placed.append(previous)
        held_box = held if 0 <= held < count else None
        if held_box is not None:
            grasped.add(held_box)
            if placed and tasks[placed[-1]].pallet != tasks[held_box].pallet:
                placed = []
        waiting = next((t.index for t in tasks if t.index not in grasped), None) if held < 0 else None
        states.extend([BoxState(held_box, tuple(placed), waiting)] * (end - start))
        previous = held
    return states


def rest_stretches(positions: np.ndarray, period: float, speed_tolerance: float,
                   minimum_s: float = 0.0) -> list[tuple[int, int]]:
    """(first sample, length in periods) of each stretch of sample intervals in which no joint
    moves faster than speed_tolerance, at least minimum_s long."""
    still = np.max(np.abs(np.diff(positions, axis=0)), axis=1) / period <= speed_tolerance
    out: list[tuple[int, int]] = []
    k = 0
    while k < len(still):
        if not still[k]:
            k += 1
            continue
        start = k
        while k < len(still) and still[k]:
            k += 1
        if (k - start) * period >= minimum_s - 1e-12:
            out.append((start, k - start))
    return out


def scene_segments(robot: RobotModel, cell: Cell, tasks: list[BoxTask], times: np.ndarray,
                   positions: np.ndarray, box: np.ndarray, poses: np.ndarray | None = None) -> list[Segment]:
    """Maximal runs of samples that see the same scene (poses: the samples' tool poses, if known)."""
    offset_inv = np.linalg.inv(box_in_tool_frame(cell))
    pick_tool = tasks[0].pick_pose @ offset_inv if tasks else None
    slot_tool = {t.index: t.place_pose @ offset_inv for t in tasks}
    height = cell.motion.approach_length + TUBE_RADIUS_M
    tips = (tool_poses(robot, positions) if poses is None else poses)[:, :3, 3]
    at_pick = _in_tube_many(tips, pick_tool, height) if pick_tool is not None else np.zeros(len(tips), dtype=bool)
    at_slot: dict[int, np.ndarray] = {}

    def in_slot(index: int, k: int) -> bool:
        if index not in at_slot:
            at_slot[index] = _in_tube_many(tips, slot_tool[index], height)
        return bool(at_slot[index][k])

    scenes: list[Scene] = []
    for k, state in enumerate(box_states(box, tasks)):
        touching: set[tuple[str, str]] = set()
        if state.held is not None:
            if at_pick[k]:
                touching.add((HELD_BOX, tasks[state.held].pick_support))
            if in_slot(state.held, k):
                touching.add((HELD_BOX, tasks[state.held].place_support))
        else:
            if state.waiting is not None and at_pick[k]:
                touching.add(("gripper", CONVEYOR_BOX))
            if state.placed and in_slot(state.placed[-1], k):
                touching.add(("gripper", placed_box_name(state.placed[-1])))
        scenes.append(Scene(state.placed, state.waiting, state.held, frozenset(touching)))
    segments: list[Segment] = []
    start = 0
    for k in range(1, len(scenes) + 1):
        if k == len(scenes) or scenes[k] != scenes[start]:
            segments.append(Segment("held" if scenes[start].held is not None else "free",
                                    float(times[start]), float(times[k - 1]), int(box[start]), len(segments),
                                    scenes[start]))
            start = k
    return segments
