"""What a trajectory does, derived from its samples and the cell alone (never from its own claims):
grasp and release events from the box column, and the scene (placed boxes, the box waiting on the
conveyor, allowed touches) at every sample.

A touch is allowed only inside the vertical tube above a grasp or release pose, up to the
approach length: the gripper on the box it takes or leaves, the held box on what it stands on.
"""

from __future__ import annotations

import numpy as np

from palplan.cellfile.pattern import BoxTask, placed_box_name
from palplan.cellfile.schema import Cell
from palplan.collision.world import CONVEYOR_BOX, HELD_BOX, Scene, box_in_tool_frame
from palplan.robot.kinematics import tool_pose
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


def _in_tube(tip: np.ndarray, rest_tool: np.ndarray, height: float) -> bool:
    offset = tip - rest_tool[:3, 3]
    return bool(np.hypot(offset[0], offset[1]) <= TUBE_RADIUS_M and -TUBE_RADIUS_M <= offset[2] <= height)


def scene_segments(robot: RobotModel, cell: Cell, tasks: list[BoxTask], times: np.ndarray,
                   positions: np.ndarray, box: np.ndarray) -> list[Segment]:
    """Maximal runs of samples that see the same scene."""
    offset_inv = np.linalg.inv(box_in_tool_frame(cell))
    pick_tool = tasks[0].pick_pose @ offset_inv if tasks else None
    slot_tool = {t.index: t.place_pose @ offset_inv for t in tasks}
    height = cell.motion.approach_length + TUBE_RADIUS_M
    placed: list[int] = []
    grasped: set[int] = set()
    last_released: int | None = None
    scenes: list[Scene] = []
    previous = -1
    for k in range(len(times)):
        held = int(box[k])
        if previous >= 0 and held != previous:
            placed.append(previous)
            last_released = previous
        if held >= 0:
            grasped.add(held)
        previous = held
        waiting = None
        if held < 0:
            remaining = [t.index for t in tasks if t.index not in grasped]
            waiting = remaining[0] if remaining else None
        tip = tool_pose(robot, positions[k])[:3, 3]
        touching: set[tuple[str, str]] = set()
        if held >= 0 and held < len(tasks):
            if pick_tool is not None and _in_tube(tip, pick_tool, height):
                touching.add((HELD_BOX, tasks[held].pick_support))
            if _in_tube(tip, slot_tool[held], height):
                touching.add((HELD_BOX, tasks[held].place_support))
        else:
            if waiting is not None and pick_tool is not None and _in_tube(tip, pick_tool, height):
                touching.add(("gripper", CONVEYOR_BOX))
            if last_released is not None and _in_tube(tip, slot_tool[last_released], height):
                touching.add(("gripper", placed_box_name(last_released)))
        scenes.append(Scene(tuple(p for p in placed if p < len(tasks)), waiting,
                            held if 0 <= held < len(tasks) else None, frozenset(touching)))
    segments: list[Segment] = []
    start = 0
    for k in range(1, len(scenes) + 1):
        if k == len(scenes) or scenes[k] != scenes[start]:
            segments.append(Segment("held" if scenes[start].held is not None else "free",
                                    float(times[start]), float(times[k - 1]), int(box[start]), len(segments),
                                    scenes[start]))
            start = k
    return segments
