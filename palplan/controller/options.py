"""The command-line options every controller command has (the trajectory and what it is validated
against, as `palplan validate` takes them), and a controller command run on its own, outside
palplan's command line (`python -m palplan.controller.rsi`)."""

from __future__ import annotations

import argparse
from collections.abc import Callable

from palplan.cellfile.edits import add_set_option
from palplan.option_types import whole_number

MAX_DIGITAL_OUTPUT = 4096  # the highest digital output $OUT[n] of a KR C4


def add_vacuum_output_option(command: argparse.ArgumentParser) -> None:
    """--vacuum-output N, required: the controller's $OUT the vacuum is on (no default: a wrong
    one would switch another device's output)."""
    command.add_argument("--vacuum-output", required=True, type=whole_number(1, MAX_DIGITAL_OUTPUT), metavar="N",
                         help=f"the digital output $OUT[N] that holds the vacuum (1-{MAX_DIGITAL_OUTPUT})")


def add_trajectory_options(command: argparse.ArgumentParser, trajectory_help: str) -> None:
    """TRAJECTORY, --cell, --set and --recorded-edits: the trajectory, validated as `palplan validate`
    would validate it with the same options before anything is made of it."""
    command.add_argument("trajectory", help=trajectory_help)
    command.add_argument("--cell", help="cell description to validate against (default: the one recorded "
                                        "with the trajectory)")
    add_set_option(command, "set a field of the cell for the validation, as palplan validate --set "
                            "(e.g. --set motion.tilt_max_deg=1.5)")
    command.add_argument("--recorded-edits", action="store_true",
                         help="validate with the edits recorded with the plan (its `palplan plan --set`), "
                              "as palplan validate --recorded-edits")


def run_alone(prog: str, define: Callable[[argparse.ArgumentParser], None], argv: list[str] | None) -> int:
    """The command that `define` adds its arguments and its run (set_defaults(run=...)) to, as a
    program of its own named `prog`: its exit code."""
    parser = argparse.ArgumentParser(prog=prog)
    define(parser)
    args = parser.parse_args(argv)
    return args.run(args)
