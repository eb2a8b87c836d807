"""The palletizing task from the cell: which box goes where, as poses (never typed setpoints)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from palplan.cellfile.schema import Cell
from palplan.geometry import pose_from_xyz_yaw


@dataclass(frozen=True)
class BoxTask:
    """Box `index` (0-based) is picked at `pick_pose` and released at `place_pose` (box-centre poses)."""

    index: int
    stack: int  # 0-based
    layer: int  # 0-based
    pick_pose: np.ndarray  # 4x4, box centre
    place_pose: np.ndarray  # 4x4, box centre
    pick_support: str  # what the box stands on at the pick
    place_support: str  # what the box stands on at its slot: the pallet or the box below

    @property
    def label(self) -> str:
        return f"box {self.index + 1} (stack {self.stack + 1}, layer {self.layer + 1})"


def placed_box_name(index: int) -> str:
    return f"placed_box_{index + 1}"


def box_tasks(cell: Cell) -> list[BoxTask]:
    """Slots in the report's fill order: stack 1 layer 1, stack 2 layer 1, stack 1 layer 2, ..."""
    pallet = cell.obstacle(cell.pallet.obstacle)
    height = float(cell.box.size[2])
    pick_pose = pose_from_xyz_yaw(cell.pick.center, cell.pick.yaw)
    tasks: list[BoxTask] = []
    below: dict[int, int] = {}
    for layer in range(cell.pallet.layers):
        for stack, (sx, sy) in enumerate(cell.pallet.stacks_xy):
            index = len(tasks)
            centre = np.array([pallet.center[0] + sx, pallet.center[1] + sy,
                               pallet.top_z + layer * height + height / 2.0])
            support = placed_box_name(below[stack]) if stack in below else pallet.name
            tasks.append(BoxTask(index=index, stack=stack, layer=layer, pick_pose=pick_pose,
                                 place_pose=pose_from_xyz_yaw(centre, cell.pallet.yaw),
                                 pick_support=cell.pick.support, place_support=support))
            below[stack] = index
    return tasks
