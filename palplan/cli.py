"""Command line: `palplan plan CELL --out DIR` and the commands over one trajectory file; exit codes: EXIT_CODES."""

from __future__ import annotations

import argparse
import signal
import sys
import time
from pathlib import Path

from palplan import __version__
from palplan.cellfile.edits import add_set_option
from palplan.controller.krl import add_krl_command
from palplan.controller.ros2_command import add_ros2_command
from palplan.controller.rsi import add_rsi_commands
from palplan.exit_codes import (
    EXIT_BAD_INPUT,
    EXIT_CODES,
    EXIT_FAILED,
    EXIT_INTERRUPTED,
    EXIT_OK,
    run_reporting_errors,
)
from palplan.option_types import whole_number
from palplan.work_limits import MAX_PALLETS

__all__ = ["EXIT_BAD_INPUT", "EXIT_CODES", "EXIT_FAILED", "EXIT_INTERRUPTED", "EXIT_OK", "build_parser", "main"]

OUTPUTS = ("Outputs are replaced whole, never half-written: the files are written beside the old ones first, "
           "then moved into place; a run that fails, is interrupted or is killed leaves the previous outputs "
           "as they were. An output is locked for the whole run: a second run writing the same output while "
           "one runs stops at once (exit 2), naming it and the other run's pid.")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="palplan",
                                     description="Offline palletizing planner for a KUKA KR5 R850 cell.",
                                     epilog=f"{OUTPUTS} Exit codes: {EXIT_CODES}.")
    parser.add_argument("--version", action="version", version=f"palplan {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)
    plan = sub.add_parser("plan", help="plan a cell and write out/<cell>/ (trajectory files, replay, plots)")
    plan.add_argument("cell", help="cell description (TOML)")
    plan.add_argument("--out", default="out",
                      help="output folder (default: out); the plan's folder in it, out/<cell>/, is replaced "
                           "whole once the plan is done, and locked from the start: a second plan into the "
                           "same folder meanwhile stops at once (exit 2)")
    plan.add_argument("--pallets", type=whole_number(1, MAX_PALLETS), default=1,
                      help="pallets in a row, an empty one replacing each full one (default: 1); "
                           "written to out/<cell>-<N>-pallets/ when more than one")
    plan.add_argument("--optimise", action="store_true",
                      help="optimise each motion's law in joint space too (the cell's [optimiser], IPOPT): "
                           "a shorter trajectory (about 11 %%) for 30-60x the planning time")
    plan.add_argument("--quiet", action="store_true", help="no progress on stderr (shown for runs over a few "
                                                            "seconds: a bar on a terminal, else plain lines)")
    add_set_option(plan, "set a field of the cell file or a solver setting for this plan, FIELD as the errors "
                         "name it and VALUE in TOML (--set motion.tilt_max_deg=1.5 --set optimiser.tilt=false); "
                         "recorded with the trajectory (palplan validate --recorded-edits applies it)")
    _file_command(sub, "export-mcap", "write a Foxglove MCAP of a palplan trajectory",
                  "MCAP file (default: beside the trajectory, .mcap)")
    _file_command(sub, "plot", "write PNG plots of a trajectory",
                  "folder for the PNG files: the six are written beside the old ones first, then moved over "
                  "them together; any other file in it is kept",
                  out_required=True)
    _file_command(sub, "replay", "write a self-contained replay page (HTML) of a palplan trajectory",
                  "HTML file (default: replay.html beside the trajectory)")
    validate = sub.add_parser("validate", help="check a trajectory file against the cell's limits and task")
    validate.add_argument("trajectory", help="trajectory CSV (t,q1..q6[,qd..,qdd..][,box]) or palplan JSON")
    validate.add_argument("--cell", help="cell description (default: the one recorded with the trajectory)")
    validate.add_argument("--json", action="store_true", help="print the report as one JSON document")
    validate.add_argument("--recorded-edits", action="store_true",
                          help="apply the edits recorded with the plan (its `palplan plan --set`, --optimise); "
                               "without it the cell file is checked as it is")
    add_set_option(validate, "set a field of the cell for this check (on top of the recorded edits with "
                             "--recorded-edits), e.g. --set motion.tilt_max_deg=1.5")
    settings = sub.add_parser("settings", help="list the solver settings with their defaults, units and meanings")
    settings.add_argument("--markdown", action="store_true", help="as the Markdown tables of docs/cell-file.md")
    add_rsi_commands(sub)
    add_krl_command(sub)
    add_ros2_command(sub)
    return parser


def _file_command(sub, name: str, help_text: str, out_help: str, out_required: bool = False) -> None:
    """A command over one trajectory file: TRAJECTORY, --out, --cell."""
    command = sub.add_parser(name, help=help_text)
    command.add_argument("trajectory", help="palplan trajectory JSON (or CSV)")
    command.add_argument("--out", required=out_required, help=out_help)
    command.add_argument("--cell", help="cell description (default: the one recorded with the trajectory)")


def _plan(args: argparse.Namespace) -> int:
    from palplan.cellfile.load import load_cell
    from palplan.export.atomic import folder_output, plan_folder
    from palplan.export.bundle import PLAN_FILES, planned_files
    from palplan.production.report import report_lines
    from palplan.progress import reporter

    began = time.perf_counter()
    edits = dict(args.edits) | ({"optimiser.enabled": True} if args.optimise else {})
    # the cell read first, a few ms, for the folder's name: it is checked and locked before planning
    name = _folder_name(load_cell(args.cell, edits or None).name, args.pallets)
    target = plan_folder(Path(args.out), name)
    with folder_output(target, PLAN_FILES) as write:
        result, files = planned_files(args.cell, args.pallets, __version__, edits=edits or None)
        _same_folder(result.cell.path, name, _folder_name(result.cell.name, args.pallets))
        started = time.perf_counter()
        write(files)
        result.stage_seconds["writing"] = time.perf_counter() - started
    reporter().done()
    traj = result.trajectory
    summary = result.summary()
    print(f"palplan {__version__}: {result.cell.path} -> {target}/")
    print(f"  boxes placed     {summary['boxes_placed']}")
    print(f"  total duration   {summary['duration_s']:.3f} s ({len(traj.times)} samples every "
          f"{result.cell.motion.sample_period * 1000:.0f} ms)")
    print(f"  time per box     {summary['time_per_box_s']:.3f} s (last release at {summary['last_release_s']:.3f} s)")
    if result.shift is not None:
        for line in report_lines(result.shift.report):
            print(f"  {line}")
    if result.cell.optimiser.enabled:
        unique = [law for law, m in zip(result.laws, result.motions) if m.reuses is None]
        print(f"  optimised        {sum(law.optimised for law in unique)} of {len(unique)} unique motions "
              "(the others: quicker as timed, or the program's law collided or broke a limit)")
    print("  checks:")
    for check in result.checks:
        print("    " + check.line())
    print("  wall time per stage:")
    for stage, seconds in result.stage_seconds.items():
        print(f"    {stage:32} {seconds:8.3f} s")
    print(f"    {'total':32} {time.perf_counter() - began:8.3f} s")
    return EXIT_OK


def _folder_name(cell_name: str, pallets: int) -> str:
    return cell_name if pallets == 1 else f"{cell_name}-{pallets}-pallets"


def _same_folder(cell_path: str, locked: str, planned: str) -> None:
    """The folder named by the plan is the one locked before it (the cell file unchanged meanwhile)."""
    from palplan.export.atomic import OutputError

    if planned != locked:
        raise OutputError(cell_path, f"the cell's name changed while it was planned ({locked!r}, then "
                                     f"{planned!r}): nothing written")


def _export_mcap(args: argparse.Namespace) -> int:
    from palplan.export.atomic import file_output
    from palplan.export.mcap_file import mcap_bytes
    from palplan.trajectory.load import load_trajectory_file

    target = Path(args.out) if args.out else Path(args.trajectory).with_suffix(".mcap")
    with file_output(target, Path(args.trajectory)) as write:
        loaded = load_trajectory_file(args.trajectory, args.cell)
        summary = loaded.summary
        data = mcap_bytes(loaded.trajectory, loaded.cell, loaded.robot, loaded.tasks, summary)
        write(data)
    print(f"palplan: wrote {target} ({len(data)} bytes)")
    _notes(loaded)
    return EXIT_OK


def _plot(args: argparse.Namespace) -> int:
    from palplan.export.atomic import files_output
    from palplan.plot import plot_files
    from palplan.trajectory.load import load_trajectory_file

    with files_output(Path(args.out)) as write:
        loaded = load_trajectory_file(args.trajectory, args.cell)
        files = plot_files(loaded.trajectory, loaded.robot, loaded.cell, loaded.segments)
        write(files)
    print(f"palplan: wrote {len(files)} plots into {args.out}/: {', '.join(files)}")
    _notes(loaded)
    return EXIT_OK


def _replay(args: argparse.Namespace) -> int:
    from palplan.export.atomic import file_output
    from palplan.replay.page import replay_html
    from palplan.trajectory.load import load_trajectory_file

    target = Path(args.out) if args.out else Path(args.trajectory).with_name("replay.html")
    with file_output(target, Path(args.trajectory)) as write:
        loaded = load_trajectory_file(args.trajectory, args.cell)
        data = replay_html(loaded.trajectory, loaded.cell, loaded.robot, loaded.tasks, loaded.segments)
        write(data)
    print(f"palplan: wrote {target} ({len(data) / 1e6:.1f} MB); open it in a browser")
    _notes(loaded)
    return EXIT_OK


def _settings(args: argparse.Namespace) -> int:
    from palplan.cellfile.settings import settings_markdown, settings_text

    print(settings_markdown() if args.markdown else settings_text())
    return EXIT_OK


def _notes(loaded) -> None:
    """What a drawing command should know of the file it drew: which cell, that nothing is validated."""
    for note in loaded.notes:
        print(f"  note: {note}")


def _validate(args: argparse.Namespace) -> int:
    from palplan.validate.report import report_json, report_text
    from palplan.validate.run import validate_file

    report = validate_file(args.trajectory, args.cell, dict(args.edits), recorded_edits=args.recorded_edits)
    print(report_json(report) if args.json else report_text(report))
    return 0 if report.ok else 1


def main(argv: list[str] | None = None) -> int:
    try:
        return _run(build_parser().parse_args(argv))
    except KeyboardInterrupt:  # the outputs were cleaned up on the way here
        signal.signal(signal.SIGINT, signal.SIG_IGN)  # a second Ctrl-C would print a traceback now
        print("palplan: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED


def _run(args: argparse.Namespace) -> int:
    """The command, its errors told on one line, with their exit codes (palplan.exit_codes)."""
    from palplan.progress import configure

    # a command that brings its own run function (set_defaults(run=...)) runs that
    run = getattr(args, "run", None) or _COMMANDS[args.command]
    progress = configure(quiet=getattr(args, "quiet", False))
    try:
        return run_reporting_errors(run, args)
    finally:
        progress.done()


_COMMANDS = {"plan": _plan, "validate": _validate, "export-mcap": _export_mcap, "plot": _plot, "replay": _replay,
             "settings": _settings}
