"""Validate a trajectory against a cell: structure first, then every physical and task check."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from palplan.cellfile.load import load_cell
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
from palplan.validate.read import POSITION_COLUMNS, RawTrajectory, read_trajectory

PERIOD_TOLERANCE_S = 1e-6
MINIMAL_COLUMNS = ["t", *POSITION_COLUMNS]


@dataclass
class ValidationReport:
    trajectory_path: str
    cell_path: str
    samples: int
    duration: float
    checks: list[CheckResult]
    skipped: str = ""
    cell_edits: dict = field(default_factory=dict)  # the cell's fields set for this check (resolve_edits)

    @property
    def ok(self) -> bool:
        return all(c.ok for c in self.checks) and not self.skipped


def structure_checks(raw: RawTrajectory, cell: Cell) -> list[CheckResult]:
    header = raw.header
    missing = [c for c in MINIMAL_COLUMNS if c not in header]
    full = header == list(COLUMNS)
    accepted = full or header in (MINIMAL_COLUMNS, MINIMAL_COLUMNS + ["box"])
    detail = (f"missing {', '.join(missing)}" if missing else
              "-" if accepted else f"header {','.join(header)[:120]}")
    results = [CheckResult("structure: columns", accepted, float(len(missing)), 0.0, "missing", detail,
                           "the CSV contract, or t,q1..q6 (and box)")]
    results.append(CheckResult("structure: numbers", not raw.problems and bool(raw.rows), float(len(raw.problems)),
                               0.0, "bad rows", (raw.problems[0] if raw.problems else
                                                 "-" if raw.rows else "no samples")[:200],
                               "every row complete, every value a finite number"))
    t = raw.column("t")
    if t is None or len(t) < 2 or not np.all(np.isfinite(t)):
        results.append(CheckResult("structure: time", False, math.nan, 0.0, "s", "no usable time column",
                                   "from 0, strictly increasing"))
        return results
    steps = np.diff(t)
    backwards = np.flatnonzero(steps <= 0)
    time_ok = abs(t[0]) <= 1e-12 and backwards.size == 0
    where = (f"t[0] = {t[0]:.6g} s" if abs(t[0]) > 1e-12 else
             f"row {backwards[0] + 3}: t goes from {t[backwards[0]]:.6f} to {t[backwards[0] + 1]:.6f} s"
             if backwards.size else "-")
    results.append(CheckResult("structure: time", time_ok, float(t[0]), 0.0, "s", where,
                               "from 0, strictly increasing"))
    period = cell.motion.sample_period
    deviation = np.abs(steps - period)
    k = int(np.argmax(deviation))
    results.append(CheckResult("structure: sample period", bool(deviation[k] <= PERIOD_TOLERANCE_S),
                               float(steps[k]), period, "s",
                               f"between t={t[k]:.6f} and {t[k + 1]:.6f} s" if deviation[k] > PERIOD_TOLERANCE_S
                               else "-", f"every step {period} s within {PERIOD_TOLERANCE_S} s (no gaps)"))
    box = raw.column("box")
    if box is not None and np.all(np.isfinite(box)):
        bad = np.flatnonzero((box != np.round(box)) | (box < -1))
        results.append(CheckResult("structure: box column", bad.size == 0, float(bad.size), 0.0, "bad values",
                                   f"row {bad[0] + 2}: box = {box[bad[0]]:g}" if bad.size else "-",
                                   f"-1 or a box index 0, 1, ... ({boxes_per_pallet(cell)} per pallet)"))
    return results


def trajectory_from_raw(raw: RawTrajectory, robot: RobotModel, cell: Cell,
                        tasks: list[BoxTask]) -> tuple[Trajectory, bool, np.ndarray]:
    """The trajectory, whether the file stores its derivatives, and its samples' tool poses."""
    t = raw.column("t")
    q = np.column_stack([raw.column(c) for c in POSITION_COLUMNS])
    h = cell.motion.sample_period
    stored = all(c in raw.header for c in COLUMNS[7:19])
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


def check_trajectory(robot: RobotModel, cell: Cell, traj: Trajectory, stored: bool = True) -> list[CheckResult]:
    """All checks of an in-memory trajectory, with events and scenes derived from its samples."""
    tasks = box_tasks(cell, pallets_in(traj.box, cell))
    poses = tool_poses(robot, traj.positions)  # once, for the scenes, the box and the lines
    derived = Trajectory(times=traj.times, positions=traj.positions, velocities=traj.velocities,
                         accelerations=traj.accelerations, box=traj.box,
                         events=tuple(events_from_box_column(robot, cell, traj.times, traj.positions, traj.box)),
                         segments=tuple(scene_segments(robot, cell, tasks, traj.times, traj.positions, traj.box,
                                                       poses)))
    return all_checks(robot, cell, derived, tasks, stored, poses)


def resolve_cell(raw: RawTrajectory, cell_path: str | None, record: dict) -> str:
    """--cell, else the cell recorded in the JSON (or in a CSV's sibling trajectory.json): `record`,
    as _recorded_cell reads it."""
    if cell_path:
        return cell_path
    recorded = record.get("file")
    if not isinstance(recorded, str) or not recorded:
        raise TrajectoryReadError(f"{raw.path}: no cell recorded with it; name one with --cell")
    # recorded as given to `palplan plan`: relative to where it ran, which is often a parent
    # of the output folder
    for base in [Path.cwd(), *Path(raw.path).resolve().parents]:
        if (base / recorded).exists():
            return str(base / recorded) if base != Path.cwd() else str(recorded)
    return str(recorded)


def resolve_edits(raw: RawTrajectory, cell_path: str | None, edits: dict | None, record: dict) -> dict:
    """The cell's edits to check against: with --cell, `edits` only (the cell named as it is);
    else those recorded with the plan (`record`: `palplan plan --set`, --optimise), then `edits` on
    top, so a plan is checked against the limits it was planned under unless told otherwise."""
    recorded = {} if cell_path else (record.get("edits") or {})
    if not isinstance(recorded, dict):
        raise TrajectoryReadError(f"{raw.path}: cell.edits is not a table of fields and values")
    return {**recorded, **(edits or {})}


def load_trajectory_cell(raw: RawTrajectory, cell_path: str | None, edits: dict | None = None) -> Cell:
    """The cell a trajectory is read and checked with (resolve_cell, resolve_edits). An edit that
    the cell file refuses is named as the trajectory's own when it came from its record."""
    record = {} if cell_path else _recorded_cell(raw)  # read once: a CSV's is its sibling JSON, parsed
    resolved = resolve_edits(raw, cell_path, edits, record)
    try:
        return load_cell(resolve_cell(raw, cell_path, record), resolved or None)
    except CellError as error:
        recorded = set(resolved) - set(edits or {})
        if error.field not in recorded:
            raise
        raise CellError(error.path, error.field,
                        f"{error.reason} (an edit recorded with {raw.path} when it was planned; "
                        "--cell checks against a file as it is)") from None


def _recorded_cell(raw: RawTrajectory) -> dict:
    """The cell recorded in the JSON's metadata, or in a CSV's sibling trajectory.json ({} if none)."""
    metadata = raw.metadata
    if metadata is None:
        sibling = Path(raw.path).with_suffix(".json")
        if sibling.exists():
            try:
                metadata = read_trajectory(str(sibling)).metadata
            except TrajectoryReadError:
                metadata = None
    cell = metadata.get("cell") if isinstance(metadata, dict) else None
    return cell if isinstance(cell, dict) else {}


def validate_file(trajectory_path: str, cell_path: str | None = None, edits: dict | None = None) -> ValidationReport:
    """Against `cell_path` (else the recorded cell), with `edits` of its fields (resolve_edits).
    Raises TrajectoryReadError or CellError when the files cannot be read (exit 2)."""
    raw = read_trajectory(trajectory_path)
    cell = load_trajectory_cell(raw, cell_path, edits)
    resolved, applied = cell.path, dict(cell.edits)
    robot = load_robot(cell)
    structure = structure_checks(raw, cell)
    count = len(raw.rows)
    if not all(c.ok for c in structure):
        return ValidationReport(trajectory_path, resolved, count, 0.0, structure,
                                skipped="the other checks need a sound structure", cell_edits=applied)
    box = raw.column("box")
    tasks = box_tasks(cell, 1 if box is None else pallets_in(box, cell))
    traj, stored, poses = trajectory_from_raw(raw, robot, cell, tasks)
    checks = structure + all_checks(robot, cell, traj, tasks, stored, poses)
    return ValidationReport(trajectory_path, resolved, count, float(traj.times[-1]), checks, cell_edits=applied)


__all__ = ["CellError", "ValidationReport", "check_trajectory", "validate_file"]
