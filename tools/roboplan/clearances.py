"""The least distance palplan's validator measures for each pair of bodies, not only the worst.

`palplan validate` reports the least clearance of a trajectory; this lists every pair (robot body,
obstacle or robot body) it measured nearer than the cell's clearance plus 2 mm, the least first.
Run it with palplan's Python, on a trajectory CSV and its cell:

    PYTHONPATH=. .venv/bin/python tools/roboplan/clearances.py out/roboplan/default/trajectory.csv \
        cell/default.toml

It runs the validator in one process (PALPLAN_WORKERS=1), recording each distance measured; the
validator measures exactly only the states it cannot prove clear, so a pair it lists as nearer
than the clearance is one the validator found nearer, and a pair it leaves out kept the clearance.
"""

from __future__ import annotations

import os
import sys

import numpy as np

os.environ["PALPLAN_WORKERS"] = "1"

from palplan.collision import check  # noqa: E402
from palplan.validate import run  # noqa: E402


def least_distances(trajectory: str, cell: str) -> tuple[dict[tuple[str, str], float], float]:
    """(body, other) -> the least distance measured, and the cell's clearance."""
    least: dict[tuple[str, str], float] = {}
    measure = check.SceneChecker.clearances

    def recording(self: check.SceneChecker, q: np.ndarray) -> list[tuple[str, str, float]]:
        found = measure(self, q)
        for body, other, distance in found:
            least[(body, other)] = min(distance, least.get((body, other), distance))
        return found

    check.SceneChecker.clearances = recording
    try:
        report = run.validate_file(trajectory, cell)
    finally:
        check.SceneChecker.clearances = measure
    limit = next(c.limit for c in report.checks if c.name == "clearance")
    return least, limit


def main(argv: list[str]) -> int:
    if len(argv) != 2:
        print(__doc__.split("\n\n")[2], file=sys.stderr)
        return 2
    least, limit = least_distances(argv[0], argv[1])
    near = sorted(((d, pair) for pair, d in least.items() if d < limit + 0.002))
    print(f"pairs measured nearer than {(limit + 0.002) * 1000:.0f} mm (the clearance {limit * 1000:.0f} mm):")
    for distance, (body, other) in near:
        print(f"  {'under' if distance < limit else 'kept '}  {distance * 1000:7.2f} mm  {body} - {other}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
