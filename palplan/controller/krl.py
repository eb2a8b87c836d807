"""`palplan export-krl TRAJECTORY --out DIR`: a KRL program that replays a validated plan on the KUKA
controller with no PC attached, with a report of how closely it follows the plan (docs/krl.md).

DIR receives NAME.src and NAME.dat (the main module), NAME_01.src/.dat ... when the program is
split, and NAME_report.json, written together as a set of files among others in DIR
(atomic.files_output): staged first and all moved into place at the end, so a run that fails
leaves the folder as it was; sub-modules of the same name that an earlier, longer export left are
removed once the new ones are in.
"""

from __future__ import annotations

import argparse
import json
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from palplan.cellfile.schema import Cell
from palplan.controller.krl_grammar import KrlSyntaxError, ParsedFile, parse_krl
from palplan.controller.krl_model import Deviation, corner_bound, motion_time, path_deviation
from palplan.controller.krl_program import (
    MAX_PERCENT,
    MIN_PERCENT,
    Controller,
    KrlExportError,
    KrlProgram,
    build_program,
)
from palplan.controller.krl_text import (
    MAX_LINES_PER_MODULE,
    MAX_NAME_CHARS,
    MODULE_NUMBER_DIGITS,
    Module,
    check_name,
    program_modules,
)
from palplan.controller.krl_vias import DEFAULT_TOLERANCE_DEG, DEFAULT_TOLERANCE_MM, Tolerance
from palplan.controller.options import add_trajectory_options, add_vacuum_output_option
from palplan.controller.source import checked_trajectory
from palplan.exit_codes import EXIT_OK, reports_errors
from palplan.export.atomic import files_output
from palplan.option_types import positive_number, six_positive_numbers, whole_number
from palplan.robot.model import RobotModel
from palplan.trajectory.load import LoadedTrajectory

DEFAULT_APPROXIMATION_PCT = 50  # $APO.CPTP: half the machine's approximation distance
MIN_LINES_PER_MODULE = 100  # --max-lines below this would leave no room for a motion after the preamble
MAX_LINES_OPTION = 10**6  # --max-lines above this is a mistake, not a controller's file
NAME_PREFIX = "pal_"  # the default module name: this and the cell's name
REPORT_SUFFIX = "_report.json"


@dataclass(frozen=True)
class KrlOptions:
    vacuum_output: int
    name: str | None = None
    tolerance: Tolerance = Tolerance(DEFAULT_TOLERANCE_DEG, DEFAULT_TOLERANCE_MM)
    approximation_pct: int = DEFAULT_APPROXIMATION_PCT
    max_lines: int = MAX_LINES_PER_MODULE
    controller_velocity_deg_s: tuple[float, ...] | None = None  # default: the cell's velocity limits
    controller_acceleration_deg_s2: tuple[float, ...] | None = None  # default: the cell's acceleration limits


@dataclass(frozen=True)
class KrlExport:
    name: str
    modules: list[Module]
    report: dict
    summary: list[str]  # the lines printed and written at the head of the main .src

    def files(self) -> dict[str, bytes]:
        out = {}
        for module in self.modules:
            out[f"{module.name}.src"] = module.src.encode()
            out[f"{module.name}.dat"] = module.dat.encode()
        out[f"{self.name}{REPORT_SUFFIX}"] = (json.dumps(self.report, indent=2) + "\n").encode()
        return out


# --- the command ---------------------------------------------------------------------------------

def add_krl_command(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """The `export-krl` sub-command, its run function in set_defaults(run=...)."""
    command = subparsers.add_parser(
        "export-krl", help="write a KRL program (.src/.dat) that replays a trajectory on the KUKA controller",
        description="Write a KRL program that replays a validated palplan trajectory with PTP motions "
                    "(C_PTP) through axis positions chosen from its samples, with the vacuum switched at "
                    "each grasp and release; prints and writes how closely it follows the plan.")
    command.add_argument("--out", required=True, help="folder for NAME.src/.dat, its sub-modules and NAME_report.json")
    add_trajectory_options(command, "palplan trajectory JSON or CSV (a CSV needs --cell or its JSON beside it)")
    add_vacuum_output_option(command)
    command.add_argument("--name", help=f"module name, at most {MAX_NAME_CHARS} characters with its sub-modules' "
                                        f"suffix (default: {NAME_PREFIX}<cell name>)")
    command.add_argument("--tolerance-deg", type=positive_number, default=DEFAULT_TOLERANCE_DEG,
                         help="a via is added where an axis departs from the written line by more "
                              f"(default: {DEFAULT_TOLERANCE_DEG})")
    command.add_argument("--tolerance-mm", type=positive_number, default=DEFAULT_TOLERANCE_MM,
                         help="a via is added where the tool departs from the written line's by more "
                              f"(default: {DEFAULT_TOLERANCE_MM})")
    command.add_argument("--approximation", type=whole_number(MIN_PERCENT, MAX_PERCENT),
                         default=DEFAULT_APPROXIMATION_PCT, metavar="PCT",
                         help=f"$APO.CPTP for the C_PTP points (default: {DEFAULT_APPROXIMATION_PCT})")
    command.add_argument("--max-lines", type=whole_number(MIN_LINES_PER_MODULE, MAX_LINES_OPTION),
                         default=MAX_LINES_PER_MODULE,
                         help=f"lines of one .src before the program is split (default: {MAX_LINES_PER_MODULE})")
    command.add_argument("--controller-velocity", type=six_positive_numbers, metavar="A1,..,A6",
                         help="the controller's axis velocities at 100 %% $VEL_AXIS, deg/s (default: the "
                              "cell's velocity limits)")
    command.add_argument("--controller-acceleration", type=six_positive_numbers, metavar="A1,..,A6",
                         help="the controller's axis accelerations at 100 %% $ACC_AXIS, deg/s^2 (default: "
                              "the cell's acceleration limits)")
    command.set_defaults(run=run_export_krl)
    return command


@reports_errors()
def run_export_krl(args: argparse.Namespace) -> int:
    """The command: the export written, its summary printed; a bad input or output one line on
    stderr and exit 2, nothing written."""
    options = KrlOptions(vacuum_output=args.vacuum_output, name=args.name,
                         tolerance=Tolerance(args.tolerance_deg, args.tolerance_mm),
                         approximation_pct=args.approximation, max_lines=args.max_lines,
                         controller_velocity_deg_s=args.controller_velocity,
                         controller_acceleration_deg_s2=args.controller_acceleration)
    loaded = checked_trajectory(args.trajectory, args.cell, dict(args.edits), args.recorded_edits)
    export = export_krl(loaded, args.trajectory, options)
    out = Path(args.out)
    with files_output(out) as write:
        write(export.files(), remove=stale_modules(out, export))
    print("\n".join(export.summary))
    print(f"palplan: wrote {', '.join(export.files())} into {out}/")
    return EXIT_OK


# --- the export ----------------------------------------------------------------------------------

def export_krl(loaded: LoadedTrajectory, source: str, options: KrlOptions) -> KrlExport:
    """The modules and the report for a checked trajectory; KrlExportError where the program would
    leave the cell's limits or its names KRL's."""
    robot, cell, traj = loaded.robot, loaded.cell, loaded.trajectory
    name = options.name or default_name(cell.name)
    modules_needed = 1 + len(traj.events)  # more sub-modules than motions are never needed
    check_name(name, "--name", 1 + max(MODULE_NUMBER_DIGITS, len(str(modules_needed))))
    controller = controller_maxima(robot, options)
    program = build_program(robot, traj, cell.robot.home, cell.motion.line_tolerance, options.tolerance,
                            controller, options.vacuum_output, options.approximation_pct)
    report = program_report(robot, cell, loaded, source, program, controller, options, name)
    summary = summary_lines(report)
    comments = [f"; {line}" for line in summary]
    modules = program_modules(program, name, comments, options.max_lines)
    report["modules"] = [m.name for m in modules]
    check_written(modules, program, robot, controller)
    return KrlExport(name, modules, report, summary)


def default_name(cell_name: str) -> str:
    """pal_<cell name>, every character outside KRL's names as _, short enough for the sub-modules' suffix."""
    cleaned = re.sub(r"[^A-Za-z0-9_]", "_", cell_name)
    room = MAX_NAME_CHARS - len(NAME_PREFIX) - 1 - MODULE_NUMBER_DIGITS - 1  # _NN, and a third digit
    return NAME_PREFIX + cleaned[:room]


def controller_maxima(robot: RobotModel, options: KrlOptions) -> Controller:
    velocity = (robot.velocity_limit if options.controller_velocity_deg_s is None
                else np.radians(options.controller_velocity_deg_s))
    acceleration = (robot.acceleration_limit if options.controller_acceleration_deg_s2 is None
                    else np.radians(options.controller_acceleration_deg_s2))
    return Controller(np.asarray(velocity, dtype=float), np.asarray(acceleration, dtype=float))


# --- the report ----------------------------------------------------------------------------------

def program_report(robot: RobotModel, cell: Cell, loaded: LoadedTrajectory, source: str, program: KrlProgram,
                   controller: Controller, options: KrlOptions, name: str) -> dict:
    """How closely the program follows the plan, by krl_model's model: durations and path deviation."""
    traj = loaded.trajectory
    pieces, corners, rows = [], [], []
    blended_total, stops_total = 0.0, 0.0
    for motion in program.motions:
        blended, stops = estimated_motion_s(robot, controller, motion.start_degrees,
                                            [(m.degrees, m.velocity_pct, m.acceleration_pct) for m in motion.moves])
        blended_total += blended + motion.dwell_s
        stops_total += stops + motion.dwell_s
        previous_sample, previous = motion.first_sample, motion.start_degrees
        written = [np.radians(motion.start_degrees)]
        for move in motion.moves:
            pieces.append((previous_sample, move.sample, np.radians(previous), np.radians(move.degrees)))
            previous_sample, previous = move.sample, move.degrees
            written.append(np.radians(move.degrees))
        corners.append(written)
        rows.append({"motion": motion.number, "label": motion.label, "points": len(motion.moves),
                     "plan_s": round(motion.plan_s, 3), "estimate_s": round(blended, 3),
                     "exact_stops_s": round(stops, 3), "dwell_s": motion.dwell_s})
    deviation: Deviation = path_deviation(robot, traj.times, traj.positions, pieces)
    corner_deg, corner_mm = corner_bound(robot, corners)
    return {
        "format": "palplan-krl-report", "format_version": 1, "module": name,
        "source": {"trajectory": source, "cell": cell.name, "cell_file": cell.path, "notes": loaded.notes},
        "method": {
            "points": "rest poses, tops of the vertical lines, and Douglas-Peucker vias in joint space",
            "via_tolerance_deg": options.tolerance.degrees, "via_tolerance_mm": options.tolerance.millimetres,
            "motion": "PTP to AXIS points, C_PTP between rests, exact stop at each rest",
            "approximation_pct": program.approximation_pct,
            "controller_velocity_deg_s": [round(float(v), 3) for v in np.degrees(controller.velocity)],
            "controller_acceleration_deg_s2": [round(float(a), 3) for a in np.degrees(controller.acceleration)],
            "vacuum_output": program.vacuum_output},
        "points": sum(len(m.moves) for m in program.motions) + 1,
        "motions": len(program.motions),
        "duration": {"plan_s": round(traj.duration, 3), "estimate_s": round(blended_total, 3),
                     "exact_stops_s": round(stops_total, 3),
                     "estimate_vs_plan_pct": round(100.0 * (blended_total / traj.duration - 1.0), 2),
                     "ptps_at_speed_cap": program.capped},
        "deviation": deviation.as_dict(robot.joint_names),
        "corner_bound": {"max_deg": dict(zip(robot.joint_names, (round(float(d), 4) for d in corner_deg))),
                         "max_mm": round(corner_mm, 3)},
        "per_motion": rows,
    }


def estimated_motion_s(robot: RobotModel, controller: Controller, start: tuple[float, ...],
                       moves: list[tuple[tuple[float, ...], tuple[int, ...], tuple[int, ...]]]) -> tuple[float, float]:
    """The model's time of one motion's PTPs (degrees and percentages as written): blended through
    its C_PTP points, and with an exact stop at every point."""
    blended, stops = 0.0, 0.0
    previous = np.radians(start)
    for j, (degrees, velocity_pct, acceleration_pct) in enumerate(moves):
        delta = np.radians(degrees) - previous
        velocity = np.asarray(velocity_pct) / 100.0 * controller.velocity
        acceleration = np.asarray(acceleration_pct) / 100.0 * controller.acceleration
        blended += motion_time(delta, velocity, acceleration, robot.jerk_limit, j == 0, j == len(moves) - 1)
        stops += motion_time(delta, velocity, acceleration, robot.jerk_limit, True, True)
        previous = np.radians(degrees)
    return blended, stops


def summary_lines(report: dict) -> list[str]:
    duration, deviation, corner = report["duration"], report["deviation"], report["corner_bound"]
    axes = " ".join(f"{v:.3f}" for v in deviation["max_deg"].values())
    corner_axes = " ".join(f"{v:.3f}" for v in corner["max_deg"].values())
    method = report["method"]
    lines = [
        f"palplan export-krl: {report['module']} from {report['source']['trajectory']} "
        f"(cell {report['source']['cell']})",
        f"  {report['points']} points in {report['motions']} motions: rest poses, line tops, vias within "
        f"{method['via_tolerance_deg']:g} deg / {method['via_tolerance_mm']:g} mm",
        f"  PTP to AXIS points, C_PTP between rests ($APO.CPTP = {method['approximation_pct']}), vacuum "
        f"$OUT[{method['vacuum_output']}]",
        f"  duration: plan {duration['plan_s']:.3f} s, model estimate {duration['estimate_s']:.3f} s "
        f"({duration['estimate_vs_plan_pct']:+.2f} %), with exact stops at every point "
        f"{duration['exact_stops_s']:.3f} s",
        f"  path deviation from the written lines: max {deviation['max_mm']:.3f} mm at the tool "
        f"(t={deviation['at_s']:.3f} s), per axis A1..A6 {axes} deg",
        f"  corner rounding (C_PTP) may add at most: {corner['max_mm']:.3f} mm, per axis {corner_axes} deg",
        "  percentages of the controller's maxima (deg/s, deg/s^2): "
        + " ".join(f"{v:g}" for v in method["controller_velocity_deg_s"]) + " / "
        + " ".join(f"{a:g}" for a in method["controller_acceleration_deg_s2"]),
    ]
    if duration["ptps_at_speed_cap"]:
        lines.append(f"  {duration['ptps_at_speed_cap']} PTPs held at the plan's peak speed or the cell's "
                     "limit, where the model would need more to keep the plan's time")
    return lines


# --- the checks of what is written ---------------------------------------------------------------

def check_written(modules: list[Module], program: KrlProgram, robot: RobotModel, controller: Controller) -> None:
    """The text parsed back: every file in the KRL subset, every PTP's point declared in its module's
    data list with the program's axes, every percentage within [1, 100] and the cell's limits, every
    axis within its range. KrlExportError naming the first that fails (a fault of the export)."""
    expected = {move.name.upper(): move.degrees for motion in program.motions for move in motion.moves}
    expected.update({m.start_name.upper(): m.start_degrees for m in program.motions})
    lower, upper = np.degrees(robot.lower), np.degrees(robot.upper)
    limits = {"$VEL_AXIS": robot.velocity_limit / controller.velocity,
              "$ACC_AXIS": robot.acceleration_limit / controller.acceleration}
    for module in modules:
        src, dat = _parsed(module.name, ".src", module.src), _parsed(module.name, ".dat", module.dat)
        for point, axes in dat.points.items():
            values = tuple(axes[f"A{i + 1}"] for i in range(robot.dof))
            if point not in expected or values != expected[point]:
                raise KrlExportError(f"{module.name}.dat: {point} is not written as planned")
            for i, value in enumerate(values):
                if not lower[i] <= value <= upper[i]:
                    raise KrlExportError(f"{module.name}.dat: {point}: A{i + 1} = {value} is outside its range")
        for statement in src.statements:
            if statement.kind == "ptp" and statement.target not in dat.points:
                raise KrlExportError(f"{module.name}.src: PTP {statement.target} has no point in {module.name}.dat")
            if statement.kind == "assign" and statement.target.split("[")[0] in limits:
                variable, index = statement.target.rstrip("]").split("[")
                share = limits[variable][int(index) - 1]
                if not (MIN_PERCENT <= statement.value <= MAX_PERCENT
                        and statement.value <= 100.0 * share * (1 + 1e-12)):
                    raise KrlExportError(f"{module.name}.src: {statement.target} = {statement.value} is beyond "
                                         "the cell's limits")


def _parsed(name: str, suffix: str, text: str) -> ParsedFile:
    try:
        return parse_krl(text)
    except KrlSyntaxError as exc:
        raise KrlExportError(f"{name}{suffix}: the export wrote text outside its KRL subset: {exc}") from None


# --- writing ---------------------------------------------------------------------------------------

def stale_modules(folder: Path, export: KrlExport) -> list[str]:
    """Sub-modules of the same name that an earlier, longer export left in `folder`: the main module
    no longer calls them."""
    pattern = re.compile(rf"{re.escape(export.name)}_\d+\.(src|dat)", re.IGNORECASE)
    if not folder.is_dir():
        return []
    written = {name.lower() for name in export.files()}
    return sorted(p.name for p in folder.iterdir() if pattern.fullmatch(p.name) and p.name.lower() not in written)
