"""Retime roboplan's paths under palplan's limits, jerk included, and check the result with palplan.

compare.py writes roboplan's paths (its waypoints after shortcutting) as paths.json. This script,
run with palplan's Python, gives each path the time law roboplan's own TOPP-RA gives it in its
default mode (at rest at every waypoint, along the straight line between two), but jerk-limited:
Ruckig from rest to rest on each segment, the joints synchronised in phase so the segment stays the
straight line roboplan checked. The joint limits are the URDF's speeds and the cell's accelerations
and jerks. A motion holding a box, or ending at a grasp, is then slowed as a whole (the same path,
every instant later by one factor) until the tool point's acceleration and jerk, sampled finely,
are within the box's limits; each motion is stretched to a whole number of sample periods. The
dwells and the box column are compare.py's. The tilt, the vertical lines and the clearance are not
changed: those are in roboplan's paths. The result is written as a palplan trajectory CSV and
checked by `palplan validate`.

    PYTHONPATH=. .venv/bin/python tools/roboplan/retime.py out/roboplan/clutter_fence/paths.json \\
        cell/clutter_fence.toml --out out/roboplan/clutter_fence/retimed
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import ruckig
from ruckig import InputParameter, Result, Ruckig, Synchronization

from palplan.cellfile.load import load_cell
from palplan.export.csv_file import csv_bytes
from palplan.robot.kinematics import tool_positions
from palplan.robot.model import RobotModel, load_robot
from palplan.types import Trajectory
from palplan.validate.run import validate_file

FINE_STEP_S = 0.0005  # the tool point sampled this often for its acceleration and jerk
SLOWING_MARGIN = 1e-3  # a motion slowed by this much more than its sampled excess


@dataclass(frozen=True)
class TimedPath:
    """One motion's segments, each a Ruckig trajectory from rest to rest, and its time factor."""

    segments: list[ruckig.Trajectory]
    factor: float  # every instant of the segments' laws later by this factor

    @property
    def duration(self) -> float:
        return self.factor * sum(s.duration for s in self.segments)

    def state(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Position, velocity and acceleration at time t of the slowed law."""
        local = t / self.factor
        for segment in self.segments:
            if local <= segment.duration or segment is self.segments[-1]:
                q, qd, qdd = segment.at_time(min(local, segment.duration))
                return (np.asarray(q), np.asarray(qd) / self.factor, np.asarray(qdd) / self.factor ** 2)
            local -= segment.duration
        raise AssertionError("unreachable")


def rest_to_rest(robot: RobotModel, start: np.ndarray, goal: np.ndarray) -> ruckig.Trajectory:
    """The quickest jerk-limited law from rest at start to rest at goal along the straight line."""
    dof = robot.dof
    inp = InputParameter(dof)
    inp.current_position, inp.target_position = start.tolist(), goal.tolist()
    inp.current_velocity = inp.current_acceleration = [0.0] * dof
    inp.target_velocity = inp.target_acceleration = [0.0] * dof
    inp.max_velocity = robot.velocity_limit.tolist()
    inp.max_acceleration = robot.acceleration_limit.tolist()
    inp.max_jerk = robot.jerk_limit.tolist()
    inp.synchronization = Synchronization.Phase
    trajectory = ruckig.Trajectory(dof)
    result = Ruckig(dof).calculate(inp, trajectory)
    if result != Result.Working and result != Result.Finished:
        raise SystemExit(f"Ruckig failed between {start} and {goal}: {result}")
    return trajectory


def box_factor(robot: RobotModel, law: TimedPath, acceleration_max: float, jerk_max: float) -> float:
    """The least factor that brings the tool point's acceleration and jerk (finite differences of
    positions sampled every FINE_STEP_S) within the box's limits: they scale as its -2nd and -3rd
    power."""
    times = np.arange(0.0, law.duration + FINE_STEP_S / 2, FINE_STEP_S)
    p = tool_positions(robot, np.array([law.state(t)[0] for t in times]))
    acceleration = np.linalg.norm(np.diff(p, 2, axis=0), axis=1).max() / FINE_STEP_S ** 2
    jerk = np.linalg.norm(np.diff(p, 3, axis=0), axis=1).max() / FINE_STEP_S ** 3
    return max(1.0, math.sqrt(acceleration / acceleration_max), (jerk / jerk_max) ** (1.0 / 3.0))


def timed_motion(robot: RobotModel, waypoints: np.ndarray, bounded: bool, acceleration_max: float,
                 jerk_max: float, period: float) -> TimedPath:
    segments = [rest_to_rest(robot, a, b) for a, b in zip(waypoints[:-1], waypoints[1:])
                if np.abs(b - a).max() > 0.0]
    if not segments:
        raise SystemExit("a path whose waypoints are all the same configuration: nothing to time")
    law = TimedPath(segments, 1.0)
    if bounded:
        factor = box_factor(robot, law, acceleration_max, jerk_max)
        if factor > 1.0:
            law = TimedPath(segments, factor * (1.0 + SLOWING_MARGIN))
    steps = math.ceil(law.duration / period - 1e-9)
    return TimedPath(segments, law.factor * steps * period / law.duration)


def assemble(laws: list[TimedPath], motions: list[dict], period: float, dwell: float
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The motions end to end on the sample grid, a dwell at each event; the box column as
    compare.py's (held from the grasp's sample, no longer at the release's)."""
    rest_steps = round(dwell / period)
    qs, qds, qdds, boxes = [], [], [], []
    held = -1
    for k, (law, motion) in enumerate(zip(laws, motions)):
        steps = round(law.duration / period)
        first = 0 if k == 0 else 1
        states = [law.state(i * period) for i in range(first, steps + 1)]
        q = np.array([s[0] for s in states])
        qd = np.array([s[1] for s in states])
        qdd = np.array([s[2] for s in states])
        qd[-1] = qdd[-1] = 0.0
        box = np.full(len(q), held)
        if motion["event"] is not None:
            kind, index = motion["event"]
            held = int(index) if kind == "grasp" else -1
            box[-1] = held
            rest = np.repeat(q[-1:], rest_steps, axis=0)
            q, qd, qdd = np.vstack([q, rest]), np.vstack([qd, 0 * rest]), np.vstack([qdd, 0 * rest])
            box = np.concatenate([box, np.full(rest_steps, held)])
        qs.append(q)
        qds.append(qd)
        qdds.append(qdd)
        boxes.append(box)
    return np.vstack(qs), np.vstack(qds), np.vstack(qdds), np.concatenate(boxes)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("paths", type=Path, help="compare.py's paths.json")
    parser.add_argument("cell", type=Path, help="the palplan cell file")
    parser.add_argument("--out", type=Path, required=True, help="folder for trajectory.csv and figures.json")
    args = parser.parse_args(argv)
    data = json.loads(args.paths.read_text())
    cell = load_cell(str(args.cell))
    robot = load_robot(cell)
    period, dwell = float(data["sample_period_s"]), float(data["dwell_s"])
    laws = []
    for motion in data["motions"]:
        bounded = bool(motion["held"]) or (motion["event"] is not None and motion["event"][0] == "grasp")
        laws.append(timed_motion(robot, np.asarray(motion["waypoints"], dtype=float), bounded,
                                 cell.motion.box_acceleration_max, cell.motion.box_jerk_max, period))
    q, qd, qdd, box = assemble(laws, data["motions"], period, dwell)
    args.out.mkdir(parents=True, exist_ok=True)
    csv_path = args.out / "trajectory.csv"
    csv_path.write_bytes(csv_bytes(Trajectory(np.arange(len(q)) * period, q, qd, qdd, box, (), ())))
    duration = (len(q) - 1) * period
    print(f"roboplan's paths retimed (Ruckig, at rest at each waypoint) on {cell.name}: {duration:.3f} s, "
          f"{sum(len(m['waypoints']) - 2 for m in data['motions'])} inner waypoints in {len(laws)} motions")
    print("  motions: " + ", ".join(f"{law.duration:.3f}" for law in laws) + " s")
    report = validate_file(str(csv_path), str(args.cell))
    print(f"  palplan validate: {'PASS' if all(c.ok for c in report.checks) else 'FAIL'}")
    for check in report.checks:
        if not check.ok:
            print("    " + check.line())
    figures = {"cell": cell.name, "trajectory_s": duration, "motions_s": [law.duration for law in laws],
               "checks": [asdict(c) for c in report.checks]}
    (args.out / "figures.json").write_text(json.dumps(figures, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
