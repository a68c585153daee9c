"""The socialnav dm_control domain: loading, specs, actions, termination, rewards, errors."""

import dataclasses
import gzip
import json
import pickle
import shutil

import numpy as np
import pytest

from mjsocial import constants, suite
from mjsocial.robot import DiscreteAction
from mjsocial.suite.socialnav import VARIANTS, TaskConfig
from suite_helpers import follow_shortest_path, occupancy_ray


def test_all_tasks_load_and_unknown_names_are_errors():
    assert {t for _, t in suite.ALL_TASKS} == set(VARIANTS)
    assert suite.TASKS_BY_DOMAIN == {"socialnav": tuple(t for _, t in suite.ALL_TASKS)}
    with pytest.raises(ValueError, match="unknown task 'nope'.*small"):
        suite.load("socialnav", "nope")
    with pytest.raises(ValueError, match="unknown domain"):
        suite.load("cartpole", "small")
    with pytest.raises(ValueError, match="TaskConfig.action"):
        TaskConfig(action="teleport")
    with pytest.raises(ValueError, match="task_kwargs: unknown 'humans_count'; valid: data_dir, .* max_humans"):
        suite.load("socialnav", "small", task_kwargs={"humans_count": 3})
    with pytest.raises(ValueError, match="needs a STOP action"):
        TaskConfig(action="continuous", protocol="falcon")



@pytest.mark.parametrize("field, value", [("max_steps", 0), ("depth_size", 0), ("depth_pool", 1.5),
                                          ("lidar_beams", -1), ("future_horizon", 0), ("max_humans", True),
                                          ("scene_cache_size", 0), ("scene_cache_size", 1.5),
                                          ("scene_cache_size", True), ("scene_cache_size", "2")])
def test_bad_config_numbers_are_errors_naming_the_field(field, value):
    with pytest.raises(ValueError, match=rf"TaskConfig.{field} must be an integer >= \d, got {value!r}"):
        TaskConfig(**{field: value})
    with pytest.raises(ValueError, match=r"TaskConfig.human_sensor_range must be a finite number > 0 m, got 0"):
        TaskConfig(human_sensor_range=0)
    with pytest.raises(ValueError, match=r"TaskConfig.max_humans must be at most 100 .*, got 10000"):
        TaskConfig(max_humans=10_000)
    assert TaskConfig(max_humans=100).max_humans == 100


# Values task_kwargs let through that used to fail late (at reset, with a TypeError) or be taken silently
# (the string "False" is truthy: the people stayed in).
BAD_CONFIGS = {
    "classes as a string": (dict(area_classes="medium"), "TaskConfig.area_classes must be a non-empty tuple"),
    "no classes": (dict(area_classes=()), "TaskConfig.area_classes must be a non-empty tuple"),
    "humans as text": (dict(humans="False"), "TaskConfig.humans must be True or False, got 'False'"),
    "visible as 0": (dict(robot_visible=0), "TaskConfig.robot_visible must be True or False, got 0"),
    "range as text": (dict(human_sensor_range="5"), "TaskConfig.human_sensor_range must be a finite number"),
    "infinite range": (dict(human_sensor_range=float("inf")), "TaskConfig.human_sensor_range must be a finite"),
    "lidar on depth": (dict(lidar_beams=10), "TaskConfig.lidar_beams=10 needs observation='state'"),
    "noise of three": (dict(odometry="wheels", odometry_noise=(0.1, 0.1, 0.1)),
                       r"TaskConfig.odometry_noise must be \(multiplicative, additive m\)"),
    "noise a number": (dict(odometry="wheels", odometry_noise=0.1), "TaskConfig.odometry_noise must be"),
    "negative noise": (dict(odometry="wheels", odometry_noise=(-0.1, 0.0)),
                       r"TaskConfig.odometry_noise=\(-0.1, 0.0\): OdometryNoise.multiplicative must be"),
    "noise on ground truth": (dict(odometry_noise=(0.02, 0.0)), "needs odometry='wheels'"),
    "400-digit noise": (dict(odometry="wheels", odometry_noise=(10**400, 0.0)),
                        "OdometryNoise.multiplicative must be a finite number >= 0"),
    "noise a bool": (dict(odometry="wheels", odometry_noise=(True, 0.0)), "OdometryNoise.multiplicative must be"),
}


@pytest.mark.parametrize("case", sorted(BAD_CONFIGS))
def test_bad_config_values_are_errors_naming_the_field(case):
    kwargs, message = BAD_CONFIGS[case]
    with pytest.raises(ValueError, match=message):
        TaskConfig(**kwargs)


def test_reward_coefficients_are_config():
    """A preset name, a RewardConfig, or a dict of coefficients over Falcon's; each term still reported."""
    from mjsocial.rewards import RewardConfig

    for reward, slack in (("falcon", -0.002), ({"slack": -0.5}, -0.5), (RewardConfig(slack=-0.25), -0.25)):
        env = suite.load("socialnav", "medium_state", task_kwargs={"seed": 0, "reward": reward})
        env.reset()
        env.step(2)
        assert env.task.reward_terms["slack"] == slack
        assert env.task.reward_config.success == 10.0 and hash(env.task.config)
    assert TaskConfig(reward={"success": 5.0}).reward == RewardConfig(success=5.0)   # kept in full for results
    numpy_made = TaskConfig(reward=RewardConfig(success=np.float32(5.0), path_blocking_horizon=np.int64(3)))
    assert type(numpy_made.reward.success) is float and type(numpy_made.reward.path_blocking_horizon) is int
    for bad, message in (({"sucess": 5.0}, "unknown reward coefficient 'sucess'; RewardConfig has progress_weight"),
                         ({"success": "5"}, "RewardConfig.success must be a finite number, got '5'"),
                         ({"slack": float("nan")}, "RewardConfig.slack must be a finite number, got nan"),
                         ({"path_blocking_horizon": 2.5}, "RewardConfig.path_blocking_horizon must be an integer"),
                         ("dense", "unknown reward preset 'dense'"), (3, "a reward is a preset name")):
        with pytest.raises(ValueError, match=rf"TaskConfig.reward: .*{message}"):
            TaskConfig(reward=bad)


def test_config_sequences_from_task_kwargs_are_kept_as_tuples():
    config = TaskConfig(area_classes=["medium"], odometry="wheels", odometry_noise=[0.02, 0.001])
    assert config.area_classes == ("medium",) and config.odometry_noise == (0.02, 0.001)
    hash(config)  # still hashable: a frozen dataclass of tuples


def test_config_takes_numpy_values_and_keeps_them_as_plain_python():
    """What a sweep script builds with numpy: accepted as before the type checks, stored as Python values
    (results files write them as JSON)."""
    config = TaskConfig(area_classes=np.array(["medium"]), humans=np.False_, robot_visible=np.True_,
                        human_sensor_range=np.float32(5.0), odometry="wheels", odometry_noise=np.array([0.02, 0.0]),
                        max_steps=np.int64(9),
                        reward={"success": np.float32(5.0), "path_blocking_horizon": np.int64(3)})
    assert config == TaskConfig(area_classes=("medium",), humans=False, robot_visible=True, human_sensor_range=5.0,
                                odometry="wheels", odometry_noise=(0.02, 0.0), max_steps=9,
                                reward={"success": 5.0, "path_blocking_horizon": 3})
    values = [config.humans, config.robot_visible, config.human_sensor_range, config.max_steps,
              *config.odometry_noise, config.reward.success, config.reward.path_blocking_horizon,
              *config.area_classes]
    assert [type(v) for v in values] == [bool, bool, float, int, float, float, float, int, str]
    json.dumps(dataclasses.asdict(config))


def test_episode_ids_may_be_any_iterable_of_ids_or_pairs():
    first = suite.socialnav.EpisodeSource(None, "val").episodes[:2]
    ids = [e.episode_id for e in first]
    for given in (tuple(ids), iter(ids), np.array(ids), [(e.scene_id, e.episode_id) for e in first],
                  np.array([(e.scene_id, e.episode_id) for e in first])):
        assert suite.socialnav.EpisodeSource(None, "val", episode_ids=given).episodes == first


def test_episode_ids_naming_an_episode_twice_or_unordered_are_refused():
    """A repeat was accepted, and then reset(options={"episode_id": ...}) said the id was 'in several scenes'
    (val-000-small, val-000-small); a set played in an order that changed with PYTHONHASHSEED."""
    first = suite.socialnav.EpisodeSource(None, "val").episodes[0]
    for twice in ([first.episode_id, first.episode_id], [first.episode_id, (first.scene_id, first.episode_id)]):
        with pytest.raises(ValueError, match=rf"episode_ids names episode \('{first.scene_id}', "
                                             rf"'{first.episode_id}'\) twice"):
            suite.socialnav.EpisodeSource(None, "val", episode_ids=twice)
    for unordered in ({first.episode_id}, frozenset([first.episode_id])):
        with pytest.raises(ValueError, match=r"episode_ids must be an ordered sequence .* got a (frozen)?set"):
            suite.socialnav.EpisodeSource(None, "val", episode_ids=unordered)


@pytest.mark.parametrize("seed", [-1, 2**32, 1.5, True])
def test_bad_seeds_are_errors(seed):
    with pytest.raises(ValueError, match=rf"seed must be None or an integer in \[0, 2\*\*32\), got {seed!r}"):
        suite.load("socialnav", "small", task_kwargs={"seed": seed})

def _episode_draws(seed, resets, **task_kwargs):
    """(episode id, the people's drawn speeds, the odometry noise generator's state) at each of ``resets``
    resets, and the task's episode count."""
    env = suite.load("socialnav", "small", task_kwargs={"seed": seed, "observation": "state", **task_kwargs})
    draws = []
    for _ in range(resets):
        env.reset()
        task = env.task
        noise = task.odometry.rng.bit_generator.state["state"]["state"] if task.odometry.rng else None
        draws.append((task.episode.episode_id, tuple(task.crowd.speeds), noise))
    env.close()
    return draws, len(task.source.episodes)


def test_an_episode_drawn_again_at_random_meets_new_people_and_one_in_file_order_the_same():
    """Drawing at random (training), an episode that comes up again draws its people's speeds and pauses and
    the odometry noise anew: they used to replay the first draw's, a fixed crowd per episode to learn by
    heart. In file order each time round is alike, and the same seed repeats everything."""
    kwargs = dict(shuffle=True, odometry="wheels", odometry_noise=(0.05, 0.0))
    _, count = _episode_draws(0, 1)
    draws, _ = _episode_draws(0, 2 * count, **kwargs)
    assert draws == _episode_draws(0, 2 * count, **kwargs)[0]
    firsts, again = {}, 0
    for episode_id, speeds, noise in draws:
        if episode_id in firsts:
            assert firsts[episode_id][1] != noise, episode_id
            assert firsts[episode_id][0] != speeds or not speeds, episode_id   # some have no one in them
            again += bool(speeds)
        firsts.setdefault(episode_id, (speeds, noise))
    assert again >= 2, "too few episodes with people came up twice: draw more"
    in_order, _ = _episode_draws(0, 2 * count)
    half = count
    assert in_order[:half] == in_order[half:] and len({d[0] for d in in_order}) == half


def test_a_shuffled_task_plays_every_episode_once_a_pass_each_pass_in_a_new_order():
    """As habitat-lab's shuffled EpisodeIterator. Drawn with replacement, 8 draws of 30 episodes repeated one
    episode with seed 0 and two with seed 1, while others waited."""
    env = suite.load("socialnav", "all_state", task_kwargs={"seed": 1, "shuffle": True})
    episodes = [(e.scene_id, e.episode_id) for e in env.task.source.episodes]
    passes = []
    for _ in range(3):
        drawn = []
        for _ in episodes:
            env.reset()
            drawn.append((env.task.episode.scene_id, env.task.episode.episode_id))
        passes.append(drawn)
    assert all(sorted(p) == sorted(episodes) for p in passes)
    assert len({tuple(p) for p in passes}) == 3 and passes[0] != episodes   # new orders, not file order
    env.task.reseed(1)   # the same seed: the same passes again
    assert [(env.reset() and env.task.episode.scene_id, env.task.episode.episode_id)
            for _ in episodes] == passes[0]


def _shuffled_depth_run(monkeypatch, episodes, **task_kwargs):
    """Play ``episodes`` episodes (two steps each) of a shuffled depth task over the shipped scenes; yields
    the env, the timestep and the GL contexts made so far after each reset and step, then once closed."""
    from mjsocial.sensors import gl

    made, init = [], gl.OffscreenContext.__init__

    def recording(self, *args, **kwargs):
        init(self, *args, **kwargs)
        made.append(self)

    monkeypatch.setattr(gl.OffscreenContext, "__init__", recording)
    env = suite.load("socialnav", "all", task_kwargs={"seed": 0, "shuffle": True, **task_kwargs})
    for _ in range(episodes):
        yield env, env.reset(), made
        for action in (DiscreteAction.TURN_LEFT, DiscreteAction.MOVE_FORWARD):
            yield env, env.step(int(action)), made
    env.close()
    yield env, None, made


@pytest.mark.parametrize("size", [1, 2])
def test_a_shuffled_run_keeps_at_most_scene_cache_size_scenes_and_gl_contexts(monkeypatch, size):
    """A task kept every scene it visited, each with a GL context, until close: a shuffled run over
    Social-HM3D's hundreds of scenes grew without bound. Now the least recently used go, cameras closed."""
    scenes, cameras = set(), []
    for env, timestep, made in _shuffled_depth_run(monkeypatch, 12, scene_cache_size=size):
        task = env.task
        if timestep is None:   # closed: everything freed
            assert not task._scene_models and made and all(c.gl is None for c in made)
            break
        assert len(task._scene_models) <= size
        assert sum(c.gl is not None for c in made) <= size
        scenes.add(task.episode.scene_id)
        camera = task._sensors(env.physics.scene)[0]
        if camera not in cameras:
            cameras.append(camera)
        kept = [k.sensors[0] for k in task._scene_models.values() if k.sensors]
        assert camera in kept and [c for c in cameras if c._ctx is not None] == [c for c in cameras if c in kept]
    assert len(scenes) == 3 and len(cameras) > 3   # every shipped scene, and one built again after it went


def test_the_scene_cache_changes_no_observation_or_reward(monkeypatch):
    """Scenes let go and built again play bit for bit as kept ones: the same seed, the same episodes,
    observations and rewards with a cache of one scene as with the default."""
    def run(**task_kwargs):
        return [(env.task.episode.episode_id, timestep.reward, timestep.observation["depth"].tobytes(),
                 timestep.observation["pointgoal_with_gps_compass"].tobytes())
                for env, timestep, _ in _shuffled_depth_run(monkeypatch, 7, **task_kwargs) if timestep]

    small, default = run(scene_cache_size=1), run()
    assert len({episode for episode, *_ in small}) >= 3
    assert small == default


def test_the_source_keeps_a_bounded_number_of_scene_assets_and_hands_out_those_in_use_again(monkeypatch):
    """The source kept every scene's asset, navigability map caches and all (15 MB for the large val scene
    after 3000 steps), for its whole life: a shuffled run over many scenes held every visited one's."""
    import gc
    import weakref

    monkeypatch.setattr(suite.socialnav.EpisodeSource, "ASSETS_KEPT", 1)
    source = suite.socialnav.EpisodeSource(None, "val")
    scene_ids = list(dict.fromkeys(e.scene_id for e in source.episodes))
    assert len(scene_ids) == 3 and len(source._assets) == 1   # all three validated, one kept
    held = source.asset(scene_ids[0])
    dropped = weakref.ref(source.asset(scene_ids[1]))
    source.asset(scene_ids[2])
    gc.collect()
    assert dropped() is None                                   # neither kept nor in use: freed
    assert source.asset(scene_ids[0]) is held                  # in use elsewhere: the same object
    assert source.scene_id_of(held) == scene_ids[0]
    again = source.asset(scene_ids[1])                         # loaded anew, alike
    assert np.array_equal(again.navmap.free, source.asset(scene_ids[1]).navmap.free)
    # A task over all three scenes, one kept each way, plays as with the defaults
    def run(**task_kwargs):
        env = suite.load("socialnav", "all_state", task_kwargs={"seed": 0, "shuffle": True, **task_kwargs})
        out = []
        for _ in range(7):
            env.reset()
            out.append((env.task.episode.scene_id, env.task.episode.episode_id, env.step(1).reward,
                        env.step(3).reward))
        env.close()
        return out

    bounded = run(scene_cache_size=1)
    monkeypatch.undo()
    assert bounded == run() and len({e for _, e, *_ in bounded}) == 7
    scenes = [scene for scene, *_ in bounded]
    assert len(set(scenes)) == 3 and any(a != b and a in scenes[:i] for i, (a, b) in
                                         enumerate(zip(scenes[1:], scenes), 1))   # one came back: reloaded


def test_observations_match_their_specs_and_hide_privileged_targets():
    env = suite.load("socialnav", "small", task_kwargs={"seed": 0})
    timestep = env.reset()
    spec = env.observation_spec()
    assert set(timestep.observation) == set(spec) == {"depth", "pointgoal_with_gps_compass"}
    for name, value in timestep.observation.items():
        assert value.shape == spec[name].shape and value.dtype == spec[name].dtype
    depth = timestep.observation["depth"]
    assert depth.shape == (128, 128, 1) and 0.0 <= depth.min() and depth.max() <= 1.0 and depth.std() > 0
    rho, phi = timestep.observation["pointgoal_with_gps_compass"]
    x, y, yaw = env.physics.robot_pose()
    gx, gy = env.task.goal
    assert rho == pytest.approx(np.hypot(gx - x, gy - y), abs=1e-4)
    assert phi == pytest.approx((np.arctan2(gy - y, gx - x) - yaw + np.pi) % (2 * np.pi) - np.pi, abs=1e-4)
    privileged = env.task.privileged_observation(env.physics)
    assert privileged["human_count"] == len(env.task.episode.humans)
    assert privileged["human_future_positions"].shape == (6, 4, 2)
    assert not set(privileged) & set(timestep.observation)


def test_state_mode_renders_nothing_and_sees_people_in_the_robot_frame():
    env = suite.load("socialnav", "medium_state", task_kwargs={"seed": 0})
    obs = env.reset().observation
    assert set(obs) == {"pointgoal_with_gps_compass", "robot_velocity", "humans", "humans_mask", "lidar"}
    n = int(obs["humans_mask"].sum())
    visible = env.task.visible_humans(env.physics)   # walls hide three of the four people here
    assert n == visible.sum() == 1 and len(env.task.crowd.positions) == 4
    pose = env.physics.robot_pose()
    nearest = min(np.linalg.norm(env.task.crowd.positions[visible] - pose[:2], axis=1))
    assert np.hypot(*obs["humans"][0, :2]) == pytest.approx(nearest, abs=1e-5)
    assert np.all(obs["humans"][:n, 4] == pytest.approx(constants.HUMAN_RADIUS))
    assert obs["lidar"].shape == (180,) and 0 < obs["lidar"].min() < obs["lidar"].max() <= 10.0
    assert "scene_visual" not in [env.physics.model.ptr.geom(i).name for i in range(env.physics.model.ptr.ngeom)]


def test_state_mode_lidar_sees_the_walls_at_its_height():
    """The scan starts LIDAR_HEIGHT above the floor and hits the scene's collision hulls, never the floor:
    its ranges agree with rays marched on the scene's occupancy grid (obstacles between the step height
    and the robot's height; low furniture and the hulls' few-cm slack make some beams differ)."""
    env = suite.load("socialnav", "medium_state", task_kwargs={"seed": 0, "humans": False})
    for forward_steps in (0, 7):
        env.reset()
        for _ in range(forward_steps):
            env.step(int(DiscreteAction.MOVE_FORWARD))
        scan = env.task.get_observation(env.physics)["lidar"]
        lidar = env.task._sensors(env.physics.scene)[1]
        model, data = env.physics.model.ptr, env.physics.data.ptr
        origin, _ = lidar.origin_and_rotation(data)
        assert origin[2] - env.physics.scene.asset.floor_height == pytest.approx(constants.LIDAR_HEIGHT, abs=0.01)
        hit = {model.geom(g).name.split("_")[0] for g in lidar.last_geom_ids if g >= 0}
        assert hit == {"hull"}, hit
        x, y, yaw = env.physics.robot_pose()
        marched = np.array([occupancy_ray(env.physics.scene.asset.navmap, x, y, yaw + a) for a in lidar.angles])
        assert np.mean(np.abs(marched - scan) < 0.1) >= 0.8


@pytest.mark.parametrize("task", ["medium", "medium_state"])
def test_a_model_without_people_steps(task):
    """max_humans=0 compiles a model with no mocap bodies at all (humans=False keeps the capsules, unused)."""
    env = suite.load("socialnav", task, task_kwargs={"seed": 0, "max_humans": 0})
    env.reset()
    assert env.physics.model.ptr.nmocap == 0
    start = env.physics.robot_pose()
    for _ in range(3):
        timestep = env.step(int(DiscreteAction.MOVE_FORWARD))
    assert np.linalg.norm(env.physics.robot_pose()[:2] - start[:2]) > 0.4
    assert env.task.privileged_observation(env.physics)["human_count"] == 0
    if task == "medium_state":
        assert timestep.observation["humans"].shape == (0, 5)


def test_oracle_path_following_succeeds_without_people():
    env = suite.load("socialnav", "small", task_kwargs={"seed": 0, "humans": False})
    env.reset()
    timestep = follow_shortest_path(env)
    assert timestep.last() and timestep.discount == 0.0
    metrics = env.task.episode_metrics
    assert metrics["success"] == 1 and 0.5 < metrics["spl"] <= 1.0 and metrics["psc"] == 1.0
    assert env.task.reward_terms["success"] == pytest.approx(10.0)


def test_falcon_protocol_ends_on_stop():
    env = suite.load("socialnav", "falcon", task_kwargs={"seed": 0, "humans": False, "area_classes": ("small",)})
    env.reset()
    timestep = env.step(int(DiscreteAction.STOP))        # far from the goal: the episode ends, failed
    assert timestep.last() and timestep.discount == 0.0
    assert env.task.episode_metrics["success"] == 0
    env.reset()
    timestep = follow_shortest_path(env, stop_at=0.15)
    assert timestep.last() and env.task.episode_metrics["success"] == 1


def test_time_limit_truncates_with_discount_one():
    env = suite.load("socialnav", "small", task_kwargs={"seed": 0, "max_steps": 3})
    env.reset()
    steps = [env.step(int(DiscreteAction.TURN_LEFT)) for _ in range(3)]
    assert [s.last() for s in steps] == [False, False, True] and steps[-1].discount == 1.0
    assert env.task.episode_metrics["timeout"] == 1


def test_reward_terms_are_reported_and_add_up():
    env = suite.load("socialnav", "medium", task_kwargs={"seed": 0})
    env.reset()
    for action in (1, 1, 2, 1):
        timestep = env.step(action)
        terms = env.task.reward_terms
        assert set(terms) >= {"progress", "slack", "success", "static_collision", "human_collision",
                              "proximity", "path_blocking", "total"}
        assert terms["total"] == pytest.approx(sum(v for k, v in terms.items() if k != "total"))
        assert timestep.reward == terms["total"]


def test_path_blocking_term_equals_the_full_look_ahead():
    """The task skips the people's look-ahead when no one can reach the robot within the horizon: the term
    it reports is still the one computed from everyone's planned positions."""
    from mjsocial.rewards import path_blocking_reward

    env = suite.load("socialnav", "medium", task_kwargs={"seed": 0, "observation": "state", "robot_visible": False})
    env.reset()
    task, physics = env.task, env.physics
    cfg = task.reward_config
    blocked = 0
    for step in range(40):
        walking = np.flatnonzero(~task.crowd.paused)
        if step % 10 == 5 and len(walking):  # stand where a walking person plans to be in 5 control steps
            spot = task.crowd.planned_positions(cfg.path_blocking_horizon)[walking[0], -1]
            if physics.scene.asset.navmap.is_navigable(spot):
                physics.scene.robot.set_pose(physics.data.ptr, spot[0], spot[1], 0.0)
        ts = env.step(int(DiscreteAction.STOP))
        pose = physics.robot_pose()
        full = (path_blocking_reward(cfg, pose[:2], task.crowd.planned_positions(cfg.path_blocking_horizon))
                if task.geodesic > cfg.social_goal_distance else 0.0)
        assert task.reward_terms["path_blocking"] == full, f"step {step}"
        blocked += full != 0.0
        if ts.last():
            env.reset()
    assert blocked >= 1


@pytest.mark.parametrize("action, message", [
    (float("nan"), "action"), (7, "action"), (np.array([1, 2]), "action"), (-1, "action")])
def test_bad_discrete_actions_are_errors(action, message):
    env = suite.load("socialnav", "small", task_kwargs={"seed": 0})
    env.reset()
    with pytest.raises(ValueError, match=message):
        env.step(action)


def test_discrete_actions_as_one_element_arrays_step_like_integers():
    """What a policy's act() often returns: (1,) or () arrays of an integer dtype, STOP included."""
    steps = {}
    for kind, actions in (("int", [1, 2, 0]), ("(1,)", [np.array([1]), np.array([2], np.int32), np.array([0])]),
                          ("()", [np.array(1), np.int64(2), np.array(0, np.uint8)])):
        env = suite.load("socialnav", "all_state", task_kwargs={"seed": 0})
        env.reset()
        steps[kind] = [env.step(a).observation["pointgoal_with_gps_compass"].tobytes() for a in actions]
        assert env.task.stop_called  # the last action, STOP, was read as STOP
    assert steps["int"] == steps["(1,)"] == steps["()"]


@pytest.mark.parametrize("task, actions", [
    ("all_state", [1, np.array([1]), np.array(2, np.int32), 1]),
    ("small_continuous", [[0.5, 0.1], np.array([0.4, -0.2], np.float32), (0.3, 0.0)]),
])
def test_accepted_action_forms_may_mix_within_an_episode(task, actions):
    """The episode record used to keep each action as given: an int after a (1,) array made its metrics
    fail on an inhomogeneous array."""
    env = suite.load("socialnav", task, task_kwargs={"seed": 0, "max_steps": len(actions), "observation": "state"})
    env.reset()
    for action in actions:
        timestep = env.step(action)
    assert timestep.last() and env.task.episode_metrics["path_length"] > 0


@pytest.mark.parametrize("action", [np.array([np.nan, 0.0]), np.array([5.0, 0.0]), np.array([0.5]),
                                    np.array([0.0, np.inf])])
def test_bad_continuous_actions_are_errors(action):
    env = suite.load("socialnav", "small_continuous", task_kwargs={"seed": 0})
    env.reset()
    with pytest.raises(ValueError):
        env.step(action)


def test_continuous_and_planar_variants_move_the_robot():
    for task, kwargs, action in (("small_continuous", {}, np.array([0.5, 0.0])),
                                 ("small", {"base": "planar"}, 1)):
        env = suite.load("socialnav", task, task_kwargs={"seed": 0, "humans": False, **kwargs})
        env.reset()
        start = env.physics.robot_pose()
        env.step(action)
        env.step(action)
        assert np.linalg.norm(env.physics.robot_pose()[:2] - start[:2]) > 0.1


def test_episode_start_inside_an_obstacle_is_an_error_naming_it(tmp_path):
    data = tmp_path / "splits"
    shutil.copytree(suite.socialnav.EpisodeSource(None, "val").data_dir, data)
    content = data / "val" / "content" / "val-000-small.json.gz"
    doc = json.loads(gzip.decompress(content.read_bytes()))
    bad_id = doc["episodes"][1]["episode_id"]
    doc["episodes"][1]["start_position"] = [0.0, 0.0, 0.0]   # the apartment's outer corner: a wall
    content.write_bytes(gzip.compress(json.dumps(doc).encode()))
    with pytest.raises(ValueError, match=rf"val-000-small.json.gz.*{bad_id}.*start_position"):
        suite.load("socialnav", "small", task_kwargs={"data_dir": data})



def test_episode_source_reads_the_split_as_habitat_does(tmp_path):
    """Episodes in the split's top file count as well as those in content/; a Social-HM3D-style scene id
    finds its scene by the short name; a plain episode id found in two scenes is an error, its pair is not."""
    data = tmp_path / "splits"
    shutil.copytree(suite.socialnav.EpisodeSource(None, "val").data_dir, data)
    content = data / "val" / "content"

    def read(name):
        return json.loads(gzip.decompress((content / name).read_bytes()))

    def write(path, doc):
        path.write_bytes(gzip.compress(json.dumps(doc).encode()))

    small, medium = read("val-000-small.json.gz"), read("val-001-medium.json.gz")
    moved = small["episodes"].pop()
    write(content / "val-000-small.json.gz", small)
    write(data / "val" / "val.json.gz", {"episodes": [moved]})
    for episode in medium["episodes"]:
        episode["scene_id"] = "hm3d/val/00800-XYZ/val-001-medium.basis.glb"
    medium["episodes"][0]["episode_id"] = small["episodes"][0]["episode_id"]
    write(content / "val-001-medium.json.gz", medium)

    source = suite.socialnav.EpisodeSource(data, "val")
    assert len(source) == 30 and moved["episode_id"] in [e.episode_id for e in source.episodes]
    shared = small["episodes"][0]["episode_id"]
    with pytest.raises(ValueError, match=rf"episode id '{shared}' is in several scenes.*val-000-small.*"
                                         r"give \(scene_id, episode_id\)"):
        suite.socialnav.EpisodeSource(data, "val", episode_ids=[shared])
    pair = ("hm3d/val/00800-XYZ/val-001-medium.basis.glb", shared)
    [episode] = suite.socialnav.EpisodeSource(data, "val", episode_ids=[pair]).episodes
    assert episode.scene_id == pair[0]

def test_episode_selection_errors_say_what_is_wrong(tmp_path):
    source = suite.socialnav.EpisodeSource(None, "val")
    small_id = next(e.episode_id for e in source.episodes if "small" in e.scene_id)
    with pytest.raises(ValueError, match=rf"episode '{small_id}' of split 'val' is in scene 'val-000-small', a small "
                                         r"scene: not one of this task's area classes \('medium',\)"):
        suite.load("socialnav", "medium_state", task_kwargs={"episode_ids": [small_id]})
    for ids in (small_id, []):   # a bare string would be read letter by letter; an empty list selects nothing
        with pytest.raises(ValueError, match="episode_ids must be a non-empty list"):
            suite.socialnav.EpisodeSource(None, "val", episode_ids=ids)
    with pytest.raises(ValueError, match="area_classes must be a sequence of classes, got the string 'medium'"):
        suite.socialnav.EpisodeSource(None, "val", area_classes="medium")
    # these were bare TypeErrors ("unhashable type", "'int' object is not iterable") naming nothing
    with pytest.raises(ValueError, match="episode_ids must be a non-empty list .*, got 5"):
        suite.socialnav.EpisodeSource(None, "val", episode_ids=5)
    for bad in ({"id": small_id}, ("val-000-small", [small_id]), ("val-000-small", small_id, "x"), 3):
        with pytest.raises(ValueError, match=r"episode_ids: .* is neither an episode id \(a string\) nor a"):
            suite.socialnav.EpisodeSource(None, "val", episode_ids=[bad])
    with pytest.raises(ValueError, match=r"domain_name must be a string, got \['socialnav'\]"):
        suite.load(["socialnav"], "small")
    with pytest.raises(ValueError, match=r"task_name must be a string, got \['small'\]"):
        suite.load("socialnav", ["small"])
    with pytest.raises(ValueError, match=r"unknown protocol \['falcon'\]; valid protocols"):
        suite.load("socialnav", "small", task_kwargs={"protocol": ["falcon"]})


def test_an_empty_or_unreadable_split_is_not_blamed_on_the_area_classes(tmp_path):
    data = tmp_path / "splits"
    shutil.copytree(suite.socialnav.EpisodeSource(None, "val").data_dir, data)
    content = data / "val" / "content"
    small = content / "val-000-small.json.gz"
    text = gzip.decompress(small.read_bytes())
    small.unlink()
    with pytest.raises(ValueError, match=r"no episodes for area classes \('small',\); its episodes are in large "
                                         r"\(10\), medium \(10\) scenes"):
        suite.socialnav.EpisodeSource(data, "val", area_classes=("small",))
    (content / "val-000-small.json").write_bytes(text)   # gunzipped by hand: once silently skipped
    with pytest.raises(ValueError, match=r"content: val-000-small.json: episode files are read only as "
                                         r"gzip-compressed"):
        suite.socialnav.EpisodeSource(data, "val")
    shutil.rmtree(content)
    with pytest.raises(ValueError, match=r"val: its episode files hold no episodes \(read: val/val.json.gz\)"):
        suite.socialnav.EpisodeSource(data, "val")


@pytest.mark.parametrize("task", ["small", "medium_state"])
def test_flat_observation_spec_describes_the_flat_observation(task):
    env = suite.load("socialnav", task, task_kwargs={"seed": 0}, environment_kwargs={"flat_observation": True})
    spec, parts = env.observation_spec(), suite.load("socialnav", task).observation_spec()
    assert list(spec) == ["observations"]
    assert spec["observations"].shape == (sum(int(np.prod(p.shape)) for p in parts.values()),)
    for timestep in [env.reset()] + [env.step(1) for _ in range(3)]:
        spec["observations"].validate(timestep.observation["observations"])  # shape, dtype and bounds


def test_a_dm_control_time_limit_is_refused_for_max_steps():
    """The task ends its episodes at max_steps and records their metrics then; dm_control's time limit
    ended them earlier without metrics."""
    with pytest.raises(ValueError, match=r"time_limit=10.0: .* at max_steps control steps \(now 500, 125 s\)"):
        suite.load("socialnav", "small", environment_kwargs={"time_limit": 10.0})


def test_people_avoid_the_robot_at_its_measured_velocity(monkeypatch):
    """The crowd's ORCA gets the robot's velocity as MuJoCo integrated it over the last physics step (the
    free joint's displacement over that step, over dt), not the commanded twist or zero."""
    from mjsocial.humans.crowd import Crowd

    seen = []
    original = Crowd.step
    monkeypatch.setattr(Crowd, "step", lambda self, position, velocity: (seen.append(np.array(velocity)),
                                                                        original(self, position, velocity))[1])
    env = suite.load("socialnav", "medium_state", task_kwargs={"seed": 0})
    env.reset()
    physics = env.physics
    qpos = 1 + physics.scene.robot.qpos_adr[0]   # mjSTATE_FULLPHYSICS rows: time, then qpos
    dt = physics.model.opt.timestep
    measured = []
    for action in (1, 1, 1, 2, 1):
        env.step(action)
        states = physics.substep_states
        measured.append((states[-1, qpos:qpos + 2] - states[-2, qpos:qpos + 2]) / dt)
    # The velocity of step k's start is the one measured at the end of step k - 1.
    np.testing.assert_allclose(np.array(seen[1:]), np.array(measured[:-1]), rtol=0, atol=1e-9)
    assert np.linalg.norm(seen[0]) < 1e-3 and max(np.linalg.norm(v) for v in seen) > 0.5   # at rest, then driving


def test_physics_copies_and_pickles_keep_their_scene():
    """dm_control's copy() and pickling rebuilt the Physics from its data alone: no scene, no accessors."""
    env = suite.load("socialnav", "medium_state", task_kwargs={"seed": 0})
    env.reset()
    for _ in range(3):
        env.step(1)
    physics = env.physics
    before = physics.get_state()
    for twin in (physics.copy(), physics.copy(share_model=True), pickle.loads(pickle.dumps(physics))):
        np.testing.assert_array_equal(twin.get_state(), before)
        assert twin.robot_pose().tolist() == physics.robot_pose().tolist()
        twin.queue_robot_controls(np.full((15, 2), 5.0))   # both wheels forward (rad/s)
        twin.step(15)
        assert twin.robot_pose()[0] != physics.robot_pose()[0] or twin.robot_pose()[1] != physics.robot_pose()[1]
        np.testing.assert_array_equal(physics.get_state(), before)   # the original did not move


def test_restored_states_copies_and_pickles_step_on_exactly_as_the_original():
    """MPC-style: from a saved state (get_state/set_state after simulating on), a copy or a pickle, the same
    step gives the same states bit for bit (MuJoCo's warm start is part of the state) and the same contact
    flags (the hull contacts the last step already counted are not counted again)."""
    env = suite.load("socialnav", "small_continuous", task_kwargs={"seed": 0})
    physics = env.physics
    queued = {}
    robot, people = physics.queue_robot_controls, physics.queue_human_motion
    physics.queue_robot_controls = lambda c: (queued.__setitem__("robot", c), robot(c))
    physics.queue_human_motion = lambda p, y: (queued.__setitem__("people", (p, y)), people(p, y))

    def step(p):
        p.queue_robot_controls(queued["robot"])
        p.queue_human_motion(*queued["people"])
        p.step(15)
        return p.substep_states.copy(), p.static_contact, p.human_contact

    rng = np.random.default_rng(0)
    env.reset()
    checked = 0
    for _ in range(60):
        saved, twins = physics.get_state(), [physics.copy(), pickle.loads(pickle.dumps(physics))]
        assert np.isfinite(saved).all()   # a state compares, hashes and serialises like numbers
        if env.step(np.array([rng.uniform(-0.2, 0.5), rng.uniform(-1.0, 1.0)])).last():
            break
        states, static, human = physics.substep_states.copy(), physics.static_contact, physics.human_contact
        after = physics.get_state()
        for twin in twins:
            twin_states, *flags = step(twin)
            np.testing.assert_array_equal(twin_states, states)
            assert flags == [static, human]
        step(physics)   # simulate on (another candidate), then go back and replay the step
        physics.set_state(saved)
        replayed, *flags = step(physics)
        np.testing.assert_array_equal(replayed[:, 1:], states[:, 1:])   # column 0, the clock: not in dm_control's state
        assert flags == [static, human]
        physics.set_state(after)
        physics.static_contact, physics.human_contact = static, human
        checked += static
    assert checked >= 3   # the drive pushes a wall: the recount case is exercised


def test_physics_state_round_trip_restores_the_people():
    env = suite.load("socialnav", "medium_state", task_kwargs={"seed": 0})
    env.reset()
    physics = env.physics
    state, people, geoms = physics.get_state(), physics.data.mocap_pos.copy(), physics.data.geom_xpos.copy()
    for _ in range(4):
        env.step(1)
    assert np.abs(physics.data.mocap_pos - people).max() > 0.1   # the people walked
    physics.set_state(state)
    physics.forward()
    np.testing.assert_array_equal(physics.data.mocap_pos, people)
    np.testing.assert_array_equal(physics.data.geom_xpos, geoms)   # robot and people collide/render as before


def test_missing_split_is_an_error(tmp_path):
    with pytest.raises(FileNotFoundError, match="no such split directory"):
        suite.load("socialnav", "small", task_kwargs={"data_dir": tmp_path, "split": "val"})
    # The splits it offers are folders holding <split>/<split>.json.gz: not the shipped directory's scenes/
    with pytest.raises(FileNotFoundError, match=r"splits of .*assets/splits: test, train, val\)"):
        suite.load("socialnav", "small", task_kwargs={"split": "valid"})
    # A path for a split (the directory `mjsocial eval --split` takes) says how to name one
    with pytest.raises(ValueError, match="got the path .*: for a directory written by .*pass data_dir=DIR"):
        suite.load("socialnav", "small", task_kwargs={"split": str(tmp_path)})


def test_a_split_without_its_compressed_file_or_its_scene_says_which_file(tmp_path):
    """A plain val.json (habitat-lab reads the .gz name too) was "no such episode file" with no hint; an
    episode file naming a scene not built named neither the file nor an episode."""
    import gzip
    import shutil

    from mjsocial.suite.scenes import DEFAULT_DATA_DIR

    split = tmp_path / "val"
    shutil.copytree(DEFAULT_DATA_DIR / "val", split)
    (split / "val.json").write_bytes(gzip.decompress((split / "val.json.gz").read_bytes()))
    (split / "val.json.gz").unlink()
    with pytest.raises(FileNotFoundError, match=r"val.json.gz: no such episode file .*; val.json is there: compress "
                                                r"it \(gzip val.json\)"):
        suite.load("socialnav", "small", task_kwargs={"data_dir": tmp_path, "split": "val"})
    (split / "val.json").rename(split / "val.json.gz.tmp")
    (split / "val.json.gz").write_bytes(gzip.compress((split / "val.json.gz.tmp").read_bytes()))
    (split / "val.json.gz.tmp").unlink()
    (tmp_path / "scenes").mkdir()      # no scene built: the first content file's episodes name theirs
    with pytest.raises(FileNotFoundError, match=r"content/val-000-small.json.gz: episode 'val-000-small_0000' and "
                                                r"\d+ more: scene 'val-000-small': no scene asset at"):
        suite.load("socialnav", "small", task_kwargs={"data_dir": tmp_path, "split": "val"})


def test_a_control_step_other_than_the_tasks_is_an_error():
    with pytest.raises(ValueError, match=r"control step of 0.1 s; socialnav tasks run at 0.25 s"):
        suite.load("socialnav", "small", environment_kwargs={"control_timestep": 0.1})
    with pytest.raises(ValueError, match=r"control step of 0.1666.* s; socialnav tasks run at 0.25 s"):
        suite.load("socialnav", "small", environment_kwargs={"n_sub_steps": 10})
    env = suite.load("socialnav", "small", environment_kwargs={"flat_observation": True})
    assert env.control_timestep() == constants.CONTROL_DT
    # dm_control's other way to say it: 15 physics steps (the task's own control step is not added to it)
    env = suite.load("socialnav", "small", environment_kwargs={"n_sub_steps": 15})
    assert env.control_timestep() == pytest.approx(constants.CONTROL_DT, rel=1e-12)


def test_a_stepping_mode_the_physics_does_not_have_is_refused():
    """dm_control's legacy_step=False asks for positions left from before the last integration; this
    Physics always recomputes them for the final state (what legacy_step=True gives)."""
    with pytest.raises(ValueError, match=r"legacy_step=False: .* always leaves the positions of the final state"):
        suite.load("socialnav", "small", environment_kwargs={"legacy_step": False})
    assert suite.load("socialnav", "small", environment_kwargs={"legacy_step": True}).physics.legacy_step


@pytest.mark.parametrize("task_kwargs, environment_kwargs, message", [
    ("val", None, r"task_kwargs must be a dict .*, got 'val'"),
    ({"split": None}, None, r"split must be the name of a split folder, e.g. 'val', got None"),
    ({"split": 1}, None, r"split must be the name of a split folder, e.g. 'val', got 1"),
    ({"split": ""}, None, r"split must be the name of a split folder, e.g. 'val', got ''"),
    ({"data_dir": 123}, None, r"data_dir must be a path \(str or os.PathLike\) or None, got 123"),
    ({"shuffle": "False"}, None, r"shuffle must be True or False, got 'False'"),
    ({"shuffle": 1}, None, r"shuffle must be True or False, got 1"),
    (None, [("n_sub_steps", 15)], r"environment_kwargs must be a dict of dm_control Environment arguments"),
])
def test_arguments_of_the_wrong_type_are_errors_naming_them(task_kwargs, environment_kwargs, message):
    """Not a TypeError from deep inside pathlib, nor a string that shuffles because it is truthy."""
    with pytest.raises(ValueError, match=message):
        suite.load("socialnav", "small", task_kwargs=task_kwargs, environment_kwargs=environment_kwargs)


def test_odometry_noise_does_not_move_the_people():
    """The noise has a random stream of its own: with it on, the people walk exactly as with it off, and
    only the GPS+compass reading changes."""
    runs = []
    for noise in ((0.0, 0.0), (0.05, 0.01)):
        env = suite.load("socialnav", "medium", task_kwargs={"seed": 3, "observation": "state",
                                                            "odometry": "wheels", "odometry_noise": noise})
        env.reset()
        people, goals = [], []
        for action in [1, 1, 2, 1, 1, 3, 1, 1, 1, 1]:
            goals.append(env.step(action).observation["pointgoal_with_gps_compass"])
            people.append(env.task.crowd.positions.copy())
        runs.append((np.array(people), np.array(goals)))
    (people_off, goals_off), (people_on, goals_on) = runs
    assert people_off.size and np.array_equal(people_off, people_on)
    assert not np.allclose(goals_off, goals_on)


def test_geodesic_stays_finite_on_a_sliver_cut_off_from_the_goal():
    """val-001-medium's map has a 45-cell sliver apart from the rest: a robot squeezed onto it still gets a
    finite geodesic distance, so the progress reward cannot become -inf or NaN."""
    env = suite.load("socialnav", "medium", task_kwargs={"seed": 0, "humans": False,
                                                         "episode_ids": ["val-001-medium_0000"]})
    env.reset()
    navmap = env.physics.scene.asset.navmap
    assert navmap.num_components == 2
    sliver = np.argmin(navmap.component_areas()[1:]) + 1
    cell = np.argwhere(navmap.labels == sliver)[0]
    position = navmap.cell_to_world(cell)
    assert navmap.distance_from_field(env.task.distance_field, position) == float("inf")
    assert np.isfinite(env.task._geodesic(env.physics, position))

@pytest.mark.parametrize("base", ["diffdrive", "planar"])
def test_discrete_actions_move_by_their_step_whatever_came_before(base):
    """FORWARD travels 0.25 m and TURN turns 10° (± 10 %, rest to rest), also when one follows the other:
    the wheel commands ramp (`twist_ramp`), so a turn does not carry on into the next FORWARD."""
    env = suite.load("socialnav", "small", task_kwargs={
        "seed": 0, "episode_ids": ["val-000-small_0000"], "humans": False, "base": base})
    for actions, distance, turn in (([1, 0, 0], 0.25, 0.0), ([2, 0, 0], 0.0, 10.0), ([3, 0, 0], 0.0, -10.0),
                                    ([2, 1, 0, 0], 0.25, 10.0), ([1, 3, 1, 0, 0], 0.5, -10.0)):
        env.reset()
        start = env.physics.robot_pose()
        for a in actions:
            env.step(a)
        end = env.physics.robot_pose()
        assert np.hypot(*(end[:2] - start[:2])) == pytest.approx(distance, rel=0.1, abs=0.01), actions
        assert np.degrees(end[2] - start[2]) == pytest.approx(turn, rel=0.1, abs=0.5), actions


@pytest.mark.parametrize("base", ["diffdrive", "planar"])
def test_sleep_flag_skips_static_geoms_but_nothing_falls_asleep(base):
    """Scene models enable MuJoCo's sleep flag for its caching of static geom poses. The robot must never
    fall asleep, even after standing still far longer than MuJoCo's sleep delay (a sleeping robot would
    ignore its wheel commands), and the static hulls must hold the poses MuJoCo computes with sleep off."""
    import mujoco

    env = suite.load("socialnav", "small", task_kwargs={
        "seed": 0, "episode_ids": ["val-000-small_0000"], "humans": False, "base": base})
    env.reset()
    model, data = env.physics.model.ptr, env.physics.data.ptr
    assert model.opt.enableflags & mujoco.mjtEnableBit.mjENBL_SLEEP
    reference = mujoco.MjData(model)
    model.opt.enableflags &= ~int(mujoco.mjtEnableBit.mjENBL_SLEEP)
    mujoco.mj_forward(model, reference)  # every geom pose computed, sleep off
    model.opt.enableflags |= int(mujoco.mjtEnableBit.mjENBL_SLEEP)
    hulls = [i for i in range(model.ngeom) if model.geom(i).name.startswith("hull_")]
    assert hulls
    for _ in range(40):  # 600 MuJoCo steps at rest; a tree allowed to sleep sleeps after 10 (mjMINAWAKE)
        env.step(int(DiscreteAction.STOP))
    np.testing.assert_array_equal(data.geom_xpos[hulls], reference.geom_xpos[hulls])
    np.testing.assert_array_equal(data.geom_xmat[hulls], reference.geom_xmat[hulls])
    assert (data.tree_asleep < 0).all(), "the robot fell asleep"
    start = env.physics.robot_pose()
    for action in (DiscreteAction.MOVE_FORWARD, DiscreteAction.STOP, DiscreteAction.STOP):
        env.step(int(action))
    assert np.hypot(*(env.physics.robot_pose()[:2] - start[:2])) == pytest.approx(0.25, rel=0.1)


def test_observations_show_the_state_the_step_ends_in():
    """After a step, positions in ``data`` are those of the final state (mj_step alone leaves the ones from
    before its last integration, 1/60 s earlier): the depth image equals a render of the final state set
    into fresh data, and the robot body sits where `robot_pose` (qpos) says."""
    import mujoco

    env = suite.load("socialnav", "medium", task_kwargs={"seed": 0})
    env.reset()
    for action in (DiscreteAction.MOVE_FORWARD, DiscreteAction.TURN_LEFT):  # moving and turning at the end
        timestep = env.step(int(action))
    physics = env.physics
    model, data = physics.model.ptr, physics.data.ptr
    base = model.body(physics.scene.robot.body_name).id
    np.testing.assert_array_equal(data.xpos[base][:2], physics.robot_pose()[:2])
    spec = mujoco.mjtState.mjSTATE_INTEGRATION
    state = np.empty(mujoco.mj_stateSize(model, spec))
    mujoco.mj_getState(model, data, state, spec)
    fresh = mujoco.MjData(model)
    mujoco.mj_setState(model, fresh, state, spec)
    mujoco.mj_forward(model, fresh)
    camera, _ = env.task._sensors(physics.scene)
    np.testing.assert_array_equal(timestep.observation["depth"], camera.render(fresh))


def test_a_step_reports_the_contacts_of_the_states_it_passed_through_once():
    """A step's hull contact flag is whether any of its 15 post-integration states touches a hull (and, on an
    episode's first step, the start state). mj_step's sensors see each substep's state before its
    integration: a contact made by the last substep used to be reported a step late, and one at the
    boundary, checked at the end of one step and the start of the next, would have counted twice."""
    import mujoco

    env = suite.load("socialnav", "medium_state", task_kwargs={"seed": 0, "humans": False, "action": "continuous"})
    physics = env.physics
    model, fresh = physics.model.ptr, mujoco.MjData(physics.model.ptr)
    full, sensor = int(mujoco.mjtState.mjSTATE_FULLPHYSICS), physics.scene.static_contact_sensor

    def touches(state) -> bool:
        mujoco.mj_setState(model, fresh, state, full)
        mujoco.mj_forward(model, fresh)
        return bool(fresh.sensordata[sensor])

    rng = np.random.default_rng(0)
    late = twice = 0
    for _ in range(30):
        env.reset()
        start = np.empty(mujoco.mj_stateSize(model, full))
        mujoco.mj_getState(model, physics.data.ptr, start, full)
        first = True
        for _ in range(25):
            timestep = env.step(np.array([rng.uniform(-1.0, 1.0), rng.uniform(-1.5, 1.5)]))
            passed = [touches(state) for state in physics.substep_states]
            expected = any(passed) or (first and touches(start))
            assert physics.static_contact == expected
            sensed = physics.substep_sensordata[:, sensor] > 0   # what the sensors alone saw: s0 .. s14
            if sensed[-1]:   # the last mj_step's contacts and their forces are still in physics.data
                assert physics.data.ptr.ncon > 0 and physics.data.ptr.nefc > 0
            late += passed[-1] and not sensed.any()
            twice += (not first) and sensed[0] and not any(passed)
            first = False
            if timestep.last():
                break
    assert late >= 1 and twice >= 1   # this drive has both cases


def test_final_state_contacts_are_classified_as_the_sensors_count_them():
    import mujoco

    env = suite.load("socialnav", "medium_state", task_kwargs={"seed": 0})
    env.reset()
    physics = env.physics
    model, data, scene = physics.model.ptr, physics.data.ptr, physics.scene
    x, y, _ = physics.robot_pose()
    data.mocap_pos[scene.humans.mocap_ids[0], :2] = (x + 0.5, y)      # a person 5 cm into the robot
    mujoco.mj_forward(model, data)
    assert data.sensordata[scene.human_contact_sensors[0]] > 0
    assert physics._final_contacts() == (True, bool(data.sensordata[scene.static_contact_sensor]))


def test_no_seed_draws_a_fresh_one_that_replays_the_run():
    """dm_control's random=None: fresh entropy. It meant seed 0, so every unseeded env played alike."""
    a, b = (suite.load("socialnav", "medium_state") for _ in range(2))
    assert a.task.seed != b.task.seed and 0 <= a.task.seed < 2**32
    replay = suite.load("socialnav", "medium_state", task_kwargs={"seed": a.task.seed})
    for env in (a, replay):
        env.reset()
    np.testing.assert_array_equal(a.task.crowd.speeds, replay.task.crowd.speeds)
    a.task.reseed(None)   # was a TypeError naming nothing
    assert a.task.seed != replay.task.seed


def test_dm_control_arguments_are_taken_or_pointed_to():
    with pytest.raises(ValueError, match="n_sub_steps=15.0: a whole number of physics steps per control step"):
        suite.load("socialnav", "small", environment_kwargs={"n_sub_steps": 15.0})   # failed at the first step
    for name, hint in (("time_limit", "max_steps"), ("random", "seed")):
        with pytest.raises(ValueError, match=f"task_kwargs {name}=.*socialnav tasks take {hint}"):
            suite.load("socialnav", "small", task_kwargs={name: 20})
    assert suite.load("socialnav", "medium_state", visualize_reward=True).task.visualize_reward is True
    with pytest.raises(ValueError, match="visualize_reward must be True or False"):
        suite.load("socialnav", "medium_state", visualize_reward="yes")
    assert set(suite.EXTRA) == set(suite.ALL_TASKS) - set(suite.BENCHMARKING) and suite.EXTRA
    assert ("socialnav", "medium_state") in suite.EXTRA


def test_a_state_tasks_render_shows_its_walls():
    """A state model has no visual mesh; its hulls are in a geom group MuJoCo hides by default, so
    dm_control's `physics.render()` showed the floor and the people only."""
    env = suite.load("socialnav", "medium_state", task_kwargs={"seed": 0})
    env.reset()
    physics = env.physics
    model = physics.model.ptr
    segmentation = physics.render(120, 160, camera_id="robot/depth", segmentation=True)
    geoms = segmentation[..., 0][segmentation[..., 1] == 5]   # mjOBJ_GEOM
    assert (model.geom_group[geoms] == constants.GROUP_COLLISION).mean() > 0.2
