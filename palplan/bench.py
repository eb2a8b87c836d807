"""`make bench`: how fast palplan plans, and how fast the robot then works, against two baselines:
the physical bound (no path between the same rest states can be faster) and the report's
controller on the same poses. Prints a table and writes out/bench.json."""

from __future__ import annotations

import argparse
import json
import resource
import statistics
import time
from pathlib import Path

from ruckig import InputParameter, Result, Ruckig, Trajectory

from palplan.baseline import run_report_controller
from palplan.collision.check import SceneChecker
from palplan.export.atomic import write_files_atomically
from palplan.pipeline import PlanResult, plan


def single_joint_time(distance: float, v: float, a: float, j: float) -> float:
    """Time-optimal rest-to-rest time of one joint under its velocity, acceleration, jerk limits."""
    if abs(distance) < 1e-12:
        return 0.0
    otg, inp, traj = Ruckig(1), InputParameter(1), Trajectory(1)
    inp.current_position, inp.target_position = [0.0], [abs(distance)]
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = [v], [a], [j]
    if otg.calculate(inp, traj) != Result.Working:
        raise RuntimeError("ruckig failed on a rest-to-rest bound")
    return float(traj.duration)


def physical_bound(result: PlanResult) -> dict:
    robot = result.robot
    motions = []
    for motion in result.motions:
        delta = motion.end.q - motion.start.q
        times = [single_joint_time(d, robot.velocity_limit[i], robot.acceleration_limit[i], robot.jerk_limit[i])
                 for i, d in enumerate(delta)]
        motions.append(max(times))
    dwells = sum(1 for m in result.motions if m.end.kind in ("grasp", "release")) * result.cell.motion.dwell
    return {"motions_s": motions, "dwells_s": dwells, "total_s": float(sum(motions) + dwells)}


def report_controller(result: PlanResult) -> dict:
    states = [m.end for m in result.motions]
    run = run_report_controller(result.robot, result.motions[0].start.q, [s.tool_pose for s in states])
    releases = [t for s, t in zip(states, run.arrival_times) if s.kind == "release"]
    return {"total_s": run.total_time, "last_release_s": releases[-1] if releases else None,
            "reached_all": run.reached_all, "peak_speed_fraction": run.peak_speed_ratio}


def one_run(cell: str) -> tuple[PlanResult, float, int, float, int]:
    calls = {"n": 0, "t": 0.0}
    original = SceneChecker.valid

    def counted(self, q):
        began = time.perf_counter()
        try:
            return original(self, q)
        finally:
            calls["n"] += 1
            calls["t"] += time.perf_counter() - began

    SceneChecker.valid = counted
    began = time.perf_counter()
    try:
        result = plan(cell)
    finally:
        SceneChecker.valid = original
    wall = time.perf_counter() - began
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024  # kB on Linux
    return result, wall, calls["n"], (calls["t"] / calls["n"] if calls["n"] else 0.0), peak


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="palplan-bench")
    parser.add_argument("--cell", default="cell/default.toml")
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--out", default="out")
    args = parser.parse_args(argv)
    runs = [one_run(args.cell) for _ in range(args.repeat)]
    result = runs[0][0]
    walls = [r[1] for r in runs]
    stages = {k: statistics.median(r[0].stage_seconds[k] for r in runs) for k in result.stage_seconds}
    duration = result.trajectory.duration
    boxes = result.summary()["boxes_placed"]
    bound = physical_bound(result)
    controller = report_controller(result)
    figures = {
        "cell": args.cell, "repetitions": args.repeat,
        "wall_s": {"median": statistics.median(walls), "min": min(walls), "max": max(walls)},
        "stage_wall_s_median": stages,
        "collision_checks": runs[0][2], "collision_check_mean_us": runs[0][3] * 1e6,
        "peak_memory_mb": runs[0][4] / 2**20,
        "trajectory_s": duration, "time_per_box_s": duration / boxes, "boxes_per_hour": 3600 * boxes / duration,
        "physical_bound_s": bound["total_s"], "ratio_to_bound": duration / bound["total_s"],
        "report_controller": controller,
        "speedup_vs_report_controller": controller["total_s"] / duration,
        "bound_per_motion_s": bound["motions_s"],
    }
    print(f"palplan bench: {args.cell}, {args.repeat} runs")
    print(f"  plan wall time      median {figures['wall_s']['median']:.2f} s "
          f"(min {figures['wall_s']['min']:.2f}, max {figures['wall_s']['max']:.2f})")
    for stage, seconds in stages.items():
        print(f"    {stage:18} {seconds:8.3f} s")
    print(f"  collision checks    {figures['collision_checks']} (mean {figures['collision_check_mean_us']:.0f} us)")
    print(f"  peak memory (RSS)  {figures['peak_memory_mb']:.0f} MB")
    print(f"  trajectory          {duration:.2f} s, {figures['time_per_box_s']:.2f} s per box, "
          f"{figures['boxes_per_hour']:.0f} boxes per hour")
    print(f"  physical bound      {bound['total_s']:.2f} s (palplan = {figures['ratio_to_bound']:.2f} x bound)")
    print(f"  report's controller {controller['total_s']:.2f} s on the same poses "
          f"(6th release at {controller['last_release_s']:.2f} s; palplan is "
          f"{figures['speedup_vs_report_controller']:.2f} x faster)")
    write_files_atomically(Path(args.out), {"bench.json": (json.dumps(figures, indent=1) + "\n").encode()})
    print(f"  wrote {args.out}/bench.json")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())


