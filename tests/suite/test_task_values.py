"""Values the socialnav task reports, checked against independent computations.

Each test rebuilds an observation, a reward term or a metric from the simulator's ground truth (the robot
pose in ``physics``, the people's state in ``task.crowd``, the goal) with its own arithmetic: its own
rotation matrices, distances and block means, never the function under test.

Robot frame: x forward, y left; a world point p seen from pose (x, y, yaw) is R(-yaw) @ (p - (x, y)).
"""

import math

import mujoco
import numpy as np
import pytest

from mjsocial import constants, suite
from mjsocial.robot import DiscreteAction
from suite_helpers import follow_shortest_path, occupancy_ray

STOP, FORWARD = int(DiscreteAction.STOP), int(DiscreteAction.MOVE_FORWARD)
LEFT, RIGHT = int(DiscreteAction.TURN_LEFT), int(DiscreteAction.TURN_RIGHT)


def rotation(theta: float) -> np.ndarray:
    """The 2x2 matrix turning a vector by ``theta`` rad counter-clockwise."""
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, -s], [s, c]])


def in_robot_frame(pose, points) -> np.ndarray:
    """(..., 2) world points -> the frame of ``pose``: R(-yaw) @ (p - xy)."""
    return (np.asarray(points, float) - pose[:2]) @ rotation(-pose[2]).T


def in_line_of_sight(env, person: int) -> bool:
    """Whether a plain ``mj_ray`` from the robot's camera to the person's axis at 0.5, 1.0 or 1.6 m above
    the floor meets no collision hull before the person's near surface (the fraction of the segment where
    its planar distance to the axis falls to the radius)."""
    physics, crowd = env.physics, env.task.crowd
    model, data = physics.model.ptr, physics.data.ptr
    origin = data.cam_xpos[physics.scene.robot.camera_id].copy()
    groups = np.zeros(mujoco.mjNGROUP, np.uint8)
    groups[constants.GROUP_COLLISION] = 1
    planar = math.dist(origin[:2], crowd.positions[person])
    surface = max(planar - crowd.radii[person], 0.0) / planar
    for height in (0.5, 1.0, 1.6):
        target = np.r_[crowd.positions[person], physics.scene.asset.floor_height + height]
        geomid = np.array([-1], np.int32)
        x = mujoco.mj_ray(model, data, origin, target - origin, groups, 1, physics.scene.robot.body_id, geomid)
        if geomid[0] < 0 or x >= surface:
            return True
    return False


def expected_state_humans(env, max_humans: int, sensor_range: float, occlusion: bool = False):
    """The state observation's people, built from the crowd: rows (x, y, vx, vy, r) in the robot frame,
    nearest first, only those within ``sensor_range`` (and in line of sight, with ``occlusion``),
    zero-padded; and the mask."""
    pose = env.physics.robot_pose()
    crowd = env.task.crowd
    rot = rotation(-pose[2])
    positions = (crowd.positions - pose[:2]) @ rot.T
    velocities = crowd.velocities @ rot.T
    distances = np.linalg.norm(crowd.positions - pose[:2], axis=1)
    rows = np.zeros((max_humans, 5))
    mask = np.zeros(max_humans)
    order = [i for i in np.argsort(distances, kind="stable") if distances[i] <= sensor_range
             and (not occlusion or in_line_of_sight(env, i))][:max_humans]
    for row, i in enumerate(order):
        rows[row] = (*positions[i], *velocities[i], crowd.radii[i])
        mask[row] = 1.0
    return rows, mask


def test_state_humans_are_positions_and_velocities_rotated_into_the_robot_frame():
    """``obs["humans"]`` rows are each person's position and velocity turned into the robot frame
    (R(-yaw) applied to the offset and to the world velocity), nearest first, with the radius; the mask
    marks the filled rows. medium_state seed 0 starts at yaw ≈ 90°, so a frame left unrotated is far off;
    the velocities are checked after some steps, once the people walk. Everyone within range is listed
    (``human_occlusion=False``: three of the four are behind walls)."""
    env = suite.load("socialnav", "medium_state", task_kwargs={"seed": 0, "human_occlusion": False})
    timestep = env.reset()
    assert abs(env.physics.robot_pose()[2] - 1.566) < 0.01  # the frames differ by about 90°
    walked = 0
    for step, action in enumerate([None, FORWARD, STOP, LEFT, FORWARD, STOP]):
        if action is not None:
            timestep = env.step(action)
        obs = timestep.observation
        rows, mask = expected_state_humans(env, env.task.config.max_humans, env.task.config.human_sensor_range)
        assert mask.sum() == 4, "all four people are within the default 10 m"
        np.testing.assert_array_equal(obs["humans_mask"], mask)
        np.testing.assert_allclose(obs["humans"][:, :2], rows[:, :2], atol=1e-5,
                                   err_msg=f"positions, step {step}")
        np.testing.assert_allclose(obs["humans"][:, 2:4], rows[:, 2:4], atol=1e-5,
                                   err_msg=f"velocities, step {step}")
        np.testing.assert_allclose(obs["humans"][:, 4], rows[:, 4], atol=1e-6)
        walked += np.abs(rows[:, 2:4]).max() > 0.2
    assert walked >= 3, "the people must walk for the velocity rows to mean anything"


def test_human_sensor_range_drops_people_farther_away():
    """With ``human_sensor_range=3.0`` only the people within 3 m of the robot are in the state
    observation (medium_state seed 0: two of four at reset), nearest first; the rows after them are zero
    (walls hide no one here: ``human_occlusion=False``)."""
    env = suite.load("socialnav", "medium_state",
                     task_kwargs={"seed": 0, "human_sensor_range": 3.0, "human_occlusion": False})
    timestep = env.reset()
    seen = []
    for step, action in enumerate([None, STOP, STOP, FORWARD]):
        if action is not None:
            timestep = env.step(action)
        obs = timestep.observation
        distances = np.linalg.norm(env.task.crowd.positions - env.physics.robot_pose()[:2], axis=1)
        near = int(np.sum(distances <= 3.0))
        assert 0 < near < len(distances), "some people must be within the range and some beyond it"
        np.testing.assert_array_equal(obs["humans_mask"], [1.0] * near + [0.0] * (6 - near),
                                      err_msg=f"step {step}: distances {np.round(distances, 2)}")
        np.testing.assert_array_equal(obs["humans"][near:], 0.0)
        rows, _ = expected_state_humans(env, 6, 3.0)
        np.testing.assert_allclose(obs["humans"], rows, atol=1e-5)
        seen.append(near)
    assert seen[0] == 2


def test_state_humans_are_the_people_in_line_of_sight():
    """By default (``human_occlusion``) the state observation lists only the people within range whom a
    ray from the camera reaches before any collision hull, rebuilt here with one ``mj_ray`` per point:
    all_state seed 0, drawn at random, 150 random steps over several episodes, with people both hidden
    and seen within range."""
    env = suite.load("socialnav", "all_state", task_kwargs={"seed": 0, "shuffle": True})
    rng = np.random.default_rng(0)
    timestep = env.reset()
    hidden = seen = 0
    for step in range(150):
        if timestep.last():
            timestep = env.reset()
        obs, cfg = timestep.observation, env.task.config
        rows, mask = expected_state_humans(env, cfg.max_humans, cfg.human_sensor_range, occlusion=True)
        np.testing.assert_array_equal(obs["humans_mask"], mask, err_msg=f"step {step}")
        np.testing.assert_allclose(obs["humans"], rows, atol=1e-5, err_msg=f"step {step}")
        in_range = int(np.sum(np.linalg.norm(env.task.crowd.positions - env.physics.robot_pose()[:2], axis=1)
                              <= cfg.human_sensor_range))
        seen += int(mask.sum())
        hidden += in_range - int(mask.sum())
        timestep = env.step(int(rng.integers(1, 4)))
    assert seen > 50 and hidden > 50, (seen, hidden)


def test_privileged_positions_and_plans_are_in_the_robot_frame():
    """``privileged_observation``: ``human_positions`` (max_humans, 2) and ``human_future_positions``
    (max_humans, future_horizon, 2) are the crowd's positions and its planned positions turned into the
    robot frame, people in crowd order, padded with zeros; ``human_mask`` marks the people."""
    env = suite.load("socialnav", "medium_state", task_kwargs={"seed": 0})
    env.reset()
    task = env.task
    assert task.config.future_horizon == 4 and task.config.max_humans == 6
    for step, action in enumerate([None, FORWARD, LEFT, STOP]):
        if action is not None:
            env.step(action)
        pose = env.physics.robot_pose()
        priv = task.privileged_observation(env.physics)
        n = len(task.crowd.positions)
        assert n == 4 and priv["human_count"] == n
        np.testing.assert_array_equal(priv["human_mask"], [1.0] * n + [0.0] * (6 - n))
        rot = rotation(-pose[2])
        positions = (task.crowd.positions - pose[:2]) @ rot.T
        plans = (task.crowd.planned_positions(4) - pose[:2]) @ rot.T
        assert priv["human_positions"].shape == (6, 2) and priv["human_future_positions"].shape == (6, 4, 2)
        np.testing.assert_allclose(priv["human_positions"][:n], positions, atol=1e-5, err_msg=f"step {step}")
        np.testing.assert_allclose(priv["human_future_positions"][:n], plans, atol=1e-5, err_msg=f"step {step}")
        np.testing.assert_array_equal(priv["human_positions"][n:], 0.0)
        np.testing.assert_array_equal(priv["human_future_positions"][n:], 0.0)
        np.testing.assert_allclose(priv["robot_pose"], pose, atol=1e-5)


def test_robot_velocity_observation_is_forward_speed_and_yaw_rate():
    """``obs["robot_velocity"]`` is (forward m/s, yaw rate rad/s): holding the twist (0.5 m/s, 0.5 rad/s)
    for four control steps, it reads (0.5, 0.5) within 5 % (a lateral velocity would read ≈ 0)."""
    env = suite.load("socialnav", "small_continuous",
                     task_kwargs={"seed": 0, "observation": "state", "humans": False})
    env.reset()
    for _ in range(4):
        timestep = env.step(np.array([0.5, 0.5]))
    np.testing.assert_allclose(timestep.observation["robot_velocity"], [0.5, 0.5], rtol=0.05)


def test_progress_reward_is_the_geodesic_decrease_and_gps_compass_is_the_current_pose():
    """Every step: ``reward_terms["progress"]`` = 1.5 × (geodesic before the step − after), nonzero after
    a FORWARD; and the GPS+compass reading (ground-truth odometry) is (ρ, φ) of the goal seen from the pose
    the step ended in, φ counter-clockwise from the robot's forward axis."""
    env = suite.load("socialnav", "small", task_kwargs={"seed": 0, "observation": "state", "humans": False})
    timestep = env.reset()
    task = env.task
    assert task.reward_config.progress_weight == 1.5
    moved = 0
    # Turned away from the wall the episode starts facing, into open floor (FORWARD into it stops at the wall).
    for step, action in enumerate([None, RIGHT, RIGHT, RIGHT, FORWARD, FORWARD, LEFT, FORWARD, FORWARD, STOP]):
        if action is not None:
            before = task.geodesic
            timestep = env.step(action)
            after = task.geodesic
            navmap = env.physics.scene.asset.navmap
            assert after == pytest.approx(navmap.distance_to_goal(
                navmap.distance_field(task.goal), env.physics.robot_pose()[:2], task.goal, snap_to_reachable=True))
            assert task.reward_terms["progress"] == pytest.approx(1.5 * (before - after), abs=1e-9), f"step {step}"
            if action == FORWARD:
                assert abs(task.reward_terms["progress"]) > 0.05, f"step {step}: a FORWARD changes the geodesic"
                moved += 1
        x, y, yaw = env.physics.robot_pose()
        offset = rotation(-yaw) @ (task.goal - (x, y))
        rho, phi = timestep.observation["pointgoal_with_gps_compass"]
        assert rho == pytest.approx(np.hypot(*offset), abs=1e-4), f"step {step}"
        assert phi == pytest.approx(math.atan2(offset[1], offset[0]), abs=1e-4), f"step {step}"
    assert moved == 4


def test_state_lidar_sees_the_people():
    """The state mode's lidar hits the people's capsules (it hides only the robot and the unused groups):
    over some STOP steps among people, some beam's geom is a person's, and every such beam's range is where
    that beam's ray meets the person's circle (radius HUMAN_RADIUS about the crowd position) at the lidar's
    height: at least the centre distance less the radius, and exactly that for a beam aimed at the centre."""
    env = suite.load("socialnav", "medium_state", task_kwargs={"seed": 0})
    env.reset()
    physics = env.physics
    lidar = env.task._sensors(physics.scene)[1]
    person_of_geom = {int(g): i for i, g in enumerate(physics.scene.humans.geom_ids)}
    base = physics.model.ptr.body(physics.scene.robot.body_name).id
    radius = constants.HUMAN_RADIUS
    beams_on_people = 0
    for step in range(8):
        timestep = env.step(STOP)
        scan = timestep.observation["lidar"]
        origin = physics.data.xpos[base][:2]  # the beams start LIDAR_HEIGHT straight above the base origin
        yaw = physics.robot_pose()[2]
        people = env.task.crowd.positions
        for beam, g in enumerate(lidar.last_geom_ids):
            if int(g) not in person_of_geom:
                continue
            centre = people[person_of_geom[int(g)]] - origin
            direction = np.array([math.cos(yaw + lidar.angles[beam]), math.sin(yaw + lidar.angles[beam])])
            along = direction @ centre
            miss = np.hypot(*centre) ** 2 - along ** 2  # squared distance of the centre from the ray
            assert miss <= (radius + 0.01) ** 2, f"step {step}, beam {beam}: the ray passes the person by"
            entry = along - math.sqrt(max(radius ** 2 - miss, 0.0))
            assert scan[beam] >= np.hypot(*centre) - radius - 0.01
            assert scan[beam] == pytest.approx(entry, abs=0.005), f"step {step}, beam {beam}"
            beams_on_people += 1
    assert beams_on_people >= 1, "no lidar beam hit a person"


def test_falcon_depth_is_a_256_render_mean_pooled_to_128():
    """The ``falcon`` task renders depth at 256² and averages 2×2 blocks: its observation equals the block
    mean of a 256² `DepthCamera` render of the same data."""
    from mjsocial.sensors import DepthCamera

    env = suite.load("socialnav", "falcon", task_kwargs={"seed": 0, "area_classes": ("small",)})
    timestep = env.reset()
    physics = env.physics
    camera = DepthCamera(physics.model.ptr, physics.scene.robot.camera_name, 256, 256)
    try:
        for action in (None, FORWARD, LEFT):
            if action is not None:
                timestep = env.step(action)
            depth = timestep.observation["depth"]
            assert depth.shape == (128, 128, 1)
            full = camera.render(physics.data.ptr)[..., 0].astype(np.float64)
            pooled = full.reshape(128, 2, 128, 2).mean(axis=(1, 3))
            np.testing.assert_allclose(depth[..., 0], pooled, atol=1e-6)
    finally:
        camera.close()


def test_oracle_episode_spl_uses_the_episode_geodesic_and_records_the_current_geodesic():
    """A successful oracle episode: SPL = l / max(path length, l) with l the episode's geodesic start-goal
    distance (not the straight one), and the recorder holds the task's geodesic after every step (the last
    one being ``task.geodesic``), the start's first."""
    env = suite.load("socialnav", "small", task_kwargs={"seed": 0, "humans": False, "observation": "state"})
    env.reset()
    task = env.task
    ep = task.episode
    start = env.physics.robot_pose()
    start_geodesic = task.geodesic
    straight = np.hypot(*(task.goal - start[:2]))
    assert ep.geodesic_distance > straight + 0.05, "the check needs geodesic and straight distances apart"
    geodesics = []
    timestep = follow_shortest_path(env, on_step=lambda _: geodesics.append(task.geodesic))
    metrics = task.episode_metrics
    assert timestep.last() and metrics["success"] == 1
    path = metrics["path_length"]
    assert abs(ep.geodesic_distance / max(path, ep.geodesic_distance) - straight / max(path, straight)) > 0.01
    assert metrics["spl"] == pytest.approx(ep.geodesic_distance / max(path, ep.geodesic_distance))
    assert task.recorder.geodesic[-1] == task.geodesic
    np.testing.assert_array_equal(task.recorder.geodesic, [start_geodesic] + geodesics)


def test_social_terms_are_gated_by_the_geodesic_not_the_straight_distance():
    """Proximity counts while the GEODESIC distance to the goal exceeds 2 m: a robot standing behind a
    wall, under 1.6 m from the goal in a straight line but over 3 m away along the floor, with a person
    about a metre away, gets the proximity penalty -0.003 exp(-d / 2)."""
    env = suite.load("socialnav", "medium", task_kwargs={"seed": 0, "observation": "state",
                                                         "episode_ids": ["val-001-medium_0000"]})
    env.reset()
    task, physics = env.task, env.physics
    navmap = physics.scene.asset.navmap
    field = navmap.distance_field(task.goal)
    cells = np.argwhere(navmap.navigable)
    xy = navmap.cell_to_world(cells)
    straight = np.linalg.norm(xy - task.goal, axis=1)
    geodesic = field[cells[:, 0], cells[:, 1]]
    behind_wall = np.flatnonzero((straight < 1.6) & (geodesic > 3.0) & np.isfinite(geodesic))
    assert len(behind_wall), "the scene has a spot behind a wall from the goal"
    spot = xy[behind_wall[np.argmax(geodesic[behind_wall] - straight[behind_wall])]]
    # A person about a metre away in plain sight of that spot.
    around = np.linalg.norm(xy - spot, axis=1)
    candidates = [p for p in xy[(around > 0.9) & (around < 1.1)] if navmap.line_of_sight(spot, p)]
    assert candidates
    person = candidates[0]

    physics.scene.robot.set_pose(physics.data.ptr, spot[0], spot[1], 0.0, physics.scene.asset.floor_height)
    physics.forward()
    crowd = task.crowd
    crowd._position = crowd._position.copy()
    crowd._position[0] = person
    crowd._velocity = np.zeros_like(crowd._velocity)
    env.step(STOP)

    pose = physics.robot_pose()
    assert np.hypot(*(task.goal - pose[:2])) < 1.8 and task.geodesic > 2.5
    assert not physics.human_contact
    distances = np.linalg.norm(crowd.positions - pose[:2], axis=1)
    assert distances.min() < 1.5
    expected = sum(-0.003 * math.exp(-d / 2.0) for d in distances if d < 2.0)
    assert task.reward_terms["proximity"] < 0
    assert task.reward_terms["proximity"] == pytest.approx(expected)


def test_static_collisions_count_the_steps_with_scene_contact():
    """Driving FORWARD into a wall, the episode metrics' ``static_collisions`` is the number of steps on
    which ``physics.static_contact`` was set (at least one), and no person was touched."""
    env = suite.load("socialnav", "small", task_kwargs={"seed": 0, "observation": "state", "humans": False})
    env.reset()
    task, physics = env.task, env.physics
    navmap = physics.scene.asset.navmap
    # Face the nearest wall: the heading whose occupancy ray is shortest, in TURN steps of 10°.
    x, y, yaw = physics.robot_pose()
    headings = yaw + np.radians(10.0) * np.arange(-18, 18)

    turns = int(np.arange(-18, 18)[np.argmin([occupancy_ray(navmap, x, y, h, step=0.02) for h in headings])])
    contacts = []
    for action in [LEFT if turns > 0 else RIGHT] * abs(turns) + [FORWARD] * 12:
        timestep = env.step(action)
        contacts.append(physics.static_contact)
        assert not timestep.last()
    assert sum(contacts) >= 1
    metrics = task.metrics()
    assert metrics["static_collisions"] == sum(contacts)
    assert metrics["static_collision"] == 1.0 and metrics["human_collision"] == 0.0


def test_human_rows_pair_each_state_row_with_its_persons_targets():
    """The state rows are nearest first within the sensor range, the targets in crowd order: without
    ``human_rows`` a per-row head would pair row k with the wrong person on most steps."""
    env = suite.load("socialnav", "medium_state", task_kwargs={"seed": 0, "human_sensor_range": 3.0})
    timestep = env.reset()
    reordered = padded = 0
    for step in range(60):
        if step:
            timestep = env.step([FORWARD, LEFT, STOP][step % 3])
        obs, priv = timestep.observation, env.task.privileged_observation(env.physics)
        rows = priv["human_rows"]
        assert rows.dtype == np.int64 and rows.shape == (6,)
        seen = obs["humans_mask"] == 1.0
        np.testing.assert_array_equal(rows >= 0, seen)
        np.testing.assert_allclose(obs["humans"][seen, :2], priv["human_positions"][rows[seen]], atol=1e-5)
        reordered += not np.array_equal(rows[seen], np.arange(seen.sum()))
        padded += int(priv["human_mask"].sum() - seen.sum())
    assert reordered > 0 and padded > 0   # the two orders and masks do differ in this run


def test_falcon_stop_success_is_judged_on_the_distance_in_plain_sight_not_on_grid_cells():
    """Falcon's STOP within 0.2 m geodesic: in plain sight of the goal the geodesic is the straight line.
    The distance field alone (cell centre to cell centre) read some points 0.22 m away as under 0.2 m and
    some 0.17 m away as over it; both are picked here where it did."""
    import mujoco

    env = suite.load("socialnav", "small", task_kwargs={"seed": 0, "observation": "state", "humans": False,
                                                        "protocol": "falcon"})
    task, physics = env.task, env.physics

    def misread(radius, wrong):   # a point in sight at `radius` whose field value is on the wrong side
        for angle in np.linspace(0, 2 * np.pi, 360, endpoint=False):
            p = goal + radius * np.array([math.cos(angle), math.sin(angle)])
            if (navmap.is_navigable(p) and navmap.line_of_sight(p, goal)
                    and wrong(navmap.distance_from_field(task.distance_field, p))):
                return p
        pytest.fail(f"no point at {radius} m around this goal that the grid misreads: pick another episode")

    for radius, wrong, expected in ((0.22, lambda d: d < 0.2, 0.0), (0.17, lambda d: d > 0.2, 1.0)):
        task.set_next_episode(0)
        env.reset()
        navmap, goal = physics.scene.asset.navmap, task.goal
        p = misread(radius, wrong)
        physics.scene.robot.set_pose(physics.data.ptr, p[0], p[1], 0.0, physics.scene.asset.floor_height)
        mujoco.mj_forward(physics.model.ptr, physics.data.ptr)
        assert env.step(STOP).last()
        d = float(np.linalg.norm(physics.robot_pose()[:2] - goal))
        assert task.geodesic == pytest.approx(d, abs=1e-12)
        assert task.episode_metrics["success"] == expected, (radius, d)
