"""RSI: the sensor side (`palplan rsi`) against the controller simulator over real UDP on 127.0.0.1
(ephemeral ports), and the controller's files (`palplan rsi-config`). The simulator runs faster than
real time and waits for each answer (lockstep), so a loaded machine slows the tests but does not
change what is answered; the answer latency at the real 4 ms cycle is a benchmark
(palplan.bench.rsi_latency), not a test."""

from __future__ import annotations

import argparse
import collections
import json
import re
import signal
import socket
import subprocess
import sys
import threading
import time
import xml.etree.ElementTree as ET
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pytest

from palplan.controller.rsi import add_rsi_commands
from palplan.controller.rsi_args import Address
from palplan.controller.rsi_config import correction_limits
from palplan.controller.rsi_simulator import Faults, Simulator, SimulatorSettings, receive_tags_of
from palplan.controller.rsi_stream import IPOC_STEP
from palplan.controller.rsi_xml import SenLayout, parse_tag, read_sen
from tests.conftest import ROOT

FAST_CYCLE_S = 0.0005  # the simulator's cycle in the tests: 8 times real time
ANSWER_WAIT_S = 2.0  # the simulator waits this long for each answer: load slows the test, never fails it
SIM_TIMEOUT_COUNT = 3  # answers missing in a row that end the simulator (its sensor is gone)
READY_WAIT_S = 30.0  # how long the simulator waits for the sensor to listen
SENSOR_TIMEOUT_S = 10.0  # s: the sensor's patience with the simulator, where silence is not what is tested
JOIN_S = 30.0  # how long a test waits for the simulator to end once the sensor has
DECIMALS = 4
NO_ANSWER_S = 0.2  # s: how long the test waits for an answer that should not come
ROUNDING_DEG = 0.5 * 10.0 ** -DECIMALS + 1e-9  # a pose sent with DECIMALS decimals is this near the CSV's
PYTHON = sys.executable


def rsi_parser() -> argparse.ArgumentParser:
    """A command line with the two commands, as palplan's will have them."""
    parser = argparse.ArgumentParser(prog="palplan")
    add_rsi_commands(parser.add_subparsers(dest="command", required=True))
    return parser


def run_command(argv: list[str]) -> int:
    args = rsi_parser().parse_args([str(a) for a in argv])
    return args.run(args)


@pytest.fixture(scope="module")
def trajectory(plan_dir) -> Path:
    return plan_dir / "trajectory.csv"


@pytest.fixture(scope="module")
def samples(plan_csv):
    """The CSV's poses in degrees and its vacuum (a box held) per sample."""
    header, data = plan_csv
    columns = [header.index(f"q{i}") for i in range(1, 7)]
    return np.degrees(np.asarray(data)[:, columns]), np.asarray(data)[:, header.index("box")] >= 0


@pytest.fixture(scope="module")
def config_dir(trajectory, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("rsi-config")
    assert run_command(["rsi-config", trajectory, "--out", out, "--listen", "192.168.1.20:49152",
                        "--vacuum-output", "1"]) == 0
    return out


def program_start(program: str) -> tuple[float, ...]:
    """The PTP literal of the program rsi-config wrote: where the controller switches RSI on."""
    found = re.search(r"PTP \{AXIS: (.*)\}", program)
    return tuple(float(part.split()[1]) for part in found.group(1).split(","))


class SimulatorThread:
    """The simulator in a thread, connecting once the sensor has written its ready file."""

    def __init__(self, ready_file: Path, settings: SimulatorSettings) -> None:
        self.ready_file, self.settings = ready_file, settings
        self.cancel = threading.Event()
        self.simulator: Simulator | None = None
        self.error: BaseException | None = None
        self.thread = threading.Thread(target=self._run, daemon=True)

    def _run(self) -> None:
        try:
            deadline = time.monotonic() + READY_WAIT_S
            while not self.ready_file.exists() or not self.ready_file.read_text().strip():
                if time.monotonic() > deadline or self.cancel.is_set():
                    return
                time.sleep(0.01)
            host, port = self.ready_file.read_text().strip().rsplit(":", 1)
            self.simulator = Simulator(Address(host, int(port)), self.settings)
            self.simulator.run(self.cancel)
        except BaseException as exc:  # shown by the test that joins
            self.error = exc

    @property
    def record(self):
        assert self.simulator is not None, "the simulator never connected"
        return self.simulator.record


@contextmanager
def simulator(tmp_path: Path, settings: SimulatorSettings):
    sim = SimulatorThread(tmp_path / "ready", settings)
    sim.thread.start()
    try:
        yield sim
    finally:
        sim.thread.join(JOIN_S)
        sim.cancel.set()
        sim.thread.join(JOIN_S)
    assert sim.error is None, sim.error


def fast_settings(start_deg, **changes) -> SimulatorSettings:
    settings = {"cycle_s": FAST_CYCLE_S, "answer_timeout_s": ANSWER_WAIT_S, "timeout_count": SIM_TIMEOUT_COUNT}
    return SimulatorSettings(tuple(start_deg), **(settings | changes))


def sensor(trajectory: Path, tmp_path: Path, *options) -> list:
    """`rsi` on an ephemeral port, patient with a loaded machine unless `options` say otherwise."""
    return ["rsi", trajectory, "--listen", "127.0.0.1:0", "--ready-file", tmp_path / "ready", "--wait-s",
            str(READY_WAIT_S), "--timeout-s", str(SENSOR_TIMEOUT_S), *options]


def assert_consecutive(answers, poses_deg: np.ndarray, start_deg, first_sample: int = 1) -> int:
    """The answers carry consecutive samples from `first_sample` (none skipped, none repeated), each
    putting the robot at the CSV's pose to the datagram's decimals; how many samples they carried."""
    start = np.asarray(start_deg)
    reached = np.asarray([a.correction_deg for a in answers]) + start
    expected = poses_deg[first_sample:first_sample + len(answers)]
    n = min(len(expected), len(reached))
    error = np.abs(reached[:n] - expected[:n])
    worst = np.unravel_index(np.argmax(error), error.shape)
    assert error[worst] <= ROUNDING_DEG, f"answer {worst[0]} (sample {first_sample + worst[0]}) off by {error[worst]}"
    return n


def test_the_whole_plan_is_streamed_sample_by_sample(trajectory, samples, config_dir, tmp_path, capsys):
    poses, vacuum = samples
    start = program_start((config_dir / "palplan_rsi.src").read_text())
    assert np.allclose(start, poses[0], atol=ROUNDING_DEG)
    tags = receive_tags_of(config_dir / "palplan_rsi_ethernet.xml")
    with simulator(tmp_path, fast_settings(start, receive_tags=tags)) as sim:
        assert run_command(sensor(trajectory, tmp_path)) == 0
    record = sim.record
    out = capsys.readouterr().out
    assert f"samples streamed   {len(poses) - 1} of {len(poses) - 1}" in out
    assert "missing datagrams  0" in out and "repeated           0" in out
    assert record.ending.startswith("the sensor asked to stop"), record.ending
    # every IPOC sent is answered exactly once, in time, and each answer holds every RECEIVE tag
    assert record.sent == [record.sent[0] + IPOC_STEP * i for i in range(len(record.sent))]
    assert collections.Counter(a.ipoc for a in record.answers) == collections.Counter(record.sent)
    assert all(a.on_time and a.sen_type == "ImFree" for a in record.answers)
    assert all(value is not None for a in record.answers for value in a.values.values())
    assert set(record.answers[0].values) == {str(tag) for tag in tags}
    # the samples in order, then the last pose held, then the stop
    motion = record.answers[:len(poses) - 1]
    assert assert_consecutive(motion, poses, start) == len(poses) - 1
    rest = record.answers[len(poses) - 1:]
    assert [a.stop for a in rest] == [False] * (len(rest) - 1) + [True]
    assert all(a.correction_deg == motion[-1].correction_deg for a in rest)
    assert not any(a.stop for a in motion)
    assert np.allclose(record.final_pose_deg, poses[-1], atol=ROUNDING_DEG)
    # the vacuum on from each grasp to its release, switched at their samples
    sent_vacuum = np.asarray([a.vacuum for a in motion])
    assert (sent_vacuum == vacuum[1:]).all()
    switched = np.flatnonzero(np.diff(np.concatenate([[vacuum[0]], sent_vacuum]).astype(int))) + 1
    assert len(switched) == 12  # six grasps, six releases


def test_events_switch_the_vacuum_at_their_times(plan_json, samples):
    """The vacuum column the stream sends switches at the plan's grasp and release times."""
    _, vacuum = samples
    times = np.asarray(plan_json["samples"]["t"])
    on = times[np.flatnonzero(np.diff(vacuum.astype(int)) == 1) + 1]
    off = times[np.flatnonzero(np.diff(vacuum.astype(int)) == -1) + 1]
    events = plan_json["events"]
    assert np.allclose(on, [e["time_s"] for e in events if e["kind"] == "grasp"])
    assert np.allclose(off, [e["time_s"] for e in events if e["kind"] == "release"])


def test_lost_repeated_and_late_datagrams_never_skip_the_trajectory(trajectory, samples, tmp_path, capsys):
    poses, _ = samples
    start = tuple(np.round(poses[0], DECIMALS))
    faults = Faults(drop=frozenset({100, 2000, 2001}), duplicate=frozenset({300, 4000}),
                    delay=frozenset({500, 3000}), delay_s=0.02)
    with simulator(tmp_path, fast_settings(start, faults=faults)) as sim:
        assert run_command(sensor(trajectory, tmp_path)) == 0
    record = sim.record
    out = capsys.readouterr().out
    counts = {name: int(re.search(rf"{name} +(\d+)", out).group(1))
              for name in ("missing datagrams", "repeated", "superseded", "late datagrams")}
    assert counts["late datagrams"] >= 2  # the delayed ones (a loaded machine may add more)
    assert len(record.sent) == len(set(record.sent)) + 2  # two sent twice, the dropped ones never
    answered = collections.Counter(a.ipoc for a in record.answers)
    assert set(answered) <= set(record.sent) and max(answered.values()) == 1  # no IPOC answered twice
    if counts["superseded"] == 0:
        # no stall: each repeat read after its first copy was answered, every IPOC sent answered
        assert (counts["missing datagrams"], counts["repeated"]) == (3, 2)
        assert set(answered) == set(record.sent)
    else:
        # the sensor stalled (a loaded machine): what waited was answered newest first, and a copy
        # read after a newer datagram is superseded, not answered
        assert counts["repeated"] + counts["superseded"] >= 2 and counts["repeated"] <= 2
        assert counts["missing datagrams"] >= 3
    motion = record.answers[:len(poses) - 1]
    assert assert_consecutive(motion, poses, start) == len(poses) - 1
    assert np.allclose(record.final_pose_deg, poses[-1], atol=ROUNDING_DEG)


def test_a_wrong_start_pose_is_refused_naming_the_axes(trajectory, samples, tmp_path, capsys):
    poses, _ = samples
    start = poses[0] + np.array([0.0, 1.0, 0.0, 0.0, -0.5, 0.0])
    with simulator(tmp_path, fast_settings(start)) as sim:
        assert run_command(sensor(trajectory, tmp_path)) == 1
    err = capsys.readouterr().err
    assert "not at the trajectory's first pose" in err
    assert "A2 trajectory -90.0000 deg, actual -89.0000 deg, difference +1.0000 deg" in err
    assert "A5 trajectory 90.0000 deg, actual 89.5000 deg, difference -0.5000 deg" in err
    assert "A1 " not in err and "Traceback" not in err
    answers = sim.record.answers
    assert len(answers) == 1 and answers[0].stop and answers[0].correction_deg == [0.0] * 6
    assert np.allclose(sim.record.final_pose_deg, start)


def test_a_robot_that_stops_following_aborts_holding_the_pose(trajectory, samples, tmp_path, capsys):
    poses, _ = samples
    start = tuple(np.round(poses[0], DECIMALS))
    frozen_at = 400  # cycles: the robot is moving by then
    with simulator(tmp_path, fast_settings(start, faults=Faults(freeze_after=frozen_at))) as sim:
        assert run_command(sensor(trajectory, tmp_path, "--tolerance-deg", "0.5")) == 1
    err = capsys.readouterr().err
    assert "the robot is not where it was commanded" in err and "(tolerance 0.5 deg)" in err
    figures = re.findall(r"(A\d) commanded (-?[\d.]+) deg, actual (-?[\d.]+) deg, difference ([+-][\d.]+) deg", err)
    assert figures and all(abs(float(d)) > 0.5 for *_, d in figures)
    answers = sim.record.answers
    moving = [a for a in answers if not a.stop]
    assert assert_consecutive(moving, poses, start) == len(moving) > frozen_at
    assert answers[-1].stop and answers[-1].correction_deg == moving[-1].correction_deg


def test_a_controller_that_falls_silent_times_out(trajectory, samples, tmp_path, capsys):
    """The simulator run as `python -m palplan.controller.rsi_simulator`, falling silent after 150 cycles."""
    poses, _ = samples
    ready, record_file = tmp_path / "ready", tmp_path / "record.json"
    finished: list[subprocess.CompletedProcess] = []

    def controller() -> None:
        while not (ready.exists() and ready.read_text().strip()):
            time.sleep(0.01)
        finished.append(subprocess.run(
            [PYTHON, "-m", "palplan.controller.rsi_simulator", "--connect", ready.read_text().strip(),
             "--start-deg", ",".join(f"{value:.4f}" for value in poses[0]), "--cycle-s", str(FAST_CYCLE_S),
             "--answer-timeout-s", str(ANSWER_WAIT_S), "--stop-after", "150", "--record", str(record_file)],
            cwd=ROOT, capture_output=True, text=True, timeout=JOIN_S))

    thread = threading.Thread(target=controller, daemon=True)
    thread.start()
    assert run_command(sensor(trajectory, tmp_path, "--timeout-s", "0.3")) == 1
    thread.join(JOIN_S)
    err = capsys.readouterr().err
    assert re.search(r"error: the controller at 127\.0\.0\.1:\d+ sent nothing for 0\.3 s \(at sample 150 of", err)
    done = finished[0]
    assert done.returncode == 0 and "stopped sending after 150 cycles" in done.stdout, done.stderr
    record = json.loads(record_file.read_text())
    assert len(record["answers"]) == 150 and all(answer["on_time"] for answer in record["answers"])


def test_a_port_in_use_or_an_address_not_here_is_refused(trajectory, tmp_path, capsys):
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as taken:
        taken.bind(("127.0.0.1", 0))
        port = taken.getsockname()[1]
        assert run_command(["rsi", trajectory, "--listen", f"127.0.0.1:{port}"]) == 2
    err = capsys.readouterr().err.strip()
    assert err == f"palplan rsi: error: cannot listen on 127.0.0.1:{port}: Address already in use"
    assert run_command(["rsi", trajectory, "--listen", "192.0.2.1:0"]) == 2  # TEST-NET: no interface has it
    err = capsys.readouterr().err.strip()
    assert err.startswith("palplan rsi: error: cannot listen on 192.0.2.1:0: ") and "\n" not in err


def test_malformed_datagrams_are_counted_and_answered_with_a_hold(trajectory, samples, tmp_path, capsys):
    """The test plays the controller by hand: a good datagram, a broken one with an IPOC (held), one
    that is not XML at all (not answered), a good one (the next sample), then silence."""
    poses, _ = samples
    start = np.round(poses[0], DECIMALS)
    answers: list = []
    tags = [tag for tag, _, _ in SenLayout().receive_tags()]

    def controller() -> None:
        ready = tmp_path / "ready"
        while not (ready.exists() and ready.read_text().strip()):
            time.sleep(0.01)
        host, port = ready.read_text().strip().rsplit(":", 1)
        axes = " ".join(f'A{i + 1}="{v:.4f}"' for i, v in enumerate(start))
        good = '<Rob TYPE="KUKA"><AIPos {a}/><ASPos {a}/><Delay D="0"/><IPOC>{ipoc}</IPOC></Rob>'
        datagrams = [good.format(a=axes, ipoc=100), '<Rob TYPE="KUKA"><AIPos A1="x"/><IPOC>104</IPOC></Rob>',
                     "\xff not xml", '<!DOCTYPE x><Rob><IPOC>108</IPOC></Rob>', good.format(a=axes, ipoc=112)]
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
            for datagram in datagrams:
                sock.settimeout(NO_ANSWER_S if datagram.startswith("\xff") else ANSWER_WAIT_S)
                sock.sendto(datagram.encode("latin-1"), (host, int(port)))
                try:
                    answers.append(read_sen(sock.recv(4096), tags))
                except TimeoutError:
                    answers.append(None)

    thread = threading.Thread(target=controller, daemon=True)
    thread.start()
    assert run_command(sensor(trajectory, tmp_path, "--timeout-s", "0.5")) == 1
    thread.join(JOIN_S)
    out = capsys.readouterr().out
    assert "malformed          3" in out
    assert [a.ipoc if a else None for a in answers] == [100, 104, None, 108, 112]
    first, held, _, held_again, second = answers
    assert held.values == first.values == held_again.values  # the hold: the sample last sent
    corrections = [float(second.values[f"AK.A{i}"]) for i in range(1, 7)]
    assert np.allclose(start + corrections, poses[2], atol=ROUNDING_DEG)  # then the next sample: 2


def test_ctrl_c_holds_the_pose_and_exits_130(trajectory, samples, tmp_path):
    """`python -m palplan.controller.rsi` interrupted mid-stream: it holds the pose last commanded, asks
    the controller to stop, and exits 130 without a traceback."""
    poses, _ = samples
    start = tuple(np.round(poses[0], DECIMALS))
    command = [PYTHON, "-m", "palplan.controller.rsi", *[str(a) for a in sensor(trajectory, tmp_path)[1:]]]
    with simulator(tmp_path, fast_settings(start, cycle_s=0.002)) as sim:
        process = subprocess.Popen(command, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        deadline = time.monotonic() + READY_WAIT_S * 2
        while (sim.simulator is None or len(sim.record.answers) < 300) and time.monotonic() < deadline:
            time.sleep(0.01)
        process.send_signal(signal.SIGINT)
        out, err = process.communicate(timeout=JOIN_S)
    assert process.returncode == 130, err
    assert "Traceback" not in err and re.search(r"interrupted at sample \d+ of \d+: held there", err)
    answers = sim.record.answers
    stops = [i for i, a in enumerate(answers) if a.stop]
    assert stops and sim.record.ending.startswith("the sensor asked to stop"), (sim.record.ending, len(answers), err)
    assert answers[stops[0]].correction_deg == answers[stops[0] - 1].correction_deg
    assert assert_consecutive(answers[:stops[0]], poses, start) == stops[0]
    assert "ended              interrupted" in out


def test_rsi_config_writes_the_controller_files(trajectory, samples, robot, tmp_path, capsys):
    poses, _ = samples
    out = tmp_path / "controller"
    assert run_command(["rsi-config", trajectory, "--out", out, "--listen", "10.0.0.7:59152", "--name", "stack6",
                        "--sen-type", "PalPlan", "--vacuum-tag", "Gripper", "--vacuum-output", "17",
                        "--margin-deg", "3"]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["stack6.rsix", "stack6.src", "stack6_ethernet.xml"]
    printed = capsys.readouterr().out
    assert r"C:\KRC\ROBOTER\Config\User\Common\SensorInterface" in printed and r"KRC:\R1\Program" in printed
    # the Ethernet configuration: where, and the RECEIVE entries the answer fills
    ethernet = ET.parse(out / "stack6_ethernet.xml").getroot()
    assert ethernet.findtext("CONFIG/IP_NUMBER") == "10.0.0.7" and ethernet.findtext("CONFIG/PORT") == "59152"
    assert ethernet.findtext("CONFIG/SENTYPE") == "PalPlan"
    receive = [(e.get("TAG"), e.get("INDX"), e.get("HOLDON")) for e in ethernet.iterfind("RECEIVE/ELEMENTS/ELEMENT")]
    assert receive == [("Stop", "1", "0"), *[(f"AK.A{i}", str(i + 1), "1") for i in range(1, 7)],
                       ("Gripper", "8", "1")]
    assert "DEF_AIPos" in {e.get("TAG") for e in ethernet.iterfind("SEND/ELEMENTS/ELEMENT")}
    # an answer in this layout fills exactly those tags
    layout = SenLayout("PalPlan", parse_tag("Gripper"), DECIMALS)
    answer = read_sen(layout.answer(8, [1.0] * 6, True, False), [parse_tag(t) for t, _, _ in receive])
    assert answer.sen_type == "PalPlan" and answer.values["Gripper"] == "1" and answer.values["Stop"] == "0"
    # the context: the limits around the trajectory's range, within the joints', the objects wired
    context = ET.fromstring((out / "stack6.rsix").read_text(encoding="utf-8-sig"))
    objects = {o.get("ObjId"): o for o in context.iter("RsiObject")}
    assert set(objects) == {"Ethernet_1", "AxisCorr_1", "AxisCorrMon_1", "Stop_1", "Map2DigOut_1"}

    def parameters(name):
        return {p.get("Name"): p.get("ParamValue") for p in objects[name].iter("Parameter")}

    assert parameters("Ethernet_1")["ConfigFile"] == "stack6_ethernet.xml"
    assert parameters("Map2DigOut_1")["Index"] == "17" and parameters("Stop_1")["Mode"] == "4"
    axis_corr = parameters("AxisCorr_1")
    lower = np.array([float(axis_corr[f"LowerLimA{i}"]) for i in range(1, 7)])
    upper = np.array([float(axis_corr[f"UpperLimA{i}"]) for i in range(1, 7)])
    offsets = poses - poses[0]
    assert (lower <= offsets.min(axis=0)).all() and (upper >= offsets.max(axis=0)).all()
    assert (lower >= np.degrees(robot.lower) - poses[0] - 1e-9).all()
    assert (upper <= np.degrees(robot.upper) - poses[0] + 1e-9).all()
    wired = sorted(int(i.get("OutIdx")) for i in context.iter("Input") if i.get("OutObjId") == "Ethernet_1")
    assert wired == list(range(8))  # each RECEIVE entry to its object: the stop, six corrections, the vacuum
    # the program: PTP to the first pose, RSI on at 4 ms, the corrections, RSI off
    raw = (out / "stack6.src").read_bytes()
    assert raw.count(b"\r\n") == raw.count(b"\n")  # the controller's (Windows) line ends
    program = raw.decode("ascii")
    assert "DEF stack6( )" in program
    assert np.allclose(program_start(program), poses[0], atol=ROUNDING_DEG)
    steps = ['RSI_CREATE("stack6",CONTID,TRUE)', "RSI_ON(#ABSOLUTE, #IPO_FAST)", "RSI_MOVECORR()", "RSI_OFF()"]
    positions = [program.index(step) for step in steps]
    assert positions == sorted(positions) and program.index("PTP {AXIS:") < positions[0]


def test_rsi_config_writes_nothing_when_a_file_cannot_be(trajectory, tmp_path, capsys):
    out = tmp_path / "controller"
    (out / "palplan_rsi.src").mkdir(parents=True)  # a folder where the program goes
    assert run_command(["rsi-config", trajectory, "--out", out, "--listen", "10.0.0.7:49152",
                        "--vacuum-output", "1"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("palplan rsi-config: error: ") and "palplan_rsi.src" in err and "\n" not in err
    assert sorted(p.name for p in out.iterdir()) == ["palplan_rsi.src"]  # nothing else, nothing staged
    blocker = tmp_path / "a-file"
    blocker.write_text("x")
    assert run_command(["rsi-config", trajectory, "--out", blocker / "sub", "--listen", "10.0.0.7:49152",
                        "--vacuum-output", "1"]) == 2
    assert "cannot make this folder" in capsys.readouterr().err


def test_bad_input_is_one_line_and_exit_2(tmp_path, capsys):
    missing = tmp_path / "missing.csv"
    assert run_command(["rsi", missing, "--listen", "127.0.0.1:0"]) == 2
    assert run_command(["rsi-config", missing, "--out", tmp_path / "out", "--listen", "10.0.0.7:49152",
                        "--vacuum-output", "1"]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 2 and all(str(missing) in line for line in lines)
    assert not (tmp_path / "out").exists()
    for bad in (["rsi", missing, "--listen", "nowhere"], ["rsi-config", missing, "--out", tmp_path,
                                                         "--listen", "0.0.0.0:49152", "--vacuum-output", "1"],
                ["rsi-config", missing, "--out", tmp_path, "--listen", "10.0.0.7:49152"],  # no vacuum output
                ["rsi-config", missing, "--out", tmp_path, "--listen", "10.0.0.7:49152", "--vacuum-output", "4097"],
                ["rsi", missing, "--listen", "127.0.0.1:0", "--vacuum-tag", "AK.Vacuum"],
                ["rsi", missing, "--listen", "127.0.0.1:0", "--vacuum-tag", "DO.1"]):
        with pytest.raises(SystemExit) as exited:
            run_command(bad)
        assert exited.value.code == 2


def test_correction_limits_stop_at_the_joints_limits():
    poses = np.array([[0.0, -90.0, 90.0, 0.0, 90.0, 0.0], [10.0, -88.0, 100.0, 0.0, 118.0, -1.0]])
    lower_joint = np.array([-170.0, -190.0, -119.0, -190.0, -120.0, -358.0])
    upper_joint = np.array([170.0, 45.0, 165.0, 190.0, 120.0, 358.0])
    limits = correction_limits(poses, lower_joint, upper_joint, margin_deg=5.0, decimals=DECIMALS)
    assert limits.lower_deg.tolist() == [-5.0, -5.0, -5.0, -5.0, -5.0, -6.0]
    assert limits.upper_deg.tolist() == [15.0, 7.0, 15.0, 5.0, 30.0, 5.0]  # A5 stops at its joint's 120 deg
    assert limits.at_joint_limit == ("A5",)


def test_after_a_stall_only_the_newest_datagram_moves_the_trajectory_on():
    """Datagrams read together after a stall: the newest is answered with the next sample, the older
    ones (the controller has dropped their answers) are counted and not answered, so the robot is
    never sent several samples at once; an abort then holds at the controller's setpoint."""
    from palplan.controller.rsi import _newest_first
    from palplan.controller.rsi_stream import Stream, StreamSettings
    from palplan.controller.rsi_xml import RobDatagram, read_rob, rob_datagram

    poses = np.cumsum(np.full((10, 6), 0.5), axis=0)  # deg: every axis 0.5 deg a sample
    stream = Stream(poses, np.zeros(10, dtype=bool), StreamSettings(0.05, 2.0, 3))
    at = lambda k, ipoc: RobDatagram(ipoc, tuple(poses[k]), tuple(poses[k]), None)  # noqa: E731
    assert stream.on_datagram(at(0, 100), 0.0) is not None  # sample 1
    # 104, 108 and 112 read together, in that order: 112 first
    waiting = [(rob_datagram(ipoc, list(poses[1]), list(poses[1]), 0, DECIMALS), None, 0.1) for ipoc in (104, 108, 112)]
    assert [read_rob(data).ipoc for data, _, _ in _newest_first(waiting)] == [112, 104, 108]
    answer = stream.on_datagram(at(1, 112), 0.1)
    assert np.allclose(answer.correction_deg, poses[2] - poses[0])  # the next sample, not the fourth
    assert stream.on_datagram(at(1, 104), 0.1) is None and stream.on_datagram(at(1, 108), 0.1) is None
    assert stream.counts.superseded == 2 and stream.counts.samples == 2
    # the robot far from where it was sent: held where the controller's setpoint is, not further on
    stuck = RobDatagram(116, tuple(poses[0] - 5.0), tuple(poses[1]), None)
    held = stream.on_datagram(stuck, 0.2)
    assert held.stop and np.allclose(held.correction_deg, poses[1] - poses[0])
