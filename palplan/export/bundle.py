"""Every file `palplan plan` writes for one plan, as bytes (written atomically by the caller)."""

from __future__ import annotations

from palplan.export.csv_file import csv_bytes
from palplan.export.json_file import as_exported, json_bytes, trajectory_document
from palplan.export.mcap_file import mcap_bytes
from palplan.pipeline import PlanResult
from palplan.plot import plot_files
from palplan.replay.page import replay_html


def plan_files(result: PlanResult, version: str) -> dict[str, bytes]:
    traj = result.trajectory
    summary = result.summary()
    document = trajectory_document(traj, result.cell, result.robot, version, summary)
    # replay and plots are made from the samples as exported, so they match what other tools read
    exported = as_exported(traj)
    files = {"trajectory.csv": csv_bytes(traj), "trajectory.json": json_bytes(document),
             "trajectory.mcap": mcap_bytes(exported, result.cell, result.robot, result.tasks, summary)}
    segments = [(s["kind"], s["start_s"], s["end_s"], s["box"]) for s in document["segments"]]
    files |= plot_files(exported, result.robot, result.cell, segments)
    files["replay.html"] = replay_html(exported, result.cell, result.robot, result.tasks, segments)
    return files
