"""The MCAP read back with an independent reader (mcap + its protobuf/ros2 decoders, CRCs on),
the tool pose rebuilt from /tf against FK of the CSV, the boxes around their events; the plots."""

from __future__ import annotations

import json
import time
import zlib

import numpy as np
import pytest
from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.records import Footer
from mcap.stream_reader import StreamReader
from mcap_protobuf.decoder import DecoderFactory as ProtobufDecoders
from mcap_ros2.decoder import DecoderFactory as Ros2Decoders

from palplan.cli import main
from palplan.robot.kinematics import tool_pose

EPOCH_NS = 1_700_000_000_000_000_000
TOPICS = {"/tf", "/joint_states", "/robot_description", "/robot/links", "/cell/static", "/cell/boxes", "/events",
          "/tool_path", "/joint_limits"}


class _JsonDecoders:
    def decoder_for(self, message_encoding, schema):
        return (lambda data: json.loads(data)) if message_encoding == "json" else None


def _verify_integrity(path) -> None:
    """Every CRC the file carries: each chunk's and the data section's (StreamReader), and the
    summary's (recomputed: the library does not check it)."""
    raw = path.read_bytes()
    with open(path, "rb") as f:
        records = list(StreamReader(f, validate_crcs=True, emit_chunks=True).records)
    footer = next(r for r in records if isinstance(r, Footer))
    if footer.summary_start and footer.summary_crc:
        if zlib.crc32(raw[footer.summary_start:len(raw) - 12]) != footer.summary_crc:
            raise McapError("summary CRC mismatch")


def _read(path):
    _verify_integrity(path)
    with open(path, "rb") as f:
        reader = make_reader(f, validate_crcs=True,
                             decoder_factories=[ProtobufDecoders(), Ros2Decoders(), _JsonDecoders()])
        summary = reader.get_summary()
        messages = [(channel.topic, message.log_time, decoded)
                    for _, channel, message, decoded in reader.iter_decoded_messages(log_time_order=True)]
    return summary, messages


@pytest.fixture(scope="module")
def mcap_read(plan_dir):
    return _read(plan_dir / "trajectory.mcap")


def _matrix(transform) -> np.ndarray:
    r, t = transform.rotation, transform.translation
    x, y, z, w = r.x, r.y, r.z, r.w
    m = np.eye(4)
    m[:3, :3] = [[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                 [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                 [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]]
    m[:3, 3] = [t.x, t.y, t.z]
    return m


def _frame_in_world(tf_message, frame: str) -> np.ndarray:
    parents = {t.child_frame_id: t for t in tf_message.transforms}
    pose = np.eye(4)
    while frame != "world":
        link = parents[frame]
        pose = _matrix(link) @ pose
        frame = link.parent_frame_id
    return pose


def test_topics_counts_and_time_range(mcap_read, plan_json):
    summary, messages = mcap_read
    topics = {c.topic for c in summary.channels.values()}
    assert topics == TOPICS
    counts = {summary.channels[cid].topic: n for cid, n in summary.statistics.channel_message_counts.items()}
    duration = plan_json["summary"]["duration_s"]
    assert counts["/tf"] == counts["/joint_states"] >= duration / 0.02
    assert counts["/events"] == 12 + 12  # grasps and releases, and the 12 dwells as waits
    assert summary.statistics.message_start_time == EPOCH_NS
    assert abs(summary.statistics.message_end_time - (EPOCH_NS + duration * 1e9)) < 1e3
    assert len(messages) == summary.statistics.message_count  # every message decoded with the file's schema
    urdf = next(m for topic, _, m in messages if topic == "/robot_description")
    assert "<robot" in urdf.data and "kr5" in urdf.data


def test_tf_rebuilds_the_tool_pose_of_the_csv(mcap_read, plan_csv, robot, cell):
    _, messages = mcap_read
    _, data = plan_csv
    tf = [(t, m) for topic, t, m in messages if topic == "/tf"]
    for message in tf:
        assert all(tr.timestamp.seconds * 10**9 + tr.timestamp.nanos == message[0] for tr in message[1].transforms)
    for k in np.linspace(0, len(data) - 1, 9).astype(int):
        t_ns = EPOCH_NS + int(round(data[k, 0] * 1e9))
        candidates = [m for t, m in tf if t == t_ns]
        if not candidates:
            continue
        rebuilt = _frame_in_world(candidates[0], cell.robot.tool_frame)
        expected = tool_pose(robot, data[k, 1:7])
        assert np.allclose(rebuilt, expected, atol=1e-6)


def test_boxes_follow_their_events(mcap_read, plan_json, cell):
    _, messages = mcap_read
    snapshots = [(t, m) for topic, t, m in messages if topic == "/cell/boxes"]

    def state_at(time_s):
        t_ns = EPOCH_NS + int(round(time_s * 1e9))
        latest = [m for t, m in snapshots if t <= t_ns][-1]
        return {e.id: e for e in latest.entities}

    for event in plan_json["events"]:
        box_id = f"box/{event['box'] + 1}"
        before, after = state_at(event["time_s"] - 0.01), state_at(event["time_s"] + 0.01)
        pose = event["box_pose"]["position_m"]
        if event["kind"] == "grasp":
            assert before[box_id].frame_id == "world" and not before[box_id].frame_locked
            assert np.allclose([before[box_id].cubes[0].pose.position.x, before[box_id].cubes[0].pose.position.y,
                                before[box_id].cubes[0].pose.position.z], pose, atol=1e-3)
            assert after[box_id].frame_id == cell.robot.tool_frame and after[box_id].frame_locked
        else:
            assert before[box_id].frame_id == cell.robot.tool_frame
            placed = after[box_id].cubes[0].pose.position
            assert after[box_id].frame_id == "world"
            assert np.allclose([placed.x, placed.y, placed.z], pose, atol=1e-3)
    final = state_at(plan_json["summary"]["duration_s"])
    assert sorted(final) == [f"box/{i}" for i in range(1, 7)]


@pytest.mark.parametrize("where", [0.01, 1 / 3, 0.5, 0.9, 0.999])
def test_a_flipped_byte_fails_to_read(plan_dir, tmp_path, where):
    data = bytearray((plan_dir / "trajectory.mcap").read_bytes())
    data[int(len(data) * where)] ^= 0xFF
    broken = tmp_path / "broken.mcap"
    broken.write_bytes(bytes(data))
    with pytest.raises(Exception) as info:  # CRC, decompression or record errors, whatever the byte hit
        _read(broken)
    assert not isinstance(info.value, AssertionError)


def test_export_mcap_command_is_deterministic(plan_dir, tmp_path):
    out = tmp_path / "again.mcap"
    assert main(["export-mcap", str(plan_dir / "trajectory.json"), "--out", str(out)]) == 0
    assert out.read_bytes() == (plan_dir / "trajectory.mcap").read_bytes()


def test_plots_are_images(plan_dir, tmp_path):
    names = ["joint_positions.png", "joint_velocities.png", "joint_accelerations.png", "joint_jerks.png",
             "box.png", "timeline.png"]
    for name in names:
        data = (plan_dir / name).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000
    assert main(["plot", str(plan_dir / "trajectory.csv"), "--out", str(tmp_path / "plots")]) == 0
    assert sorted(p.name for p in (tmp_path / "plots").iterdir()) == sorted(names)


def test_layout_file_names_the_topics():
    from tests.conftest import ROOT

    layout = json.loads((ROOT / "cell" / "foxglove-layout.json").read_text())
    three_d = layout["configById"]["3D!palplan"]
    assert three_d["followTf"] == "world"
    assert all(three_d["topics"][t]["visible"] for t in ("/cell/static", "/cell/boxes", "/robot/links"))
    paths = " ".join(p["value"] for p in layout["configById"]["Plot!positions"]["paths"])
    assert "/joint_states" in paths and "/joint_limits" in paths


def test_files_made_alongside_are_the_files_made_inline(plan_dir, monkeypatch):
    """The forked child and the parent share the files between them; the bytes are those made in
    one process, and the plan's own files."""

    from palplan.export.bundle import TRAJECTORY_FILES, BackgroundFiles, plot_segments
    from palplan.export.csv_file import csv_bytes
    from palplan.export.json_file import as_exported
    from palplan.plot import PLOT_NAMES, plot_files
    from palplan.trajectory.load import load_trajectory_file

    monkeypatch.delenv("PALPLAN_WORKERS", raising=False)  # both cores, whatever the suite runs with
    loaded = load_trajectory_file(str(plan_dir / "trajectory.json"))
    traj = loaded.trajectory
    shared = BackgroundFiles(loaded.cell, loaded.robot, loaded.tasks, traj, "test")
    assert shared.shared  # a child took part (fork is there, PALPLAN_WORKERS is not 1)
    files, exported_at = shared.result()
    assert list(files) == list(TRAJECTORY_FILES + PLOT_NAMES)
    plots = plot_files(as_exported(traj), loaded.robot, loaded.cell, plot_segments(traj))
    assert {name: files[name] for name in PLOT_NAMES} == plots
    assert files["trajectory.csv"] == csv_bytes(as_exported(traj)) == (plan_dir / "trajectory.csv").read_bytes()
    assert exported_at > 0.0
    assert _children_end()


def test_a_failed_plan_leaves_no_file_process_behind(cell, monkeypatch):
    import multiprocessing

    monkeypatch.delenv("PALPLAN_WORKERS", raising=False)  # a child making files, to be stopped
    from palplan.errors import PlanningError
    from palplan.export.bundle import planned_files
    from palplan.pipeline import plan

    def failing(cell_path, pallets, on_assembled):
        def hook(c, robot, tasks, traj):
            assert _children_end()  # the stages' children, not waited for, are gone before the files'
            on_assembled(c, robot, tasks, traj)
            assert multiprocessing.active_children()  # the files have started
            raise PlanningError("the checks failed")  # as plan does after a failed check
        return plan(cell_path, pallets, on_assembled=hook)

    with pytest.raises(PlanningError):
        planned_files(cell.path, 1, "test", plan_fn=failing)
    assert _children_end()


CHILD_END_S = 5.0  # a child that sent its results (or was killed) has ended by then, even on a loaded machine
_POLL_S = 0.002  # how often the tests look whether a child is still there


def _children_end() -> bool:
    """Whether every child process has ended within CHILD_END_S (a finished child of SharedWork's
    is not waited for: it ends on its own)."""
    import multiprocessing

    ends_by = time.monotonic() + CHILD_END_S
    while multiprocessing.active_children() and time.monotonic() < ends_by:
        time.sleep(_POLL_S)
    return not multiprocessing.active_children()


def test_a_long_series_is_drawn_as_an_envelope_that_keeps_every_peak():
    from palplan.plot import _trace

    t = np.arange(60_000) * 0.004
    v = np.sin(t * 7.0)
    v[12_345] = 9.0  # one spike
    v[40_000:41_000] = np.nan  # a stretch not drawn (no box held)
    tt, vv = _trace(t, v)
    assert len(tt) == len(vv) <= 8000
    assert np.nanmax(vv) == 9.0 and np.nanmin(vv) == np.nanmin(v)
    assert np.all(np.diff(tt) >= 0.0)
    short = np.arange(100.0)
    assert _trace(short, short)[1] is short
