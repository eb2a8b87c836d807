"""Load any trajectory file palplan can read, with its cell, for export and plotting."""

from __future__ import annotations

from dataclasses import dataclass

from palplan.cellfile.pattern import BoxTask, box_tasks, pallets_in
from palplan.cellfile.schema import Cell
from palplan.errors import TrajectoryReadError
from palplan.robot.model import RobotModel, load_robot
from palplan.types import Trajectory
from palplan.validate.read import read_trajectory
from palplan.validate.run import load_trajectory_cell, structure_checks, trajectory_from_raw


@dataclass
class LoadedTrajectory:
    cell: Cell
    robot: RobotModel
    tasks: list[BoxTask]
    trajectory: Trajectory
    segments: list[tuple[str, float, float, int]]  # (kind, start, end, box): the file's own, or held/free
    metadata: dict | None


def load_trajectory_file(path: str, cell_path: str | None = None) -> LoadedTrajectory:
    """With `cell_path`, else the recorded cell and its recorded edits (validate.run.resolve_edits).
    Raises TrajectoryReadError when the file is not a sound trajectory (run `palplan validate`)."""
    raw = read_trajectory(path)
    cell = load_trajectory_cell(raw, cell_path)
    robot = load_robot(cell)
    broken = [c for c in structure_checks(raw, cell) if not c.ok]
    if broken:
        raise TrajectoryReadError(f"{path}: {broken[0].name} fails ({broken[0].where}); see palplan validate")
    box = raw.column("box")
    tasks = box_tasks(cell, 1 if box is None else pallets_in(box, cell))
    traj, _, _ = trajectory_from_raw(raw, robot, cell, tasks)
    recorded = (raw.metadata or {}).get("segments")
    if isinstance(recorded, list) and recorded:
        segments = [(str(s["kind"]), float(s["start_s"]), float(s["end_s"]), int(s.get("box", -1)))
                    for s in recorded]
    else:
        segments = [(s.kind, s.start, s.end, s.box) for s in traj.segments]
    return LoadedTrajectory(cell, robot, tasks, traj, segments, raw.metadata)
