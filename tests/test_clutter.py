"""The cluttered cells (cell/clutter_*.toml, issue 26): each plans and passes its own checks, A6
turns no more than the box's change of yaw needs, the shortcuts keep a detour round an obstacle,
and a motion that cannot be planned says which, what is in the way and what to raise."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from palplan.bench.variants import load_variants
from palplan.errors import PlanningError, RetimingError
from palplan.planning.shortcut import shortened, smoothed, without_needless_vertices
from palplan.planning.subspace import level_subspace
from palplan.planning.transit import subdivided
from palplan.robot.kinematics import tool_positions

from .conftest import ROOT

CLUTTER = ROOT / "cell" / "clutter_variants.toml"
A6_TOLERANCE_DEG = 0.5  # the vertical lines' own turn of A6 (the IK's yaw tolerance and rounding)
SAME_POINT_M = 0.01  # a via over the same point as another: the shortening moves vias a little
CLOCK_SPREAD_S = 0.01  # the new clock may run another law's slack: a motion a few ms either way
PER_VIA_GAIN_S = 0.5  # the least the column cell must gain from each via's own speed


def _cluttered_cells() -> list:
    return [variant.cell for variant in load_variants(CLUTTER)[1]]


@pytest.fixture(scope="module", params=_cluttered_cells(), ids=lambda path: path.stem)
def planned(request):
    """Each cluttered cell planned once per test session (pipeline.plan raises if any check fails)."""
    from palplan.pipeline import plan

    return plan(str(request.param))


def test_every_cluttered_cell_plans_and_passes_its_checks(planned):
    assert all(check.ok for check in planned.checks)
    assert planned.summary()["boxes_placed"] == len(planned.tasks)


def test_a6_turns_no_more_than_the_box_needs(planned):
    """A symmetric box turns at most 90 deg between any grasp and release (the nearest of its two
    yaws is taken), and home's tool yaw is within 90 deg of the pick's and the slots': A6's whole
    turn along every motion, lines and transit, stays within that."""
    times = planned.trajectory.times
    a6 = planned.trajectory.positions[:, 5]
    edges = [0.0] + [e.time for e in planned.trajectory.events] + [planned.trajectory.duration]
    for begin, end in zip(edges[:-1], edges[1:]):
        inside = (times >= begin) & (times <= end)
        turn = math.degrees(float(np.sum(np.abs(np.diff(a6[inside])))))
        assert turn <= 90.0 + A6_TOLERANCE_DEG, f"A6 turns {turn:.1f} deg between {begin:.3f} and {end:.3f} s"


def test_searched_transits_are_shortened_and_their_figures_recorded(planned):
    for motion in planned.motions:
        stats = motion.plan_stats
        if not stats.get("searched"):
            continue
        assert stats["length_rad"] <= stats["searched_length_rad"] + 1e-9, motion.label
        assert stats["length_rad"] >= stats["straight_rad"] - 1e-9, motion.label


def test_similar_motions_start_from_the_first_ones_path(planned):
    """On the column between conveyor and pallet every motion to and from the pallet goes round
    the column: the later ones are tried on the first one's path before OMPL."""
    if planned.cell.name != "clutter_column_mid":
        pytest.skip("checked on the column between conveyor and pallet")
    planners = [m.plan_stats.get("planner", "") for m in planned.motions]
    assert any(p.startswith("example") for p in planners), planners


def test_a_slot_higher_than_the_first_takes_its_path_raised(planned):
    """By the pallet's column the first loaded motion's path passes low over the near stack; the
    last box, on top of the far stack, takes that path with its vias raised over the layers placed
    since, and no loaded motion but the first searches with OMPL."""
    if planned.cell.name != "clutter_column_pallet":
        pytest.skip("checked on the column by the pallet")
    loaded = [m for m in planned.motions if m.held is not None and m.reuses is None]
    planners = [m.plan_stats.get("planner", "") for m in loaded]
    assert planners[0] == "RRTConnect" and all(not p.startswith("RRT") for p in planners[1:]), planners
    subspace = level_subspace(planned.cell, planned.robot)
    first, last = (tool_positions(planned.robot, subspace.full_many(m.transit[1:-1])) for m in (loaded[0], loaded[-1]))
    # the first's via over the near stack, and the last's over the same point, higher
    over = [p for p in last if np.linalg.norm(p[:2] - first[-1][:2]) < SAME_POINT_M]
    assert over and over[0][2] >= first[-1][2] + min(planned.cell.planner.lift_heights) - SAME_POINT_M, (first, last)


def test_each_via_passed_at_its_own_speed_quickens_the_column_cell(planned):
    """Round the column between conveyor and pallet one via of a loaded transit is by the column,
    the others are not: each raised on its own (timing.via_raise_fractions) gives a quicker plan
    than one speed for all, and it passes every check (the fixture's plan raises otherwise)."""
    if planned.cell.name != "clutter_column_mid":
        pytest.skip("checked on the column between conveyor and pallet")
    from palplan.pipeline import plan

    one_speed = plan(planned.cell.path, edits={"timing.via_raise_fractions": []})
    own = [law.candidate[2] for law in planned.laws if isinstance(law.candidate[2], tuple)]
    assert any(len(set(fractions)) > 1 for fractions in own), own
    assert planned.trajectory.duration < one_speed.trajectory.duration - PER_VIA_GAIN_S
    for raised, uniform in zip(planned.laws, one_speed.laws, strict=True):
        assert raised.duration <= uniform.duration + CLOCK_SPREAD_S


def _wall_free(points: np.ndarray) -> bool:
    """A wall x = 1 from y = -10 to y = 1.5 (a 2-D stand-in for an obstacle): every state of the
    polyline, 0.01 apart, off it."""
    states = subdivided(points, 0.01)
    return bool(np.all((np.abs(states[:, 0] - 1.0) > 0.05) | (states[:, 1] > 1.5)))


def test_a_shortcut_across_an_obstacle_is_not_taken():
    """The only way round the wall is over its end: every shortcut is checked whole, so the
    straight line through the wall is never taken and the path keeps its detour, only shorter."""
    detour = np.array([[0.0, 0.0], [0.0, 2.0], [1.0, 3.0], [2.0, 2.0], [2.0, 0.0]])

    def length(points: np.ndarray) -> float:
        return float(np.sum(np.linalg.norm(np.diff(points, axis=0), axis=1)))

    short = shortened(detour, _wall_free, _wall_free, length, 50, 12, np.random.default_rng(1))
    assert _wall_free(short) and len(short) >= 3
    assert np.allclose(short[0], detour[0]) and np.allclose(short[-1], detour[-1])
    assert length(short) < length(detour)
    assert np.max(short[:, 1]) > 1.5  # still over the wall's end
    assert np.array_equal(without_needless_vertices(np.array([[0.0, 0.0], [2.0, 0.0]]), _wall_free),
                          [[0.0, 0.0], [2.0, 0.0]])  # a straight piece is the path's own: kept as it is


@settings(max_examples=80, deadline=None)
@given(st.floats(1.6, 4.0), st.floats(-1.0, 3.0), st.integers(1, 3), st.booleans())
def test_smoothing_pulls_a_via_in_and_never_through_the_wall(height, off, rounds, beyond):
    """A via put off the way (a random sample of the search, say) is pulled towards its
    neighbours' line, so the path gets shorter, but only as far as the wall's end allows: both
    pieces it moves are checked (the via before the wall or beyond it), and it stays over the end."""
    x = 1.5 - off * 0.1 if beyond else 0.5 + off * 0.1
    path = np.array([[0.0, 0.0], [x, height], [2.0, 0.0]])
    assume(_wall_free(path))

    def length(points: np.ndarray) -> float:
        return float(np.sum(np.linalg.norm(np.diff(points, axis=0), axis=1)))

    smooth = smoothed(path, (_wall_free,), length, rounds, (0.5, 0.25))
    assert _wall_free(smooth) and len(smooth) == 3
    assert np.array_equal(smooth[[0, -1]], path[[0, -1]])
    assert length(smooth) <= length(path)
    assert smooth[1, 1] > 1.5
    down = [np.array([path[0], path[1] + step * (np.array([path[1, 0], 0.0]) - path[1]), path[2]])
            for step in (0.5, 0.25)]  # part of the way to the line between its neighbours
    if any(_wall_free(c) for c in down):  # shorter, so taken where free
        assert length(smooth) < length(path) - 1e-6
    assert np.array_equal(smoothed(path, (_wall_free,), length, 0, (0.5,)), path)  # no rounds: as it was


def test_a_motion_out_of_search_names_the_motion_the_bodies_and_the_settings():
    from palplan.pipeline import plan

    with pytest.raises(PlanningError, match=r"motion 2 \(grasp box 1 -> release box 1\).*within \d+ state checks"
                                            r".*in the way of the straight line: .*column.*"
                                            r"raise planner.max_state_checks"):
        plan(str(ROOT / "cell" / "clutter_column_mid.toml"),
             edits={"planner.max_state_checks": 20, "planner.roomy_state_checks": 0})


def test_motions_out_of_search_are_all_named_the_earliest_first():
    """Where several motions cannot be planned, the error is the earliest motion's, and names the
    others: those that failed, and those of a kind whose first motion failed (not tried: each
    would spend the whole budget going round the same obstacle)."""
    from palplan.pipeline import plan

    with pytest.raises(PlanningError) as raised:
        plan(str(ROOT / "cell" / "clutter_column_mid.toml"),
             edits={"planner.max_state_checks": 20, "planner.roomy_state_checks": 0})
    message = str(raised.value)
    assert message.startswith("motion 2 (grasp box 1 -> release box 1): ")
    failed, untried = message.split("also not planned: ")[1].split("; not tried, as the first of their kind failed: ")
    assert failed == "'motion 3 (release box 1 -> grasp box 2)', 'motion 13 (release box 6 -> home)'"
    assert [f"'motion {k} (" in untried for k in range(4, 13)] == [True] * 9


def test_the_earliest_failed_motion_is_raised_whatever_order_they_were_planned_in():
    from palplan.planning.motions import _raise_earliest_failure
    from palplan.planning.transit import OutOfTime

    plans = [SimpleNamespace(index=k, label=f"motion {k + 1}") for k in range(6)]
    paths = {5: PlanningError("motion 6: no transit"), 0: "a path", 2: OutOfTime("motion 3: out of time")}
    with pytest.raises(OutOfTime, match=r"^motion 3: out of time; also not planned: 'motion 6'$"):
        _raise_earliest_failure(plans, paths, [])
    with pytest.raises(PlanningError, match=r"^motion 6: no transit; not tried, as the first of their kind "
                                            r"failed: 'motion 2', 'motion 5'$"):
        _raise_earliest_failure(plans, {5: paths[5]}, [plans[4], plans[1]])
    _raise_earliest_failure(plans, {0: "a path"}, [])  # none failed: nothing raised
    with pytest.raises(RetimingError, match=r"^motion 2: no law; also not planned: 'motion 3'$"):
        _raise_earliest_failure(plans, {2: paths[2], 1: RetimingError("motion 2: no law")}, [])
