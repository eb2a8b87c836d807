"""Every file `palplan plan` writes for one plan, as bytes (written atomically by the caller)."""

from __future__ import annotations

import time

from palplan.export.csv_file import csv_bytes
from palplan.export.json_file import as_exported, json_bytes, trajectory_document
from palplan.export.mcap_file import mcap_bytes
from palplan.pipeline import PlanResult
from palplan.plot import plot_files
from palplan.replay.page import replay_html


def plan_files(result: PlanResult, version: str) -> dict[str, bytes]:
    """Name -> bytes; the wall time of the trajectory files ("export") and of the PNG plots
    ("plots") is added to result.stage_seconds."""
    began = time.perf_counter()
    traj = result.trajectory
    summary = result.summary()
    # every file is made from the samples as exported, so they match what other tools read
    exported = as_exported(traj)
    document = trajectory_document(exported, result.cell, result.robot, version, summary)
    files = {"trajectory.csv": csv_bytes(exported), "trajectory.json": json_bytes(document),
             "trajectory.mcap": mcap_bytes(exported, result.cell, result.robot, result.tasks, summary)}
    segments = [(s["kind"], s["start_s"], s["end_s"], s["box"]) for s in document["segments"]]
    files["replay.html"] = replay_html(exported, result.cell, result.robot, result.tasks, segments)
    plotted = time.perf_counter()
    files |= plot_files(exported, result.robot, result.cell, segments)
    result.stage_seconds["export"] = plotted - began
    result.stage_seconds["plots"] = time.perf_counter() - plotted
    return files
