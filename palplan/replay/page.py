"""Build the replay page: the plan as JSON, the viewer (app.js) and three.js, all inline.

three.js comes from the npm registry (package.json at the repository root; `make plan` runs
`npm ci`). Its two ES modules are embedded as text and loaded through blob URLs and an import
map, so the page opens from disk with no network access.
"""

from __future__ import annotations

import json
import os
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pinocchio as pin

from palplan.cellfile.pattern import BoxTask
from palplan.cellfile.schema import Cell
from palplan.collision.shapes import link_primitives
from palplan.errors import PalplanError
from palplan.export.mcap_file import box_snapshots
from palplan.production.record import shift_events
from palplan.robot.kinematics import tool_pose
from palplan.robot.model import RobotModel
from palplan.types import Trajectory
from palplan.validate.derive import events_from_box_column

FRAME_PERIOD_S = 0.02
REPO_ROOT = Path(__file__).resolve().parents[2]


def three_dir() -> Path:
    candidates = [Path(os.environ["PALPLAN_THREE_DIR"])] if "PALPLAN_THREE_DIR" in os.environ else []
    candidates += [REPO_ROOT / "node_modules" / "three" / "build", Path.cwd() / "node_modules" / "three" / "build"]
    for folder in candidates:
        if (folder / "three.module.js").exists() and (folder / "three.core.js").exists():
            return folder
    raise PalplanError("three.js not found (node_modules/three/build): run `npm ci` in the repository "
                       "(make plan does), or set PALPLAN_THREE_DIR")


def _rows(matrix: np.ndarray) -> list[float]:
    return [round(float(v), 9) for v in np.asarray(matrix).reshape(-1)]


def page_data(traj: Trajectory, cell: Cell, robot: RobotModel, tasks: list[BoxTask],
              segments: list[tuple[str, float, float, int]]) -> dict:
    model = robot.model
    axes = _urdf_axes(cell.robot.urdf_text)
    root = np.eye(4)
    root[:3, 3] = robot.base_translation
    joints = []
    for frame in model.frames:
        if frame.type != pin.FrameType.BODY or frame.parentFrame == 0:
            continue
        joint_frame = model.frames[frame.parentFrame]
        parent = model.frames[joint_frame.parentFrame].name
        if joint_frame.type == pin.FrameType.JOINT:
            joint_id = model.getJointId(joint_frame.name)
            origin = model.jointPlacements[joint_id].homogeneous
            joints.append({"parent": parent, "child": frame.name, "origin": _rows(origin),
                           "axis": axes[joint_frame.name], "index": int(model.joints[joint_id].idx_q)})
        else:
            placement = (model.frames[joint_frame.parentFrame].placement.inverse() * frame.placement).homogeneous
            joints.append({"parent": parent, "child": frame.name, "origin": _rows(placement), "axis": [0, 0, 1],
                           "index": -1})
    step = max(1, int(round(FRAME_PERIOD_S / traj.period)))
    frames = traj.positions[::step]
    prims = link_primitives(cell.robot.urdf_text, cell.robot.urdf_path)
    tips = np.array([tool_pose(robot, q)[:3, 3] for q in frames])
    events = [{"kind": e.kind, "t": e.time, "box": e.box}
              for e in events_from_box_column(robot, cell, traj.times, traj.positions, traj.box)]
    if traj.timeline is not None:  # a shift's: arrivals, waits and their cause, swaps too
        events = [{"kind": e["kind"], "t": e["t"], "box": -1 if e.get("box") is None else e["box"],
                   "text": e["text"]} for e in shift_events(traj.timeline)]
    snapshots = box_snapshots(traj, cell, tasks)
    return {
        "cell": cell.name, "duration": float(traj.times[-1]), "frame_period": step * traj.period,
        "q": [[round(float(v), 7) for v in q] for q in frames],
        "root": _rows(root), "root_link": model.frames[1].name, "joints": joints, "tool_frame": cell.robot.tool_frame,
        "links": {name: [{"kind": p.kind, "size": [float(v) for v in p.size], "origin": _rows(p.origin)}
                         for p in items] for name, items in prims.items() if items},
        "obstacles": [{"name": o.name, "shape": o.shape, "size": [float(v) for v in o.size],
                       "center": [float(v) for v in o.center]} for o in cell.obstacles],
        "pallet": cell.pallet.obstacle, "box_size": [float(v) for v in cell.box.size], "box_count": len(tasks),
        "boxes": [{"t": t, "boxes": [{"index": i, "where": where, "frame": frame, "pose": _rows(pose)}
                                     for i, where, frame, pose in items]} for t, items in snapshots],
        "events": events,
        "segments": [{"kind": kind, "start": start, "end": end, "box": box} for kind, start, end, box in segments],
        "tool_path": [[round(float(v), 5) for v in p] for p in tips],
        "view_target": [0.3, 0.3, 0.35],
    }


def _urdf_axes(urdf_text: str) -> dict[str, list[float]]:
    """Each movable joint's axis, as the URDF states it (in the joint frame)."""
    axes = {}
    for joint in ET.fromstring(urdf_text).findall("joint"):
        axis = joint.find("axis")
        values = (axis.get("xyz") if axis is not None else None) or "1 0 0"
        axes[joint.get("name", "")] = [float(v) for v in values.split()]
    return axes


def replay_html(traj: Trajectory, cell: Cell, robot: RobotModel, tasks: list[BoxTask],
                segments: list[tuple[str, float, float, int]]) -> bytes:
    folder = three_dir()
    core = (folder / "three.core.js").read_text(encoding="utf-8")
    module = (folder / "three.module.js").read_text(encoding="utf-8").replace("'./three.core.js'", "'three-core'")
    app = (Path(__file__).parent / "app.js").read_text(encoding="utf-8")
    data = json.dumps(page_data(traj, cell, robot, tasks, segments), separators=(",", ":"))
    for text in (core, module, app, data):
        if "</script" in text.lower():
            raise PalplanError("cannot embed a script containing </script")
    template = (Path(__file__).parent / "page.html").read_text(encoding="utf-8")
    html = (template.replace("@@TITLE@@", f"palplan replay: {cell.name}")
            .replace("@@DATA@@", data).replace("@@THREE_CORE@@", core).replace("@@THREE_MODULE@@", module)
            .replace("@@APP@@", app))
    return html.encode("utf-8")
