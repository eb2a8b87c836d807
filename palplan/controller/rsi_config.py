"""`palplan rsi-config TRAJECTORY --out DIR --listen HOST:PORT`: the controller's side of streaming that
trajectory over RSI, written into DIR: the Ethernet configuration, the RSI context (.rsix) with the
trajectory's correction limits, and the KRL program (rsi_files renders them). The files are written
together as a set among the others in DIR (atomic.files_output): all staged, then moved into place,
so a failure leaves none half-written. `python -m palplan.controller.rsi_config` runs it alone."""

from __future__ import annotations

import argparse
import re
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from palplan import __version__
from palplan.controller.options import add_vacuum_output_option, run_alone
from palplan.controller.rsi_args import add_layout_options, add_rsi_trajectory_options, controller_address, layout
from palplan.controller.rsi_files import ControllerFiles, ethernet_config, krl_program, rsi_context
from palplan.controller.rsi_stream import RSI_CYCLE_S
from palplan.controller.rsi_xml import AXES
from palplan.exit_codes import EXIT_BAD_INPUT, EXIT_INTERRUPTED, EXIT_OK, reports_errors
from palplan.export.atomic import files_output
from palplan.option_types import non_negative_number, positive_whole_number

PROGRAM = "palplan rsi-config"  # what its lines on stderr begin with
MS_PER_S = 1000.0  # for showing seconds in milliseconds
DEFAULT_NAME = "palplan_rsi"  # the program's and the context's name
DEFAULT_MARGIN_DEG = 5.0  # deg: AxisCorr's limits this far beyond the trajectory's range (within the joints')
DEFAULT_TIMEOUT_CYCLES = 100  # answers missing in a row that stop RSI, as both drivers' contexts
KRL_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]{0,23}\Z")  # a KRL name: 24 characters at most
CONTROLLER_FOLDERS = {  # where each file goes on the controller
    "context": r"C:\KRC\ROBOTER\Config\User\Common\SensorInterface",
    "ethernet": r"C:\KRC\ROBOTER\Config\User\Common\SensorInterface",
    "program": r"KRC:\R1\Program",
}


@dataclass(frozen=True)
class CorrectionLimits:
    """AxisCorr's limits per axis, degrees from the start pose, and the trajectory's own range."""

    lower_deg: np.ndarray
    upper_deg: np.ndarray
    range_low_deg: np.ndarray  # the trajectory's smallest and largest deg(q) - deg(q0)
    range_high_deg: np.ndarray
    at_joint_limit: tuple[str, ...]  # the axes whose margin the joint's limit cut short


def correction_limits(poses_deg: np.ndarray, joint_lower_deg: np.ndarray, joint_upper_deg: np.ndarray,
                      margin_deg: float, decimals: int) -> CorrectionLimits:
    """The trajectory's range of corrections plus `margin_deg`, never beyond the joints' limits, at
    `decimals` (rounded outwards, except where a joint's limit is the bound: inwards)."""
    start = poses_deg[0]
    offsets = poses_deg - start
    low, high = offsets.min(axis=0), offsets.max(axis=0)
    scale = 10.0 ** decimals
    wanted_low, wanted_high = np.floor((low - margin_deg) * scale) / scale, np.ceil((high + margin_deg) * scale) / scale
    joint_low = np.ceil((joint_lower_deg - start) * scale) / scale
    joint_high = np.floor((joint_upper_deg - start) * scale) / scale
    cut = (wanted_low < joint_low) | (wanted_high > joint_high)
    return CorrectionLimits(np.maximum(wanted_low, joint_low), np.minimum(wanted_high, joint_high), low, high,
                            tuple(axis for axis, c in zip(AXES, cut) if c))


def add_rsi_config_command(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    command = subparsers.add_parser("rsi-config", help="write the controller's files for `palplan rsi` (Ethernet "
                                                       "configuration, RSI context, KRL program)")
    define_rsi_config_command(command)
    return command


def define_rsi_config_command(command: argparse.ArgumentParser) -> None:
    """The arguments of `rsi-config`, and its `run`."""
    command.description = ("Write the controller's side of `palplan rsi` for a trajectory: NAME_ethernet.xml "
                           "and NAME.rsix (for C:\\KRC\\ROBOTER\\Config\\User\\Common\\SensorInterface) and "
                           "NAME.src (for KRC:\\R1\\Program). Give `palplan rsi` the same --listen, --sen-type, "
                           "--vacuum-tag and --decimals.")
    command.epilog = (f"Exit codes: {EXIT_OK} written, {EXIT_BAD_INPUT} bad input or a file cannot be written "
                      f"(then none is), {EXIT_INTERRUPTED} Ctrl-C (nothing written).")
    add_rsi_trajectory_options(command)
    command.add_argument("--out", type=Path, required=True, metavar="DIR",
                         help="folder for the three files (made if missing; other files in it are kept)")
    command.add_argument("--listen", type=controller_address, required=True, metavar="IP:PORT",
                         help="the sensor PC's address and the port `palplan rsi --listen` uses: where the "
                              "controller sends (IP_NUMBER, PORT)")
    add_layout_options(command)
    command.add_argument("--name", type=_krl_name, default=DEFAULT_NAME,
                         help=f"the program's and the context's name (default: {DEFAULT_NAME})")
    command.add_argument("--margin-deg", type=non_negative_number, default=DEFAULT_MARGIN_DEG,
                         help="AxisCorr's limits this far beyond the trajectory's range of corrections, never "
                              f"beyond the joints' limits (default: {DEFAULT_MARGIN_DEG} deg)")
    add_vacuum_output_option(command)
    command.add_argument("--timeout-cycles", type=positive_whole_number, default=DEFAULT_TIMEOUT_CYCLES, metavar="N",
                         help="answers missing in a row that stop RSI, the Ethernet object's Timeout (default: "
                              f"{DEFAULT_TIMEOUT_CYCLES})")
    command.set_defaults(run=run_rsi_config)


def _krl_name(text: str) -> str:
    if not KRL_NAME.match(text):
        raise argparse.ArgumentTypeError(f"{text!r}: a KRL name is 1 to 24 letters, digits and underscores, "
                                         "not beginning with a digit")
    return text


@reports_errors(PROGRAM, interrupted="interrupted (nothing written)")
def run_rsi_config(args: argparse.Namespace) -> int:
    """`palplan rsi-config`: the exit code; errors one line on stderr."""
    from palplan.controller.source import checked_trajectory

    answer_layout = layout(args)
    loaded = checked_trajectory(args.trajectory, args.cell, dict(args.edits), args.recorded_edits, RSI_CYCLE_S)
    traj, robot = loaded.trajectory, loaded.robot
    poses = np.degrees(traj.positions)
    limits = correction_limits(poses, np.degrees(robot.lower), np.degrees(robot.upper), args.margin_deg,
                               answer_layout.decimals)
    about = (f"Written by palplan {__version__} for {Path(args.trajectory).name}: {len(traj.times)} samples every "
             f"{traj.period * MS_PER_S:g} ms ({traj.duration:.3f} s).")
    command = (f"palplan rsi {Path(args.trajectory).name} --listen {args.listen} --sen-type {answer_layout.sen_type} "
               f"--vacuum-tag {answer_layout.vacuum} --decimals {answer_layout.decimals}")
    files = ControllerFiles(args.name, args.listen.host, args.listen.port, answer_layout, poses[0].tolist(),
                            limits.lower_deg.tolist(), limits.upper_deg.tolist(), args.timeout_cycles,
                            args.vacuum_output, bool(traj.box[0] >= 0), about, command)
    texts = {files.ethernet_name: ("ethernet", ethernet_config(files)),
             files.context_name: ("context", rsi_context(files)),
             files.program_name: ("program", krl_program(files))}
    with files_output(args.out) as write:
        write({name: text.encode("utf-8") for name, (_, text) in texts.items()})
    print(f"{PROGRAM}: {args.trajectory} -> {args.out}/")
    for name, (kind, _) in texts.items():
        print(f"  {name:32} -> {CONTROLLER_FOLDERS[kind]}")
    print("  correction limits (AxisCorr, deg from the start pose; the trajectory's range in brackets):")
    for i, axis in enumerate(AXES):
        print(f"    {axis}  {files.number(limits.lower_deg[i]):>10} .. {files.number(limits.upper_deg[i]):<10} "
              f"[{files.number(limits.range_low_deg[i])} .. {files.number(limits.range_high_deg[i])}]")
    if limits.at_joint_limit:
        print(f"  the joints' limits cut the margin of {', '.join(limits.at_joint_limit)}")
    return EXIT_OK


def main(argv: list[str] | None = None) -> int:
    """`python -m palplan.controller.rsi_config TRAJECTORY --out DIR --listen IP:PORT ...`."""
    return run_alone("python -m palplan.controller.rsi_config", define_rsi_config_command, argv)


if __name__ == "__main__":
    sys.exit(main())
