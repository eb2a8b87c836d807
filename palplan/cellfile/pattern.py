"""The palletizing task from the cell: which box goes where, as poses (never typed setpoints)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from palplan.cellfile.schema import Cell
from palplan.geometry import pose_from_xyz_yaw


@dataclass(frozen=True)
class BoxTask:
    """Box `index` (0-based, over the whole job) is picked at `pick_pose` and released at
    `place_pose` (box-centre poses): slot `slot` of pallet `pallet`."""

    index: int
    pallet: int  # 0-based: the pallet it goes on (an empty one replaces each full one)
    slot: int  # 0-based, in fill order
    stack: int  # 0-based
    layer: int  # 0-based
    pick_pose: np.ndarray  # 4x4, box centre
    place_pose: np.ndarray  # 4x4, box centre
    pick_support: str  # what the box stands on at the pick
    place_support: str  # what the box stands on at its slot: the pallet or the box below

    @property
    def label(self) -> str:
        pallet = f"pallet {self.pallet + 1}, " if self.pallet else ""
        return f"box {self.index + 1} ({pallet}stack {self.stack + 1}, layer {self.layer + 1})"


def placed_box_name(index: int) -> str:
    return f"placed_box_{index + 1}"


def boxes_per_pallet(cell: Cell) -> int:
    return cell.pallet.layers * len(cell.pallet.stacks_xy)


def pallets_in(box: np.ndarray, cell: Cell) -> int:
    """How many pallets a trajectory's box column fills (at least one)."""
    highest = int(np.max(box)) if len(box) else -1
    return max(1, highest // boxes_per_pallet(cell) + 1)


def box_tasks(cell: Cell, pallets: int = 1) -> list[BoxTask]:
    """Slots in the report's fill order: stack 1 layer 1, stack 2 layer 1, stack 1 layer 2, ...;
    pallet after pallet."""
    pallet = cell.obstacle(cell.pallet.obstacle)
    height = float(cell.box.size[2])
    pick_pose = pose_from_xyz_yaw(cell.pick.center, cell.pick.yaw)
    tasks: list[BoxTask] = []
    for number in range(pallets):
        below: dict[int, int] = {}
        slot = 0
        for layer in range(cell.pallet.layers):
            for stack, (sx, sy) in enumerate(cell.pallet.stacks_xy):
                index = len(tasks)
                centre = np.array([pallet.center[0] + sx, pallet.center[1] + sy,
                                   pallet.top_z + layer * height + height / 2.0])
                support = placed_box_name(below[stack]) if stack in below else pallet.name
                tasks.append(BoxTask(index=index, pallet=number, slot=slot, stack=stack, layer=layer,
                                     pick_pose=pick_pose, place_pose=pose_from_xyz_yaw(centre, cell.pallet.yaw),
                                     pick_support=cell.pick.support, place_support=support))
                below[stack] = index
                slot += 1
    return tasks
