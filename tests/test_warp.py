"""The slack warp (timing/warp.py): the same path on a quicker clock, every limit kept."""

from __future__ import annotations

import numpy as np
import pytest

from palplan.cellfile.pattern import box_tasks
from palplan.collision.fast import FastWorld
from palplan.planning.motions import motion_paths, rest_states
from palplan.planning.subspace import level_subspace
from palplan.timing.fit import fit_limits, peak_ratios, setup_candidates
from palplan.timing.warp import _resampled, warped
from palplan.validate.derivatives import fd_acceleration, fd_velocity


@pytest.fixture(scope="module")
def held_motion(cell, robot):
    """Motion 2 (box 1 from the conveyor to its slot) and its plain law (stopping at every via)."""
    subspace = level_subspace(cell, robot)
    tasks = box_tasks(cell, 1)
    states = rest_states(cell, robot, subspace, tasks)[:3]
    inflate = cell.motion.clearance_min + cell.planner.padding
    world = FastWorld(cell, robot, inflate, tasks)
    motion = motion_paths(cell, robot, subspace, tasks, states, world, 0.004)[1]
    assert motion.held == 0
    setup = setup_candidates(robot, cell, motion)
    timed, law = fit_limits(robot, cell, subspace, motion, motion.transit, ("planned", (0.0, 0.0), 0.0), setup)
    return timed, law


def test_a_rate_of_one_gives_back_the_same_samples(cell, held_motion):
    timed, law = held_motion
    h = cell.motion.sample_period
    grid = np.arange(len(timed.positions)) * h
    same, old_times = _resampled(law, timed, grid, np.ones(len(grid)), h)
    assert abs(same.duration - timed.duration) < 1e-9
    assert np.allclose(old_times, np.minimum(grid, timed.duration)[: len(old_times)], atol=1e-9)
    assert np.max(np.abs(same.positions - timed.positions[: len(same.positions)])) < 1e-9


def test_the_warped_law_is_quicker_on_the_same_path_within_every_limit(robot, cell, held_motion):
    timed, law = held_motion
    quicker = warped(robot, cell, law, timed, holding=True)
    assert quicker.duration < timed.duration - 0.05  # the plain law stops at its vias: slack to take
    ratios = peak_ratios(robot, cell, quicker.positions, True)
    assert max(float(np.max(v)) for v in ratios.values()) <= 1.0
    # every warped sample lies on the old law's path (found on a fine grid of old times)
    fine = np.linspace(0.0, timed.duration, 40 * len(timed.positions))
    path, _, _, _ = law.states(fine)
    for q in quicker.positions[:: 7]:
        assert np.min(np.max(np.abs(path - q), axis=1)) < 2e-4  # within the fine grid's spacing
    # the stored rates are the samples' own (as the validator measures them)
    h = cell.motion.sample_period
    inner = slice(2, -2)
    assert np.max(np.abs(fd_velocity(quicker.positions, h) - quicker.velocities)[inner]) < 1e-3
    assert np.max(np.abs(fd_acceleration(quicker.positions, h) - quicker.accelerations)[inner]) < 0.2
    # rest at both ends, spans in order and covering the motion
    assert np.allclose(quicker.velocities[[0, -1]], 0.0) and np.allclose(quicker.positions[-1], timed.positions[-1])
    assert quicker.spans[0][1] == 0.0 and abs(quicker.spans[-1][2] - quicker.duration) < 1e-9
