"""Read a trajectory file (palplan's CSV contract or JSON) into raw samples, without judging them.

Reading is tolerant: a bad row or a missing column is recorded for the structure check to report,
not raised. Only a file that is not a trajectory at all raises TrajectoryReadError (exit 2).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from palplan.errors import TrajectoryReadError
from palplan.export.csv_file import COLUMNS

POSITION_COLUMNS = [f"q{i}" for i in range(1, 7)]


@dataclass
class RawTrajectory:
    path: str
    kind: str  # "csv" | "json"
    header: list[str]
    rows: list[list[float]]  # parsed rows (unparsable cells become NaN)
    problems: list[str] = field(default_factory=list)  # what the reader already saw
    metadata: dict | None = None  # palplan JSON metadata (without samples)

    def column(self, name: str) -> np.ndarray | None:
        if name not in self.header:
            return None
        k = self.header.index(name)
        return np.array([row[k] if k < len(row) else math.nan for row in self.rows], dtype=float)


def _number(text: str) -> float:
    try:
        return float(text)
    except ValueError:
        return math.nan


def read_trajectory(path: str) -> RawTrajectory:
    file = Path(path)
    try:
        text = file.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise TrajectoryReadError(f"{path}: cannot be read: {getattr(exc, 'strerror', None) or exc}") from None
    if file.suffix.lower() == ".json" or text.lstrip().startswith("{"):
        return _read_json(path, text)
    return _read_csv(path, text)


def _read_csv(path: str, text: str) -> RawTrajectory:
    lines = [line for line in text.splitlines() if line.strip()]
    if not lines:
        raise TrajectoryReadError(f"{path}: empty file, not a trajectory")
    header = [h.strip() for h in lines[0].split(",")]
    if "t" not in header or not any(c in header for c in POSITION_COLUMNS):
        raise TrajectoryReadError(f"{path}: no header with t and q1..q6, not a palplan trajectory CSV")
    raw = RawTrajectory(path=path, kind="csv", header=header, rows=[])
    for number, line in enumerate(lines[1:], start=2):
        cells = line.split(",")
        if len(cells) != len(header):
            raw.problems.append(f"line {number}: {len(cells)} values for {len(header)} columns")
        values = [_number(c.strip()) for c in cells]
        bad = [header[k] if k < len(header) else f"#{k + 1}" for k, v in enumerate(values) if not math.isfinite(v)]
        if bad:
            raw.problems.append(f"line {number}: not a finite number in {', '.join(bad[:3])}")
        raw.rows.append(values)
    return raw


def _read_json(path: str, text: str) -> RawTrajectory:
    try:
        document = json.loads(text)
    except json.JSONDecodeError as exc:
        raise TrajectoryReadError(f"{path}: not valid JSON ({exc.msg} at line {exc.lineno})") from None
    samples = document.get("samples") if isinstance(document, dict) else None
    if not isinstance(samples, dict) or "t" not in samples or "q" not in samples:
        raise TrajectoryReadError(f"{path}: no samples.t and samples.q, not a palplan trajectory JSON")
    header = list(COLUMNS)
    rows: list[list[float]] = []
    problems: list[str] = []
    t, q = samples.get("t", []), samples.get("q", [])
    qd, qdd, box = samples.get("qd"), samples.get("qdd"), samples.get("box")
    if qd is None or qdd is None:
        header = ["t", *POSITION_COLUMNS] + (["box"] if box is not None else [])
    for k in range(len(t)):
        try:
            row = [float(t[k]), *map(float, q[k])]
            if qd is not None and qdd is not None:
                row += [*map(float, qd[k]), *map(float, qdd[k])]
            if box is not None:
                row.append(float(box[k]))
        except (TypeError, ValueError, IndexError):
            problems.append(f"sample {k}: missing or non-numeric values")
            row = [math.nan] * len(header)
        if len(row) != len(header):
            problems.append(f"sample {k}: {len(row)} values for {len(header)} columns")
        if not all(math.isfinite(v) for v in row):
            problems.append(f"sample {k}: not a finite number")
        rows.append(row)
    metadata = {k: v for k, v in document.items() if k != "samples"}
    return RawTrajectory(path=path, kind="json", header=header, rows=rows, problems=problems, metadata=metadata)
