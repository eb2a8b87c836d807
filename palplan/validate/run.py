"""Validate a trajectory against a cell: structure first, then every physical and task check."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from palplan.cellfile.load import cell_sha256, load_cell
from palplan.cellfile.pattern import BoxTask, box_tasks, boxes_per_pallet, pallets_in
from palplan.cellfile.schema import Cell
from palplan.errors import CellError, TrajectoryReadError
from palplan.export.csv_file import COLUMNS
from palplan.robot.kinematics import tool_poses
from palplan.robot.model import RobotModel, load_robot
from palplan.types import Trajectory
from palplan.validate.checks import CheckResult, all_checks
from palplan.validate.derivatives import fd_acceleration, fd_velocity
from palplan.validate.derive import events_from_box_column, scene_segments
from palplan.validate.read import MINIMAL_COLUMNS, POSITION_COLUMNS, RawTrajectory, read_trajectory
from palplan.work_limits import MAX_BOXES, MAX_PALLETS

PERIOD_TOLERANCE_S = 1e-6
START_TOLERANCE_S = 1e-12  # t[0] this near 0 is 0
POSITION_MARGIN_RAD = 1.0  # a position beyond its joint's range by more than this is no robot's: the file is broken
MAX_BOX_CHANGES = 2 * MAX_BOXES  # changes of one box column: a grasp and a release for every box palplan checks
DERIVATIVE_COLUMNS = list(COLUMNS[7:19])
MAX_PATH_CHARS = 4096  # the longest recorded cell path followed (Linux's PATH_MAX)


@dataclass
class ValidationReport:
    trajectory_path: str
    cell_path: str
    samples: int
    duration: float
    checks: list[CheckResult]
    skipped: str = ""
    cell_edits: dict = field(default_factory=dict)  # every field set for this check (recorded and given)
    recorded_edits: dict | None = None  # those recorded with the plan, when applied (--recorded-edits)
    given_edits: dict = field(default_factory=dict)  # those given for this check (--set)
    notes: list[str] = field(default_factory=list)  # what the reader and the cell's record said

    @property
    def ok(self) -> bool:
        return all(c.ok for c in self.checks) and not self.skipped


@dataclass(frozen=True)
class TrajectoryCell:
    """The cell a trajectory is checked (or drawn) with, how it was chosen, and what was noticed
    on the way: the cell file differing from the one the plan was made with, a broken record."""

    cell: Cell
    recorded_edits: dict | None  # applied from the plan's record; None when not asked to
    given_edits: dict
    notes: tuple[str, ...]


# --- structure ----------------------------------------------------------------------------------

def structure_checks(raw: RawTrajectory, cell: Cell, robot: RobotModel) -> list[CheckResult]:
    """The file as a trajectory, before any physical check: each of these bounds what the
    others may take (samples, boxes, pallets, how far positions are from any robot's)."""
    with np.errstate(over="ignore", invalid="ignore"):  # steps between huge times overflow to inf: reported
        return _structure_checks(raw, cell, robot)


def _structure_checks(raw: RawTrajectory, cell: Cell, robot: RobotModel) -> list[CheckResult]:
    results = [_columns_check(raw.header), _numbers_check(raw)]
    t = raw.column("t")
    if t is None or len(t) < 2 or not np.all(np.isfinite(t)):
        why = ("no time column" if t is None else "fewer than two samples" if len(t) < 2
               else "a time that is no finite number")
        results.append(CheckResult("structure: time", False, math.nan, 0.0, "s", why, "from 0, strictly increasing"))
        return results
    results += [_time_check(raw, t), _period_check(t, cell.motion.sample_period)]
    box = raw.column("box")
    if box is not None and np.all(np.isfinite(box)):
        results.append(_box_check(raw, box, cell))
    positions = [raw.column(c) for c in POSITION_COLUMNS]
    if all(p is not None and np.all(np.isfinite(p)) for p in positions):
        results.append(_positions_check(raw, np.column_stack(positions), robot))
    return results


def _columns_check(header: list[str]) -> CheckResult:
    """The contract's columns, or t,q1..q6 and perhaps box; what is missing or extra named."""
    accepted = header in (list(COLUMNS), MINIMAL_COLUMNS, MINIMAL_COLUMNS + ["box"])
    derived = not any(c in header for c in DERIVATIVE_COLUMNS)
    expected = MINIMAL_COLUMNS + (["box"] if "box" in header else []) if derived else list(COLUMNS)
    missing = [c for c in expected if c not in header]
    extra = [c for c in header if c not in expected]
    if accepted:
        detail = "-"
    elif missing:
        detail = f"missing column{'s' if len(missing) > 1 else ''} {', '.join(missing[:6])}"
    elif extra:
        detail = f"unexpected column{'s' if len(extra) > 1 else ''} {', '.join(extra[:6])[:120]}"
    else:
        detail = f"columns out of order or repeated: {','.join(header)[:120]}"
    return CheckResult("structure: columns", accepted, float(len(missing)), 0.0, "missing", detail,
                       "the CSV contract, or t,q1..q6 (and box)")


def _numbers_check(raw: RawTrajectory) -> CheckResult:
    detail = raw.problems[0] if raw.problems else "-" if raw.samples else "no samples"
    return CheckResult("structure: numbers", not raw.problem_count and raw.samples > 0, float(raw.problem_count),
                       0.0, "bad rows", detail[:200], "every row complete, every value a finite number")


def _time_check(raw: RawTrajectory, t: np.ndarray) -> CheckResult:
    backwards = np.flatnonzero(np.diff(t) <= 0)
    starts = bool(abs(t[0]) <= START_TOLERANCE_S)
    if not starts:
        where = f"t[0] = {t[0]:.6g} s"
    elif backwards.size:
        k = int(backwards[0])
        where = f"{raw.row_label(k + 1)}: t goes from {_seconds(t[k])} to {_seconds(t[k + 1])} s"
    else:
        where = "-"
    return CheckResult("structure: time", starts and backwards.size == 0, float(t[0]), 0.0, "s", where,
                       "from 0, strictly increasing")


def _period_check(t: np.ndarray, period: float) -> CheckResult:
    steps = np.diff(t)
    deviation = np.abs(steps - period)
    k = int(np.argmax(deviation))
    ok = bool(deviation[k] <= PERIOD_TOLERANCE_S)
    return CheckResult("structure: sample period", ok, float(steps[k]), period, "s",
                       "-" if ok else f"between t={_seconds(t[k])} and {_seconds(t[k + 1])} s",
                       f"every step {period} s within {PERIOD_TOLERANCE_S} s (no gaps)")


def _box_check(raw: RawTrajectory, box: np.ndarray, cell: Cell) -> CheckResult:
    """-1 or a box index, no more boxes nor pallets than palplan checks, and no more changes than
    a grasp and a release of each: the scenes and the tasks follow from this column."""
    per_pallet = boxes_per_pallet(cell)
    box_limit = min(MAX_BOXES, MAX_PALLETS * per_pallet)
    tolerance = (f"-1 or a box index 0, 1, ... ({per_pallet} per pallet) below {box_limit} "
                 f"(palplan checks {MAX_PALLETS} pallets, {MAX_BOXES} boxes at most)")
    bad = np.flatnonzero((box != np.round(box)) | (box < -1) | (box >= box_limit))
    if bad.size:
        k = int(bad[0])
        value = box[k]
        reason = (f", {math.floor(value) // per_pallet + 1:.0f} pallets of {per_pallet} boxes"
                  if value >= box_limit and value == np.round(value) else "")
        return CheckResult("structure: box column", False, float(bad.size), 0.0, "bad values",
                           f"{raw.row_label(k)}: box = {value:g}{reason}", tolerance)
    changes = int(np.count_nonzero(np.diff(box)))
    if changes > MAX_BOX_CHANGES:
        return CheckResult("structure: box column", False, float(changes), float(MAX_BOX_CHANGES), "changes",
                           f"the box column changes {changes} times", tolerance)
    return CheckResult("structure: box column", True, 0.0, 0.0, "bad values", "-", tolerance)


def _positions_check(raw: RawTrajectory, q: np.ndarray, robot: RobotModel) -> CheckResult:
    """Positions within the joints' ranges plus POSITION_MARGIN_RAD: beyond that a file is no
    robot's motion, and the physical checks (the clearance's subdivision above all) are not run
    on it. A position just outside the range is the joint position check's to report."""
    over = np.maximum(q - robot.upper, robot.lower - q)
    k, j = np.unravel_index(int(np.argmax(over)), over.shape)
    ok = bool(over[k, j] <= POSITION_MARGIN_RAD)
    where = "-" if ok else (f"{raw.row_label(int(k))}: q{j + 1} = {q[k, j]:.6g} rad, outside "
                            f"{robot.joint_names[j]}'s [{robot.lower[j]:.4g}, {robot.upper[j]:.4g}]")
    return CheckResult("structure: positions", ok, float(over[k, j]), POSITION_MARGIN_RAD, "rad", where,
                       f"within each joint's range plus {POSITION_MARGIN_RAD} rad")


def _seconds(value: float) -> str:
    return f"{value:.6f}" if abs(value) < 1e6 else f"{value:.6g}"


# --- the trajectory -----------------------------------------------------------------------------

def trajectory_from_raw(raw: RawTrajectory, robot: RobotModel, cell: Cell,
                        tasks: list[BoxTask]) -> tuple[Trajectory, bool, np.ndarray]:
    """The trajectory, whether the file stores its derivatives, and its samples' tool poses."""
    t = raw.column("t")
    q = np.column_stack([raw.column(c) for c in POSITION_COLUMNS])
    h = cell.motion.sample_period
    stored = all(c in raw.header for c in DERIVATIVE_COLUMNS)
    if stored:
        qd = np.column_stack([raw.column(c) for c in COLUMNS[7:13]])
        qdd = np.column_stack([raw.column(c) for c in COLUMNS[13:19]])
    else:
        qd, qdd = fd_velocity(q, h), fd_acceleration(q, h)
    box_column = raw.column("box")
    box = np.full(len(t), -1, dtype=int) if box_column is None else box_column.astype(int)
    events = events_from_box_column(robot, cell, t, q, box)
    poses = tool_poses(robot, q)
    segments = scene_segments(robot, cell, tasks, t, q, box, poses)
    return Trajectory(times=t, positions=q, velocities=qd, accelerations=qdd, box=box,
                      events=tuple(events), segments=tuple(segments)), stored, poses


def job_tasks(raw: RawTrajectory, cell: Cell) -> list[BoxTask]:
    """The boxes the file's box column asks for (after the structure check has bounded it)."""
    box = raw.column("box")
    return checked_tasks(cell, box)


def checked_tasks(cell: Cell, box: np.ndarray | None) -> list[BoxTask]:
    """The boxes a trajectory is checked with: the pallets its box column fills, and in a
    production shift one more (the belt runs on: a box waits at the pick at the end too)."""
    pallets = 1 if box is None else pallets_in(box, cell)
    return box_tasks(cell, pallets + (1 if cell.production is not None else 0))


def check_trajectory(robot: RobotModel, cell: Cell, traj: Trajectory, stored: bool = True) -> list[CheckResult]:
    """All checks of an in-memory trajectory, with events and scenes derived from its samples."""
    tasks = checked_tasks(cell, traj.box)
    poses = tool_poses(robot, traj.positions)  # once, for the scenes, the box and the lines
    derived = Trajectory(times=traj.times, positions=traj.positions, velocities=traj.velocities,
                         accelerations=traj.accelerations, box=traj.box,
                         events=tuple(events_from_box_column(robot, cell, traj.times, traj.positions, traj.box)),
                         segments=tuple(scene_segments(robot, cell, tasks, traj.times, traj.positions, traj.box,
                                                       poses)))
    return all_checks(robot, cell, derived, tasks, stored, poses)


# --- the cell -----------------------------------------------------------------------------------

def resolve_cell(raw: RawTrajectory, cell_path: str | None, record: dict, notes: list[str]) -> str:
    """--cell, else the cell recorded in the JSON (or in a CSV's sibling trajectory.json): `record`,
    as recorded_cell reads it."""
    if cell_path:
        return cell_path
    recorded = record.get("file")
    if not isinstance(recorded, str) or not recorded:
        why = f" ({notes[-1]})" if notes else ""
        raise TrajectoryReadError(f"{raw.path}: cell.file: no cell recorded with it{why}; name one with --cell")
    if "\0" in recorded or len(recorded) > MAX_PATH_CHARS:
        raise TrajectoryReadError(f"{raw.path}: cell.file: not a path ({len(recorded)} characters"
                                  f"{', a NUL among them' if chr(0) in recorded else ''}); name a cell with --cell")
    # recorded as given to `palplan plan`: relative to where it ran, which is often a parent
    # of the output folder
    for base in [Path.cwd(), *Path(raw.path).resolve().parents]:
        if _exists(base / recorded):
            return str(base / recorded) if base != Path.cwd() else str(recorded)
    return str(recorded)


def _exists(path: Path) -> bool:
    """Whether a path names a file; a name the system refuses (too long) names none."""
    try:
        return path.exists()
    except OSError:
        return False


def resolve_edits(raw: RawTrajectory, edits: dict | None, record: dict,
                  recorded_edits: bool) -> tuple[dict | None, dict]:
    """The edits recorded with the plan, when asked for (`palplan plan --set`, --optimise; else
    None: the cell file is checked as it is), and every edit to apply: those, then `edits`
    (--set) on top."""
    if not recorded_edits:
        return None, dict(edits or {})
    if not record:
        raise TrajectoryReadError(f"{raw.path}: cell.edits: --recorded-edits asks for the edits recorded with "
                                  "the plan, and no cell is recorded with it (a CSV's is in the .json beside it)")
    recorded = record.get("edits", {})
    if not isinstance(recorded, dict):
        raise TrajectoryReadError(f"{raw.path}: cell.edits: must be a table of fields and values")
    return dict(recorded), {**recorded, **(edits or {})}


def load_trajectory_cell(raw: RawTrajectory, cell_path: str | None, edits: dict | None = None,
                         recorded_edits: bool = False) -> TrajectoryCell:
    """The cell a trajectory is read and checked with (resolve_cell, resolve_edits), and notes:
    whether the cell file is the one the plan was made with (its recorded cell.sha256). An edit
    the cell file refuses is named as the trajectory's own when it came from its record."""
    notes = list(raw.notes)
    record = recorded_cell(raw, notes)  # read once: a CSV's is its sibling JSON, parsed
    path = resolve_cell(raw, cell_path, record, notes)
    recorded, resolved = resolve_edits(raw, edits, record, recorded_edits)
    try:
        cell = load_cell(path, resolved or None)
    except CellError as error:
        if error.field not in set(recorded or {}) - set(edits or {}):
            raise
        raise CellError(error.path, error.field,
                        f"{error.reason} (an edit recorded with {raw.path} when it was planned; --cell, or "
                        "validate without --recorded-edits, takes the cell file as it is)") from None
    notes += hash_notes(cell, record, recorded is not None)
    return TrajectoryCell(cell, recorded, dict(edits or {}), tuple(notes))


def recorded_cell(raw: RawTrajectory, notes: list[str]) -> dict:
    """The cell recorded in the JSON's metadata, or in a CSV's sibling trajectory.json ({} if
    none). A sibling that cannot be read is not used, and said in `notes`."""
    metadata = raw.metadata
    if metadata is None:
        sibling = Path(raw.path).with_suffix(".json")
        if _exists(sibling) and sibling.is_file():
            try:
                metadata = read_trajectory(str(sibling)).metadata
            except TrajectoryReadError as error:
                notes.append(f"the cell record beside it is not used: {error}")
    cell = metadata.get("cell") if isinstance(metadata, dict) else None
    if metadata is not None and not isinstance(cell, dict):
        notes.append("its cell record (cell) is missing or not a table: not used")
    return cell if isinstance(cell, dict) else {}


def hash_notes(cell: Cell, record: dict, recorded_applied: bool) -> list[str]:
    """What the recorded cell.sha256 says of the cell file: the same as the plan's, other edits
    than the plan's, or another file."""
    if not record:
        return []
    recorded_hash = record.get("sha256")
    if not isinstance(recorded_hash, str):
        return ["no cell.sha256 is recorded with the plan: the cell file cannot be compared with the plan's"]
    if cell.sha256 == recorded_hash:
        return []
    plan_edits = record.get("edits") if isinstance(record.get("edits"), dict) else {}
    if plan_edits != dict(cell.edits) and cell_hash(cell.path, plan_edits) == recorded_hash:
        if recorded_applied or not plan_edits:
            return []  # the same file; the edits given with --set make the difference
        shown = ", ".join(f"{k}={v!r}" for k, v in sorted(plan_edits.items()))
        return [f"the plan was made with edits not applied here: {shown} (--recorded-edits applies them)"]
    return [f"the cell file differs from the one the plan was made with (its sha256 is not the recorded "
            f"cell.sha256 {recorded_hash[:12]}...)"]


def cell_hash(path: str, edits: dict) -> str | None:
    """The hash a cell file would have with these edits (load.cell_sha256); None if unreadable."""
    try:
        return cell_sha256(Path(path).read_bytes(), edits)
    except OSError:
        return None


# --- the command --------------------------------------------------------------------------------

def validate_file(trajectory_path: str, cell_path: str | None = None, edits: dict | None = None,
                  recorded_edits: bool = False) -> ValidationReport:
    """Against `cell_path` (else the recorded cell) as it is, with `edits` of its fields, and
    with the edits recorded with the plan first if `recorded_edits` (resolve_edits). Raises
    TrajectoryReadError or CellError when the files cannot be read (exit 2)."""
    raw = read_trajectory(trajectory_path)
    chosen = load_trajectory_cell(raw, cell_path, edits, recorded_edits)
    cell = chosen.cell
    robot = load_robot(cell)
    structure = structure_checks(raw, cell, robot)

    def report(checks: list[CheckResult], duration: float, skipped: str = "") -> ValidationReport:
        return ValidationReport(trajectory_path, cell.path, raw.samples, duration, checks, skipped=skipped,
                                cell_edits=dict(cell.edits), recorded_edits=chosen.recorded_edits,
                                given_edits=chosen.given_edits, notes=list(chosen.notes))

    if not all(c.ok for c in structure):
        return report(structure, 0.0, skipped="the other checks need a sound structure")
    tasks = job_tasks(raw, cell)
    traj, stored, poses = trajectory_from_raw(raw, robot, cell, tasks)
    return report(structure + all_checks(robot, cell, traj, tasks, stored, poses), float(traj.times[-1]))


__all__ = ["CellError", "ValidationReport", "check_trajectory", "validate_file"]
