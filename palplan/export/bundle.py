"""Every file `palplan plan` writes for one plan, as bytes (written atomically by the caller).

The PNG plots take as long as the rest of the export and validation together; a forked process
starts drawing them on the other core the moment the trajectory is assembled, while the parent
checks and exports it, and the parent draws what is left once it is done. Nothing is written
unless the checks pass (the caller writes the files).
"""

from __future__ import annotations

import time
from collections.abc import Callable

from palplan.cellfile.schema import Cell
from palplan.export.csv_file import csv_bytes
from palplan.export.json_file import as_exported, json_bytes, trajectory_document
from palplan.export.mcap_file import mcap_bytes
from palplan.parallel import SharedWork
from palplan.pipeline import PlanResult, plan
from palplan.plot import PLOT_NAMES, draw_plot, plot_files
from palplan.replay.page import replay_html
from palplan.robot.model import RobotModel
from palplan.types import Trajectory


def plot_segments(traj: Trajectory) -> list[tuple]:
    """(kind, start, end, box) of every segment, as the plots and the replay page take them (times
    rounded as the JSON file has them)."""
    return [(s.kind, round(s.start, 9), round(s.end, 9), s.box) for s in traj.segments]


class BackgroundPlots:
    """The plots of one trajectory, begun by a forked child the moment it is made; the parent
    joins in once it is done with its own work (result())."""

    def __init__(self, cell: Cell, robot: RobotModel, traj: Trajectory) -> None:
        job = (as_exported(traj), robot, cell, plot_segments(traj))
        self._work = SharedWork(lambda name: draw_plot(name, *job), PLOT_NAMES)

    @property
    def shared(self) -> bool:
        return self._work.shared

    @property
    def drawing_s(self) -> float:
        """The child's time on them (it draws on the other core while the parent works)."""
        return self._work.child_seconds

    def result(self) -> dict[str, bytes]:
        return dict(zip(PLOT_NAMES, self._work.results()))

    def cancel(self) -> None:
        self._work.cancel()


def planned_files(cell_path: str, pallets: int, version: str,
                  plan_fn: Callable[..., PlanResult] = plan) -> tuple[PlanResult, dict[str, bytes]]:
    """Plan the cell and make every file, the plots drawn alongside the checks and the export.
    Raises what plan raises; no plot process outlives a failure."""
    holder: list[BackgroundPlots] = []
    try:
        result = plan_fn(cell_path, pallets,
                         on_assembled=lambda cell, robot, traj: holder.append(BackgroundPlots(cell, robot, traj)))
        files = plan_files(result, version, holder[0] if holder else None)
    finally:
        for plots in holder:
            plots.cancel()
    return result, files


def plan_files(result: PlanResult, version: str, plots: BackgroundPlots | None = None) -> dict[str, bytes]:
    """Name -> bytes; the wall time of the trajectory files ("export") and of the PNG plots
    ("plots": drawing them, or waiting for the process that draws them) is added to
    result.stage_seconds."""
    began = time.perf_counter()
    traj = result.trajectory
    summary = result.summary()
    # every file is made from the samples as exported, so they match what other tools read
    exported = as_exported(traj)
    document = trajectory_document(exported, result.cell, result.robot, version, summary)
    files = {"trajectory.csv": csv_bytes(exported), "trajectory.json": json_bytes(document),
             "trajectory.mcap": mcap_bytes(exported, result.cell, result.robot, result.tasks, summary)}
    files["replay.html"] = replay_html(exported, result.cell, result.robot, result.tasks, plot_segments(traj))
    plotted = time.perf_counter()
    if plots is None:
        files |= plot_files(exported, result.robot, result.cell, plot_segments(traj))
    else:
        files |= plots.result()
    shared = plots is not None and plots.shared
    if shared:
        result.stage_seconds["plots (the other core)"] = plots.drawing_s
    result.stage_seconds["export"] = plotted - began
    result.stage_seconds["plots (this core, after export)" if shared else "plots"] = time.perf_counter() - plotted
    return files
