"""Shared fixtures: the default cell, its robot, one default plan run through the CLI, the browser."""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from palplan.cellfile import load_cell
from palplan.cli import main
from palplan.export.csv_file import read_csv_columns
from palplan.robot.model import load_robot

ROOT = Path(__file__).resolve().parent.parent
DEFAULT_CELL = ROOT / "cell" / "default.toml"
LISTING1_CELL = ROOT / "cell" / "report-listing1.toml"


@pytest.fixture(scope="session")
def cell():
    return load_cell(DEFAULT_CELL)


@pytest.fixture(scope="session")
def robot(cell):
    return load_robot(cell)


@pytest.fixture(scope="session")
def plan_dir(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("plan")
    assert main(["plan", str(DEFAULT_CELL), "--out", str(out)]) == 0
    return out / "default"


@pytest.fixture(scope="session")
def plan_csv(plan_dir):
    header, data = read_csv_columns((plan_dir / "trajectory.csv").read_text())
    return header, data


@pytest.fixture(scope="session")
def plan_json(plan_dir):
    return json.loads((plan_dir / "trajectory.json").read_text())


@pytest.fixture
def cell_copy(tmp_path):
    """A writable copy of the default cell and its URDF, for breaking on purpose."""
    shutil.copy(DEFAULT_CELL, tmp_path / "default.toml")
    shutil.copy(ROOT / "cell" / "kr5_r850.urdf", tmp_path / "kr5_r850.urdf")
    return tmp_path / "default.toml"


def as_array(x) -> np.ndarray:
    return np.asarray(x, dtype=float)


@pytest.fixture(scope="session")
def chromium() -> str:
    path = shutil.which("chromium")
    if path is None:
        # the test set-up installs Debian's chromium where it is missing (CI runs as root)
        subprocess.run(["apt-get", "update", "-qq"], check=True, capture_output=True)
        subprocess.run(["apt-get", "install", "-y", "-qq", "chromium"], check=True, capture_output=True)
        path = shutil.which("chromium")
    assert path, "chromium could not be installed"
    return path
