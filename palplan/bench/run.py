"""`make bench`: how fast palplan plans, and how fast the robot then works, against four
yardsticks: the physical bound (no path between the same rest states can be faster), the same
bound with A1 held on the vertical lines, within what the line tolerance and the tilt limit let
it turn there (bounds.py), TOPP-RA's
second-order optimum along the same paths (path_bound.py) and the report's controller on the same
poses. For the default cell, a long job of several pallets and a production shift of hours
(shift.py); prints a table and writes out/bench.json."""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import asdict
from pathlib import Path

from palplan import __version__
from palplan.bench.baseline import run_report_controller
from palplan.bench.bounds import line_aware_bound, physical_bound
from palplan.bench.clutter import clutter_figures, print_clutter
from palplan.bench.path_bound import path_bound
from palplan.bench.shift import print_shift, shift_figures
from palplan.bench.targets import NOT_COMPARED, load_targets, target_rows
from palplan.collision.check import SceneChecker
from palplan.collision.fast import FastChecker
from palplan.errors import CellError
from palplan.export.atomic import write_files_atomically
from palplan.export.bundle import planned_files
from palplan.pipeline import PlanResult


def report_controller(result: PlanResult) -> dict:
    states = [m.end for m in result.motions]
    run = run_report_controller(result.robot, result.motions[0].start.q, [s.tool_pose for s in states])
    releases = [t for s, t in zip(states, run.arrival_times) if s.kind == "release"]
    return {"total_s": run.total_time, "last_release_s": releases[-1] if releases else None,
            "reached_all": run.reached_all, "peak_speed_fraction": run.peak_speed_ratio}


def one_run(cell: str, pallets: int, count_checks: bool = False, edits: dict | None = None) -> dict:
    """One plan with its export (files built in memory, as `palplan plan` writes them). With
    count_checks, every collision check is counted and timed, all in this process (a child's
    checks could not be counted): a run for the counts, not for the wall time."""
    counters = {"planner": [FastChecker, 0, 0.0], "validator": [SceneChecker, 0, 0.0]}
    originals = {name: entry[0].valid for name, entry in counters.items()}

    def counting(name):
        original = originals[name]

        def counted(self, q):
            began = time.perf_counter()
            try:
                return original(self, q)
            finally:
                counters[name][1] += 1
                counters[name][2] += time.perf_counter() - began
        return counted

    if count_checks:
        os.environ["PALPLAN_WORKERS"] = "1"
        for name, entry in counters.items():
            entry[0].valid = counting(name)
    began = time.perf_counter()
    try:
        result, files = planned_files(cell, pallets, __version__, edits=edits)
    finally:
        if count_checks:
            del os.environ["PALPLAN_WORKERS"]
            for name, entry in counters.items():
                entry[0].valid = originals[name]
    wall = time.perf_counter() - began
    # up to the checked and exported trajectory: all but the plots still drawn once the trajectory
    # files are made
    exported = wall - result.stage_seconds["plots (after the export)"]
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024  # kB on Linux
    checks = {name: {"count": entry[1], "mean_us": entry[2] / entry[1] * 1e6 if entry[1] else 0.0}
              for name, entry in counters.items()}
    ompl = sum(m.plan_stats.get("time_s", 0.0) for m in result.motions)
    return {"result": result, "wall_s": wall, "wall_to_export_s": exported, "checks": checks, "peak_bytes": peak,
            "transit_queries_s": ompl, "bytes": sum(len(v) for v in files.values())}


def job_figures(cell: str, pallets: int, repeat: int, edits: dict | None = None) -> dict:
    runs = [one_run(cell, pallets, edits=edits) for _ in range(repeat)]
    counted = one_run(cell, pallets, count_checks=True, edits=edits)
    result: PlanResult = runs[0]["result"]
    walls = [r["wall_s"] for r in runs]
    to_export = [r["wall_to_export_s"] for r in runs]
    stages = {k: statistics.median(r["result"].stage_seconds.get(k, 0.0) for r in runs)
              for k in result.stage_seconds}
    queries = [r["transit_queries_s"] for r in runs]
    duration = result.trajectory.duration
    boxes = result.summary()["boxes_placed"]
    bound = physical_bound(result.robot, result.cell, result.motions)
    with_lines = line_aware_bound(result.robot, result.cell, result.motions)
    along = path_bound(result.robot, result.cell, result.trajectory)
    controller = report_controller(result)
    return {
        "cell_name": result.cell.name, "pallets": pallets, "boxes": boxes, "repetitions": repeat,
        "wall_s": {"median": statistics.median(walls), "min": min(walls), "max": max(walls)},
        "wall_to_export_s": {"median": statistics.median(to_export), "min": min(to_export), "max": max(to_export)},
        "stage_wall_s_median": stages,
        "transit_queries_s_median": statistics.median(queries),
        "motions": len(result.motions), "motions_reused": sum(m.reuses is not None for m in result.motions),
        "unique_motions_on_the_new_clock": sum(law.clocked for law, m in zip(result.laws, result.motions)
                                               if m.reuses is None),
        "unique_motions_optimised": sum(law.optimised for law, m in zip(result.laws, result.motions)
                                        if m.reuses is None),
        "collision_checks": counted["checks"], "peak_memory_mb": max(r["peak_bytes"] for r in runs) / 2**20,
        "output_mb": runs[0]["bytes"] / 2**20,
        "trajectory_s": duration, "time_per_box_s": duration / boxes, "boxes_per_hour": 3600 * boxes / duration,
        "physical_bound_s": bound["total_s"], "ratio_to_bound": duration / bound["total_s"],
        "line_aware_bound_s": with_lines["total_s"], "ratio_to_line_aware_bound": duration / with_lines["total_s"],
        "line_aware_bound_lines_s": with_lines["lines_s"],
        "topp_ra_on_the_same_paths_s": along["total_s"], "ratio_to_topp_ra": duration / along["total_s"],
        "report_controller": controller,
        "speedup_vs_report_controller": controller["total_s"] / duration,
        "bound_per_motion_s": bound["motions_s"], "line_aware_bound_per_motion_s": with_lines["motions_s"],
        "motions_over_their_bound": _over_bound(result, with_lines["motions_s"]),
    }


def _over_bound(result: PlanResult, bounds: list[float]) -> list[dict]:
    """The unique motions by how far their laws run over their bounds with the lines, the
    furthest first: where the time goes."""
    rows = [{"motion": m.label, "duration_s": law.duration, "bound_s": bound, "over_s": law.duration - bound}
            for m, law, bound in zip(result.motions, result.laws, bounds) if m.reuses is None]
    return sorted(rows, key=lambda row: -row["over_s"])


def command_figures(cell: str, repeat: int, optimise: bool) -> dict:
    """The wall time a user waits for: `palplan plan` in a fresh process, from the interpreter's
    start (imports included) to its exit, every file written."""
    walls = []
    with tempfile.TemporaryDirectory(prefix="palplan-bench-") as out:
        command = [sys.executable, "-m", "palplan", "plan", cell, "--out", out] + (["--optimise"] if optimise else [])
        for _ in range(repeat):
            began = time.perf_counter()
            done = subprocess.run(command, capture_output=True, text=True)
            walls.append(time.perf_counter() - began)
            if done.returncode != 0:
                raise RuntimeError(f"{' '.join(command)} failed ({done.returncode}):\n{done.stderr}")
    return {"median": statistics.median(walls), "min": min(walls), "max": max(walls), "repetitions": repeat}


def print_job(name: str, figures: dict) -> None:
    wall = figures["wall_s"]
    print(f"{name}: {figures['pallets']} pallet(s), {figures['boxes']} boxes, {figures['motions']} motions "
          f"({figures['motions_reused']} reused), {figures['repetitions']} runs")
    print(f"  wall time, export and plots included  median {wall['median']:.2f} s "
          f"(min {wall['min']:.2f}, max {wall['max']:.2f})")
    upto = figures["wall_to_export_s"]
    print(f"  wall time to the checked, exported trajectory (all but the plots)  median {upto['median']:.2f} s "
          f"(min {upto['min']:.2f}, max {upto['max']:.2f})")
    if "command_wall_s" in figures:
        command = figures["command_wall_s"]
        print(f"  the command, `palplan plan` in a fresh process (start-up, imports, files written)  median "
              f"{command['median']:.2f} s (min {command['min']:.2f}, max {command['max']:.2f})")
    for stage, seconds in figures["stage_wall_s_median"].items():
        print(f"    {stage:18} {seconds:8.3f} s")
    print(f"    of planning: transit queries (straight, preferred, OMPL) {figures['transit_queries_s_median']:.3f} s"
          " (their times summed over both cores)")
    for who, c in figures["collision_checks"].items():
        print(f"  collision checks ({who:9}) {c['count']} (mean {c['mean_us']:.0f} us)")
    print(f"  peak memory (RSS)  {figures['peak_memory_mb']:.0f} MB; files {figures['output_mb']:.1f} MB")
    print(f"  trajectory          {figures['trajectory_s']:.2f} s, {figures['time_per_box_s']:.2f} s per box, "
          f"{figures['boxes_per_hour']:.0f} boxes per hour")
    unique = figures["motions"] - figures["motions_reused"]
    print(f"  on the new clock    {figures['unique_motions_on_the_new_clock']} of the {unique} unique motions "
          f"(any other as fitted); optimised {figures['unique_motions_optimised']}")
    print(f"  physical bound      {figures['physical_bound_s']:.2f} s "
          f"(palplan = {figures['ratio_to_bound']:.2f} x bound)")
    print(f"  bound with the lines {figures['line_aware_bound_s']:.2f} s (A1 and the box within the line tolerance "
          f"and tilt on the vertical lines, {figures['line_aware_bound_lines_s']:.2f} s of lines; "
          f"palplan = {figures['ratio_to_line_aware_bound']:.2f} x)")
    furthest = ", ".join(f"{row['motion']} {row['duration_s']:.2f} s (+{row['over_s']:.2f})"
                         for row in figures["motions_over_their_bound"][:3])
    print(f"    furthest over it  {furthest}")
    print(f"  TOPP-RA on the same paths {figures['topp_ra_on_the_same_paths_s']:.2f} s "
          f"(second order, no jerk limit; palplan = {figures['ratio_to_topp_ra']:.2f} x)")
    controller = figures["report_controller"]
    print(f"  report's controller {controller['total_s']:.2f} s on the same poses "
          f"(last release at {controller['last_release_s']:.2f} s; palplan is "
          f"{figures['speedup_vs_report_controller']:.2f} x faster)")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="palplan-bench")
    parser.add_argument("--cell", default="cell/default.toml")
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--long-pallets", type=int, default=10, help="pallets of the long job (0: skip it)")
    parser.add_argument("--out", default="out")
    parser.add_argument("--optimise", action="store_true",
                        help="with the cell's optimiser on (palplan plan --optimise)")
    parser.add_argument("--shift-cell", default="cell/shift.toml", help="the production shift's cell")
    parser.add_argument("--shift-hours", type=float, default=8.0, help="hours of the production shift (0: skip it)")
    parser.add_argument("--clutter", default="cell/clutter_variants.toml",
                        help="the cluttered cells' variants file ('': skip them)")
    parser.add_argument("--targets", default="cell/benchmark.toml",
                        help="the targets and the other planners' figures the results are held against")
    args = parser.parse_args(argv)
    try:
        targets = load_targets(args.targets)  # before the runs: a bad file fails at once
    except CellError as exc:
        print(f"palplan-bench: error: {exc}", file=sys.stderr)
        return 2
    edits = {"optimiser.enabled": True} if args.optimise else None
    figures = {"cell": args.cell, "optimiser": args.optimise, "default": job_figures(args.cell, 1, args.repeat, edits)}
    figures["default"]["command_wall_s"] = command_figures(args.cell, args.repeat, args.optimise)
    print_job("default plan", figures["default"])
    # the cluttered cells before the long job: its heap, left to this process, makes every fork
    # after it slower (the child's page tables are copied), which a cell planned in a process of
    # its own does not see (the shift is planned in a process of its own)
    if args.clutter:
        figures["clutter"] = clutter_figures(args.clutter, max(1, args.repeat))
        print_clutter(figures["clutter"], targets)
    if args.long_pallets > 0:
        figures["long_job"] = job_figures(args.cell, args.long_pallets, max(1, args.repeat), edits)
        print_job("long job", figures["long_job"])
    if args.shift_hours > 0 and not args.optimise:
        figures["production_shift"] = shift_figures(args.shift_cell, args.shift_hours)
        print_shift(figures["production_shift"])
    rows = target_rows(targets, figures["default"]["cell_name"], figures["default"], figures.get("long_job"))
    print(f"targets ({targets.path}){', with the optimiser' if args.optimise else ''}:")
    for row in rows:
        if row.status != NOT_COMPARED:  # the other cells' planners are printed with their cells
            print("  " + row.line())
    elsewhere = sum(row.status == NOT_COMPARED for row in rows)
    if elsewhere:
        print(f"  ({elsewhere} other planners' figures are of other cells: printed with the cluttered cells, "
              "all in bench.json)")
    figures["targets"] = {"file": targets.path, "rows": [asdict(row) for row in rows]}
    write_files_atomically(Path(args.out), {"bench.json": (json.dumps(figures, indent=1) + "\n").encode()})
    print(f"wrote {args.out}/bench.json")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
