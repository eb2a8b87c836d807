"""Foxglove replay: an MCAP with TF, joint states, robot and cell geometry, boxes, events, tool path.

Written with the Foxglove SDK and Foxglove's well-known schemas. Log times start at a fixed epoch
and every message carries its own timestamp, so two runs give byte-identical files.
"""

from __future__ import annotations

import io
import json
import struct
from dataclasses import dataclass, replace

import numpy as np
import pinocchio as pin
from foxglove import Channel, Context, Schema, open_mcap
from foxglove.channels import FrameTransformsChannel, JointStatesChannel, LogChannel, SceneUpdateChannel
from foxglove.mcap import MCAPCompression, MCAPWriteOptions
from foxglove.messages import (
    Color,
    CubePrimitive,
    CylinderPrimitive,
    FrameTransform,
    FrameTransforms,
    JointState,
    JointStates,
    LinePrimitive,
    LinePrimitiveLineType,
    Log,
    LogLevel,
    Point3,
    Pose,
    Quaternion,
    SceneEntity,
    SceneEntityDeletion,
    SceneEntityDeletionType,
    SceneUpdate,
    SpherePrimitive,
    Timestamp,
    Vector3,
)

from palplan.cellfile.pattern import BoxTask
from palplan.cellfile.schema import Cell
from palplan.collision.shapes import Primitive, link_primitives
from palplan.collision.world import box_in_tool_frame
from palplan.geometry import quaternion_wxyz
from palplan.production.record import shift_box_snapshots, shift_events
from palplan.robot.kinematics import tool_pose
from palplan.robot.model import RobotModel
from palplan.types import Trajectory
from palplan.validate.derive import box_states, events_from_box_column, rest_stretches

EPOCH_NS = 1_700_000_000_000_000_000  # fixed start of the log, for deterministic files
WORLD = "world"
TF_PERIOD_S = 0.02  # 50 Hz, plus every event instant
LIMITS_PERIOD_S = 0.5
WAIT_SPEED_RAD_S = 1e-6  # a wait: no joint faster than this ...
WAIT_MINIMUM_S = 0.05  # ... for at least this long
ROBOT_COLOR = Color(r=0.96, g=0.47, b=0.0, a=1.0)
GRIPPER_COLOR = Color(r=0.6, g=0.6, b=0.65, a=1.0)
CELL_COLOR = Color(r=0.55, g=0.57, b=0.6, a=1.0)
PALLET_COLOR = Color(r=0.72, g=0.55, b=0.35, a=1.0)
BOX_COLOR = Color(r=0.0, g=0.3, b=0.6, a=1.0)
PATH_COLOR = Color(r=0.1, g=0.8, b=0.3, a=1.0)


def _ns(t: float) -> int:
    return EPOCH_NS + int(round(t * 1e9))


def _stamp(t: float) -> Timestamp:
    ns = _ns(t)
    return Timestamp(sec=ns // 1_000_000_000, nsec=ns % 1_000_000_000)


def _pose(matrix: np.ndarray) -> Pose:
    w, x, y, z = quaternion_wxyz(matrix[:3, :3])
    p = matrix[:3, 3]
    return Pose(position=Vector3(x=float(p[0]), y=float(p[1]), z=float(p[2])),
                orientation=Quaternion(x=float(x), y=float(y), z=float(z), w=float(w)))


def _shape(kind: str, size: np.ndarray, pose: np.ndarray, color: Color) -> dict:
    """A scene primitive as keyword arguments for SceneEntity (cubes / cylinders / spheres)."""
    p = _pose(pose)
    if kind == "box":
        return {"cubes": [CubePrimitive(pose=p, size=Vector3(x=float(size[0]), y=float(size[1]), z=float(size[2])),
                                        color=color)]}
    if kind == "cylinder":
        d = float(2 * size[0])
        return {"cylinders": [CylinderPrimitive(pose=p, size=Vector3(x=d, y=d, z=float(size[2])),
                                                bottom_scale=1.0, top_scale=1.0, color=color)]}
    d = float(2 * size[0])
    return {"spheres": [SpherePrimitive(pose=p, size=Vector3(x=d, y=d, z=d), color=color)]}


def _entity(t: float, frame: str, entity_id: str, shapes: list[dict], frame_locked: bool) -> SceneEntity:
    merged: dict[str, list] = {}
    for shape in shapes:
        for key, value in shape.items():
            merged.setdefault(key, []).extend(value)
    return SceneEntity(timestamp=_stamp(t), frame_id=frame, id=entity_id, frame_locked=frame_locked, **merged)


@dataclass(frozen=True)
class _TfLink:
    """One /tf transform, parent link -> child link: constant, or a constant times a turn about
    the child's joint axis (the translation stays: the joint turns about the child's origin)."""

    parent: str
    child: str
    translation: np.ndarray
    rotation_wxyz: np.ndarray  # at joint angle 0
    joint: int | None  # index into q of the joint that turns it
    axis: np.ndarray  # unit axis in the child frame


def _link_transforms(robot: RobotModel, q: np.ndarray) -> list[tuple[str, str, np.ndarray]]:
    """world -> the URDF root link, then one transform per URDF joint (parent link -> child link)."""
    model, data = robot.model, robot.data
    pin.framesForwardKinematics(model, data, np.asarray(q, dtype=float))
    root = np.eye(4)
    root[:3, 3] = robot.base_translation
    out = []
    for index, frame in enumerate(model.frames):
        if frame.type != pin.FrameType.BODY:
            continue
        joint_frame = model.frames[frame.parentFrame]
        if joint_frame.type not in (pin.FrameType.JOINT, pin.FrameType.FIXED_JOINT) or frame.parentFrame == 0:
            out.append((WORLD, frame.name, root @ data.oMf[index].homogeneous))
            continue
        parent = joint_frame.parentFrame
        out.append((model.frames[parent].name, frame.name, (data.oMf[parent].inverse() * data.oMf[index]).homogeneous))
    return out


def _tf_links(robot: RobotModel) -> tuple[_TfLink, ...]:
    """The /tf chain as constants and joint axes, found by turning each joint alone, and checked
    against forward kinematics at a configuration with every joint turned."""
    zero = np.zeros(robot.dof)
    at_zero = _link_transforms(robot, zero)
    links = []
    for index, (parent, child, matrix) in enumerate(at_zero):
        joint, axis = None, np.zeros(3)
        for j in range(robot.dof):
            turned = zero.copy()
            turned[j] = 0.5
            other = _link_transforms(robot, turned)[index][2]
            if not np.allclose(other, matrix, atol=1e-12):
                joint = j
                axis = pin.log3(matrix[:3, :3].T @ other[:3, :3]) / 0.5
                break
        links.append(_TfLink(parent, child, matrix[:3, 3].copy(), quaternion_wxyz(matrix[:3, :3]), joint, axis))
    probe = np.linspace(-1.1, 1.3, robot.dof)
    for link, (_, _, matrix) in zip(links, _link_transforms(robot, probe)):
        rebuilt = _tf_rotations(link, probe[None, :])[0]
        # two unit quaternions of one rotation have a dot product of +-1
        if not (np.allclose(matrix[:3, 3], link.translation, atol=1e-12)
                and abs(abs(float(rebuilt @ quaternion_wxyz(matrix[:3, :3]))) - 1.0) < 1e-9):
            raise ValueError(f"/tf: the transform {link.parent} -> {link.child} is not a constant times one joint turn")
    return tuple(links)


def _tf_rotations(link: _TfLink, q: np.ndarray) -> np.ndarray:
    """(K, 4) quaternions wxyz, w >= 0, of the link's rotation at each row of q."""
    w0, x0, y0, z0 = link.rotation_wxyz
    if link.joint is None:
        return np.tile(link.rotation_wxyz, (len(q), 1))
    half = q[:, link.joint] / 2.0
    c, s = np.cos(half), np.sin(half)
    ax, ay, az = link.axis[0] * s, link.axis[1] * s, link.axis[2] * s
    # q0 * (c, a s)
    w = w0 * c - x0 * ax - y0 * ay - z0 * az
    x = w0 * ax + x0 * c + y0 * az - z0 * ay
    y = w0 * ay - x0 * az + y0 * c + z0 * ax
    z = w0 * az + x0 * ay - y0 * ax + z0 * c
    out = np.column_stack([w, x, y, z])
    return out * np.where(out[:, :1] < 0, -1.0, 1.0)


def _cdr_string(text: str) -> bytes:
    payload = text.encode("utf-8") + b"\0"
    return b"\x00\x01\x00\x00" + struct.pack("<I", len(payload)) + payload


def mcap_bytes(traj: Trajectory, cell: Cell, robot: RobotModel, tasks: list[BoxTask], summary: dict) -> bytes:
    """The replay of a trajectory; its events are read from the samples' box column, as the
    validator reads them, so a plan and its re-export give the same file."""
    events = events_from_box_column(robot, cell, traj.times, traj.positions, traj.box)
    traj = replace(traj, events=tuple(events))
    buffer = io.BytesIO()
    context = Context()
    options = MCAPWriteOptions(compression=MCAPCompression.Zstd)
    with open_mcap(buffer, allow_overwrite=True, context=context, writer_options=options) as writer:
        writer.write_metadata("palplan", {"cell": cell.name, "cell_file": cell.path, "cell_sha256": cell.sha256,
                                          "cell_edits": json.dumps(dict(cell.edits)),
                                          "planner_seed": str(cell.planner.seed)})
        writer.write_metadata("limits", {
            "velocity_rad_s": json.dumps(robot.velocity_limit.round(9).tolist()),
            "acceleration_rad_s2": json.dumps(robot.acceleration_limit.tolist()),
            "jerk_rad_s3": json.dumps(robot.jerk_limit.tolist()),
            "box_acceleration_m_s2": str(cell.motion.box_acceleration_max),
            "box_jerk_m_s3": str(cell.motion.box_jerk_max), "clearance_m": str(cell.motion.clearance_min)})
        writer.write_metadata("summary", {k: str(v) for k, v in summary.items()})
        _write_static(context, traj, cell, robot)
        _write_motion(context, traj, cell, robot, tasks)
    return buffer.getvalue()


def _write_static(context: Context, traj: Trajectory, cell: Cell, robot: RobotModel) -> None:
    t0 = 0.0
    description = Channel("/robot_description", context=context, message_encoding="cdr",
                          schema=Schema(name="std_msgs/msg/String", encoding="ros2msg", data=b"string data"))
    description.log(_cdr_string(cell.robot.urdf_text), log_time=_ns(t0))
    static = SceneUpdateChannel("/cell/static", context=context)
    entities = [_entity(t0, WORLD, o.name, [_shape(o.shape, o.size, _translation(o.center),
                                                   PALLET_COLOR if o.name == cell.pallet.obstacle else CELL_COLOR)],
                        False) for o in cell.obstacles]
    static.log(SceneUpdate(entities=entities), log_time=_ns(t0))
    links = SceneUpdateChannel("/robot/links", context=context)
    prims = link_primitives(cell.robot.urdf_text, cell.robot.urdf_path)
    link_entities = [_entity(t0, link, f"link/{link}", [_prim_shape(p, link) for p in items], True)
                     for link, items in prims.items() if items]
    links.log(SceneUpdate(entities=link_entities), log_time=_ns(t0))
    tips = np.array([tool_pose(robot, q)[:3, 3] for q in traj.positions[::5]])
    path = SceneUpdateChannel("/tool_path", context=context)
    line = LinePrimitive(type=LinePrimitiveLineType.LineStrip, thickness=0.004, color=PATH_COLOR,
                         points=[Point3(x=float(p[0]), y=float(p[1]), z=float(p[2])) for p in tips])
    path.log(SceneUpdate(entities=[SceneEntity(timestamp=_stamp(t0), frame_id=WORLD, id="tool_path",
                                               lines=[line])]), log_time=_ns(t0))


def _prim_shape(prim: Primitive, link: str) -> dict:
    return _shape(prim.kind, prim.size, prim.origin, GRIPPER_COLOR if link == "gripper" else ROBOT_COLOR)


def _translation(xyz: np.ndarray) -> np.ndarray:
    pose = np.eye(4)
    pose[:3, 3] = xyz
    return pose


def tf_sample_indices(traj: Trajectory) -> list[int]:
    step = max(1, int(round(TF_PERIOD_S / traj.period)))
    chosen = set(range(0, len(traj.times), step)) | {len(traj.times) - 1}
    chosen |= {int(round(e.time / traj.period)) for e in traj.events}
    return sorted(chosen)


def box_snapshots(traj: Trajectory, cell: Cell, tasks: list[BoxTask]
                  ) -> list[tuple[float, list[tuple[int, str, str, np.ndarray]]]]:
    """Whenever a box changes: (time, [(box, where, frame, pose in that frame)]) for every box in view:
    waiting on the conveyor, held (locked to the tool frame), or on the pallet. A shift's from its
    timeline: boxes appear on the belt as they arrive, and leave a station with its pallet."""
    offset = box_in_tool_frame(cell)
    if traj.timeline is not None and cell.production is not None:
        return shift_box_snapshots(traj.timeline, cell.production.queue_centers_m, tasks[0].pick_pose,
                                   [t.place_pose for t in tasks], cell.robot.tool_frame, offset, WORLD)
    out = []
    previous = None
    for k, state in enumerate(box_states(traj.box, tasks)):
        if state == previous:
            continue
        boxes = [(i, "pallet", WORLD, tasks[i].place_pose) for i in state.placed]
        if state.held is not None:
            boxes.append((state.held, "held", cell.robot.tool_frame, offset))
        if state.waiting is not None:
            boxes.append((state.waiting, "conveyor", WORLD, tasks[state.waiting].pick_pose))
        out.append((float(traj.times[k]), boxes))
        previous = state
    return out


def _write_motion(context: Context, traj: Trajectory, cell: Cell, robot: RobotModel, tasks: list[BoxTask]) -> None:
    tf = FrameTransformsChannel("/tf", context=context)
    joints = JointStatesChannel("/joint_states", context=context)
    limits = Channel("/joint_limits", context=context, schema={
        "type": "object", "title": "palplan.JointLimits",
        "properties": {name: {"type": "object"} for name in robot.joint_names}})
    boxes = SceneUpdateChannel("/cell/boxes", context=context)
    events = LogChannel("/events", context=context)
    snapshots = box_snapshots(traj, cell, tasks)
    snapshot_at = {int(round(t / traj.period)): b for t, b in snapshots}
    event_at: dict[int, list] = {}
    for event in traj.events:
        event_at.setdefault(int(round(event.time / traj.period)), []).append(event)
    shift_at: dict[int, list[str]] = {}  # a shift's own events: arrivals, waits and their cause, swaps
    for shift_event in shift_events(traj.timeline) if traj.timeline is not None else ():
        at = int(round(shift_event["t"] / traj.period))
        if shift_event["kind"] not in ("grasp", "release") and at < len(traj.times):  # a swap may end after
            shift_at.setdefault(at, []).append(shift_event["text"])
    wait_at = ({} if traj.timeline is not None else
               dict(rest_stretches(traj.positions, traj.period, WAIT_SPEED_RAD_S, WAIT_MINIMUM_S)))
    limit_step = int(round(LIMITS_PERIOD_S / traj.period))
    samples = sorted(set(tf_sample_indices(traj)) | set(snapshot_at) | set(wait_at) | set(shift_at)
                     | set(range(0, len(traj.times), limit_step)))
    shown: set[str] = set()  # the boxes in view: one no longer in a snapshot is deleted
    # every /tf message at once: constants and one turn per joint (see _tf_links)
    links = _tf_links(robot)
    tf_row = {k: row for row, k in enumerate(samples)}
    rotations = [_tf_rotations(link, traj.positions[samples]).tolist() for link in links]
    # the SDK copies what it is given: each link's constant translation built once
    translations = [Vector3(x=float(p[0]), y=float(p[1]), z=float(p[2]))
                    for p in (link.translation.tolist() for link in links)]
    positions, velocities, accelerations = (x.tolist() for x in (traj.positions, traj.velocities,
                                                                 traj.accelerations))
    for k in samples:
        t = float(traj.times[k])
        log_time = _ns(t)
        if k in snapshot_at:
            entities = [_entity(t, frame, f"box/{i + 1}", [_shape("box", cell.box.size, pose, BOX_COLOR)],
                                frame != WORLD) for i, _, frame, pose in snapshot_at[k]]
            now = {f"box/{i + 1}" for i, *_ in snapshot_at[k]}
            gone = [SceneEntityDeletion(timestamp=_stamp(t), type=SceneEntityDeletionType.MatchingId, id=name)
                    for name in sorted(shown - now)]
            shown = now
            boxes.log(SceneUpdate(deletions=gone, entities=entities), log_time=log_time)
        for text in shift_at.get(k, []):
            events.log(Log(timestamp=_stamp(t), level=LogLevel.Info, name="palplan", message=text),
                       log_time=log_time)
        for event in event_at.get(k, []):
            p = np.round(event.box_pose[:3, 3], 4) + 0.0  # + 0.0: no "-0.0000"
            events.log(Log(timestamp=_stamp(t), level=LogLevel.Info, name="palplan",
                           message=f"{event.kind} box {event.box + 1} at ({p[0]:.4f}, {p[1]:.4f}, {p[2]:.4f})"),
                       log_time=log_time)
        if k in wait_at:
            events.log(Log(timestamp=_stamp(t), level=LogLevel.Info, name="palplan",
                           message=f"wait: at rest for {wait_at[k] * traj.period:.3f} s"), log_time=log_time)
        if k % limit_step == 0:
            limits.log({name: {"lower": float(robot.lower[j]), "upper": float(robot.upper[j]),
                               "velocity": float(robot.velocity_limit[j]),
                               "velocity_min": -float(robot.velocity_limit[j])}
                        for j, name in enumerate(robot.joint_names)}, log_time=log_time)
        row, stamp = tf_row[k], _stamp(t)
        tf.log(FrameTransforms(transforms=[
            FrameTransform(timestamp=stamp, parent_frame_id=link.parent, child_frame_id=link.child,
                           translation=translation, rotation=Quaternion(w=r[row][0], x=r[row][1], y=r[row][2],
                                                                         z=r[row][3]))
            for link, translation, r in zip(links, translations, rotations)]), log_time=log_time)
        joints.log(JointStates(timestamp=stamp, joints=[
            JointState(name=name, position=q, velocity=qd, acceleration=qdd)
            for name, q, qd, qdd in zip(robot.joint_names, positions[k], velocities[k], accelerations[k])]),
                   log_time=log_time)
