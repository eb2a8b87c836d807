"""Command line: `palplan plan CELL --out DIR`. Exit codes: 0 ok, 1 planning failed, 2 bad input."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from palplan import __version__
from palplan.errors import CellError, PalplanError, TrajectoryReadError, UnreachableError


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="palplan",
                                     description="Offline palletizing planner for a KUKA KR5 R850 cell.")
    parser.add_argument("--version", action="version", version=f"palplan {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)
    plan = sub.add_parser("plan", help="plan a cell and write out/<cell>/trajectory.csv and .json")
    plan.add_argument("cell", help="cell description (TOML)")
    plan.add_argument("--out", default="out", help="output folder (default: out)")
    validate = sub.add_parser("validate", help="check a trajectory file against the cell's limits and task")
    validate.add_argument("trajectory", help="trajectory CSV (t,q1..q6[,qd..,qdd..][,box]) or palplan JSON")
    validate.add_argument("--cell", help="cell description (default: the one recorded with the trajectory)")
    validate.add_argument("--json", action="store_true", help="print the report as one JSON document")
    return parser


def _plan(args: argparse.Namespace) -> int:
    from palplan.export.atomic import write_files_atomically
    from palplan.export.csv_file import csv_bytes
    from palplan.export.json_file import json_bytes, trajectory_document
    from palplan.pipeline import plan

    began = time.perf_counter()
    result = plan(args.cell)
    traj = result.trajectory
    summary = result.summary()
    document = trajectory_document(traj, result.cell, result.robot, __version__, summary)
    started = time.perf_counter()
    target = Path(args.out) / result.cell.name
    write_files_atomically(target, {"trajectory.csv": csv_bytes(traj), "trajectory.json": json_bytes(document)})
    result.stage_seconds["export"] = time.perf_counter() - started
    print(f"palplan {__version__}: {result.cell.path} -> {target}/")
    print(f"  boxes placed     {summary['boxes_placed']}")
    print(f"  total duration   {summary['duration_s']:.3f} s ({len(traj.times)} samples every "
          f"{result.cell.motion.sample_period * 1000:.0f} ms)")
    print(f"  time per box     {summary['time_per_box_s']:.3f} s (last release at {summary['last_release_s']:.3f} s)")
    print("  checks:")
    for check in result.checks:
        print("    " + check.line())
    print("  wall time per stage:")
    for stage, seconds in result.stage_seconds.items():
        print(f"    {stage:16} {seconds:8.3f} s")
    print(f"    {'total':16} {time.perf_counter() - began:8.3f} s")
    return 0


def _validate(args: argparse.Namespace) -> int:
    from palplan.validate.report import report_json, report_text
    from palplan.validate.run import validate_file

    report = validate_file(args.trajectory, args.cell)
    print(report_json(report) if args.json else report_text(report))
    return 0 if report.ok else 1


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        if args.command == "plan":
            return _plan(args)
        if args.command == "validate":
            return _validate(args)
    except (CellError, TrajectoryReadError) as exc:
        print(f"palplan: error: {exc}", file=sys.stderr)
        return 2
    except UnreachableError as exc:
        print(f"palplan: error: {exc}", file=sys.stderr)
        return 1
    except PalplanError as exc:
        print(f"palplan: error: {exc}", file=sys.stderr)
        return 1
    return 2
