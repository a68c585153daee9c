"""State mode's line of sight (``TaskConfig.human_occlusion``): walls and furniture hide people.

The state observation lists a person only when a ray from the robot's depth camera (1.25 m up on its
axis) to a point on the person's axis (0.5, 1.0 or 1.6 m up) meets no collision hull before the person's
near surface; ``human_occlusion=False`` lists everyone within ``human_sensor_range``. Metres, world frame
unless a row of ``humans`` (robot frame: x forward, y left).
"""

import mujoco
import numpy as np
import pytest

from mjsocial import constants, suite
from mjsocial.robot import DiscreteAction
from mjsocial.suite import observations
from mjsocial.suite.socialnav import TaskConfig
from suite_helpers import occupancy_ray

# medium_state at reset: person 3 stands 1.56 m from the robot with a wall between them (the audit's case).
WALL_EPISODE = "val-001-medium_0002"
HEIGHTS = (0.5, 1.0, 1.6)   # m above the floor: the points on a person's axis the rays aim at


def _load(**kwargs):
    return suite.load("socialnav", "medium_state", task_kwargs={"seed": 0, **kwargs})


def _hull_before(physics, origin, target) -> bool:
    """Whether the segment origin -> target (world, m) crosses a collision hull (one plain ``mj_ray``)."""
    groups = np.zeros(mujoco.mjNGROUP, np.uint8)
    groups[constants.GROUP_COLLISION] = 1
    geomid = np.array([-1], np.int32)
    x = mujoco.mj_ray(physics.model.ptr, physics.data.ptr, origin, target - origin, groups, 1, -1, geomid)
    return geomid[0] >= 0 and 0 <= x < 1.0


def _listed(timestep, env) -> list[int]:
    """Crowd indices of the people the state observation lists, row by row."""
    rows = env.task.privileged_observation(env.physics)["human_rows"]
    mask = timestep.observation["humans_mask"]
    assert np.array_equal(rows >= 0, mask == 1.0)
    return [int(i) for i in rows if i >= 0]


def test_a_person_behind_a_wall_within_range_is_masked_out_with_occlusion_and_listed_without():
    """Person 3, the nearest (1.56 m), is behind a wall: the segments from the camera to their axis at
    every sight height cross a hull, and the occupancy grid has an obstacle between them. With occlusion
    their row goes (all zero, mask 0) and the people in sight fill the rows; without, they are row 0."""
    hidden = _load(episode_ids=[WALL_EPISODE])
    timestep = hidden.reset()
    physics, crowd = hidden.physics, hidden.task.crowd
    pose = physics.robot_pose()
    distances = np.linalg.norm(crowd.positions - pose[:2], axis=1)
    assert int(np.argmin(distances)) == 3 and distances[3] == pytest.approx(1.56, abs=0.01)
    camera = physics.data.ptr.cam_xpos[physics.scene.robot.camera_id].copy()
    floor = physics.scene.asset.floor_height
    assert camera[2] - floor == pytest.approx(constants.CAMERA_HEIGHT, abs=0.01)
    for height in HEIGHTS:
        assert _hull_before(physics, camera, np.r_[crowd.positions[3], floor + height])
    navmap = physics.scene.asset.navmap
    offset = crowd.positions[3] - pose[:2]
    assert occupancy_ray(navmap, pose[0], pose[1], np.arctan2(offset[1], offset[0])) < distances[3] - 0.3

    listed = _listed(timestep, hidden)
    assert listed == [2, 1]   # in sight: 2 (3.05 m) and 1 (3.74 m), nearest first; 0 is hidden too
    obs = timestep.observation
    assert np.hypot(*obs["humans"][0, :2]) == pytest.approx(distances[2], abs=1e-5)
    np.testing.assert_array_equal(obs["humans"][len(listed):], 0.0)
    np.testing.assert_array_equal(obs["humans_mask"], [1, 1, 0, 0, 0, 0])
    # The training targets count every person, seen or not.
    priv = hidden.task.privileged_observation(physics)
    assert priv["human_count"] == 4 and priv["human_mask"].sum() == 4

    everyone = _load(episode_ids=[WALL_EPISODE], human_occlusion=False)
    timestep = everyone.reset()
    np.testing.assert_array_equal(everyone.task.crowd.positions, crowd.positions)
    assert _listed(timestep, everyone) == [3, 2, 1, 0]
    assert np.hypot(*timestep.observation["humans"][0, :2]) == pytest.approx(distances[3], abs=1e-5)
    assert everyone.task.visible_humans(everyone.physics) is None


def _place(env, person: int, bearing: float, distance: float) -> np.ndarray:
    """Put ``person`` at ``distance`` m and ``bearing`` rad (robot frame, CCW from forward) from the robot;
    their position in the robot frame."""
    x, y, yaw = env.physics.robot_pose()
    env.task.crowd._position[person] = (x + distance * np.cos(yaw + bearing), y + distance * np.sin(yaw + bearing))
    return distance * np.array([np.cos(bearing), np.sin(bearing)])


def test_a_person_in_the_open_in_front_of_the_robot_is_listed():
    """medium_state seed 0 at reset: the floor is free 2.48 m straight ahead. A person put 1.5 m ahead
    (their near surface 1.2 m away) is row 0, at (1.5, 0) in the robot frame."""
    env = _load()
    env.reset()
    x, y, yaw = env.physics.robot_pose()
    assert occupancy_ray(env.physics.scene.asset.navmap, x, y, yaw) > 2.4
    where = _place(env, 0, 0.0, 1.5)
    obs = env.task.get_observation(env.physics)
    np.testing.assert_allclose(obs["humans"][0, :2], where, atol=1e-5)
    assert obs["humans_mask"][0] == 1.0


def test_sight_rays_pass_the_robots_own_geoms():
    """The camera sits inside the robot's head, above its mast: rays that saw the robot's own geoms
    would stop there at once (a few cm; checked here by casting them so) and hide everyone. The task's
    rays hit none of them: people 1 m ahead and 1 m to the right (open floor) are in sight, and every
    ray reaches its person unhit."""
    env = _load()
    env.reset()
    physics, task = env.physics, env.task
    x, y, yaw = physics.robot_pose()
    navmap = physics.scene.asset.navmap
    right = -np.pi / 2
    assert occupancy_ray(navmap, x, y, yaw + right) > 5.0
    _place(env, 0, 0.0, 1.0)
    _place(env, 1, right, 1.0)
    for i in (2, 3):   # out of range: only people 0 and 1 cast rays
        _place(env, i, 0.0, 20.0)
    visible = task.visible_humans(physics)
    np.testing.assert_array_equal(visible, [True, True, False, False])
    sight = task._kept(physics.scene).sight
    assert observations.SIGHT_HEIGHTS == HEIGHTS and len(sight.last_geom_ids) == 2 * len(HEIGHTS)
    assert np.all(sight.last_geom_ids == -1)   # nothing at all between the camera and these two
    obs = task.get_observation(physics)
    np.testing.assert_array_equal(obs["humans_mask"], [1, 1, 0, 0, 0, 0])

    model = physics.model.ptr
    seeing_itself = observations.LineOfSight(model, -1, physics.scene.robot.camera_id,
                                             groups=(constants.GROUP_COLLISION, constants.GROUP_ROBOT))
    seen = seeing_itself.visible(physics.data.ptr, (x, y), task.crowd.positions, task.crowd.radii,
                                 physics.scene.asset.floor_height, 10.0)
    assert not seen.any()
    assert {model.geom(g).name for g in seeing_itself.last_geom_ids} <= {"robot/head", "robot/mast"}


@pytest.mark.parametrize("value", ["no", 0, 1, None, 1.0])
def test_human_occlusion_is_true_or_false(value):
    with pytest.raises(ValueError, match=rf"TaskConfig.human_occlusion must be True or False, got {value!r}"):
        TaskConfig(observation="state", human_occlusion=value)


def test_human_occlusion_defaults_on_and_is_refused_off_on_depth_tasks():
    """The default stands on every task (depth tasks list no people: it changes nothing there); False
    on a depth task would be a setting with no effect, and is refused naming the field."""
    assert TaskConfig().human_occlusion is True and TaskConfig(observation="state").human_occlusion is True
    assert TaskConfig(observation="state", human_occlusion=np.False_).human_occlusion is False
    assert type(TaskConfig(observation="state", human_occlusion=np.True_).human_occlusion) is bool
    with pytest.raises(ValueError, match="TaskConfig.human_occlusion=False needs observation='state'"):
        TaskConfig(human_occlusion=False)
    env = suite.load("socialnav", "small", task_kwargs={"seed": 0})
    env.reset()
    assert env.task.visible_humans(env.physics) is None   # depth: no rays cast


def test_occluded_observations_are_deterministic():
    """Two environments with one seed give the same state observations bit for bit along one action
    sequence, while people pass in and out of sight (the rays read only the final state of each step)."""
    actions = [int(a) for a in DiscreteAction] * 12
    runs = []
    for _ in range(2):
        env = suite.load("socialnav", "all_state", task_kwargs={"seed": 3, "shuffle": True})
        steps = [env.reset()]
        steps += [env.step(a) for a in actions[:40]]
        runs.append(([t.observation for t in steps], env))
    (first, env), (second, _) = runs
    for a, b in zip(first, second):
        assert a.keys() == b.keys()
        for key in a:
            np.testing.assert_array_equal(a[key], b[key])
    counts = {int(o["humans_mask"].sum()) for o in first}
    assert len(counts) > 1, counts
