"""The crowd: tours, pauses, speeds, ORCA avoidance of people, walls and the robot, determinism,
smooth substeps, planned positions; and the mocap people in a compiled MuJoCo model."""

import math

import mujoco
import numpy as np
import pytest
import shapely

from mjsocial.asset.navmap import NavMap
from mjsocial.constants import CONTROL_DT, GROUP_HUMANS, HUMAN_HEIGHT, HUMAN_RADIUS, PHYSICS_DT, ROBOT_RADIUS
from mjsocial.episodes.episode import HumanSpec
from mjsocial.humans import Crowd, CrowdParams, Humans, ObstacleSet, add_humans, giving_way, wall_polygons

RES = 0.05  # m per cell
SUBSTEPS = round(CONTROL_DT / PHYSICS_DT)
FAR = np.array([50.0, 50.0])  # m, a robot out of everyone's way


def _navmap(free):
    return NavMap(free=free, origin=(0.0, 0.0), resolution=RES, robot_radius=ROBOT_RADIUS)


def _scene(free):
    """The navigability map of ``free`` and the ORCA obstacles of its walls."""
    navmap = _navmap(free)
    return navmap, ObstacleSet.from_polygons(wall_polygons(navmap))


def _room(rows: int, cols: int, wall: int = 10):
    """A ``rows`` x ``cols``-cell map with a ``wall``-cell blocked border: free cells, to edit further."""
    free = np.zeros((rows, cols), dtype=bool)
    free[wall:rows - wall, wall:cols - wall] = True
    return free


@pytest.fixture(scope="module")
def corridor():
    """An 11 m x 2 m corridor, x in [0.5, 11.5], y in [0.5, 2.5]."""
    return _scene(_room(60, 240))


@pytest.fixture(scope="module")
def two_rooms():
    """Rooms x in [0.5, 4.5] and [4.65, 8.5], y in [0.5, 4.5], a 0.15 m wall with a 0.9 m door at
    y in [2.0, 2.9], a stub wall meeting it in a T, and a table in the left room."""
    free = _room(100, 180)
    free[10:90, 90:93] = False        # the wall
    free[40:58, 90:93] = True         # the door
    free[70:73, 93:120] = False       # the stub wall
    free[20:35, 30:50] = False        # the table
    return _scene(free)


def _human(start, *waypoints):
    return HumanSpec(start_position=[*start, 0.0], start_yaw=0.0, waypoints=[[*w, 0.0] for w in waypoints])


def _crowd(world, humans, seed=0, **params):
    navmap, obstacles = world
    return Crowd(navmap, humans, np.random.default_rng(seed), 1.0, CrowdParams(**params), obstacles)


def _run(crowd, steps, robot=FAR, robot_velocity=(0.0, 0.0)):
    """(steps, N, 2) positions after each step."""
    trace = []
    for _ in range(steps):
        crowd.step(robot, robot_velocity)
        trace.append(crowd.positions)
    return np.array(trace)


def _six():
    return [_human((1.0, 1.0), (7.5, 4.0), (1.0, 4.0)), _human((8.0, 1.0), (1.0, 3.0), (8.0, 4.0)),
            _human((3.0, 4.0), (7.0, 1.0), (3.0, 1.0)), _human((6.5, 3.0), (1.0, 2.5), (6.0, 1.0)),
            _human((2.0, 2.5), (8.0, 2.5), (3.5, 1.0)), _human((7.0, 2.0), (1.0, 2.0), (4.0, 3.5))]


def test_tour_reaches_each_waypoint_and_pauses_there(two_rooms):
    tour = [(7.5, 4.0), (1.0, 4.2), (1.0, 1.0)]
    crowd = _crowd(two_rooms, [_human((1.0, 1.0), *tour)], pause=(0.5, 1.5))
    arrivals, paused_steps, was_paused = [], [], False
    for _ in range(320):
        crowd.step(FAR, (0.0, 0.0))
        if crowd.paused[0] and not was_paused:
            arrivals.append(crowd.positions[0])
            paused_steps.append(0)
        paused_steps[-1:] = [paused_steps[-1] + crowd.paused[0]] if paused_steps else []
        was_paused = bool(crowd.paused[0])
    # start -> w1 -> w2 -> back to the start -> w1 ...: the tour is closed.
    expected = [tour[0], tour[1], tour[2], (1.0, 1.0), tour[0]]
    assert len(arrivals) >= len(expected)
    np.testing.assert_allclose(np.array(arrivals)[: len(expected)], expected, atol=0.1)
    # Pauses of U(0.5, 1.5) s last 2 to 6 control steps (rounded up; the arrival step counts).
    assert all(2 <= k <= 6 for k in paused_steps[:-1]), paused_steps


def test_speeds_are_drawn_in_range_and_never_exceeded(two_rooms):
    humans = _six()
    speeds = np.concatenate([_crowd(two_rooms, humans, seed=s).speeds for s in range(20)])
    assert speeds.min() >= 0.8 and speeds.max() <= 1.2
    assert speeds.std() > 0.05  # drawn per person per episode, not one factor for all
    crowd = _crowd(two_rooms, humans)
    start = crowd.positions
    trace = np.concatenate([start[None], _run(crowd, 60)])
    step_length = np.linalg.norm(np.diff(trace, axis=0), axis=2)
    assert np.all(step_length <= crowd.speeds * CONTROL_DT + 1e-9)


def test_head_on_in_a_corridor_they_pass_without_overlap(corridor):
    humans = [_human((1.5, 1.5), (10.5, 1.5), (10.0, 1.5)), _human((10.5, 1.5), (1.5, 1.5), (2.0, 1.5))]
    crowd = _crowd(corridor, humans, pause=(0.0, 0.0))
    trace = _run(crowd, 50)
    gap = np.linalg.norm(trace[:, 0] - trace[:, 1], axis=1)
    assert gap.min() >= 2 * HUMAN_RADIUS - 0.01
    assert trace[:, 0, 0].max() > 10.4 and trace[:, 1, 0].min() < 1.6  # both got past each other


@pytest.mark.parametrize("visible", [True, False])
def test_people_avoid_a_visible_robot_and_ignore_an_invisible_one(corridor, visible):
    crowd = _crowd(corridor, [_human((1.5, 1.5), (10.5, 1.5), (10.0, 1.5))], robot_visible=visible)
    robot = np.array([6.0, 1.5])
    trace = _run(crowd, 45, robot=robot)
    clearance = np.linalg.norm(trace[:, 0] - robot, axis=1).min()
    if visible:
        assert clearance >= HUMAN_RADIUS + ROBOT_RADIUS - 0.02
    else:
        assert clearance < 0.1
    assert trace[-1, 0, 0] > 9.0


def test_six_people_stay_on_free_floor_and_off_the_walls(two_rooms):
    navmap, obstacles = two_rooms
    walls = shapely.union_all([shapely.Polygon(p) for p in wall_polygons(navmap)])
    crowd = _crowd(two_rooms, _six())
    trace = _run(crowd, 240, robot=np.array([4.0, 1.0]))
    points = trace.reshape(-1, 2)
    ij = navmap.world_to_cell(points)
    assert np.all(navmap.free[ij[:, 0], ij[:, 1]])
    assert shapely.distance(walls, shapely.points(points)).min() >= HUMAN_RADIUS - 0.02
    assert np.all(np.linalg.norm(trace - [4.0, 1.0], axis=2) >= HUMAN_RADIUS + ROBOT_RADIUS - 0.05)
    # Everyone gets somewhere: each walked at least one leg's worth.
    assert np.all(np.linalg.norm(trace[-1] - trace[0], axis=1) + np.ptp(trace, axis=0).sum(axis=1) > 2.0)


def test_same_seed_same_crowd_bit_for_bit(two_rooms):
    runs = [_run(_crowd(two_rooms, _six(), seed=seed), 80) for seed in (7, 7, 8)]
    assert np.array_equal(runs[0], runs[1])
    assert not np.array_equal(runs[0], runs[2])


def test_substeps_interpolate_without_jumps(two_rooms):
    crowd = _crowd(two_rooms, _six())
    last = crowd.positions
    for _ in range(40):
        crowd.step(FAR, (0.0, 0.0))
        positions, yaws = crowd.poses_at_substeps(SUBSTEPS)
        assert positions.shape == (SUBSTEPS, crowd.count, 2) and yaws.shape == (SUBSTEPS, crowd.count)
        np.testing.assert_array_equal(positions[-1], crowd.positions)
        np.testing.assert_allclose(yaws[-1], crowd.yaws, atol=1e-12)
        moves = np.linalg.norm(np.diff(np.concatenate([last[None], positions]), axis=0), axis=2)
        assert np.all(moves <= crowd.speeds * PHYSICS_DT + 1e-9)
        last = positions[-1]


def test_yaw_turns_toward_the_walking_direction(corridor):
    crowd = _crowd(corridor, [HumanSpec([10.5, 1.5, 0.0], 0.0, [[1.5, 1.5, 0.0], [10.5, 1.5, 0.0]])])
    _run(crowd, 12)  # walking toward -x, having started facing +x
    assert abs(abs(crowd.yaws[0]) - math.pi) < 0.05


@pytest.mark.parametrize("world, perturbation, tolerance", [
    ("corridor", 0.0, 1e-9),     # straight legs, pauses: the plan is the walk
    ("two_rooms", 0.0, 0.05),    # near walls ORCA slows people a little (time_horizon_obst); plans do not
    ("two_rooms", 0.01, 0.05),   # and with the symmetry-breaking nudge
])
def test_planned_positions_match_the_walk_when_alone(request, world, perturbation, tolerance):
    tour = [(10.5, 1.5), (3.0, 1.5)] if world == "corridor" else [(7.5, 4.0), (1.0, 4.2)]
    start = (1.5, 1.5) if world == "corridor" else (1.0, 1.0)
    crowd = _crowd(request.getfixturevalue(world), [_human(start, *tour)], perturbation=perturbation)
    plans, trace = [], []
    for _ in range(120):  # over several legs and pauses
        plans.append(crowd.planned_positions(4))
        crowd.step(FAR, (0.0, 0.0))
        trace.append(crowd.positions[0])
    trace = np.array(trace)
    for t in range(len(trace) - 4):
        np.testing.assert_allclose(plans[t][0], trace[t:t + 4], atol=tolerance)
    assert plans[0].shape == (1, 4, 2)


def test_a_person_blocked_from_its_waypoint_moves_on(corridor):
    """The robot stands on the first waypoint: the person re-plans, then gives it up for the next one."""
    crowd = _crowd(corridor, [_human((1.5, 1.5), (6.0, 1.5), (10.5, 1.5))], stuck_time=3.0, pause=(0.0, 0.0))
    trace = _run(crowd, 120, robot=np.array([6.0, 1.5]))
    assert trace[:, 0, 0].max() > 10.0


def test_a_person_whose_door_the_robot_stands_in_takes_the_other_door():
    """Two rooms, two 0.9 m doors; the robot stands in the lower one, on the person's shortest way. Held
    still before it (ORCA finds no way past), the person re-planned on the map alone, through the robot
    again, then gave up its waypoint and went on through the same door: it never got there. Now its
    re-plan goes round the robot, through the upper door."""
    free = _room(100, 180)
    free[10:90, 90:93] = False        # the wall, x in [4.5, 4.65]
    free[20:38, 90:93] = True         # the lower door, y in [1.0, 1.9]
    free[62:80, 90:93] = True         # the upper door, y in [3.1, 4.0]
    world = _scene(free)
    goal, robot = np.array([7.0, 1.45]), np.array([4.575, 1.45])
    crowd = _crowd(world, [_human((2.0, 1.45), goal, (7.5, 4.0))], pause=(0.0, 0.0))
    trace = _run(crowd, 120, robot=robot)
    reached = np.flatnonzero(np.hypot(*(trace[:, 0] - goal).T) < 0.2)
    assert len(reached) and reached[0] < 100, "never reached its waypoint"
    assert trace[:reached[0] + 1, 0, 1].max() > 3.1           # by the upper door
    assert np.hypot(*(trace[:, 0] - robot).T).min() >= CrowdParams().robot_radius + HUMAN_RADIUS - 1e-6
    # Stuck at the robot for `stuck_time` (8 s = 32 steps) before it re-planned, not longer
    still = np.hypot(*np.diff(trace[:, 0], axis=0).T) < 1e-3
    assert still.sum() <= 40, still.sum()


def test_a_waypoint_the_robot_stands_on_is_given_up_at_the_first_re_plan(corridor):
    """No way round the robot reaches a waypoint it stands on: the person gives it up when first stuck,
    and the next leg counts as not re-planned yet (stuck on it, the person re-plans it before giving up)."""
    crowd = _crowd(corridor, [_human((1.5, 1.5), (6.0, 1.5), (10.5, 1.5))], pause=(0.0, 0.0))
    stuck_steps = round(CrowdParams().stuck_time / CONTROL_DT)
    for step in range(80):
        crowd.step(np.array([6.0, 1.5]), (0.0, 0.0))
        if crowd._leg[0] == 1:
            break
    assert crowd._leg[0] == 1 and not crowd._replanned[0]
    assert step < 20 + stuck_steps   # walking to the robot (4.5 m at >= 0.8 m/s), then stuck once


def test_people_pause_only_at_their_waypoints_not_when_they_re_plan(corridor):
    """The robot stands on the first waypoint: the person re-plans and gives it up without stopping there;
    it stands still only on reaching a stop of its tour (within reach_tolerance of it)."""
    stops = np.array([(1.5, 1.5), (6.0, 1.5), (10.5, 1.5)])
    crowd = _crowd(corridor, [_human(*stops)], stuck_time=2.0, pause=(1.0, 2.0))
    paused_at = []
    for _ in range(100):
        crowd.step(np.array([6.0, 1.5]), (0.0, 0.0))
        if crowd.paused[0]:
            paused_at.append(crowd.positions[0])
    assert paused_at  # it did reach the far waypoint and pause there
    gaps = np.linalg.norm(np.array(paused_at)[:, None] - stops[None], axis=2).min(axis=1)
    assert gaps.max() <= CrowdParams().reach_tolerance + 1e-9


def test_bad_input_raises(two_rooms):
    navmap, obstacles = two_rooms
    with pytest.raises(ValueError, match=r"human 1: waypoint 1 \[0.2, 0.2\] .* not on the scene's navigable map"):
        _crowd(two_rooms, [_human((1.0, 1.0), (2.0, 2.0), (3.0, 3.0)), _human((1.0, 1.0), (0.2, 0.2), (2.0, 2.0))])
    apart = np.zeros((40, 100), dtype=bool)
    apart[5:35, 5:45] = apart[5:35, 55:95] = True  # two rooms, no door
    with pytest.raises(ValueError, match="human 0: no path to waypoint 1"):
        Crowd(_navmap(apart), [_human((1.0, 1.0), (4.0, 1.0), (1.0, 1.2))], np.random.default_rng(0), 1.0,
              CrowdParams(), [])
    with pytest.raises(ValueError, match="robot_speed"):
        Crowd(navmap, [], np.random.default_rng(0), 0.0, CrowdParams(), obstacles)
    with pytest.raises(ValueError, match="time_horizon_obst"):
        CrowdParams(time_horizon_obst=0.1)
    with pytest.raises(ValueError, match="robot_position"):
        _crowd(two_rooms, []).step([1.0], [0.0, 0.0])


def test_a_neighbour_count_beyond_the_crowd_steps_like_everyone(two_rooms):
    """10**19 passed the check and overflowed the compiled step's int64."""
    people = [_human((1.0, 1.0), (3.0, 3.0), (1.0, 3.0)), _human((3.0, 3.0), (1.0, 1.0), (3.0, 1.0))]
    runs = []
    for many in (10, 10**19):
        crowd = _crowd(two_rooms, people, max_neighbors=many)
        for _ in range(8):
            crowd.step(FAR, (0.0, 0.0))
        runs.append(crowd.positions)
    np.testing.assert_array_equal(*runs)


@pytest.mark.parametrize("field, value", [
    ("neighbor_dist", -5.0), ("neighbor_dist", float("nan")), ("max_neighbors", -3), ("max_neighbors", 2.5),
    ("perturbation", float("nan")), ("perturbation", -0.1), ("radius", float("inf")), ("robot_visible", "no"),
    ("pause", (0.0, float("inf"))), ("speed_factor", (0.8, float("inf"))), ("time_horizon_obst", float("inf")),
    ("stuck_time", float("nan")), ("give_way_distance", -1.0), ("give_way_distance", float("inf")),
])
def test_crowd_params_out_of_range_are_errors_naming_the_field(field, value):
    """Each used to be taken: a negative or NaN neighbour distance or count switched avoidance off, a NaN
    nudge made every position NaN, "no" counted as a visible robot."""
    with pytest.raises(ValueError, match=rf"CrowdParams.{field} must"):
        CrowdParams(**{field: value})


def test_no_people_is_fine(two_rooms):
    crowd = _crowd(two_rooms, [])
    crowd.step(FAR, (0.0, 0.0))
    assert crowd.count == 0 and crowd.positions.shape == (0, 2) and crowd.planned_positions(4).shape == (0, 4, 2)


# --- The MuJoCo model -------------------------------------------------------------------------------------


def _model(count=6):
    spec = mujoco.MjSpec()
    spec.worldbody.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_BOX, size=[5, 5, 0.05], pos=[0, 0, -0.05],
                            contype=1, conaffinity=1)
    robot = spec.worldbody.add_body(name="robot", pos=[0, 0, 0.3])
    robot.add_freejoint()
    robot.add_geom(name="chassis", type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[ROBOT_RADIUS, 0.25, 0],
                   contype=1, conaffinity=3)
    add_humans(spec, count)
    model = spec.compile()
    return model, mujoco.MjData(model)


def test_mocap_people_collide_with_the_robot_only():
    model, data = _model()
    humans = Humans(model)
    assert humans.count == 6
    humans.set_poses(data, [[0.4, 0.0], [2.0, 2.0]], [0.3, -2.0], floor_height=0.0)
    mujoco.mj_forward(model, data)
    assert humans.active(data).tolist() == [True, True, False, False, False, False]
    np.testing.assert_allclose(humans.yaws(data)[:2], [0.3, -2.0])
    pairs = {frozenset((int(c.geom1), int(c.geom2))) for c in data.contact[: data.ncon]}
    chassis = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "chassis")
    assert pairs == {frozenset((chassis, int(humans.geom_ids[0])))}  # none with the floor or each other
    # The capsule stands on the floor: r = HUMAN_RADIUS, from z = 0 to HUMAN_HEIGHT.
    geom = humans.geom_ids[0]
    assert model.geom_size[geom, 0] == HUMAN_RADIUS
    top = data.geom_xpos[geom, 2] + model.geom_size[geom, 1] + HUMAN_RADIUS
    bottom = data.geom_xpos[geom, 2] - model.geom_size[geom, 1] - HUMAN_RADIUS
    assert bottom == pytest.approx(0.0) and top == pytest.approx(1.7)
    humans.park(data)
    assert not humans.active(data).any()
    with pytest.raises(ValueError, match="at most 6"):
        humans.set_poses(data, np.zeros((7, 2)), np.zeros(7))


def test_the_parked_people_are_hidden_from_the_renderer():
    """Parked under the floor, each still cost a 128² depth frame about 0.15 ms (drawn, then hidden by the
    floor): `show` gives them alpha 0, which MuJoCo's renderer skips, and gives the others theirs back."""
    model, data = _model()
    humans = Humans(model)
    colours = model.geom_rgba[humans.geom_ids].copy()
    humans.show(model, 2)
    np.testing.assert_array_equal(model.geom_rgba[humans.geom_ids[:2]], colours[:2])
    assert (model.geom_rgba[humans.geom_ids[2:], 3] == 0).all()
    humans.show(model, 5)   # the next episode has more people: they are drawn again
    np.testing.assert_array_equal(model.geom_rgba[humans.geom_ids[:5]], colours[:5])
    scene = mujoco.MjvScene(model, maxgeom=100)
    mujoco.mjv_updateScene(model, data, mujoco.MjvOption(), None, mujoco.MjvCamera(), mujoco.mjtCatBit.mjCAT_ALL,
                           scene)
    drawn = {int(scene.geoms[k].objid) for k in range(scene.ngeom)
             if scene.geoms[k].objtype == mujoco.mjtObj.mjOBJ_GEOM}
    assert set(humans.geom_ids[:5].tolist()) <= drawn and int(humans.geom_ids[5]) not in drawn
    with pytest.raises(ValueError, match=r"n must be a whole number of people in \[0, 6\]"):
        humans.show(model, 7)


def test_people_stand_on_the_given_floor_overlap_without_contact_and_render_in_their_group():
    """On a floor 0.4 m up the capsule spans z in [0.4, 0.4 + HUMAN_HEIGHT]; two people overlapping each
    other (ORCA's job to prevent) make no MuJoCo contact; every capsule is in geom group GROUP_HUMANS."""
    model, data = _model(3)
    humans = Humans(model)
    floor = 0.4
    humans.set_poses(data, [[3.0, 3.0], [3.2, 3.0], [3.1, 3.1]], [0.0, 1.0, 2.0], floor_height=floor)
    mujoco.mj_forward(model, data)
    assert data.ncon == 0  # far from the robot, into each other
    for geom in humans.geom_ids:
        half_length = model.geom_size[geom, 1]
        assert data.geom_xpos[geom, 2] - half_length - HUMAN_RADIUS == pytest.approx(floor)
        assert data.geom_xpos[geom, 2] + half_length + HUMAN_RADIUS == pytest.approx(floor + HUMAN_HEIGHT)
        assert model.geom_group[geom] == GROUP_HUMANS
    np.testing.assert_allclose(humans.positions(data), [[3.0, 3.0], [3.2, 3.0], [3.1, 3.1]])


def test_add_humans_checks_its_arguments():
    spec = mujoco.MjSpec()
    add_humans(spec, 2)
    with pytest.raises(ValueError, match="already has a body"):
        add_humans(spec, 1)
    with pytest.raises(ValueError, match="count"):
        add_humans(mujoco.MjSpec(), -1)


# --- Behaviours the module docstring promises, each rebuilt from first principles --------------------------


@pytest.fixture(scope="module")
def open_room():
    """A 10 m x 10 m empty room, x and y in [0.5, 10.5]."""
    return _scene(_room(220, 220))


def test_speed_factor_is_drawn_per_person_and_scales_the_robot_speed(two_rooms):
    navmap, obstacles = two_rooms
    for robot_speed in (1.0, 2.0):
        crowd = Crowd(navmap, _six(), np.random.default_rng(3), robot_speed, CrowdParams(), obstacles)
        factors = crowd.speeds / robot_speed
        assert np.all((factors >= 0.8) & (factors <= 1.2))
        # One episode, six people: six draws from U(0.8, 1.2), not one factor shared by everyone.
        assert len(np.unique(factors)) == 6 and np.ptp(factors) > 0.05


def _pause_lengths(crowd, steps):
    """Lengths (control steps) of person 0's completed pauses over ``steps`` steps."""
    lengths, run = [], 0
    for _ in range(steps):
        standing = bool(crowd.paused[0])
        crowd.step(FAR, (0.0, 0.0))
        if standing:
            run += 1
        elif run:
            lengths.append(run)
            run = 0
    return lengths


def test_each_waypoint_pause_is_a_fresh_draw(corridor):
    """U(pause) at every waypoint: a person's pauses differ from one waypoint to the next."""
    crowd = _crowd(corridor, [_human((3.0, 1.5), (5.0, 1.5), (7.0, 1.5))], pause=(0.0, 3.0), speed_factor=(1.0, 1.0))
    lengths = _pause_lengths(crowd, 200)
    assert len(lengths) >= 6
    assert all(1 <= k <= math.ceil(3.0 / CONTROL_DT) for k in lengths), lengths
    assert len(set(lengths)) >= 3, lengths


def test_a_pausing_person_stands_still_and_keeps_its_heading(two_rooms):
    """While pausing the preferred velocity is zero (no symmetry-breaking nudge) and the yaw is kept."""
    crowd = _crowd(two_rooms, [_human((1.0, 1.0), (3.0, 4.0), (1.0, 3.0))], pause=(1.0, 2.0), perturbation=0.05)
    checked = 0
    for _ in range(120):
        standing, before, yaw_before = bool(crowd.paused[0]), crowd.positions[0], crowd.yaws[0]
        crowd.step(FAR, (0.0, 0.0))
        if standing:
            assert np.array_equal(crowd.positions[0], before) and crowd.yaws[0] == yaw_before
            assert np.array_equal(crowd.velocities[0], [0.0, 0.0])
            checked += 1
    assert checked >= 8 and abs(math.sin(crowd.yaws[0])) > 0.1  # paused several times, not facing +x


def test_yaw_relaxes_toward_the_walking_direction_with_its_time_constant(open_room):
    """Walking straight along +y from a start facing +x: the heading error decays as exp(-t / tau)."""
    tau = 0.3
    crowd = _crowd(open_room, [HumanSpec([5.025, 2.025, 0.0], 0.0, [[5.025, 9.025, 0.0], [5.025, 2.025, 0.0]])],
                   perturbation=0.0,
                   yaw_time_constant=tau)
    for k in range(1, 9):
        crowd.step(FAR, (0.0, 0.0))
        vx, vy = crowd.velocities[0]
        assert abs(vx) < 1e-9 and vy > 0.5  # walking along +y
        expected = math.pi / 2 * (1.0 - math.exp(-k * CONTROL_DT / tau))
        assert crowd.yaws[0] == pytest.approx(expected, abs=1e-9), k


def test_substep_yaws_turn_the_short_way_across_pi(corridor):
    """A person facing just past -pi turns toward ~+pi: the substep yaws stay near pi, never sweeping
    through 0 the long way round."""
    crowd = _crowd(corridor, [HumanSpec([10.0, 1.0, 0.0], -3.0, [[2.0, 1.4, 0.0], [10.0, 1.0, 0.0]])],
                   perturbation=0.0)
    crossed = False
    for _ in range(8):
        yaw_before = crowd.yaws[0]
        crowd.step(FAR, (0.0, 0.0))
        _, yaws = crowd.poses_at_substeps(SUBSTEPS)
        crossed |= np.sign(yaw_before) != np.sign(crowd.yaws[0])
        # every substep within the short arc between the two poses, all of it near pi
        short = abs(math.remainder(crowd.yaws[0] - yaw_before, 2 * math.pi))
        for yaw in yaws[:, 0]:
            assert abs(math.remainder(yaw - yaw_before, 2 * math.pi)) <= short + 1e-12
            assert abs(math.remainder(yaw - math.pi, 2 * math.pi)) < 0.2
    assert crossed  # the heading did go across +-pi


def test_people_keep_their_orca_distance_from_a_robot_driving_at_them(corridor):
    """The robot drives head-on down the corridor; people, seeing its real velocity and taking all the
    avoidance, never come closer than their radius plus the robot's ORCA radius (less 1 cm)."""
    params = CrowdParams()
    for speed in (0.5, 1.0):
        crowd = _crowd(corridor, [_human((1.5, 1.5), (10.5, 1.5), (10.0, 1.5))])
        robot, velocity = np.array([9.0, 1.5]), np.array([-speed, 0.0])
        closest = math.inf
        for _ in range(40):
            crowd.step(robot, velocity)
            robot = robot + velocity * CONTROL_DT
            closest = min(closest, float(np.linalg.norm(crowd.positions[0] - robot)))
        assert closest >= params.radius + params.robot_radius - 0.01, speed
        assert crowd.positions[0, 0] > 10.0  # and it got past


def test_planned_positions_stand_at_a_waypoint_whose_pause_is_not_drawn_yet(corridor):
    """1 m legs at 0.25 m per step and 0.5 s pauses: 4 steps walking, 2 standing, 4 walking, then standing
    at the second waypoint to the end of the horizon (its pause is drawn only when that leg begins)."""
    crowd = _crowd(corridor, [_human((2.0, 1.5), (3.0, 1.5), (4.0, 1.5))], speed_factor=(1.0, 1.0),
                   pause=(0.5, 0.5), perturbation=0.0)
    plan = crowd.planned_positions(20)[0]
    x = np.r_[2.0 + 0.25 * np.arange(1, 5), 3.0, 3.0, 3.0 + 0.25 * np.arange(1, 5), np.full(10, 4.0)]
    np.testing.assert_allclose(plan, np.stack([x, np.full(20, 1.5)], axis=1), atol=1e-9)


def _closest_within(relative, velocity, horizon):
    """Smallest |relative + velocity t| over t in [0, horizon] (m)."""
    speed_sq = velocity @ velocity
    t = 0.0 if speed_sq == 0.0 else min(max(-(relative @ velocity) / speed_sq, 0.0), horizon)
    return float(np.linalg.norm(relative + velocity * t))


@pytest.mark.parametrize("start, robot_velocity", [
    ((9.5, 5.5), lambda k: (-1.0, 0.0)),                                               # head-on
    ((6.5, 5.5), lambda k: (-0.5 * math.cos(0.3 * k), 0.5 * math.sin(0.3 * k))),       # turning near them
    ((5.5, 5.6), lambda k: (0.0, 0.0)),                                                # standing in the way
], ids=["head_on", "turning", "standing"])
def test_people_take_all_of_the_avoidance_of_the_robot(open_room, start, robot_velocity):
    """The robot does not reciprocate, so each person's own new velocity must avoid it for the whole ORCA
    time horizon: relative to the robot going on at its velocity, the straight line from the positions at
    the start of the step stays at least the person's radius plus the robot's ORCA radius away."""
    params = CrowdParams()
    crowd = _crowd(open_room, [_human((1.5, 5.5), (9.5, 5.5), (1.5, 5.5))])
    robot = np.array(start)
    for k in range(40):
        velocity = np.array(robot_velocity(k))
        before = crowd.positions[0]
        crowd.step(robot, velocity)
        clearance = _closest_within(before - robot, crowd.velocities[0] - velocity, params.time_horizon)
        assert clearance >= params.radius + params.robot_radius - 1e-6, k
        robot = robot + velocity * CONTROL_DT


def test_no_one_walks_into_a_person_held_still_by_the_robot():
    """A person held still next to the robot (the rule above) does not do the half of the avoidance others
    count on: person 4 used to walk 22 cm deep into person 5 here (0.379 m between centres at step 28)."""
    from mjsocial import suite

    env = suite.load("socialnav", "all_state", task_kwargs={"split": "train", "seed": 0,
                                                            "episode_ids": ["train-002-large_0014"]})
    env.reset()
    closest = np.inf
    for _ in range(60):
        env.step(0)   # STOP: the robot stands where person 5 wants to pass
        positions = env.task.crowd.positions
        gaps = np.linalg.norm(positions[:, None] - positions[None], axis=-1)[np.triu_indices(len(positions), 1)]
        closest = min(closest, gaps.min())
    assert closest >= 2 * HUMAN_RADIUS - 0.01, closest


def test_a_person_starting_in_a_gap_only_the_robot_fits_walks_out_of_it():
    """Off the walk map, a start moved to its nearest walk-map cell as the crow flies: here that cell lies
    beyond the thin wall beside the gap, and the walk-map plan from it succeeds (round by a door), so the
    person walked into the wall for the whole episode, and every re-plan moved it there again."""
    free = _room(100, 210)             # 10 x 4 m, x in [0.5, 10], y in [0.5, 4.5]
    free[10:40, 90:140] = False        # below the gap, x in [4.5, 7]
    free[53:55, 90:140] = False        # the thin wall above it, y in [2.65, 2.75]
    free[55:90, 140:142] = False       # the wall between the upper room and the right one, ...
    free[66:86, 140:142] = True        # ... with a 1 m door in it
    world = _scene(free)               # the gap, y in [2.0, 2.65]: 0.65 m, the robot fits (0.5), a person not
    start, goal = (5.75, 2.325), (8.5, 2.3)
    navmap = world[0]
    assert navmap.is_navigable(start) and not navmap.with_robot_radius(HUMAN_RADIUS + RES).is_navigable(start)
    crowd = _crowd(world, [_human(start, goal, (2.0, 2.3))], pause=(0.0, 0.0))
    trace = _run(crowd, 40)[:, 0]
    assert np.linalg.norm(trace - goal, axis=1).min() < 0.3, trace[-1]   # 2.75 m along the gap


@pytest.fixture(scope="module")
def narrow_passage():
    """Rooms x in [0.5, 3.5] and [6.5, 9.5], y in [0.5, 4.5], joined by a 3 m corridor 1.0 m wide (y in
    [2.0, 3.0]): too narrow for two people (1.2 m side by side)."""
    free = _room(100, 200)
    free[10:90, 70:130] = False
    free[40:60, 70:130] = True
    return _scene(free)


def test_face_to_face_in_a_passage_too_narrow_for_both_they_get_past(narrow_passage):
    """Two people meet in a corridor too narrow for both: one ends up out of the other's way (pushed back
    along the corridor, or giving way), and both reach their waypoints without overlapping."""
    goals = np.array([(8.5, 2.5), (1.5, 2.5)])
    # Each tour's next waypoint lies beyond the other as well: giving up a waypoint does not end it.
    humans = [_human((1.5, 2.5), goals[0], (8.5, 4.0)), _human((8.5, 2.5), goals[1], (1.5, 1.0))]
    crowd = _crowd(narrow_passage, humans, pause=(0.0, 0.0))
    trace = _run(crowd, 240)   # 60 s; 7 m at about 1 m/s each, alone
    gaps = np.linalg.norm(trace[:, 0] - trace[:, 1], axis=1)
    assert gaps.min() >= 2 * HUMAN_RADIUS - 0.05
    for i in range(2):
        assert np.linalg.norm(trace[:, i] - goals[i], axis=1).min() < 0.2, f"person {i} ends at {trace[-1, i]}"


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_face_to_face_stuck_on_the_same_step_one_still_gives_way(narrow_passage, seed):
    """Starting face to face, both get stuck on the same step. The give-way decided at the first one's
    event was undone by the second one's, handled next in the same step: its re-plan dropped the refuge,
    and neither ever got past (every seed here). Without giving way, none got past in these 40 s either."""
    goals = np.array([(8.5, 2.5), (1.5, 2.5)])
    humans = [_human((5.0, 2.5), goals[0], (8.5, 4.0)), _human((5.6, 2.5), goals[1], (1.5, 1.0))]
    trace = _run(_crowd(narrow_passage, humans, seed=seed, pause=(0.0, 0.0)), 160)   # 40 s
    for i in range(2):
        assert np.linalg.norm(trace[:, i] - goals[i], axis=1).min() < 0.2, f"person {i} ends at {trace[-1, i]}"


def test_a_give_way_that_fails_is_not_repeated_with_the_same_one():
    """Here, beside the standing robot, persons 0 and 1 stood locked from 48 s to the end of the episode:
    the one giving way got stuck on its way, and the same give-way was ordered again at every stuck event.
    Now the two do not give way to each other again on these legs: the lock lasts 23 s."""
    from mjsocial import suite

    env = suite.load("socialnav", "all_state", task_kwargs={"split": "val", "seed": 6,
                                                            "episode_ids": ["val-001-medium_0000"]})
    env.reset()
    crowd, locked, longest = env.task.crowd, 0, 0
    for _ in range(500):
        env.step(0)
        slow = (np.hypot(*crowd.velocities.T) < 0.05) & ~crowd.paused
        close = np.linalg.norm(crowd.positions[0] - crowd.positions[1]) < 1.0
        locked = locked + 1 if slow[0] and slow[1] and close else 0
        longest = max(longest, locked)
    assert longest * CONTROL_DT < 60.0, longest * CONTROL_DT


def test_two_people_give_way_to_each_other_once_on_the_same_legs(monkeypatch):
    """Beside the standing robot, which blocked person 0's way, persons 1 and 0 took turns: person 1 gave
    way, came back, and gave way again, 9 times on the same legs, and person 0, re-planned by every one of
    them, never gave up its waypoint (14 stuck events on one leg; without giving way, at most 2). Between
    two give-ways of the same pair, both must have started another leg. Each person used to remember only
    the last one it gave way with, so a give-way with someone else in between lifted the bar: here 0 and 1
    gave way to each other 4 times while 1 stayed on its first leg."""
    from mjsocial import suite
    from mjsocial.humans import crowd as crowd_module

    orders = []
    give_way = crowd_module.Crowd._give_way

    def recording(self, i, j):
        done = give_way(self, i, j)
        if done:
            orders.append((*sorted((int(i), int(j))), self._leg.copy()))
        return done

    monkeypatch.setattr(crowd_module.Crowd, "_give_way", recording)
    env = suite.load("socialnav", "all_state", task_kwargs={"split": "val", "seed": 0,
                                                            "episode_ids": ["val-001-medium_0001"]})
    env.reset()
    for _ in range(500):
        env.step(0)
    assert orders
    last = {}   # (a, b) -> the legs of everyone at the pair's last give-way
    for a, b, legs in orders:
        if (a, b) in last:
            before = last[a, b]
            assert legs[a] > before[a] and legs[b] > before[b], (a, b, before[[a, b]], legs[[a, b]])
        last[a, b] = legs


def test_people_locked_face_to_face_in_a_corridor_one_gives_way():
    """In this scene's 1.1 m corridor, walls at an angle wedge two people so that neither ORCA nor pushing
    parts them; re-planning sent them through each other again, and they stood there for the whole episode
    (from 5 s on, in seeds 3 and 6). Now person 1 backs out to a spot off person 0's path and waits: it
    reaches its first waypoint in 10 s. (Person 0's first waypoint lies beside the robot, which stands still.)"""
    from mjsocial import suite

    for seed in (3, 6):
        env = suite.load("socialnav", "all_state", task_kwargs={"split": "val", "seed": seed,
                                                                "episode_ids": ["val-000-small_0002"]})
        env.reset()
        crowd = env.task.crowd
        waypoint = env.task.episode.humans[1].waypoints[0, :2]
        closest = np.inf
        for _ in range(120):   # 30 s
            env.step(0)
            closest = min(closest, float(np.linalg.norm(crowd.positions[1] - waypoint)))
        assert closest < 0.2, f"seed {seed}: person 1 came no closer than {closest:.2f} m to {waypoint}"


def test_a_refuge_is_off_the_others_path_and_reached_without_touching_it(narrow_passage):
    navmap, _ = narrow_passage
    walk = navmap.with_robot_radius(HUMAN_RADIUS + RES)
    position, other = np.array([5.0, 2.5]), np.array([5.6, 2.5])   # face to face, 0.6 m: touching
    other_path = np.array([(1.5, 2.5)])                            # it walks west, through the person
    found = giving_way.refuge(walk, navmap, position, other, other_path, HUMAN_RADIUS, 2 * HUMAN_RADIUS + 0.1)
    path = found.path
    assert np.array_equal(path[0], position)
    # Out of the corridor, west (the way it came) into the left room, off the line the other walks.
    refuge = path[-1]
    assert refuge[0] < 3.5 and abs(refuge[1] - 2.5) >= 2 * HUMAN_RADIUS + 0.1 - RES
    # On the way, never nearer the (standing) other than when it started, and never through a wall.
    along = np.concatenate([a + np.linspace(0, 1, 20)[:, None] * (b - a) for a, b in zip(path[:-1], path[1:])])
    assert np.linalg.norm(along - other, axis=1).min() >= 0.6 - 1e-9
    assert all(navmap.line_of_sight(a, b) for a, b in zip(path[:-1], path[1:]))
    # The other is past the refuge after walking to the point of its path beside it, plus a contact distance.
    assert found.passing_distance == pytest.approx(5.6 - refuge[0] + 2 * HUMAN_RADIUS, abs=2 * RES)


def test_a_refuge_keeps_clear_of_the_robot_standing_in_the_way(narrow_passage):
    """The robot standing at the corridor's west mouth closes the way the person would back out by; the
    other person closes the east one."""
    navmap, _ = narrow_passage
    walk = navmap.with_robot_radius(HUMAN_RADIUS + RES)
    args = (walk, navmap, (5.0, 2.5), (5.6, 2.5), np.array([(1.5, 2.5)]), HUMAN_RADIUS, 2 * HUMAN_RADIUS + 0.1)
    keep = ROBOT_RADIUS + 0.1 + HUMAN_RADIUS      # the crowd's robot radius plus a person's
    assert giving_way.refuge(*args, standing=[((3.0, 2.5), keep)]) is None
    robot = np.array([2.0, 1.5])                  # in the left room, beside the way out
    path = giving_way.refuge(*args, standing=[(robot, keep)]).path
    along = np.concatenate([a + np.linspace(0, 1, 20)[:, None] * (b - a) for a, b in zip(path[:-1], path[1:])])
    assert np.linalg.norm(along - robot, axis=1).min() >= keep - 1e-9


def test_no_refuge_in_a_dead_end(narrow_passage):
    """A person at the closed end of a dead end, the other in its mouth: it has nowhere to go."""
    navmap, _ = narrow_passage
    free = navmap.free.copy()
    free[:, 130:] = False              # close the corridor's east end: a dead end from x = 3.5 to 6.5
    dead_end = _navmap(free)
    walk = dead_end.with_robot_radius(HUMAN_RADIUS + RES)
    found = giving_way.refuge(walk, dead_end, (6.0, 2.5), (5.4, 2.5), np.array([(6.1, 2.5)]), HUMAN_RADIUS,
                              2 * HUMAN_RADIUS + 0.1)
    assert found is None


def test_refuges_keep_clear_of_the_path_the_other_walks_and_of_everyone_on_the_way(monkeypatch):
    """Over shipped episodes with the robot standing: every refuge lies off the path the other then walks
    (it was found against the other's old path, and 43 of 698 refuges lay within contact of the new one),
    and the way there, first step included, comes no nearer the other, the robot or a third person standing
    still than allowed (the first step was not checked: 69 of 698 cut into the other's contact distance;
    third people were not looked at, and the way to a refuge could run through one standing in it)."""
    from mjsocial import suite
    from mjsocial.humans import crowd as crowd_module

    checked, thirds = [], []
    give_way = crowd_module.Crowd._give_way

    def checking(self, i, j):
        if not give_way(self, i, j):
            return False
        yielder = i if not np.isnan(self._refuge_wait[i]) else j   # the other's wait was cleared
        other = j if yielder == i else i
        standing = [k for k in range(len(self._position)) if k not in (i, j)
                    and np.hypot(*self._velocity[k]) < crowd_module._STANDING_SPEED]
        refuge, route = self._path[yielder][-1], np.vstack([self._position[other], self._path[other]])
        off_route, _ = giving_way._nearest_on_polyline(route, refuge[0], refuge[1])
        assert off_route >= 2 * HUMAN_RADIUS + crowd_module._PASSING_GAP - 1e-9
        path = self._path[yielder]
        along = np.concatenate([a + np.linspace(0, 1, 50)[:, None] * (b - a) for a, b in zip(path[:-1], path[1:])])
        for centre, keep in ((self._position[other], 2 * HUMAN_RADIUS),
                             (self._robot_position, self.params.robot_radius + HUMAN_RADIUS),
                             *((self._position[k], 2 * HUMAN_RADIUS) for k in standing)):
            start = np.linalg.norm(path[0] - centre)
            assert np.linalg.norm(along - centre, axis=1).min() >= min(keep, start) - 1e-6
        checked.append(yielder)
        thirds.append(len(standing))
        return True

    monkeypatch.setattr(crowd_module.Crowd, "_give_way", checking)
    env = suite.load("socialnav", "all_state", task_kwargs={"split": "val", "seed": 3})
    for k in range(len(env.task.source.episodes)):
        env.task.set_next_episode(k)
        env.reset()
        for _ in range(200):
            env.step(0)
    assert len(checked) >= 20, len(checked)
    assert sum(thirds) >= 10, thirds   # third people standing still at give-ways: they were checked
