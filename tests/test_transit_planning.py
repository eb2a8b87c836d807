"""The transit planner's three ways, each forced: the straight line, a preferred polyline, OMPL."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from palplan.errors import PlanningError
from palplan.planning.subspace import level_subspace
from palplan.planning.transit import plan_transit, polyline_valid

MAX_STEP = 0.01


def _ends(cell, robot):
    subspace = level_subspace(cell, robot)
    start = subspace.full(np.array([-0.3, -1.2, 1.4, 0.0]))
    goal = subspace.full(np.array([1.2, -1.0, 1.2, 1.0]))
    return subspace, start, goal


def _ball_free(subspace, centre, radius):
    """A joint-space ball of forbidden configurations (an obstacle the planner knows nothing of)."""
    def valid(q):
        return float(np.linalg.norm(subspace.reduced(q) - centre)) > radius
    return valid


def test_straight_line_when_free(cell, robot):
    subspace, start, goal = _ends(cell, robot)
    path, stats = plan_transit(robot, subspace, start, goal, lambda q: True, cell.planner, MAX_STEP, 1, "t")
    assert stats["planner"] == "direct" and len(path) == 2


def test_preferred_polyline_then_ompl_around_an_obstacle(cell, robot):
    subspace, start, goal = _ends(cell, robot)
    middle = (subspace.reduced(start) + subspace.reduced(goal)) / 2.0
    valid = _ball_free(subspace, middle, 0.4)
    detour = subspace.full(middle + np.array([0.0, 0.0, 0.0, 1.5]))
    blocked = subspace.full(middle)
    # the first preferred polyline is blocked, the second goes round
    path, stats = plan_transit(robot, subspace, start, goal, valid, cell.planner, MAX_STEP, 1, "t",
                               [blocked[None, :], detour[None, :]])
    assert stats["planner"] == "preferred 2" and len(path) == 3
    # without a preferred way round, OMPL finds one; the polyline is free at the check step
    path, stats = plan_transit(robot, subspace, start, goal, valid, cell.planner, MAX_STEP, 1, "t")
    assert stats["planner"] == cell.planner.algorithm
    assert np.allclose(path[0], subspace.reduced(start)) and np.allclose(path[-1], subspace.reduced(goal))
    assert polyline_valid(lambda x: valid(subspace.full(x)), path, MAX_STEP)
    again, _ = plan_transit(robot, subspace, start, goal, valid, cell.planner, MAX_STEP, 1, "t")
    assert np.array_equal(path, again)  # same seed, same path


def test_no_way_through_is_reported(cell, robot):
    subspace, start, goal = _ends(cell, robot)
    centre = subspace.reduced(goal)
    with pytest.raises(PlanningError, match="transit goal .* is not free: in collision"):
        plan_transit(robot, subspace, start, goal, _ball_free(subspace, centre, 0.2), cell.planner, MAX_STEP, 1, "t")


def test_a_line_top_inside_the_margin_is_reported_with_the_bodies_and_the_margin(cell_copy):
    """A fixed bar beside the top of slot 2's approach line: the held box there is inside the
    planner's margin (clearance plus padding) of the bar. The error says which bodies, the margin
    and the two settings behind it."""
    from palplan.pipeline import plan

    bar = '[[obstacles]]\nname = "bar"\nshape = "box"\nsize_m = [0.42, 0.015, 0.08]\ncenter_m = [0.0, 0.9125, 0.31]\n\n'
    text = cell_copy.read_text()
    cell_copy.write_text(text.replace("[[obstacles]]", bar + "[[obstacles]]", 1))
    with pytest.raises(PlanningError, match=r"release box 2.*held_box - bar within "
                                            r"the planner's margin of 18 mm \(motion.clearance_min_m plus "
                                            r"planner.padding_m\)"):
        plan(str(cell_copy))


def test_a_seed_of_0_is_refused_naming_the_setting():
    """OMPL ignores setSeed(0) once it has drawn numbers in the process: motion 0 would plan
    differently in one process than in another."""
    from palplan.cellfile.load import load_cell
    from palplan.errors import CellError
    from tests.conftest import DEFAULT_CELL

    with pytest.raises(CellError) as info:
        load_cell(DEFAULT_CELL, {"planner.seed": 0})
    assert info.value.field == "planner.seed"


@settings(max_examples=100, deadline=None)
@given(st.lists(st.lists(st.floats(-3.0, 3.0), min_size=4, max_size=4), min_size=2, max_size=6),
       st.floats(0.01, 0.5))
def test_each_subdivided_state_is_named_with_its_own_segment(points, max_step):
    """The planner learns which segment a state found not free lies on (so that it is not
    checked again): the state lies on that segment, between its two ends."""
    from palplan.planning.transit import _segment_of, subdivided

    points = np.array(points)
    states = subdivided(points, max_step)
    for index, state in enumerate(states):
        k = _segment_of(points, max_step, index)
        a, b = points[k], points[k + 1]
        along = b - a
        share = float(np.clip((state - a) @ along / max(along @ along, 1e-300), 0.0, 1.0))
        assert np.linalg.norm(a + share * along - state) < 1e-9
    # a segment's states are the same bits alone as within the polyline (what the planner's
    # memory of checked segments relies on)
    counts = [len(subdivided(points[k:k + 2], max_step)) - 1 for k in range(len(points) - 1)]
    ends = np.concatenate([[0], np.cumsum(counts)])
    for k in range(len(points) - 1):
        assert np.array_equal(subdivided(points[k:k + 2], max_step), states[ends[k]:ends[k + 1] + 1])


def test_a_transit_checked_by_rows_with_remembered_segments_is_free_state_by_state(robot, cell):
    """With a row check (the planner's memory of segments checked, the sparse screen's index),
    the transit round an obstacle is free at every state, and the same on a second run."""
    from palplan.planning.transit import TransitChecks

    subspace, start, goal = _ends(cell, robot)
    middle = (subspace.reduced(start) + subspace.reduced(goal)) / 2.0
    valid = _ball_free(subspace, middle, 0.4)

    def first_not_free(states):
        return next((i for i, q in enumerate(states) if not valid(q)), -1)

    checks = TransitChecks(valid, first_not_free, roomy_first_not_free=first_not_free)
    path, stats = plan_transit(robot, subspace, start, goal, checks, cell.planner, MAX_STEP, 1, "t")
    assert stats["searched"] and polyline_valid(lambda x: valid(subspace.full(x)), path, MAX_STEP)
    again, _ = plan_transit(robot, subspace, start, goal, checks, cell.planner, MAX_STEP, 1, "t")
    assert np.array_equal(path, again)


def test_an_example_raised_above_an_end_passes_straight_above_its_line_top(cell):
    """The similar transits tried again from above an end: the added via holds the tool level,
    planner.lift_heights_m straight above the line's top (the tool's pose by forward kinematics);
    then with the example's own vias raised by those heights, each candidate once."""
    from palplan.pipeline import plan
    from palplan.planning.motions import _above_line_top, _raised_examples, _through_above_ends, _with_vias_raised
    from palplan.robot.kinematics import tool_pose

    result = plan(str(cell.path))
    robot, subspace = result.robot, level_subspace(result.cell, result.robot)
    motion = result.motions[1]  # grasp -> release: a line at both ends
    tops = [motion.retreat.points[-1], motion.approach.points[-1]]
    ends = ((motion.start, tops[0], motion.retreat), (motion.end, tops[1], motion.approach))
    interior = subspace.reduced_many(np.array([(tops[0] + tops[1]) / 2.0]))

    def above(end: int, lift: float) -> np.ndarray | None:
        return _above_line_top(result.cell, robot, subspace, *ends[end], lift)

    raised = list(_through_above_ends(result.cell.planner.lift_heights, [interior], above))
    lifts = np.array(result.cell.planner.lift_heights)
    sides_seen = set()
    for polyline in raised:
        assert 2 <= len(polyline) <= 3 and any(np.array_equal(p, interior[0]) for p in polyline)
        for side, via in ((0, polyline[0]), (1, polyline[-1])):
            if np.array_equal(via, interior[0]):
                continue
            pose, top = tool_pose(robot, subspace.full(via)), tool_pose(robot, tops[side])
            rise = pose[2, 3] - top[2, 3]
            assert np.min(np.abs(lifts - rise)) < 2e-3  # one of the heights above the line's top
            assert np.hypot(*(pose[:2, 3] - top[:2, 3])) < 2e-3  # straight above it
            assert pose[2, 2] < -1.0 + 1e-9  # the tool points straight down
            sides_seen.add(side)
    assert sides_seen == {0, 1} and len(raised) >= len(lifts)
    assert any(len(polyline) == 3 for polyline in raised)  # both ends raised, where both are in reach
    assert not list(_raised_examples(result.cell, robot, subspace, [], ends))  # nothing to raise
    # then the example's own via raised, alone or with a via above an end: the tool level, higher
    # by one of the heights over the same point
    start_via = tool_pose(robot, subspace.full(interior[0]))
    own = list(_with_vias_raised(result.cell, robot, subspace, [interior], above))
    assert own and all(len(polyline) in (1, 2) for polyline in own)
    assert len({polyline.tobytes() for polyline in own}) == len(own)  # each candidate once
    two = subspace.reduced_many(np.array([tops[0] + (tops[1] - tops[0]) * f for f in (1 / 3, 2 / 3)]))
    both = list(_with_vias_raised(result.cell, robot, subspace, [two], above))
    assert len(both) > len(own) and len({polyline.tobytes() for polyline in both}) == len(both)
    for polyline in own:
        poses = [tool_pose(robot, subspace.full(p)) for p in polyline]
        inner = [p for p, pose in zip(polyline, poses) if np.hypot(*(pose[:2, 3] - start_via[:2, 3])) < 2e-3]
        assert len(inner) == 1, polyline
        pose = tool_pose(robot, subspace.full(inner[0]))
        assert np.min(np.abs(lifts - (pose[2, 3] - start_via[2, 3]))) < 2e-3 and pose[2, 2] < -1.0 + 1e-9


@settings(max_examples=150, deadline=None)
@given(st.lists(st.lists(st.floats(-3.0, 3.0), min_size=4, max_size=4), min_size=2, max_size=9),
       st.floats(0.005, 0.5))
def test_a_polyline_is_split_into_the_same_bits_segment_by_segment_or_in_one_pass(points, max_step):
    import palplan.planning.transit as transit

    points = np.array(points)
    few = transit._FEW_POINTS
    try:
        transit._FEW_POINTS = len(points)  # segment by segment
        by_segment = transit.subdivided(points, max_step)
        transit._FEW_POINTS = 0  # in one pass
        at_once = transit.subdivided(points, max_step)
    finally:
        transit._FEW_POINTS = few
    assert np.array_equal(by_segment, at_once)
    assert np.array_equal(by_segment[[0, -1]], points[[0, -1]])
