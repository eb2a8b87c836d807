"""IK by the task-function iteration reaches every pose; the level sub-space keeps the tool down."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from palplan.cellfile.pattern import box_tasks
from palplan.collision.world import box_in_tool_frame
from palplan.geometry import rotation_angle, tilt_angle
from palplan.ik.task import task_residual
from palplan.planning.motions import rest_states
from palplan.planning.subspace import level_subspace
from palplan.robot.kinematics import tool_pose


def test_task_function_is_zero_exactly_at_the_target(robot, cell):
    pose = tool_pose(robot, cell.robot.home)
    assert np.allclose(task_residual(pose, pose), 0.0, atol=1e-15)
    moved = pose.copy()
    moved[0, 3] += 0.01
    assert task_residual(pose, moved)[0] == np.float64(pose[0, 3] - moved[0, 3])


def test_ik_reaches_every_grasp_and_slot(robot, cell):
    tasks = box_tasks(cell)
    subspace = level_subspace(cell, robot)
    states = rest_states(cell, robot, subspace, tasks)
    assert [s.kind for s in states] == ["home"] + ["grasp", "release"] * 6 + ["home"]
    offset = box_in_tool_frame(cell)
    for state in states[1:-1]:
        task = tasks[state.box]
        expected = task.pick_pose if state.kind == "grasp" else task.place_pose
        box = tool_pose(robot, state.q) @ offset
        assert np.linalg.norm(box[:3, 3] - expected[:3, 3]) < 1e-6
        angle = rotation_angle(box[:3, :3], expected[:3, :3])
        assert min(angle, abs(np.pi - angle)) < 1e-5  # either yaw of the symmetric box
        assert np.all(state.q >= robot.lower) and np.all(state.q <= robot.upper)


def test_an_extended_line_continues_the_line_straight_up(robot, cell):
    from palplan.planning.approach import extended_line, line_heights, vertical_line
    from palplan.types import VerticalLine

    subspace = level_subspace(cell, robot)
    state = rest_states(cell, robot, subspace, box_tasks(cell))[2]  # release of box 1, on the pallet
    heights = line_heights(0.1, 0.1, 0.01)
    line = VerticalLine(heights, vertical_line(robot, subspace, state.q, state.tool_pose, heights, cell.ik, "l", "c"))
    longer = extended_line(robot, subspace, line, state.tool_pose, 0.05, 0.01, cell.ik, "l", "c")
    assert np.array_equal(longer.points[: len(line.points)], line.points)
    assert np.all(np.diff(longer.heights) > 0) and abs(longer.length - 0.15) < 1e-12
    for h, q in zip(longer.heights, longer.points):
        tip = tool_pose(robot, q)[:3, 3]
        assert np.linalg.norm(tip - (state.tool_pose[:3, 3] + [0.0, 0.0, h])) < 1e-6
        assert subspace.distance(q) < 1e-12


@settings(max_examples=60, deadline=None)
@given(st.floats(-2.9, 2.9), st.floats(-2.0, 0.5), st.floats(-1.5, 2.5), st.floats(-6.0, 6.0))
def test_level_subspace_points_the_tool_straight_down(robot, cell, a1, a2, a3, a6):
    subspace = level_subspace(cell, robot)
    q = subspace.full(np.array([a1, a2, a3, a6]))
    assert tilt_angle(tool_pose(robot, q)[:3, :3], up=False) < 1e-7


def test_slots_near_the_wrists_singularity_are_settled_in_the_sub_space(cell_copy):
    """Stacks shifted 5 cm along x: the low slots of stack 1 put A5 near 0, where the iteration
    leaves A4 and A6 trading off (its solutions 3-5e-4 rad off the sub-space; they used to be
    dropped and the slot reported outside A1's range at A1 = -96 deg). Settled within the
    sub-space, every rest state lies in it exactly and reaches its pose, and the job plans."""
    import re

    from palplan.cellfile.load import load_cell
    from palplan.pipeline import plan
    from palplan.robot.model import load_robot

    text = re.sub(r"^stacks_xy_m = [^#\n]*", "stacks_xy_m = [[-0.05, -0.15], [0.05, 0.15]]", cell_copy.read_text(),
                  flags=re.M)
    cell_copy.write_text(text)
    cell = load_cell(cell_copy)
    robot = load_robot(cell)
    subspace = level_subspace(cell, robot)
    tasks = box_tasks(cell)
    states = rest_states(cell, robot, subspace, tasks)
    offset = box_in_tool_frame(cell)
    assert min(abs(s.q[4]) for s in states[1:-1]) < np.radians(5.0)  # a wrist near its singularity
    for state in states[1:-1]:
        assert subspace.distance(state.q) < 1e-12
        task = tasks[state.box]
        expected = task.pick_pose if state.kind == "grasp" else task.place_pose
        box = tool_pose(robot, state.q) @ offset
        assert np.linalg.norm(box[:3, 3] - expected[:3, 3]) < 1e-6
        angle = rotation_angle(box[:3, :3], expected[:3, :3])
        assert min(angle, abs(np.pi - angle)) < 1e-6
    result = plan(str(cell_copy))
    assert all(c.ok for c in result.checks)


@settings(max_examples=6, deadline=None)
@given(st.integers(0, 2**31 - 1), st.integers(2, 9))
def test_each_run_of_the_lockstep_is_on_its_own(robot, cell, seed, runs):
    """A run's result does not depend on the runs beside it (which stop at other steps): the
    same, to the bit, as run alone. solve_ik's memory of runs relies on it."""
    from palplan.ik.solve import iterate_many

    rng = np.random.default_rng(seed)
    home = cell.robot.home
    targets = [tool_pose(robot, home + rng.uniform(-0.6, 0.6, 6)) for _ in range(runs)]
    seeds = [home + rng.uniform(-0.8, 0.8, 6) for _ in range(runs)]
    together = iterate_many(robot, targets, seeds, cell.ik)
    for target, start, result in zip(targets, seeds, together):
        alone = iterate_many(robot, [target], [start], cell.ik)[0]
        assert np.array_equal(alone.q, result.q) and alone.iterations == result.iterations
        assert alone.converged == result.converged


def test_solve_ik_remembers_its_runs_and_gives_the_same_answers(robot, cell):
    """The pick solved again from another configuration: the posture seeds' runs are taken from
    memory, the answers are those solved afresh."""
    from palplan.ik.solve import solve_ik
    from palplan.planning.motions import tool_targets

    tasks = box_tasks(cell, 1)
    targets = tool_targets(cell, tasks[0].pick_pose)
    weights = 1.0 / robot.velocity_limit
    known: dict = {}
    first = solve_ik(robot, targets, cell.robot.home, cell.ik, weights, known=known)
    remembered = len(known)
    previous = first[0].q + 0.3
    again = solve_ik(robot, targets, previous, cell.ik, weights, known=known)
    afresh = solve_ik(robot, targets, previous, cell.ik, weights)
    assert remembered > 0 and len(known) < 2 * remembered  # most runs were remembered
    assert len(again) == len(afresh)
    assert all(np.array_equal(a.q, b.q) for a, b in zip(again, afresh))
