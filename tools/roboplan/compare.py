"""Run roboplan 0.7 through palplan's 13 motions on one cell, and check its trajectory with palplan.

The motions are palplan's own: home -> grasp 1 -> release 1 -> ... -> release 6 -> home, between
the rest configurations of palplan's plan of the same cell (its trajectory.json). roboplan gets the
cell's limits (URDF velocities, the cell's accelerations and jerks), the cell's obstacles, the boxes
placed and waiting as palplan's segments list them, the held box on the tool, and the clearance as
padding. It plans each motion with RRT-Connect (seeded), shortcuts it and times it with TOPP-RA at
the cell's sample period; the dwells are palplan's. The result is written as a palplan trajectory
CSV and checked by `palplan validate`; roboplan's paths are written too (paths.json), for
retime.py.

Run it with a Python that has roboplan (README.md beside this file), after `palplan plan`:

    PYTHONPATH=. .venv/bin/palplan plan cell/default.toml --out out --quiet
    /work/roboplan-venv/bin/python tools/roboplan/compare.py cell/default.toml out/default \
        --out out/roboplan/default --palplan "env PYTHONPATH=. .venv/bin/palplan"

It prints the planning time (median of --repeats runs), the trajectory's duration and the
validator's failing checks; exit 0 when it ran, whatever the validator says.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import subprocess
import sys
import tempfile
import time
import tomllib
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import roboplan.core as rc
import roboplan.rrt as rr
import roboplan.toppra as rt

HELD_BOX = "held_box"
CONVEYOR_BOX = "conveyor_box"
COLOR = np.array([0.5, 0.5, 0.5, 1.0])
LEVEL_TOLERANCE = 0.005  # rad: roboplan's PoseConstraint projects within this of its bounds (its default)


@dataclass(frozen=True)
class Motion:
    """One of palplan's motions: from one rest configuration to the next, in one scene."""

    start: np.ndarray
    goal: np.ndarray
    held: bool
    placed: tuple[int, ...]  # boxes on the pallet (0-based)
    waiting: bool  # a box waits on the conveyor
    touching: frozenset[tuple[str, str]]  # (robot body, obstacle) pairs palplan lets touch
    event: tuple[str, int] | None  # ("grasp" | "release", box) at the goal, None for home


@dataclass(frozen=True)
class Plan:
    period: float
    dwell: float
    motions: list[Motion]
    box_poses: dict[str, np.ndarray]  # CONVEYOR_BOX and placed_box_N -> 4x4 pose in the world


def pose(position: list[float], quaternion_wxyz: list[float]) -> np.ndarray:
    w, x, y, z = quaternion_wxyz
    rotation = np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])
    result = np.eye(4)
    result[:3, :3] = rotation
    result[:3, 3] = position
    return result


def translation(xyz: np.ndarray | list[float]) -> np.ndarray:
    result = np.eye(4)
    result[:3, 3] = xyz
    return result


def read_plan(plan_json: Path, cell: dict) -> Plan:
    """palplan's motions, their rest configurations and scenes, from its trajectory.json."""
    data = json.loads(plan_json.read_text())
    period = float(data["sample_period_s"])
    q = np.asarray(data["samples"]["q"], dtype=float)
    home = q[0]
    events = data["events"]
    rests = [q[round(e["time_s"] / period)] for e in events]
    ends = [home, *rests, q[-1]]
    if not np.allclose(q[-1], home, atol=1e-9):
        raise SystemExit(f"{plan_json}: the plan does not end at home")
    motions = []
    for k in range(len(ends) - 1):
        # a dwell is the scene after its event, which the next motion's retreat repeats
        segments = [s for s in data["segments"] if s["motion"] == k and s["kind"] != "dwell"]
        touching = frozenset((a, b) for s in segments for a, b in s["allowed_touches"])
        event = events[k] if k < len(events) else None
        motions.append(Motion(
            start=ends[k], goal=ends[k + 1],
            held=any(s["box"] >= 0 for s in segments if s["kind"] == "transit"),
            placed=tuple(sorted({b for s in segments for b in s["placed_boxes"]})),
            waiting=any(s["waiting_box"] is not None for s in segments),
            touching=touching,
            event=None if event is None else (event["kind"], int(event["box"]))))
    box_poses = {}
    for e in events:
        p = e["box_pose"]
        name = CONVEYOR_BOX if e["kind"] == "grasp" else f"placed_box_{e['box'] + 1}"
        box_poses[name] = pose(p["position_m"], p["quaternion_wxyz"])
    return Plan(period, float(cell["motion"]["dwell_s"]), motions, box_poses)


def padded_urdf(urdf_text: str, pad: float) -> str:
    """The URDF with its visuals dropped and every collision sphere, cylinder and box grown by pad
    on every side (palplan refuses meshes)."""
    root = ET.fromstring(urdf_text)
    for link in root.findall("link"):
        for visual in link.findall("visual"):
            link.remove(visual)
        for shape in (s for collision in link.findall("collision") for s in collision.iter()):
            if shape.tag in ("sphere", "cylinder"):
                shape.set("radius", repr(float(shape.get("radius")) + pad))
            if shape.tag == "cylinder":
                shape.set("length", repr(float(shape.get("length")) + 2 * pad))
            if shape.tag == "box":
                shape.set("size", " ".join(repr(float(v) + 2 * pad) for v in shape.get("size").split()))
    return ET.tostring(root, encoding="unicode")


def moving_link(urdf_text: str, frame: str) -> str:
    """The link that carries `frame` on a moving joint (geometry is placed in that joint's frame)."""
    joints = {j.find("child").get("link"): j for j in ET.fromstring(urdf_text).findall("joint")}
    while frame in joints and joints[frame].get("type") == "fixed":
        frame = joints[frame].find("parent").get("link")
    return frame


class CellScene:
    """A roboplan Scene of the cell: the robot, the obstacles, and the boxes of each motion."""

    def __init__(self, cell_path: Path, cell: dict, plan: Plan, margin: float | None = None) -> None:
        robot = cell["robot"]
        urdf_path = (cell_path.parent / robot["urdf"]).resolve()
        urdf_text = urdf_path.read_text()
        # palplan keeps clearance_min_m between robot and obstacles, and between two robot bodies:
        # half of it padded on each side gives both
        self.pad = (float(cell["motion"]["clearance_min_m"]) if margin is None else margin) / 2.0
        self.scene = rc.Scene("cell", rc.loadUrdfSceneDescriptionFromXml(padded_urdf(urdf_text, self.pad)))
        if self.scene.getJointNames() != list(robot["joints"]):
            raise SystemExit(f"{urdf_path}: joints {self.scene.getJointNames()} are not {robot['joints']}")
        limits = "joint_limits:\n" + "".join(
            f"  {name}:\n    max_acceleration: [{a!r}]\n    max_jerk: [{j!r}]\n"
            for name, a, j in zip(robot["joints"], robot["acceleration_limit_rad_s2"], robot["jerk_limit_rad_s3"]))
        with tempfile.NamedTemporaryFile("w", suffix=".yaml", delete=False) as handle:
            handle.write(limits)
        try:
            self.scene.importJointLimitsFromConfig(rc.loadJointLimitsConfig(handle.name))
        finally:
            os.unlink(handle.name)
        tree = ET.fromstring(urdf_text)
        children = {joint.find("child").get("link") for joint in tree.findall("joint")}
        # the URDF root, on no joint, cannot move relative to the cell: as in palplan, it only
        # takes part in self checks
        self.fixed_links = [link.get("name") for link in tree.findall("link")
                            if link.get("name") not in children and link.find("collision") is not None]
        allowed = [tuple(p) for p in robot["allowed_self_pairs"] if HELD_BOX not in p]
        self.held_allowed = [p[0] if p[1] == HELD_BOX else p[1] for p in robot["allowed_self_pairs"] if HELD_BOX in p]
        self.scene.setCollisions(allowed, False)
        self.base = np.asarray(robot["base_xyz_m"], dtype=float)  # the URDF root in the world
        self.box_size = np.asarray(cell["box"]["size_m"], dtype=float)
        self.touch_gap = float(cell["motion"].get("touch_overlap_max_m", 0.0001))
        self.plan = plan
        self.objects: list[str] = []
        for obstacle in cell["obstacles"]:
            centre = translation(np.asarray(obstacle["center_m"]) - self.base)
            if obstacle["shape"] == "box":
                size = np.asarray(obstacle["size_m"], dtype=float) + 2 * self.pad
                self.scene.addBoxGeometry(obstacle["name"], "universe", rc.Box(*size), centre, COLOR)
            elif obstacle["shape"] == "cylinder":
                cylinder = rc.Cylinder(obstacle["radius_m"] + self.pad, obstacle["length_m"] + 2 * self.pad)
                self.scene.addCylinderGeometry(obstacle["name"], "universe", cylinder, centre, COLOR)
            else:
                raise SystemExit(f"{cell_path}: obstacle {obstacle['name']!r}: shape {obstacle['shape']!r}")
            self._settle(obstacle["name"])
        tool = robot["tool_frame"]
        carrier = moving_link(urdf_text, tool)
        home = plan.motions[0].start
        # the held box as palplan holds it: its top face on the tool point, centre along tool z
        self.held_placement = self.scene.forwardKinematics(home, tool, carrier) @ translation(
            [0.0, 0.0, self.box_size[2] / 2.0])
        self.carrier = carrier
        self.tool = tool
        self.dynamic: list[str] = []

    def _settle(self, name: str, robot_side: bool = False) -> None:
        """A new object: no pairs with the other objects of the cell (they stand on each other)."""
        for other in self.objects:
            self.scene.setCollisions(name, other, False)
        if not robot_side:
            for link in self.fixed_links:
                self.scene.setCollisions(name, link, False)
            self.objects.append(name)

    def _box(self, name: str, parent: str, placement: np.ndarray, trim: bool) -> None:
        """A box of the cell's size, padded, centred on `placement`. trim: its face at +z of that
        frame (a face palplan lets touch at this motion's start or goal: the held box's bottom, the
        top of a box under the gripper) set back by the clearance and motion.touch_overlap_max_m: the
        touch is no collision for roboplan, every pair stays checked, and the face can go no deeper
        into what it touches than palplan lets a touch overlap."""
        low, high = -self.box_size[2] / 2 - self.pad, self.box_size[2] / 2 + self.pad
        if trim:
            high -= 2 * self.pad + self.touch_gap
        size = np.array([*(self.box_size[:2] + 2 * self.pad), high - low])
        centre = placement @ translation([0.0, 0.0, (low + high) / 2])
        self.scene.addBoxGeometry(name, parent, rc.Box(*size), centre, COLOR)
        self.dynamic.append(name)

    def set_motion(self, motion: Motion) -> None:
        """The boxes of one motion: placed, waiting, held."""
        for name in self.dynamic:
            self.scene.removeGeometry(name)
            if name in self.objects:
                self.objects.remove(name)
        self.dynamic = []
        boxes = [f"placed_box_{i + 1}" for i in motion.placed] + ([CONVEYOR_BOX] if motion.waiting else [])
        under_gripper = {obstacle for body, obstacle in motion.touching if body != HELD_BOX}
        to_base = np.linalg.inv(translation(self.base))
        for name in boxes:
            self._box(name, "universe", to_base @ self.plan.box_poses[name], trim=name in under_gripper)
            self._settle(name)
        if motion.held:
            # tool z points down through the held box: its bottom is the face at +z
            self._box(HELD_BOX, self.carrier, self.held_placement, trim=True)
            for link in self.held_allowed:
                self.scene.setCollisions(HELD_BOX, link, False)


@dataclass(frozen=True)
class Options:
    seed: int
    step: float  # collision check step along edges, rad
    connection: float  # RRT's longest edge, rad
    max_time: float  # per query, s
    shortcut_iters: int  # 0: no shortcutting
    mode: str  # TOPP-RA's spline fitting
    connect: bool  # RRT-Connect, else RRT with goal biasing
    level: float | None  # held motions: the tool's roll and pitch kept within this, rad (no shortcutting)


def plan_motions(cell_scene: CellScene, plan: Plan,
                 options: Options) -> tuple[list[rc.JointPath], float, float]:
    """Paths for every motion, and the wall and CPU seconds spent in RRT and shortcutting (not
    in scene edits)."""
    scene = cell_scene.scene
    paths = []
    spent = cpu = 0.0
    for index, motion in enumerate(plan.motions):
        cell_scene.set_motion(motion)
        for name, q in (("start", motion.start), ("goal", motion.goal)):
            if scene.hasCollisions(q):
                scene.hasCollisions(q, True)
                raise SystemExit(f"motion {index + 1}: its {name} is in collision in roboplan's scene")
        rrt_options = rr.RRTOptions(group_name="", max_nodes=100000, max_connection_distance=options.connection,
                                    collision_check_step_size=options.step, max_planning_time=options.max_time,
                                    rrt_connect=options.connect)
        shortcut_options = rc.PathShortcuttingOptions(group_name="", max_step_size=options.step,
                                                      max_iters=options.shortcut_iters, seed=options.seed)
        names = scene.getJointNames()
        constraints = [level_constraint(cell_scene, options.level)] if options.level is not None and motion.held else []
        began, began_cpu = time.perf_counter(), time.thread_time()
        scene.setRngSeed(options.seed)
        rrt = rr.RRT(scene, rrt_options)
        rrt.setRngSeed(options.seed)
        path = rrt.plan(rc.JointConfiguration(names, motion.start), rc.JointConfiguration(names, motion.goal),
                        constraints)
        if options.shortcut_iters > 0 and not constraints:  # the shortcutter does not keep constraints
            path = rc.PathShortcutter(scene, shortcut_options).shortcut(path)
        spent += time.perf_counter() - began
        cpu += time.thread_time() - began_cpu
        paths.append(path)
    return paths, spent, cpu


def level_constraint(cell_scene: CellScene, bound: float) -> rr.PoseConstraint:
    """The tool's roll and pitch, from tool z straight down, within +-bound; its position and yaw
    free. Within the tilt limit over sqrt(2), less the projection's tolerance, the tilt (the angle
    of tool z from the vertical) is within the limit wherever the constraint holds."""
    inf = math.inf
    down = np.diag([1.0, -1.0, -1.0, 1.0])  # the region frame: z down, as the level tool's
    return rr.PoseConstraint(cell_scene.scene, "", cell_scene.tool, np.array([-inf, -inf, -inf, -bound, -bound, -inf]),
                             np.array([inf, inf, inf, bound, bound, inf]), down)


def time_paths(cell_scene: CellScene, plan: Plan, paths: list[rc.JointPath],
               options: Options) -> tuple[list[rc.JointTrajectory], float]:
    """TOPP-RA trajectories of the paths at the cell's sample period, and the seconds spent."""
    toppra = rt.PathParameterizerTOPPRA(cell_scene.scene, "")
    mode = getattr(rt.SplineFittingMode, options.mode)
    trajectories = []
    spent = 0.0
    for motion, path in zip(plan.motions, paths):
        cell_scene.set_motion(motion)  # Cubic, Adaptive and LinearBlend check their splines
        began = time.perf_counter()
        trajectories.append(toppra.generate(path, rt.TOPPRAOptions(dt=plan.period, mode=mode)))
        spent += time.perf_counter() - began
    return trajectories, spent


def assemble(plan: Plan, trajectories: list[rc.JointTrajectory]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One sampled trajectory: the motions end to end, a dwell at each event; the box column."""
    dwell = round(plan.dwell / plan.period)
    rows_q, rows_qd, rows_qdd, rows_box = [], [], [], []
    held = -1
    for k, (motion, trajectory) in enumerate(zip(plan.motions, trajectories)):
        times = np.asarray(trajectory.times)
        steps = np.diff(times)
        # TOPP-RA samples every period from 0 and adds the end of the law, less than a period after
        # the last: that sample is put on the grid, one period after the last (arriving < 1 period later)
        if not (np.allclose(steps[:-1], plan.period, atol=1e-9) and 0 < steps[-1] <= plan.period + 1e-9):
            raise SystemExit(f"motion {k + 1}: TOPP-RA's samples are not {plan.period} s apart "
                             f"({steps.min():.6g} to {steps.max():.6g} s)")
        q = np.asarray(trajectory.positions)
        qd = np.asarray(trajectory.velocities)
        qdd = np.asarray(trajectory.accelerations)
        gap = max(np.abs(q[0] - motion.start).max(), np.abs(q[-1] - motion.goal).max())
        if gap > 1e-9:
            raise SystemExit(f"motion {k + 1}: the trajectory misses its rest configuration by {gap:.3g} rad")
        q[0], q[-1] = motion.start, motion.goal
        qd[0] = qd[-1] = qdd[0] = qdd[-1] = 0.0
        first = 0 if k == 0 else 1  # the previous motion's last sample is this one's first
        rows_q.append(q[first:])
        rows_qd.append(qd[first:])
        rows_qdd.append(qdd[first:])
        box = np.full(len(q) - first, held)
        if motion.event is not None:
            kind, index = motion.event
            held = index if kind == "grasp" else -1
            box[-1] = held  # held from the grasp's sample; no longer at the release's
            rest = np.repeat(motion.goal[None, :], dwell, axis=0)
            rows_q.append(rest)
            rows_qd.append(np.zeros_like(rest))
            rows_qdd.append(np.zeros_like(rest))
            rows_box.append(box)
            box = np.full(dwell, held)
        rows_box.append(box)
    return np.vstack(rows_q), np.vstack(rows_qd), np.vstack(rows_qdd), np.concatenate(rows_box)


def write_csv(path: Path, period: float, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, box: np.ndarray) -> None:
    """palplan's trajectory.csv contract: t, q1..q6, qd1..qd6, qdd1..qdd6, box; 12 significant digits."""
    header = ",".join(["t", *(f"q{i}" for i in range(1, 7)), *(f"qd{i}" for i in range(1, 7)),
                       *(f"qdd{i}" for i in range(1, 7)), "box"])
    lines = [header]
    for k in range(len(q)):
        values = [k * period, *q[k], *qd[k], *qdd[k]]
        lines.append(",".join(f"{v:.12g}" for v in values) + f",{int(box[k])}")
    path.write_text("\n".join(lines) + "\n")


def validate(palplan: list[str], csv_path: Path, cell_path: Path) -> dict:
    result = subprocess.run([*palplan, "validate", str(csv_path), "--cell", str(cell_path), "--json"],
                            capture_output=True, text=True, check=False)
    if result.returncode not in (0, 1):
        raise SystemExit(f"palplan validate exited {result.returncode}: {result.stderr.strip()}")
    return json.loads(result.stdout)


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("cell", type=Path, help="the palplan cell file")
    parser.add_argument("plan", type=Path, help="palplan's output folder for the cell (its trajectory.json)")
    parser.add_argument("--out", type=Path, required=True, help="folder for trajectory.csv and figures.json")
    parser.add_argument("--palplan", default="palplan", help="the palplan command (split on spaces)")
    parser.add_argument("--repeats", type=int, default=5, help="planning runs; the median time is printed")
    parser.add_argument("--no-validate", action="store_true", help="write the CSV, do not run palplan validate")
    # roboplan's own defaults, except RRT-Connect, its node budget and the time per query
    parser.add_argument("--seed", type=int, default=1, help="RRT's and the shortcutter's seed")
    parser.add_argument("--step", type=float, default=0.05, help="collision check step along edges, rad")
    parser.add_argument("--connection", type=float, default=3.0, help="RRT's longest edge, rad")
    parser.add_argument("--max-time", type=float, default=10.0, help="RRT's time per motion, s")
    parser.add_argument("--shortcut-iters", type=int, default=100, help="shortcutting iterations (0: none)")
    parser.add_argument("--plain-rrt", action="store_true", help="RRT with goal biasing, not RRT-Connect")
    parser.add_argument("--level", action="store_true",
                        help="held motions planned with the tool kept level (a PoseConstraint within the tilt "
                             "limit), not shortcut")
    parser.add_argument("--mode", default="Hermite", choices=[m.name for m in rt.SplineFittingMode],
                        help="TOPP-RA's spline fitting")
    parser.add_argument("--margin", type=float, help="kept between bodies, m (default: motion.clearance_min_m)")
    return parser.parse_args(argv)


def run(args: argparse.Namespace, cell: dict, plan: Plan
        ) -> tuple[tuple[np.ndarray, ...], list[rc.JointPath], dict[str, list[float]]]:
    """Plan and time the motions --repeats times: the first run's samples and paths, and every
    run's seconds (planning: wall time, planning_cpu: the thread's CPU time, toppra: wall time)."""
    tilt = math.radians(float(cell["motion"]["tilt_max_deg"]))
    level = tilt / math.sqrt(2.0) - LEVEL_TOLERANCE if args.level else None
    options = Options(args.seed, args.step, args.connection, args.max_time, args.shortcut_iters, args.mode,
                      not args.plain_rrt, level)
    planning, planning_cpu, timing = [], [], []
    first: tuple[np.ndarray, ...] | None = None
    first_paths: list[rc.JointPath] = []
    for _ in range(max(1, args.repeats)):
        cell_scene = CellScene(args.cell, cell, plan, margin=args.margin)
        paths, spent, spent_cpu = plan_motions(cell_scene, plan, options)
        trajectories, spent_timing = time_paths(cell_scene, plan, paths, options)
        planning.append(spent)
        planning_cpu.append(spent_cpu)
        timing.append(spent_timing)
        samples = assemble(plan, trajectories)
        if first is None:
            first, first_paths = samples, paths
        elif not np.array_equal(first[0], samples[0]):
            print("note: the runs gave different trajectories; the first is written")
    return first, first_paths, {"planning": planning, "planning_cpu": planning_cpu, "toppra": timing}


def write_paths(path: Path, plan: Plan, paths: list[rc.JointPath]) -> None:
    """roboplan's paths (the waypoints after shortcutting) with each motion's event, for retime.py."""
    motions = [{"waypoints": np.asarray(p.positions, dtype=float).tolist(), "held": m.held,
                "event": None if m.event is None else list(m.event)} for m, p in zip(plan.motions, paths)]
    path.write_text(json.dumps({"sample_period_s": plan.period, "dwell_s": plan.dwell, "motions": motions}) + "\n")


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    cell = tomllib.loads(args.cell.read_text())
    plan = read_plan(args.plan / "trajectory.json" if args.plan.is_dir() else args.plan, cell)
    (q, qd, qdd, box), paths, seconds = run(args, cell, plan)
    planning, timing = seconds["planning"], seconds["toppra"]
    args.out.mkdir(parents=True, exist_ok=True)
    csv_path = args.out / "trajectory.csv"
    write_csv(csv_path, plan.period, q, qd, qdd, box)
    write_paths(args.out / "paths.json", plan, paths)
    duration = (len(q) - 1) * plan.period
    name = cell["cell"]["name"]
    print(f"roboplan {rc.__version__} on {name}: {len(plan.motions)} motions, seed {args.seed}")
    stages = f"RRT{'-Connect' if not args.plain_rrt else ''}{' + shortcutting' if args.shortcut_iters > 0 else ''}"
    print(f"  planning ({stages}), median of {len(planning)}: "
          f"{statistics.median(planning):.4f} s (runs {', '.join(f'{s:.4f}' for s in planning)}), CPU "
          f"{statistics.median(seconds['planning_cpu']):.4f} s")
    print(f"  TOPP-RA ({args.mode}), median: {statistics.median(timing):.4f} s")
    print(f"  trajectory: {duration:.3f} s, {len(q)} samples -> {csv_path}")
    figures = {"cell": name, "roboplan": rc.__version__, "arguments": {k: str(v) for k, v in vars(args).items()},
               "motions": len(plan.motions), "planning_s": statistics.median(planning), "runs_s": seconds,
               "toppra_s": statistics.median(timing), "trajectory_s": duration, "samples": len(q)}
    if not args.no_validate:
        report = validate(args.palplan.split(), csv_path, args.cell)
        figures |= {"validator_ok": report["ok"], "checks": report["checks"], "skipped": report.get("skipped")}
        print(f"  palplan validate: {'PASS' if report['ok'] else 'FAIL'}")
        for check in report["checks"]:
            if check["ok"]:
                continue
            ratio = check["worst"] / check["limit"] if check["limit"] and check["unit"] != "m" else math.nan
            times = f" ({ratio:.1f} x the limit)" if math.isfinite(ratio) else ""
            print(f"    FAIL {check['name']}: worst {check['worst']:.6g} {check['unit']}, "
                  f"limit {check['limit']:.6g}{times}, {check['where']}")
    (args.out / "figures.json").write_text(json.dumps(figures, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
