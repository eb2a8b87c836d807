"""palplan's JSON trajectory: the CSV's samples plus the metadata needed to trust and replay them."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np

from palplan.cellfile.schema import Cell
from palplan.export.csv_file import sample_texts
from palplan.production.record import shift_record
from palplan.robot.model import RobotModel
from palplan.types import Trajectory

FORMAT_NAME = "palplan-trajectory"
FORMAT_VERSION = 1


def _pose(pose: np.ndarray) -> dict:
    from palplan.geometry import quaternion_wxyz

    return {"position_m": [round(float(v), 12) for v in pose[:3, 3]],
            "quaternion_wxyz": [round(float(v), 12) for v in quaternion_wxyz(pose[:3, :3])]}


def as_exported(traj: Trajectory) -> Trajectory:
    """The trajectory with its samples rounded as the CSV and JSON files carry them."""
    return exported_with_texts(traj)[0]


def exported_with_texts(traj: Trajectory) -> tuple[Trajectory, list[str]]:
    """as_exported, and the texts it went through (12 significant digits), row by row: t,
    q1..q6, qd1..qd6, qdd1..qdd6, as the CSV writes them (formatting is most of its cost)."""
    values, texts = sample_texts(traj)
    rounded = np.array(texts, dtype=float).reshape(values.shape)  # parsed by numpy, in C
    return replace(traj, times=rounded[:, 0], positions=rounded[:, 1:7], velocities=rounded[:, 7:13],
                   accelerations=rounded[:, 13:19]), texts


def trajectory_document(traj: Trajectory, cell: Cell, robot: RobotModel, version: str,
                        summary: dict) -> dict:
    """The JSON document of a trajectory as exported (see as_exported: its samples are written
    as they are)."""
    return {
        "format": FORMAT_NAME,
        "format_version": FORMAT_VERSION,
        "palplan_version": version,
        # the hash covers the edits too (e.g. --optimise sets optimiser.enabled), named beside it
        "cell": {"name": cell.name, "file": cell.path, "sha256": cell.sha256, "edits": dict(cell.edits)},
        "planner_seed": cell.planner.seed,
        "joint_names": list(robot.joint_names),
        "units": {"time": "s", "position": "rad", "velocity": "rad/s", "acceleration": "rad/s^2",
                  "length": "m"},
        "sample_period_s": cell.motion.sample_period,
        "limits": {
            "position_lower_rad": robot.lower.tolist(), "position_upper_rad": robot.upper.tolist(),
            "velocity_rad_s": robot.velocity_limit.tolist(),
            "acceleration_rad_s2": robot.acceleration_limit.tolist(),
            "jerk_rad_s3": robot.jerk_limit.tolist(),
            "box_tilt_deg": float(np.degrees(cell.motion.tilt_max)),
            "box_acceleration_m_s2": cell.motion.box_acceleration_max,
            "box_jerk_m_s3": cell.motion.box_jerk_max,
            "clearance_m": cell.motion.clearance_min,
        },
        "events": [{"kind": e.kind, "time_s": round(e.time, 9), "box": e.box, "box_pose": _pose(e.box_pose)}
                   for e in traj.events],
        "segments": [{"kind": s.kind, "start_s": round(s.start, 9), "end_s": round(s.end, 9), "box": s.box,
                      "motion": s.motion, "placed_boxes": list(s.scene.placed),
                      "waiting_box": s.scene.waiting,
                      "allowed_touches": sorted([list(p) for p in s.scene.touching])}
                     for s in traj.segments],
        "summary": summary,
        **({"production": shift_record(traj.timeline)} if traj.timeline is not None else {}),
        "samples": {"t": traj.times.tolist(), "q": traj.positions.tolist(), "qd": traj.velocities.tolist(),
                    "qdd": traj.accelerations.tolist(), "box": traj.box.astype(int).tolist()},
    }


def json_bytes(document: dict) -> bytes:
    """Metadata indented for reading, the samples compact (most of the file)."""
    head = {k: v for k, v in document.items() if k != "samples"}
    text = json.dumps(head, indent=1)
    if "samples" in document:
        text = text[:-2] + ',\n "samples": ' + json.dumps(document["samples"], separators=(",", ":")) + "\n}"
    return (text + "\n").encode("utf-8")
