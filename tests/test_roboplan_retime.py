"""tools/roboplan/retime.py: other planners' paths timed under palplan's limits, checked by palplan's
validator (a second implementation of every limit, from the written CSV)."""

from __future__ import annotations

import importlib.util
import json
import sys

import numpy as np
import pytest

from tests.conftest import DEFAULT_CELL, ROOT

LIMIT_CHECKS = {"joint velocity", "joint acceleration", "joint jerk", "stored velocities", "stored accelerations",
                "box acceleration", "box jerk", "task: at rest for the dwell", "task: sequence",
                "task: box poses"}


@pytest.fixture(scope="module")
def retime():
    spec = importlib.util.spec_from_file_location("retime", ROOT / "tools" / "roboplan" / "retime.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # its dataclasses look their module up
    spec.loader.exec_module(module)
    return module


def paths_from_plan(plan: dict, dwell: float) -> dict:
    """The plan's motions as two straight segments each (through the rest poses' midpoint)."""
    period = plan["sample_period_s"]
    q = np.asarray(plan["samples"]["q"])
    events = plan["events"]
    rests = [q[0], *(q[round(e["time_s"] / period)] for e in events), q[-1]]
    motions = []
    held = False
    for k in range(len(rests) - 1):
        event = events[k] if k < len(events) else None
        a, b = rests[k], rests[k + 1]
        motions.append({"waypoints": [a.tolist(), ((a + b) / 2).tolist(), b.tolist()], "held": held,
                        "event": None if event is None else [event["kind"], event["box"]]})
        held = event is not None and event["kind"] == "grasp"
    return {"sample_period_s": period, "dwell_s": dwell, "motions": motions}


def single_joint_time(retime, robot, joint: int, travel: float) -> float:
    """Ruckig's quickest rest-to-rest time for one joint alone: no straight piece can be quicker."""
    inp = retime.InputParameter(1)
    inp.current_position, inp.target_position = [0.0], [travel]
    inp.max_velocity = [float(robot.velocity_limit[joint])]
    inp.max_acceleration = [float(robot.acceleration_limit[joint])]
    inp.max_jerk = [float(robot.jerk_limit[joint])]
    law = retime.ruckig.Trajectory(1)
    retime.Ruckig(1).calculate(inp, law)
    return law.duration


def test_retimed_paths_keep_every_joint_and_box_limit(retime, plan_json, robot, cell, tmp_path):
    dwell = cell.motion.dwell
    paths = paths_from_plan(plan_json, dwell)
    (tmp_path / "paths.json").write_text(json.dumps(paths))
    assert retime.main([str(tmp_path / "paths.json"), str(DEFAULT_CELL), "--out", str(tmp_path / "out")]) == 0
    figures = json.loads((tmp_path / "out" / "figures.json").read_text())
    checks = {c["name"]: c for c in figures["checks"]}
    assert LIMIT_CHECKS <= checks.keys()
    assert all(checks[name]["ok"] for name in LIMIT_CHECKS), [checks[n] for n in LIMIT_CHECKS if not checks[n]["ok"]]
    # every motion on the sample grid, end to end with a dwell at each event
    period = paths["sample_period_s"]
    steps = [d / period for d in figures["motions_s"]]
    assert np.allclose(steps, np.round(steps), atol=1e-6)
    events = len(plan_json["events"])
    assert figures["trajectory_s"] == pytest.approx(sum(figures["motions_s"]) + events * dwell, abs=1e-9)
    # a held motion is slowed for the box; no straight piece is quicker than its slowest joint alone
    factors = []
    for motion in paths["motions"]:
        waypoints = np.asarray(motion["waypoints"])
        law = retime.timed_motion(robot, waypoints, "held" if motion["held"] else None,
                                  cell.motion.box_acceleration_max, cell.motion.box_jerk_max, period)
        for segment in law.segments:
            alone = max(single_joint_time(retime, robot, j, abs(d)) for j, d in enumerate(segment.delta))
            assert segment.duration >= alone - 1e-9
        factors.append(law.factor)
    held = [f for f, m in zip(factors, paths["motions"]) if m["held"]]
    assert max(held) > 1.01


@pytest.mark.parametrize("delta", [[1.2, 0.3, -0.4, 0.8, -0.2, 1.6], [2.0, 0.1, 0.1, 3.6, 0.1, 0.1]])
def test_a_segment_stays_on_its_straight_line_within_every_joint_limit(retime, robot, delta):
    start = np.array([0.0, -1.5, 1.5, 0.0, 1.5, 0.0])
    goal = start + np.array(delta)
    law = retime.TimedPath([retime.rest_to_rest(robot, start, goal)], 1.0)
    times = np.linspace(0.0, law.duration, 400)
    states = [law.state(t) for t in times]
    for q, qd, qdd in states:
        share = (q - start) / (goal - start)
        assert np.allclose(share, share[0], atol=1e-9)
        assert np.all(np.abs(qd) <= robot.velocity_limit * (1 + 1e-9))
        assert np.all(np.abs(qdd) <= robot.acceleration_limit * (1 + 1e-9))
    jerk = np.diff([qdd for _, _, qdd in states], axis=0) / np.diff(times)[:, None]
    assert np.all(np.abs(jerk) <= robot.jerk_limit * (1 + 1e-6))
    assert np.allclose(states[-1][0], goal) and np.allclose(states[0][1], 0.0) and np.allclose(states[-1][1], 0.0)
