"""The collision world against distances computed by hand."""

from __future__ import annotations

from dataclasses import replace

import coal
import fcl
import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from palplan.cellfile.pattern import box_tasks
from palplan.collision.check import SceneChecker
from palplan.collision.world import CollisionWorld, Scene, box_in_tool_frame
from palplan.collision.wrist import clear_range, wrist_clearance
from palplan.robot.kinematics import tool_pose


def _gripper_to(checker, q, other):
    return min(d for a, b, d in checker.clearances(q) if a == "gripper" and b == other)


def test_gripper_height_above_the_waiting_box_is_its_distance(robot, cell):
    """Straight above the box the gripper's face is the nearest point: distance = height gap."""
    from palplan.planning.motions import rest_states
    from palplan.planning.subspace import level_subspace

    tasks = box_tasks(cell)
    states = rest_states(cell, robot, level_subspace(cell, robot), tasks)
    grasp = states[1]
    world = CollisionWorld(cell, robot, 0.0)
    checker = SceneChecker(world, Scene(waiting=0), tasks)
    assert abs(_gripper_to(checker, grasp.q, "conveyor_box")) < 1e-6  # suction face on the box top
    # the home pose: the gripper face is at z 0.91, the conveyor belt top at 0.5425
    home_tip = tool_pose(robot, cell.robot.home)[:3, 3]
    belt = _gripper_to(checker, cell.robot.home, "conveyor")
    assert np.isclose(belt, home_tip[2] - 0.5425, atol=1e-5)


def test_inflated_world_rejects_what_is_closer_than_the_margin(robot, cell):
    """valid() with inflation m says 'every distance >= m' (self pairs: each side takes m/2)."""
    tasks = box_tasks(cell)
    exact = SceneChecker(CollisionWorld(cell, robot, 0.0), Scene(), tasks)
    q = cell.robot.home.copy()
    nearest = min(d for _, _, d in exact.clearances(q))
    assert SceneChecker(CollisionWorld(cell, robot, 0.8 * nearest), Scene(), tasks).valid(q)
    assert not SceneChecker(CollisionWorld(cell, robot, 1.05 * nearest), Scene(), tasks).valid(q)


def test_home_is_free_of_self_collision_with_margin(robot, cell):
    world = CollisionWorld(cell, robot, cell.motion.clearance_min)
    assert SceneChecker(world, Scene(), box_tasks(cell)).valid(cell.robot.home)


def test_planner_check_with_coal_agrees_with_python_fcl_distances(robot, cell):
    """The planner checks with coal (pinocchio's geometry model, the margin as security margin);
    the validator measures with python-fcl. Both must see the same cell."""
    from palplan.cellfile.pattern import box_tasks
    from palplan.collision.check import SceneChecker
    from palplan.collision.fast import FastWorld
    from palplan.collision.world import CollisionWorld, Scene

    tasks = box_tasks(cell, 2)
    margin = 0.018
    fast = FastWorld(cell, robot, margin, tasks)
    exact = CollisionWorld(cell, robot, 0.0)
    scenes = [Scene((0, 1, 2), 3, None), Scene((6, 7), None, 8),  # a second pallet: its own box indices
              Scene((0,), None, 1, frozenset({("held_box", "placed_box_1")})),
              Scene((), 0, None, frozenset({("gripper", "conveyor_box")}))]
    rng = np.random.default_rng(7)
    for scene in scenes:
        quick, measured = fast.checker(scene), SceneChecker(exact, scene, tasks)
        seen = {True: 0, False: 0}
        for _ in range(300):
            q = rng.uniform(robot.lower, robot.upper)
            distance = min(d for _, _, d in measured.clearances(q))
            if abs(distance - margin) < 1e-6:
                continue
            assert quick.valid(q) == (distance > margin), (scene, q, distance)
            seen[distance > margin] += 1
        assert seen[True] > 20 and seen[False] > 20  # both answers were exercised


class _Distance:
    """A checker over 1-D states: free when farther than `margin` from every obstacle point."""

    def __init__(self, obstacles, margin):
        self.obstacles, self.margin, self.calls = np.asarray(obstacles), margin, 0

    def valid(self, x):
        self.calls += 1
        return bool(np.all(np.abs(self.obstacles - x[0]) > self.margin))


@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(-1.0, 11.0), max_size=4), st.integers(0, 4), st.integers(2, 400),
       st.sampled_from([0, 1, 7, 32]))
def test_coarse_pass_gives_the_same_verdict_as_checking_every_state(obstacles, reach, count, screen):
    from palplan.collision.fast import first_not_free

    step = 10.0 / count  # neighbours are one step of motion apart
    states = (np.arange(count + 1) * step)[:, None]
    fine = _Distance(obstacles, 0.3)
    coarse = _Distance(obstacles, 0.3 + reach * step)
    every = all(fine.valid(s) for s in states)
    fine.calls = 0
    assert (first_not_free(states, fine, [(coarse, reach)], screen) < 0) == every
    if every and not obstacles:
        assert fine.calls + coarse.calls <= count + 1  # never more checks than one per state
    wide = _Distance(obstacles, 0.3 + 4 * reach * step)  # a wider level first: the same verdict
    assert (first_not_free(states, fine, [(wide, 4 * reach), (coarse, reach)], screen) < 0) == every
    # the state it names is one that is not free
    at = first_not_free(states, fine, [(wide, 4 * reach), (coarse, reach)], screen)
    assert (at < 0) == every and (every or not fine.valid(states[at]))


def test_a_path_that_collides_over_a_stretch_is_refuted_in_a_few_checks():
    """A candidate transit that bulges into an obstacle collides over many neighbouring states:
    the sparse screen finds it without the states before it being checked one by one."""
    from palplan.collision.fast import first_not_free

    screen, count = 32, 1000
    states = (np.arange(count + 1) * 0.01)[:, None]  # 0 .. 10
    fine = _Distance(np.linspace(8.0, 9.0, 21), 0.3)  # the last fifth of the path collides
    coarse = _Distance(fine.obstacles, 0.3 + 2 * 0.01)
    assert first_not_free(states, fine, [(coarse, 2)], screen) >= 0
    assert fine.calls + coarse.calls <= count // screen + 1


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(0.05, 1.0), min_size=3, max_size=3))
def test_a_held_boxs_reach_from_the_tool_bounds_every_corner(cell, sizes):
    """BoxSpec.reach_from_tool (what the displacement bounds take for the held box) is at least the
    distance of each of the box's corners from the tool frame, the box placed as it is held."""
    size = np.array(sizes)
    cell = replace(cell, box=replace(cell.box, size=size))
    pose = box_in_tool_frame(cell)
    signs = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], dtype=float)
    corners = (pose[:3, :3] @ (signs * size / 2.0).T).T + pose[:3, 3]
    farthest = float(np.max(np.linalg.norm(corners, axis=1)))
    assert farthest <= cell.box.reach_from_tool + 1e-12
    assert farthest >= 0.7 * cell.box.reach_from_tool  # a bound, not a loose one


WRIST = {"link_5", "link_6", "gripper"}  # past A5
FOREARM = {"link_3", "link_4"}  # on A3 and A4


@pytest.fixture(scope="module")
def wrist_table(robot, cell):
    world = CollisionWorld(cell, robot, 0.0)
    return world, wrist_clearance(world, np.radians(1.0), 8)


@settings(max_examples=25, deadline=None)
@given(st.lists(st.floats(-1.0, 1.0), min_size=3, max_size=3), st.integers(0, 240))
@example([0.10776332190690563, -0.447265625, 0.51171875], 83)  # FCL 0.28 mm over, below
def test_the_wrists_clearance_is_the_same_in_every_arm_posture(robot, cell, wrist_table, arm, a5_index):
    """wrist_clearance's table (A4 = 0) against the exact distances of the wrist's bodies to the
    forearm's, measured at full configurations with A1-A3 anywhere, at the table's own A5 and A6."""
    world, (a5, least) = wrist_table
    q = np.zeros(6)
    q[:3] = robot.lower[:3] + (np.array(arm) + 1.0) / 2.0 * (robot.upper[:3] - robot.lower[:3])
    q[4] = a5[a5_index]
    table_here = []
    for k in range(8):
        q[5] = -np.pi + 2.0 * np.pi * k / 8
        pairs = SceneChecker(world, Scene(), box_tasks(cell)).clearances(q)
        table_here.append(min(d for a, b, d in pairs if {a, b} & WRIST and {a, b} & FOREARM))
    # FCL's distances of two cylinders depend a little on where they are: in the example above
    # link_4 to link_6 reads 0.110143 m where the table (and points sampled on both surfaces, in
    # either posture) give 0.109864 m
    assert abs(min(table_here) - least[a5_index]) < 5e-4




def test_the_clear_range_is_the_run_of_room_around_the_rests():
    a5 = np.linspace(-2.0, 2.0, 41)  # every 0.1
    room = 1.8 - np.abs(a5)  # room left up to |A5| = 1.8
    assert clear_range(a5, room, [0.5, 1.0], -2.0, 2.0) == pytest.approx((-1.7, 1.7))
    # a rest in the inset between two grid values: the range holds it
    assert clear_range(a5, room, [1.75], -2.0, 2.0) == pytest.approx((-1.7, 1.75))
    # no room anywhere between the rests: the grid cannot say, the joint's range stays
    blocked = room.copy()
    blocked[25] = -1.0  # at 0.5
    assert clear_range(a5, blocked, [0.2, 0.8], -2.0, 2.0) == (-2.0, 2.0)
    assert clear_range(a5, np.ones(41), [0.0], -2.0, 2.0) == (-2.0, 2.0)


def _placed(obj: fcl.CollisionObject) -> np.ndarray:
    """An fcl object's pose as a 4x4 matrix."""
    pose = np.eye(4)
    pose[:3, :3], pose[:3, 3] = obj.getRotation(), obj.getTranslation()
    return pose


def _cylinder_surface(size: np.ndarray, pose: np.ndarray, count: int = 500, rings: int = 150) -> np.ndarray:
    """Points on a cylinder's side and caps (radius size[0], length size[2], axis z), placed:
    `count` round each of `rings` circles along the side, and of rings / 4 circles on each cap."""
    radius, length = size[0], size[2]
    turn = np.linspace(0.0, 2.0 * np.pi, count, endpoint=False)
    circles = [np.c_[radius * np.cos(turn), radius * np.sin(turn), np.full(count, z)]
               for z in np.linspace(-length / 2.0, length / 2.0, rings)]
    circles += [np.c_[r * np.cos(turn), r * np.sin(turn), np.full(count, z)]
                for z in (-length / 2.0, length / 2.0) for r in np.linspace(0.0, radius, max(2, rings // 4))]
    return np.vstack(circles) @ pose[:3, :3].T + pose[:3, 3]


def test_a_clearance_between_two_cylinders_is_not_read_too_far(robot, cell):
    """Here FCL reads link_4 to link_6 (both cylinders, nearly parallel) 4.4 mm too far apart;
    the clearance the validator measures is the distance between points sampled on both surfaces
    (which can only be longer than the true one) or less."""
    from scipy.spatial import cKDTree

    q = np.array([-0.009818056844872025, -0.9237495806356426, 0.5712380277862747, -3.181733085212509,
                  1.8699180769702362, -4.360169445314096])
    world = CollisionWorld(cell, robot, 0.0)
    pairs = {(a, b): d for a, b, d in SceneChecker(world, Scene(), box_tasks(cell)).clearances(q)}
    measured = pairs[("link_4", "link_6")]
    (prim_4, obj_4), = world.self_bodies["link_4"]
    (prim_6, obj_6), = world.self_bodies["link_6"]
    sampled = float(cKDTree(_cylinder_surface(prim_6.size, _placed(obj_6))).query(
        _cylinder_surface(prim_4.size, _placed(obj_4)))[0].min())
    fcl_alone = fcl.distance(obj_4, obj_6, fcl.DistanceRequest(enable_signed_distance=True), fcl.DistanceResult())
    assert fcl_alone > sampled + 0.004  # what the second opinion is for
    assert measured <= sampled + 1e-6
    assert measured >= sampled - 1e-4  # and not a loose one


@settings(max_examples=10, deadline=None)
@given(st.lists(st.floats(-1.0, 1.0), min_size=6, max_size=6), st.floats(0.0, 0.01))
def test_no_cylinder_pair_is_read_further_apart_than_its_surfaces(robot, cell, fractions, inflate):
    """Any configuration, any inflation: the distance the checks take for two of the robot's
    cylinders is at most the distance between points sampled on their (inflated) surfaces."""
    from scipy.spatial import cKDTree

    q = robot.lower + (np.array(fractions) + 1.0) / 2.0 * (robot.upper - robot.lower)
    world = CollisionWorld(cell, robot, inflate)
    checker = SceneChecker(world, Scene(), box_tasks(cell))
    pairs = {(a, b): d for a, b, d in checker.clearances(q)}
    half = inflate / 2.0
    for a, b in checker.self_pairs:
        for prim_a, obj_a in world.self_bodies[a]:
            for prim_b, obj_b in world.self_bodies[b]:
                if not prim_a.kind == prim_b.kind == "cylinder" or len(world.self_bodies[a]) * len(
                        world.self_bodies[b]) > 1:
                    continue

                def surface(prim, obj):
                    grown = prim.size + np.array([half, half, 2.0 * half])
                    return _cylinder_surface(grown, _placed(obj), 120, 40)  # coarse: at most 0.5 mm long, still a bound

                sampled = float(cKDTree(surface(prim_b, obj_b)).query(surface(prim_a, obj_a))[0].min())
                if sampled > 0.005:  # apart: the sampled distance is an upper bound on the true one
                    assert pairs[(a, b)] <= sampled + 1e-5, (a, b)  # GJK's own tolerance: microns


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**32 - 1), st.booleans())
def test_a_pairs_step_share_bounds_its_bodies_relative_motion(robot, cell, seed, reduced_rule):
    """FastWorld.step_shares: in a step that moves no robot point more than the check step (in
    the level sub-space or in all six joints), no point of a pair's moving body (inflated) moves
    more than its share of that step in the other body's frame, measured by pinocchio's
    placements of random points of the body."""
    import pinocchio as pin

    from palplan.collision.fast import FastWorld
    from palplan.collision.shapes import link_primitives
    from palplan.planning.subspace import displacement_bounds, level_subspace, reduced_step_factor

    margin = 0.018
    world = FastWorld(cell, robot, margin, box_tasks(cell, 2))
    prims = link_primitives(cell.robot.urdf_text, cell.robot.urdf_path)
    radii = displacement_bounds(robot, prims, cell.box.reach_from_tool, cell.robot.tool_frame, margin)
    subspace = level_subspace(cell, robot)
    rng = np.random.default_rng(seed)
    q = rng.uniform(robot.lower, robot.upper)
    if reduced_rule:
        q = subspace.project(q)
        dx = rng.normal(size=4)
        dx *= world.check_step / reduced_step_factor(radii) / np.linalg.norm(dx)
        q_next = q + subspace.full_rates(dx)[0]
    else:
        dq = rng.normal(size=6)
        q_next = q + dq * world.check_step / np.linalg.norm(radii) / np.linalg.norm(dq)
    model, geometry = robot.model, world.geometry
    placements = []
    for config in (q, q_next):
        data, geometry_data = model.createData(), pin.GeometryData(geometry)
        pin.forwardKinematics(model, data, config)
        pin.updateGeometryPlacements(model, data, geometry, geometry_data)
        placements.append((data, geometry_data))
    objects_of: dict[str, list[int]] = {}
    for k, obj in enumerate(geometry.geometryObjects):
        objects_of.setdefault(obj.name.split("#")[0], []).append(k)
    tightest = 0.0
    for pair, share in zip(world.pairs, world.step_shares):
        moving, other = pair.body, pair.other
        joint = {name: geometry.geometryObjects[objects_of[name][0]].parentJoint for name in (moving, other)}
        if pair.kind == "self" and joint[moving] < joint[other]:
            moving, other = other, moving
        frame_joint = 0 if pair.kind == "cell" else joint[other]
        for k in objects_of[moving]:
            shape = geometry.geometryObjects[k].geometry
            if isinstance(shape, coal.Box):
                reach = float(np.linalg.norm(shape.halfSide))
            elif isinstance(shape, coal.Cylinder):
                reach = float(np.hypot(shape.radius, shape.halfLength))
            else:
                reach = float(shape.radius)
            # points on the inflated shape's bounding sphere: the farthest it reaches
            directions = rng.normal(size=(16, 3))
            points = directions / np.linalg.norm(directions, axis=1)[:, None] * (reach + margin)
            seen = []
            for data, geometry_data in placements:
                reference = data.oMi[frame_joint].inverse() * geometry_data.oMg[k]
                seen.append(points @ reference.rotation.T + reference.translation)
            moved = float(np.max(np.linalg.norm(seen[1] - seen[0], axis=1)))
            assert moved <= share * world.check_step * (1.0 + 1e-9) + 1e-12, (pair, share, moved)
            tightest = max(tightest, moved / world.check_step)
    assert tightest > 0.05  # the step moved the bodies: the bound was put to the test


def test_checkers_sharing_their_margins_answer_as_if_alone(robot, cell):
    """Checkers of different scenes with the same margins share pinocchio's data: used in turn,
    each answers as a checker of a world of its own does (its pairs switched back on)."""
    from palplan.collision.fast import FastWorld

    tasks = box_tasks(cell, 2)
    scenes = [Scene((0, 1, 2), 3, None), Scene((), 0, None, frozenset({("gripper", "conveyor_box")})),
              Scene((0,), None, 1, frozenset({("held_box", "placed_box_1")}))]
    shared = FastWorld(cell, robot, 0.018, tasks)
    checkers = [shared.checker(scene, extra_margin=0.016) for scene in scenes]
    alone = [FastWorld(cell, robot, 0.018, tasks).checker(scene, extra_margin=0.016) for scene in scenes]
    rng = np.random.default_rng(3)
    answers = set()
    for _ in range(150):
        q = rng.uniform(robot.lower, robot.upper)
        k = int(rng.integers(len(scenes)))
        assert checkers[k].valid(q) == alone[k].valid(q)
        assert checkers[k].collisions(q) == alone[k].collisions(q)
        answers.add(alone[k].valid(q))
    assert answers == {True, False}
    # the gripper on box 1's top where it was released: only the placed box tells the scenes
    # apart, so a pair left on (or not switched on) by the other checker shows at once
    from palplan.planning.motions import rest_states
    from palplan.planning.subspace import level_subspace

    release = rest_states(cell, robot, level_subspace(cell, robot), tasks)[2].q
    with_box, without = shared.checker(Scene((0,), None, None)), shared.checker(Scene((), None, None))
    for _ in range(3):
        assert not with_box.valid(release) and without.valid(release)
        assert with_box.collisions(release) and not without.collisions(release)


def test_witnesses_name_a_state_not_free_near_one_and_keep_the_latest_first():
    """A witness within the radius of a row has its nearest state checked first; the latest
    witnesses are kept, a witness that found a state comes first, one out of reach is passed."""
    from palplan.collision.fast import Witnesses

    witnesses = Witnesses(keep=2, radius=0.25)
    row = (np.arange(11) * 0.1)[:, None]  # 0.0 .. 1.0
    seen = []

    def valid(x):
        seen.append(float(x[0]))
        return not 0.55 <= x[0] <= 0.75

    assert witnesses.nearest_not_free(row, valid) == -1 and not seen  # none yet
    for state in (5.0, 0.62, 0.31):  # 5.0 falls out: two are kept
        witnesses.add(np.array([state]))
    assert witnesses.nearest_not_free(row, valid) == 6  # 0.31's nearest (0.3) is free: then 0.62's
    assert seen == pytest.approx([0.3, 0.6])
    seen.clear()
    assert witnesses.nearest_not_free(row + 2.0, valid) == -1 and not seen  # both out of reach
    assert witnesses.nearest_not_free(row, valid) == 6 and seen == pytest.approx([0.6])  # 0.62 first now
    seen.clear()
    witnesses.add(np.array([0.29]))  # 0.29 and 0.31 share their nearest state: it is tried once
    assert witnesses.nearest_not_free(row, valid) == 6 and seen == pytest.approx([0.3, 0.6])
    seen.clear()
    assert witnesses.nearest_not_free(row[6:7], valid) == -1 and not seen  # one state: its own check's


def test_rows_checked_with_witnesses_have_the_verdict_of_every_state(robot, cell):
    """One scene's row checks, with the states last found not free tried first, give each of a
    sequence of similar rows (near the same obstacles) the verdict of checking every state, and
    name a state that is not free; the witnesses decide some of the rows."""
    from palplan.collision.fast import FastWorld
    from palplan.collision.shapes import link_primitives
    from palplan.planning.subspace import displacement_bounds

    margin, tasks, scene = 0.018, box_tasks(cell, 3), Scene((0, 1), None, 2)
    checker = FastWorld(cell, robot, margin, tasks).path_checker(scene)
    plain = FastWorld(cell, robot, margin, tasks).checker(scene)
    prims = link_primitives(cell.robot.urdf_text, cell.robot.urdf_path)
    radii = displacement_bounds(robot, prims, cell.box.reach_from_tool, cell.robot.tool_frame, margin)
    step = cell.planner.check_step / float(np.linalg.norm(radii))  # rad: no point moves more between states
    decided = [0]
    found = checker.witnesses.nearest_not_free

    def counted(states, valid):
        at = found(states, valid)
        decided[0] += at >= 0
        return at

    checker.witnesses.nearest_not_free = counted
    rng = np.random.default_rng(5)
    anchors = [rng.uniform(robot.lower, robot.upper) for _ in range(5)]
    verdicts = set()
    for _ in range(40):
        a = anchors[int(rng.integers(len(anchors)))] + rng.normal(0.0, 0.03, robot.dof)
        b = a + rng.normal(0.0, 0.15, robot.dof)
        states = a + (b - a) * np.linspace(0.0, 1.0, int(np.ceil(np.linalg.norm(b - a) / step)) + 1)[:, None]
        every = all(plain.valid(q) for q in states)
        at = checker.first_not_free(states)
        assert (at < 0) == every
        assert every or not plain.valid(states[at])
        verdicts.add(every)
    assert verdicts == {True, False} and decided[0] > 0
