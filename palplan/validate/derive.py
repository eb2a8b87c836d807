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


def box_runs(box: np.ndarray) -> list[tuple[int, int]]:
    """(first, past-the-last sample) of each run of equal values of the box column."""
    if not len(box):
        return []
    starts = np.concatenate([[0], np.flatnonzero(np.diff(box)) + 1])
    ends = np.concatenate([starts[1:], [len(box)]])
    return list(zip(starts.tolist(), ends.tolist()))


def box_state_runs(box: np.ndarray, tasks: list[BoxTask]) -> list[tuple[int, int, BoxState]]:
    """(first, past-the-last sample, state) per run of the box column: a box is placed once the
    column leaves it (and no longer placed once grasped again), the next ungrasped box waits while
    the gripper is empty; a full pallet gives way to an empty one when the first box for the next
    pallet is grasped. Indices outside the job's boxes are ignored (the checks report them)."""
    count = len(tasks)
    placed: list[int] = []
    grasped = np.zeros(count, dtype=bool)
    first_ungrasped = 0  # the box waiting on the conveyor: tasks are in fill order
    runs: list[tuple[int, int, BoxState]] = []
    previous = -1
    for start, end in box_runs(box):
        held = int(box[start])
        if 0 <= previous < count and held != previous:
            placed.append(previous)
        held_box = held if 0 <= held < count else None
        if held_box is not None:
            grasped[held_box] = True
            if held_box in placed:
                placed.remove(held_box)
            if placed and tasks[placed[-1]].pallet != tasks[held_box].pallet:
                placed = []
        while first_ungrasped < count and grasped[first_ungrasped]:
            first_ungrasped += 1
        waiting = first_ungrasped if held < 0 and first_ungrasped < count else None
        runs.append((start, end, BoxState(held_box, tuple(placed), waiting)))
        previous = held
    return runs


def box_states(box: np.ndarray, tasks: list[BoxTask]) -> list[BoxState]:
    """Per sample, where the boxes are (box_state_runs)."""
    states: list[BoxState] = []
    for start, end, state in box_state_runs(box, tasks):
        states.extend([state] * (end - start))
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
    """Maximal runs of samples that see the same scene (poses: the samples' tool poses, if known).
    Work and memory grow with the samples and the box column's runs, never with their product."""
    offset_inv = np.linalg.inv(box_in_tool_frame(cell))
    pick_tool = tasks[0].pick_pose @ offset_inv if tasks else None
    height = cell.motion.approach_length + TUBE_RADIUS_M
    tips = (tool_poses(robot, positions) if poses is None else poses)[:, :3, 3]
    at_pick = _in_tube_many(tips, pick_tool, height) if pick_tool is not None else np.zeros(len(tips), dtype=bool)
    segments: list[Segment] = []
    current: tuple[Scene, int] | None = None  # the open segment's scene and first sample
    for start, end, state in box_state_runs(box, tasks):
        for first, scene in _run_scenes(cell, tasks, tips, at_pick, height, start, end, state, offset_inv):
            if current is not None and scene != current[0]:
                segments.append(_segment(current[0], current[1], first - 1, times, box, len(segments)))
            if current is None or scene != current[0]:
                current = (scene, first)
    if current is not None:
        segments.append(_segment(current[0], current[1], len(times) - 1, times, box, len(segments)))
    return segments


def _run_scenes(cell: Cell, tasks: list[BoxTask], tips: np.ndarray, at_pick: np.ndarray, height: float,
                start: int, end: int, state: BoxState, offset_inv: np.ndarray) -> list[tuple[int, Scene]]:
    """(first sample, scene) wherever the scene changes within one run of the box column: only
    the allowed touches change in it, as the tool enters or leaves the tube above the pick or a slot."""
    pick = at_pick[start:end]
    if state.held is not None:
        task = tasks[state.held]
        slot = _in_tube_many(tips[start:end], task.place_pose @ offset_inv, height)
        pick_touches = frozenset({(HELD_BOX, task.pick_support)})
        # an interlocking box is set down on every box of the layer below that it bridges
        slot_touches = frozenset((HELD_BOX, s) for s in task.place_supports or (task.place_support,))
    else:
        last = state.placed[-1] if state.placed else None
        slot = (_in_tube_many(tips[start:end], tasks[last].place_pose @ offset_inv, height) if last is not None
                else np.zeros(end - start, dtype=bool))
        pick = pick & (state.waiting is not None)
        pick_touches = frozenset({("gripper", CONVEYOR_BOX)})
        slot_touches = frozenset({("gripper", placed_box_name(last))}) if last is not None else frozenset()
    code = pick.astype(np.int8) + 2 * slot.astype(np.int8)
    changes = np.concatenate([[0], np.flatnonzero(np.diff(code)) + 1])
    queued, closed = shift_scene(cell, tasks, state)
    out = []
    for k in changes.tolist():
        touching = (pick_touches if code[k] & 1 else frozenset()) | (slot_touches if code[k] & 2 else frozenset())
        out.append((start + k, Scene(state.placed, state.waiting, state.held, touching, queued, closed)))
    return out


def shift_scene(cell: Cell, tasks: list[BoxTask], state: BoxState) -> tuple[int, tuple[int, ...]]:
    """In a production shift, what the belt and the stations hold besides: every place behind
    the pick taken by a waiting box, and every station closed but the one the robot works at
    (the held box's, else the last placed box's; none before the first)."""
    if cell.production is None:
        return 0, ()
    working = (tasks[state.held].station if state.held is not None
               else tasks[state.placed[-1]].station if state.placed else None)
    return (cell.production.queue_max - 1,
            tuple(k for k in range(len(cell.production.stations)) if k != working))


def _segment(scene: Scene, first: int, last: int, times: np.ndarray, box: np.ndarray, index: int) -> Segment:
    return Segment("held" if scene.held is not None else "free", float(times[first]), float(times[last]),
                   int(box[first]), index, scene)
