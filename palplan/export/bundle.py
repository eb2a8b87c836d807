"""Every file `palplan plan` writes for one plan, as bytes (written atomically by the caller).

The PNG plots take as long as the rest of the export and validation together; a forked process
starts drawing them on the other core the moment the trajectory is assembled, while the parent
checks and exports it, and the parent draws what is left once it is done. Nothing is written
unless the checks pass (the caller writes the files).
"""

from __future__ import annotations

import multiprocessing
import time
from collections.abc import Callable

from palplan.cellfile.schema import Cell
from palplan.export.csv_file import csv_bytes
from palplan.export.json_file import as_exported, json_bytes, trajectory_document
from palplan.export.mcap_file import mcap_bytes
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
    """The plots of one trajectory, drawn by a forked child from the moment it starts; the parent
    joins in once it is done with its own work (result()), taking the plots not yet begun from the
    same counter. Inline where fork is not available."""

    def __init__(self, cell: Cell, robot: RobotModel, traj: Trajectory) -> None:
        self._job = (as_exported(traj), robot, cell, plot_segments(traj))
        self.drawing_s = 0.0
        self._process = None
        if "fork" not in multiprocessing.get_all_start_methods():
            return
        context = multiprocessing.get_context("fork")
        self._next = context.Value("i", 0)  # index of the next plot to draw, shared, with its lock
        self._receive, send = context.Pipe(duplex=False)
        # the child inherits the job with the fork: only the PNG bytes travel back
        self._process = context.Process(target=self._child, args=(send,), daemon=True)
        self._process.start()
        send.close()

    def _take(self) -> int | None:
        with self._next.get_lock():
            index = self._next.value
            self._next.value += 1
        return index if index < len(PLOT_NAMES) else None

    def _draw_taken(self) -> dict[str, bytes]:
        files = {}
        while (index := self._take()) is not None:
            files[PLOT_NAMES[index]] = draw_plot(PLOT_NAMES[index], *self._job)
        return files

    def _child(self, send) -> None:
        began = time.perf_counter()
        try:
            files = self._draw_taken()
            send.send((files, time.perf_counter() - began, None))
        except Exception as exc:  # reported by the parent
            send.send(({}, 0.0, f"{type(exc).__name__}: {exc}"))
        finally:
            send.close()

    def result(self) -> dict[str, bytes]:
        if self._process is None:
            began = time.perf_counter()
            files = plot_files(*self._job)
            self.drawing_s = time.perf_counter() - began
            return files
        files = self._draw_taken()
        try:
            theirs, self.drawing_s, error = self._receive.recv()
        except EOFError:
            raise RuntimeError("the plot process ended without its plots") from None
        finally:
            self._process.join()
        if error is not None:
            raise RuntimeError(f"drawing the plots failed: {error}")
        files |= theirs
        return {name: files[name] for name in PLOT_NAMES}

    def cancel(self) -> None:
        if self._process is not None and self._process.is_alive():
            self._process.kill()
            self._process.join()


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
        result.stage_seconds["plots (the other core)"] = plots.drawing_s
    result.stage_seconds["export"] = plotted - began
    result.stage_seconds["plots" if plots is None else "plots (this core, after export)"] = \
        time.perf_counter() - plotted
    return files
