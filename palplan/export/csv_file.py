"""The public CSV contract: t,q1..q6,qd1..qd6,qdd1..qdd6,box (s, rad, rad/s, rad/s^2; box -1 = none)."""

from __future__ import annotations

import io

import numpy as np

from palplan.types import Trajectory

COLUMNS = (["t"] + [f"q{i}" for i in range(1, 7)] + [f"qd{i}" for i in range(1, 7)]
           + [f"qdd{i}" for i in range(1, 7)] + ["box"])


def sample_texts(traj: Trajectory) -> tuple[np.ndarray, list[str]]:
    """The samples' values, row by row in the CSV's order (t, q1..q6, qd1..qd6, qdd1..qdd6), as an
    (N, 19) array and as the texts the files carry (12 significant digits), flattened."""
    values = np.column_stack([traj.times, traj.positions, traj.velocities, traj.accelerations])
    return values, list(map("{:.12g}".format, values.ravel().tolist()))


def csv_bytes(traj: Trajectory, texts: list[str] | None = None) -> bytes:
    """texts: the samples' values as formatted already (sample_texts), if so."""
    width = 1 + 3 * traj.positions.shape[1]
    if texts is None:
        texts = sample_texts(traj)[1]
    # -0.0 written as 0
    texts = ["0" if text == "-0" else text for text in texts]
    out = io.StringIO()
    out.write(",".join(COLUMNS) + "\n")
    for k, box in enumerate(traj.box.astype(int).tolist()):
        out.write(",".join(texts[k * width:(k + 1) * width]) + f",{box}\n")
    return out.getvalue().encode("ascii")


def read_csv_columns(text: str) -> tuple[list[str], np.ndarray]:
    """Header and (N, C) float array of a CSV trajectory (no checks beyond parsing)."""
    lines = [line for line in text.splitlines() if line.strip()]
    header = [h.strip() for h in lines[0].split(",")]
    rows = [[float(v) for v in line.split(",")] for line in lines[1:]]
    return header, np.array(rows, dtype=float).reshape(len(rows), len(header))
