"""Retime roboplan's paths under palplan's limits, jerk included, and check the result with palplan.

compare.py writes roboplan's paths (its waypoints after shortcutting) as paths.json. This script,
run with palplan's Python, gives each path the time law roboplan's own TOPP-RA gives it in its
default mode (at rest at every waypoint, along the straight line between two), but jerk-limited:
on each segment the path parameter is timed by Ruckig from rest to rest, its bounds those of the
joint whose limit over its travel is the least, so the segment stays the straight line roboplan
checked. The joint limits are the URDF's speeds and the cell's accelerations and jerks. A motion
holding a box is then slowed as a whole (the same path, every instant later by one factor) until
the tool point's acceleration and jerk, sampled finely, are within the box's limits; a motion
ending at a grasp, until they are over its last few sample periods (the box is held from the
grasp's sample on). Each motion is stretched to a whole number of sample periods. The dwells and
the box column are compare.py's. The tilt, the vertical lines and the clearance are not changed:
those are in roboplan's paths. The result is written as a palplan trajectory CSV and checked by
`palplan validate`; exit 0 when it ran, whatever the validator says.

    PYTHONPATH=. .venv/bin/python tools/roboplan/retime.py out/roboplan/clutter_fence/paths.json \\
        cell/clutter_fence.toml --out out/roboplan/clutter_fence/retimed
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from dataclasses import asdict, dataclass
from functools import cached_property
from pathlib import Path

import numpy as np
import ruckig
from ruckig import InputParameter, Result, Ruckig

from palplan.cellfile.load import load_cell
from palplan.export.csv_file import csv_bytes
from palplan.robot.kinematics import tool_positions
from palplan.robot.model import RobotModel, load_robot
from palplan.types import Trajectory
from palplan.validate.run import validate_file

FINE_STEP_S = 0.0005  # the tool point sampled this often for its acceleration and jerk
SLOWING_MARGIN = 1e-3  # a motion slowed by this much more than its sampled excess
GRASP_TAIL_SAMPLES = 4  # a motion ending at a grasp: the box's limits over its last this many sample periods
GRID_SLACK = 1e-9  # a duration within this many periods of the grid is on it
JOINT_GAP_RAD = 1e-9  # waypoints this near are the same configuration
DIFFERENCE_REACH = 3  # the jerk's third differences reach this many fine steps back


@dataclass(frozen=True)
class Segment:
    """A straight piece from `start` by `delta`, its path parameter s (0 to 1) timed by Ruckig."""

    start: np.ndarray
    delta: np.ndarray
    law: ruckig.Trajectory  # one degree of freedom: s

    @property
    def duration(self) -> float:
        return self.law.duration

    def state(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        s, sd, sdd = (x[0] for x in self.law.at_time(min(max(t, 0.0), self.law.duration)))
        return self.start + s * self.delta, sd * self.delta, sdd * self.delta


@dataclass(frozen=True)
class TimedPath:
    """One motion's segments end to end, and its time factor."""

    segments: list[Segment]
    factor: float  # every instant of the segments' laws later by this factor

    @cached_property
    def ends(self) -> np.ndarray:
        """When each segment ends, before the factor."""
        return np.cumsum([s.duration for s in self.segments])

    @property
    def duration(self) -> float:
        return self.factor * float(self.ends[-1])

    def state(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Position, velocity and acceleration at time t of the slowed law."""
        ends = self.ends
        local = t / self.factor
        k = min(int(np.searchsorted(ends, local)), len(self.segments) - 1)
        q, qd, qdd = self.segments[k].state(local - (ends[k - 1] if k > 0 else 0.0))
        return q, qd / self.factor, qdd / self.factor ** 2


def rest_to_rest(robot: RobotModel, start: np.ndarray, goal: np.ndarray) -> Segment:
    """The quickest jerk-limited law from rest at start to rest at goal along the straight line:
    the path parameter's speed, acceleration and jerk bounded by the joint whose limit over its
    travel is the least, so every joint keeps its limits and the piece stays straight."""
    delta = goal - start
    travel = np.abs(delta)
    moving = travel > 0.0
    inp = InputParameter(1)
    inp.current_position, inp.target_position = [0.0], [1.0]
    inp.current_velocity = inp.current_acceleration = [0.0]
    inp.target_velocity = inp.target_acceleration = [0.0]
    inp.max_velocity = [float(np.min(robot.velocity_limit[moving] / travel[moving]))]
    inp.max_acceleration = [float(np.min(robot.acceleration_limit[moving] / travel[moving]))]
    inp.max_jerk = [float(np.min(robot.jerk_limit[moving] / travel[moving]))]
    law = ruckig.Trajectory(1)
    result = Ruckig(1).calculate(inp, law)
    if result != Result.Working and result != Result.Finished:
        raise SystemExit(f"Ruckig failed between {start} and {goal}: {result}")
    return Segment(start, delta, law)


def box_factor(robot: RobotModel, law: TimedPath, acceleration_max: float, jerk_max: float,
               tail_s: float | None) -> float:
    """The least factor that brings the tool point's acceleration and jerk (finite differences of
    positions sampled every FINE_STEP_S) within the box's limits: they scale as its -2nd and -3rd
    power. tail_s: over the law's last tail_s only (a box is held from the grasp's sample on, and
    slowing shrinks what the tail holds), else over the whole law."""
    first = 0.0 if tail_s is None else max(0.0, law.duration - tail_s - DIFFERENCE_REACH * FINE_STEP_S)
    times = np.arange(first, law.duration + FINE_STEP_S / 2, FINE_STEP_S)
    p = tool_positions(robot, np.array([law.state(t)[0] for t in times]))
    acceleration = np.linalg.norm(np.diff(p, 2, axis=0), axis=1).max() / FINE_STEP_S ** 2
    jerk = np.linalg.norm(np.diff(p, 3, axis=0), axis=1).max() / FINE_STEP_S ** 3
    return max(1.0, math.sqrt(acceleration / acceleration_max), (jerk / jerk_max) ** (1.0 / 3.0))


def timed_motion(robot: RobotModel, waypoints: np.ndarray, bound: str | None, acceleration_max: float,
                 jerk_max: float, period: float) -> TimedPath:
    """The motion through its waypoints, at rest at each, slowed for the box where `bound` says
    ("held": over the whole motion, "grasp": over its last GRASP_TAIL_SAMPLES periods, None: not),
    and stretched to a whole number of sample periods."""
    segments = [rest_to_rest(robot, a, b) for a, b in zip(waypoints[:-1], waypoints[1:])
                if np.abs(b - a).max() > JOINT_GAP_RAD]  # a piece shorter than that: none to time
    if not segments:
        raise SystemExit("a path whose waypoints are all the same configuration: nothing to time")
    law = TimedPath(segments, 1.0)
    if bound is not None:
        tail = GRASP_TAIL_SAMPLES * period if bound == "grasp" else None
        factor = box_factor(robot, law, acceleration_max, jerk_max, tail)
        if factor > 1.0:
            law = TimedPath(segments, factor * (1.0 + SLOWING_MARGIN))
    steps = math.ceil(law.duration / period - GRID_SLACK)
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
    previous = None
    for k, motion in enumerate(data["motions"]):
        waypoints = np.asarray(motion["waypoints"], dtype=float)
        if previous is not None and np.abs(waypoints[0] - previous).max() > JOINT_GAP_RAD:
            raise SystemExit(f"{args.paths}: motion {k + 1} does not start where motion {k} ends")
        previous = waypoints[-1]
        grasp = motion["event"] is not None and motion["event"][0] == "grasp"
        bound = "held" if motion["held"] else "grasp" if grasp else None
        laws.append(timed_motion(robot, waypoints, bound, cell.motion.box_acceleration_max,
                                 cell.motion.box_jerk_max, period))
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
