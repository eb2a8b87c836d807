"""`make bench`'s production row: a shift of hours (cell/shift.toml with its pallets replaced by a
duration: --set production.shift_s) planned in a fresh process, for its planning time per stage, its peak memory and the
boxes per hour it stacks. `python -m palplan.bench.shift --cell cell/shift.toml --hours 8`.

The plan is the whole of `palplan plan`'s work up to the checked trajectory in memory; the files
(a shift of hours is gigabytes of CSV and JSON) are left out, as the figures are the planner's.
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import time

from palplan.cellfile.load import load_cell

SECONDS_PER_HOUR = 3600.0


def hours_edits(hours: float) -> dict:
    """The edits that make a shift of pallets one of `hours` (shift_s takes shift_pallets' place)."""
    return {"production.shift_s": hours * SECONDS_PER_HOUR}


def measure(cell_path: str, hours: float) -> dict:
    """One plan of the shift in this process: wall time, stages, peak memory, the shift's report."""
    from palplan.pipeline import plan

    began = time.perf_counter()
    result = plan(cell_path, edits=hours_edits(hours))
    wall = time.perf_counter() - began
    failed = [c.line() for c in result.checks if not c.ok]
    report = result.shift.report
    return {"wall_s": wall, "stage_wall_s": result.stage_seconds,
            "peak_memory_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
            "samples": len(result.trajectory.times), "motions_planned": len(result.motions),
            "boxes_placed": report["boxes_placed"], "boxes_per_hour": report["boxes_per_hour"],
            "span_s": report["span_s"], "pallets_completed": report["pallets_completed"],
            "utilisation": report["utilisation"], "checks_failed": failed}


def shift_figures(cell_path: str, hours: float) -> dict:
    """The shift of `hours` planned in a fresh process (its own peak memory)."""
    load_cell(cell_path, hours_edits(hours))  # a bad cell or duration fails here, before the child
    # its progress and any error on stderr, as they come; its figures on stdout
    done = subprocess.run([sys.executable, "-m", "palplan.bench.shift", "--measure", cell_path, "--hours", str(hours)],
                          stdout=subprocess.PIPE, text=True)
    if done.returncode != 0:
        raise RuntimeError(f"the {hours:g}-hour shift of {cell_path} failed ({done.returncode})")
    figures = json.loads(done.stdout.strip().splitlines()[-1])
    return {"cell": cell_path, "hours": hours, **figures}


def print_shift(figures: dict) -> None:
    print(f"production shift: {figures['hours']:g} hours of {figures['cell']} ({figures['span_s']:.0f} s), "
          f"{figures['boxes_placed']} boxes, {figures['pallets_completed']} pallets, "
          f"{figures['samples']} samples, {figures['motions_planned']} motions planned")
    print(f"  wall time to the checked trajectory  {figures['wall_s']:.1f} s; peak memory (RSS) "
          f"{figures['peak_memory_mb']:.0f} MB")
    for stage, seconds in figures["stage_wall_s"].items():
        print(f"    {stage:18} {seconds:8.3f} s")
    print(f"  throughput          {figures['boxes_per_hour']:.0f} boxes per hour, robot busy "
          f"{figures['utilisation'] * 100:.1f} %")
    if figures["checks_failed"]:
        print("  FAILED checks: " + "; ".join(figures["checks_failed"]))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="palplan-bench-shift")
    parser.add_argument("--cell", default="cell/shift.toml")
    parser.add_argument("--hours", type=float, default=8.0)
    parser.add_argument("--measure", help=argparse.SUPPRESS)  # the child's run: one plan, its figures as JSON
    args = parser.parse_args(argv)
    if args.measure:
        print(json.dumps(measure(args.measure, args.hours)))
        return 0
    figures = shift_figures(args.cell, args.hours)
    print_shift(figures)
    return 1 if figures["checks_failed"] else 0


if __name__ == "__main__":
    raise SystemExit(main())
