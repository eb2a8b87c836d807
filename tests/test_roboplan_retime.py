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


def paths_from_plan(plan: dict) -> dict:
    """The plan's 13 motions as two straight segments each (through the rest poses' midpoint)."""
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
    return {"sample_period_s": period, "dwell_s": 0.2, "motions": motions}


def test_retimed_paths_keep_every_joint_and_box_limit(retime, plan_json, robot, cell, tmp_path):
    paths = paths_from_plan(plan_json)
    (tmp_path / "paths.json").write_text(json.dumps(paths))
    assert retime.main([str(tmp_path / "paths.json"), str(DEFAULT_CELL), "--out", str(tmp_path / "out")]) == 0
    figures = json.loads((tmp_path / "out" / "figures.json").read_text())
    checks = {c["name"]: c for c in figures["checks"]}
    assert LIMIT_CHECKS <= checks.keys()
    assert all(checks[name]["ok"] for name in LIMIT_CHECKS), [checks[n] for n in LIMIT_CHECKS if not checks[n]["ok"]]
    # every motion on the sample grid, end to end with a dwell at each of the 12 events
    period = paths["sample_period_s"]
    steps = [d / period for d in figures["motions_s"]]
    assert np.allclose(steps, np.round(steps), atol=1e-6)
    assert figures["trajectory_s"] == pytest.approx(sum(figures["motions_s"]) + 12 * 0.2, abs=1e-9)
    # a held motion is slowed for the box (no quicker than without its limits, each segment's
    # rest-to-rest law the quickest)
    factors = []
    for motion in paths["motions"]:
        if not motion["held"]:
            continue
        waypoints = np.asarray(motion["waypoints"])
        free = retime.timed_motion(robot, waypoints, False, np.inf, np.inf, period)
        bounded = retime.timed_motion(robot, waypoints, True, cell.motion.box_acceleration_max,
                                      cell.motion.box_jerk_max, period)
        assert bounded.duration >= free.duration >= sum(s.duration for s in free.segments) - 1e-12
        factors.append(bounded.factor)
    assert max(factors) > 1.01

def test_a_segment_stays_on_its_straight_line(retime, robot):
    start = np.array([0.0, -1.5, 1.5, 0.0, 1.5, 0.0])
    goal = start + np.array([1.2, 0.3, -0.4, 0.8, -0.2, 1.6])
    law = retime.TimedPath([retime.rest_to_rest(robot, start, goal)], 1.0)
    for t in np.linspace(0.0, law.duration, 50):
        q, qd, _ = law.state(t)
        s = (q - start) / (goal - start)
        assert np.allclose(s, s[0], atol=1e-6)
        assert np.all(np.abs(qd) <= robot.velocity_limit + 1e-9)
