"""Every file `palplan plan` writes for one plan, as bytes (written atomically by the caller).

The files need only the assembled trajectory, so a forked process starts making them on the other
core the moment it is assembled (the largest first: the MCAP and JSON files, then the plots), while
the parent checks it; the parent then takes what is left. Nothing is written unless the checks
pass (the caller writes the files).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from functools import cached_property

from palplan.cellfile.pattern import BoxTask
from palplan.cellfile.schema import Cell
from palplan.export.csv_file import csv_bytes
from palplan.export.json_file import exported_with_texts, json_bytes, trajectory_document
from palplan.export.mcap_file import mcap_bytes
from palplan.parallel import SharedWork
from palplan.pipeline import PlanResult, job_summary, plan
from palplan.plot import PLOT_NAMES, draw_plot
from palplan.production.plot import production_png
from palplan.replay.page import replay_html
from palplan.robot.model import RobotModel
from palplan.types import Trajectory

TRAJECTORY_FILES = ("trajectory.mcap", "trajectory.json", "trajectory.csv", "replay.html")  # the largest first
SHIFT_PLOT = "production.png"  # a production shift's queue and robot states
PLAN_FILES = frozenset(TRAJECTORY_FILES + PLOT_NAMES + (SHIFT_PLOT,))  # every file of a plan's folder


def plot_segments(traj: Trajectory) -> list[tuple]:
    """(kind, start, end, box) of every segment, as the plots and the replay page take them (times
    rounded as the JSON file has them)."""
    return [(s.kind, round(s.start, 9), round(s.end, 9), s.box) for s in traj.segments]


@dataclass(frozen=True)
class _Job:
    """What every file is made from: the samples as exported (so the files match what other
    tools read), and the job."""

    traj: Trajectory
    cell: Cell
    robot: RobotModel
    tasks: list[BoxTask]
    segments: list[tuple]
    summary: dict
    version: str

    @cached_property
    def _exported(self) -> tuple[Trajectory, list[str]]:
        # made by whichever process needs it first, after the fork: not on the parent's way to
        # the checks (0.8 s for 60 boxes)
        return exported_with_texts(self.traj)

    @property
    def exported(self) -> Trajectory:
        return self._exported[0]

    @property
    def texts(self) -> list[str]:
        """The samples' values as the CSV writes them (exported_with_texts)."""
        return self._exported[1]

    def file(self, name: str) -> bytes:
        if name == "trajectory.csv":
            return csv_bytes(self.exported, self.texts)
        if name == "trajectory.json":
            return json_bytes(trajectory_document(self.exported, self.cell, self.robot, self.version, self.summary))
        if name == "trajectory.mcap":
            return mcap_bytes(self.exported, self.cell, self.robot, self.tasks, self.summary)
        if name == "replay.html":
            return replay_html(self.exported, self.cell, self.robot, self.tasks, self.segments)
        if name == SHIFT_PLOT:
            return production_png(self.traj.timeline)
        return draw_plot(name, self.exported, self.robot, self.cell, self.segments)


class BackgroundFiles:
    """Every file of one trajectory (TRAJECTORY_FILES, then PLOT_NAMES), begun by a forked child
    the moment it is made; the parent joins in once it is done with its own work (result())."""

    def __init__(self, cell: Cell, robot: RobotModel, tasks: list[BoxTask], traj: Trajectory, version: str) -> None:
        job = _Job(traj, cell, robot, tasks, plot_segments(traj), job_summary(traj, tasks), version)
        self._names = TRAJECTORY_FILES + PLOT_NAMES + ((SHIFT_PLOT,) if traj.timeline is not None else ())
        # the plots last, begun once the checks are done: the export waits for the checks, not for them
        self._work = SharedWork(job.file, self._names, hold_from=len(TRAJECTORY_FILES))

    @property
    def shared(self) -> bool:
        return self._work.shared

    @property
    def child_s(self) -> float:
        """The child's time on them (on the other core, while the parent works)."""
        return self._work.child_seconds

    def result(self) -> tuple[dict[str, bytes], float]:
        """Name -> bytes, and when the last trajectory file (not a plot) was done (perf_counter)."""
        files = dict(zip(self._names, self._work.results()))
        return files, max(self._work.finished_at[:len(TRAJECTORY_FILES)])

    def cancel(self) -> None:
        self._work.cancel()


def planned_files(cell_path: str, pallets: int, version: str,
                  plan_fn: Callable[..., PlanResult] = plan,
                  edits: dict | None = None) -> tuple[PlanResult, dict[str, bytes]]:
    """Plan the cell (with `edits` of its fields: pipeline.plan) and make every file, alongside
    the checks. Raises what plan raises; no process making files outlives a failure."""
    holder: list[BackgroundFiles] = []
    try:
        on_assembled = lambda cell, robot, tasks, traj: holder.append(  # noqa: E731
            BackgroundFiles(cell, robot, tasks, traj, version))
        result = (plan_fn(cell_path, pallets, on_assembled=on_assembled) if edits is None
                  else plan_fn(cell_path, pallets, on_assembled=on_assembled, edits=edits))
        files = plan_files(result, version, holder[0] if holder else None)
    finally:
        for background in holder:
            background.cancel()
    return result, files


def plan_files(result: PlanResult, version: str, background: BackgroundFiles | None = None) -> dict[str, bytes]:
    """Name -> bytes; the wall time after the checks until the trajectory files are made
    ("export") and then until the PNG plots are too ("plots") is added to result.stage_seconds."""
    began = time.perf_counter()
    if background is None:
        background = BackgroundFiles(result.cell, result.robot, result.tasks, result.trajectory, version)
    files, exported = background.result()
    done = time.perf_counter()
    exported = min(max(exported, began), done)  # made while the checks ran: no export time after them
    if background.shared:
        result.stage_seconds["files (the other core)"] = background.child_s
    result.stage_seconds["export"] = exported - began
    result.stage_seconds["plots (after the export)"] = done - exported
    return files
