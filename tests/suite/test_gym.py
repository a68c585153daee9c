"""Tests of the Gymnasium adapter (`mjsocial.suite.gym`) on the shipped val split (assets/splits).

Small tasks only: ``small`` (discrete actions, depth), ``small_continuous`` and ``medium_state``.
"""

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import warnings  # noqa: E402

import gymnasium  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from gymnasium import spaces  # noqa: E402
from gymnasium.utils.env_checker import check_env  # noqa: E402

from mjsocial import suite  # noqa: E402
from mjsocial.robot import OMEGA_MAX, V_MAX, DiscreteAction  # noqa: E402
from mjsocial.metrics import aggregate  # noqa: E402
from mjsocial.suite.gym import ENV_ID_FORMAT, SocialNavEnv, episode_metrics_from_info  # noqa: E402

# What check_env warns about spaces the task defines on purpose: the goal vector and the state
# observations declare no bounds, and the twist is in physical units (m/s, rad/s), not [-1, 1].
EXPECTED_WARNINGS = ("minimum value is -infinity", "maximum value is infinity",
                     "symmetric and normalized space")

FORWARD, LEFT, STOP = int(DiscreteAction.MOVE_FORWARD), int(DiscreteAction.TURN_LEFT), int(DiscreteAction.STOP)
DISCRETE_ACTIONS = [FORWARD, FORWARD, LEFT, FORWARD, FORWARD, LEFT]


@pytest.fixture(scope="module")
def discrete_env():
    env = SocialNavEnv("small", render_mode="rgb_array")
    yield env
    env.close()


@pytest.fixture(scope="module")
def continuous_env():
    env = SocialNavEnv("small_continuous")
    yield env
    env.close()


def rollout(env, actions, seed=None, options=None):
    """reset(seed, options), then ``actions``: (reset obs, reset info, [(obs, reward, terminated, truncated, info)])."""
    obs, info = env.reset(seed=seed, options=options)
    return obs, info, [env.step(action) for action in actions]


def assert_same_obs(a, b):
    assert a.keys() == b.keys()
    for name in a:
        assert a[name].dtype == b[name].dtype and np.array_equal(a[name], b[name]), name


def assert_same_rollout(a, b):
    (obs_a, info_a, steps_a), (obs_b, info_b, steps_b) = a, b
    assert_same_obs(obs_a, obs_b)
    assert info_a["episode_id"] == info_b["episode_id"]
    for (o_a, r_a, term_a, trunc_a, i_a), (o_b, r_b, term_b, trunc_b, i_b) in zip(steps_a, steps_b, strict=True):
        assert_same_obs(o_a, o_b)
        assert (r_a, term_a, trunc_a, i_a["reward_terms"]) == (r_b, term_b, trunc_b, i_b["reward_terms"])


@pytest.mark.parametrize("task, task_kwargs", [("small", {}), ("small_continuous", {}), ("medium_state", {}),
                                               # the checker's first action is STOP, which ends a falcon
                                               # episode with undefined metrics (a NaN there failed it)
                                               ("small", {"protocol": "falcon"})])
def test_check_env_passes_with_only_the_expected_warnings(task, task_kwargs):
    env = gymnasium.make(ENV_ID_FORMAT.format(task=task), task_kwargs=task_kwargs)
    with warnings.catch_warnings(record=True) as record:
        warnings.simplefilter("always")
        check_env(env.unwrapped)  # with a spec, so it also renders a fresh env in rgb_array mode
    unexpected = [str(w.message) for w in record if not any(e in str(w.message) for e in EXPECTED_WARNINGS)]
    assert not unexpected
    env.close()


def test_spaces_follow_the_task_specs(discrete_env, continuous_env):
    assert discrete_env.action_space == spaces.Discrete(4)
    depth = discrete_env.observation_space["depth"]
    assert (depth.shape, depth.dtype, depth.low.min(), depth.high.max()) == ((128, 128, 1), np.float32, 0.0, 1.0)
    goal = discrete_env.observation_space["pointgoal_with_gps_compass"]
    assert goal.shape == (2,) and goal.dtype == np.float32
    np.testing.assert_array_equal(goal.low, np.float32([0.0, -np.pi]))
    assert np.isinf(goal.high[0]) and goal.high[1] == np.float32(np.pi)
    twist = continuous_env.action_space
    assert isinstance(twist, spaces.Box) and twist.dtype == np.float64
    np.testing.assert_array_equal(twist.low, [-V_MAX, -OMEGA_MAX])
    np.testing.assert_array_equal(twist.high, [V_MAX, OMEGA_MAX])


def test_reset_seed_reproduces_observations_and_trajectory_bit_for_bit(discrete_env):
    first = rollout(discrete_env, DISCRETE_ACTIONS, seed=3)
    rollout(discrete_env, [FORWARD])  # the next episode, in between
    assert_same_rollout(first, rollout(discrete_env, DISCRETE_ACTIONS, seed=3))
    # The same as a task built with that seed.
    fresh = SocialNavEnv("small", task_kwargs={"seed": 3})
    assert_same_rollout(first, rollout(fresh, DISCRETE_ACTIONS))
    fresh.close()


def test_seed_restarts_a_shuffled_episode_draw():
    env = SocialNavEnv("small_continuous", task_kwargs={"shuffle": True})
    draws = [[env.reset(seed=seed)[1]["episode_id"]] + [env.reset()[1]["episode_id"] for _ in range(4)]
             for seed in (5, 5, 6)]
    env.close()
    assert draws[0] == draws[1] != draws[2]


def test_privileged_targets_are_in_info_not_in_the_observation(discrete_env):
    obs, info, steps = rollout(discrete_env, [FORWARD], seed=0)
    expected = discrete_env.task.privileged_observation(discrete_env.physics)
    for observation, step_info in ((obs, info), (steps[0][0], steps[0][4])):
        assert step_info["privileged"].keys() == expected.keys()
        assert not step_info["privileged"].keys() & observation.keys()
    for name, value in expected.items():
        np.testing.assert_array_equal(steps[0][4]["privileged"][name], value)
    episode = discrete_env.task.episode
    assert (info["episode_id"], info["scene_id"]) == (episode.episode_id, episode.scene_id)


def test_step_limit_truncates_with_metrics():
    env = SocialNavEnv("small", task_kwargs={"max_steps": 5})
    _, _, steps = rollout(env, [LEFT] * 5, seed=0)
    env_terminated = [s[2] for s in steps]
    env_truncated = [s[3] for s in steps]
    assert env_terminated == [False] * 5 and env_truncated == [False] * 4 + [True]
    assert all("episode_metrics" not in s[4] for s in steps[:4])
    assert steps[-1][4]["episode_metrics"]["episode_length"] == 5
    assert steps[-1][4]["episode_metrics"]["timeout"] == 1.0
    # No contact, so no time to collision: left out (the task's None made a vector env's info an object
    # array or a NaN, depending on which env ended first; a NaN failed gymnasium's check_env)
    metrics = steps[-1][4]["episode_metrics"]
    assert "time_to_collision" not in metrics and env.task.episode_metrics["time_to_collision"] is None
    assert metrics == {k: v for k, v in env.task.episode_metrics.items() if v is not None}
    assert all(isinstance(v, (bool, int, float)) for v in metrics.values()), metrics
    with pytest.raises(ValueError, match="episode_metrics_from_info"):
        aggregate([env.task.episode_metrics, metrics])
    assert episode_metrics_from_info(metrics) == env.task.episode_metrics
    assert list(episode_metrics_from_info(metrics)) == list(env.task.episode_metrics)   # and in its order
    with pytest.raises(ValueError, match="not episode metrics.*'sr'"):
        episode_metrics_from_info({**metrics, "sr": 1.0})
    assert all(set(s[4]["reward_terms"]) >= {"progress", "total"} for s in steps)
    with pytest.raises(RuntimeError, match="reset"):
        env.step(LEFT)
    env.close()


def test_falcon_stop_terminates():
    env = SocialNavEnv("small", task_kwargs={"protocol": "falcon"})
    _, _, steps = rollout(env, [FORWARD, STOP], seed=0)
    (_, _, term_0, trunc_0, _), (_, _, term_1, trunc_1, info) = steps
    assert (term_0, trunc_0, term_1, trunc_1) == (False, False, True, False)
    assert info["episode_metrics"]["episode_length"] == 2
    env.close()


def test_gymnasium_make_with_registered_ids():
    ids = {ENV_ID_FORMAT.format(task=task) for _, task in suite.ALL_TASKS}
    assert ids <= set(gymnasium.registry)
    env = gymnasium.make("mjsocial/SocialNav-small-v0", task_kwargs={"max_steps": 3})
    obs, _ = env.reset(seed=1)
    assert obs in env.observation_space
    assert isinstance(env.unwrapped, SocialNavEnv) and env.unwrapped.task.config.max_steps == 3
    env.close()


def test_reset_options_select_an_episode(discrete_env):
    episodes = discrete_env.task.source.episodes
    assert discrete_env.reset(options={"episode_index": 2})[1]["episode_id"] == episodes[2].episode_id
    assert discrete_env.reset()[1]["episode_id"] == episodes[3].episode_id
    assert discrete_env.reset(options={"episode_id": episodes[1].episode_id})[1]["episode_id"] == episodes[1].episode_id
    for bad in ({"episode_index": len(episodes)}, {"episode_id": "nope"}, {"episode": 0}):
        with pytest.raises(ValueError):
            discrete_env.reset(options=bad)
    for bad in (1.5, True, "1"):   # once: episode 1, episode 1, a TypeError
        with pytest.raises(ValueError, match=rf"episode index must be an integer, got {bad!r}"):
            discrete_env.reset(options={"episode_index": bad})


def test_an_episode_id_two_scenes_use_is_refused_unless_its_scene_is_given(split_with_a_shared_episode_id):
    """It picked the first scene's without a word (task_kwargs' episode_ids refuse it as ambiguous)."""
    env = SocialNavEnv("all_state", task_kwargs={"data_dir": split_with_a_shared_episode_id})
    with pytest.raises(ValueError, match=r"episode_id '0' is in several scenes of this task \(val-000-small, "
                                         r"val-001-medium\): give \(scene_id, episode_id\)"):
        env.reset(options={"episode_id": "0"})
    for scene in ("val-001-medium", "val-000-small"):
        for key in ((scene, "0"), [scene, "0"], np.array([scene, "0"])):   # as task_kwargs' episode_ids take them
            info = env.reset(options={"episode_id": key})[1]
            assert (info["scene_id"], info["episode_id"]) == (scene, "0")
    with pytest.raises(ValueError, match=r"episode_id: 3 is neither an episode id \(a string\) nor a"):
        env.reset(options={"episode_id": 3})
    with pytest.raises(ValueError, match=r"unknown episode_id \('val-002-large', '0'\)"):
        env.reset(options={"episode_id": ("val-002-large", "0")})
    env.close()


@pytest.mark.parametrize("size", [(320.7, 240), (0, 240), (320,), "320x240", (True, 240), (64, (48,))])
def test_bad_render_size_is_an_error(size):
    with pytest.raises(ValueError, match=r"render_size must be \(width, height\), two integers > 0"):
        SocialNavEnv("medium_state", render_mode="rgb_array", render_size=size)


def test_render_size_may_be_numpy_and_is_kept_as_ints():
    env = SocialNavEnv("medium_state", render_mode="rgb_array", render_size=np.array([64, 48]))
    assert env.render_size == (64, 48) and all(type(n) is int for n in env.render_size)
    assert env.reset(seed=0) and env.render().shape == (48, 64, 3)
    env.close()


def test_flat_observation_is_one_vector_in_dm_controls_order():
    """environment_kwargs={"flat_observation": True}: dm_control's one vector, with a spec (and so a space)
    that describes it; without the flattened spec the adapter looked up keys the observation no longer had."""
    flat = gymnasium.make("mjsocial/SocialNav-medium_state-v0", environment_kwargs={"flat_observation": True})
    plain = gymnasium.make("mjsocial/SocialNav-medium_state-v0")
    assert list(flat.observation_space) == ["observations"] and flat.observation_space["observations"].shape == (220,)
    for env in (flat, plain):
        env.reset(seed=0)
    for step in range(3):
        vector, dictionary = flat.step(FORWARD)[0], plain.step(FORWARD)[0]
        assert vector in flat.observation_space
        expected = np.concatenate([dictionary[k].ravel() for k in sorted(dictionary)])
        np.testing.assert_array_equal(vector["observations"], expected)
    flat.close(), plain.close()


@pytest.mark.parametrize("action", [4, -1, 1.0, True, "forward", np.array([1, 2]), None])
def test_bad_discrete_action_raises_and_leaves_the_episode_usable(discrete_env, action):
    discrete_env.reset(seed=0)
    with pytest.raises(ValueError):
        discrete_env.step(action)
    discrete_env.step(FORWARD)


@pytest.mark.parametrize("action, message", [
    ([2 * V_MAX, 0.0], "linear velocity v must be finite"), ([0.0, np.nan], "angular velocity omega must be finite"),
    ([0.1, 0.0, 0.0], "must have shape"), ("fast", "real numbers"),
    # the task's own dtype checks, not a float cast in the adapter that turns them into twists
    (np.array([True, False]), "got dtype bool"), (["0.5", "0.1"], "got dtype <U3"), ([0.5, [0.1]], "must be numbers"),
])
def test_bad_continuous_action_raises(continuous_env, action, message):
    continuous_env.reset(seed=0)
    with pytest.raises(ValueError, match=message):
        continuous_env.step(action)


def test_trainer_action_types_give_the_same_step(discrete_env, continuous_env):
    for env, variants in ((discrete_env, [LEFT, np.int64(LEFT), np.array(LEFT), np.array([LEFT], np.int32)]),
                          (continuous_env, [[0.2, 0.3], np.array([0.2, 0.3]), (0.2, 0.3)])):
        reference = rollout(env, variants[:1], seed=0)
        for action in variants[1:]:
            assert_same_rollout(reference, rollout(env, [action], seed=0))
    # float32 twists, as SB3 and CleanRL pass them, are accepted (rounded to float32, not clamped).
    _, _, [(obs, *_)] = rollout(continuous_env, [np.array([0.2, -0.3], np.float32)], seed=0)
    assert obs in continuous_env.observation_space


@pytest.mark.parametrize("seed", [2**32, -1, 0.5])
def test_a_seed_the_task_cannot_take_is_refused_before_anything_is_reseeded(discrete_env, seed):
    discrete_env.reset(seed=3)
    before = discrete_env.np_random.bit_generator.state
    with pytest.raises(ValueError, match=r"seed must be None or an integer in \[0, 2\*\*32\)"):
        discrete_env.reset(seed=seed)
    assert discrete_env.np_random.bit_generator.state == before and discrete_env.task.seed == 3


def test_a_refused_reset_option_reseeds_nothing(discrete_env):
    """The task was reseeded (3 -> 7, the episode order restarted) before the option was refused."""
    discrete_env.reset(seed=3)
    discrete_env.reset()
    before = discrete_env.np_random.bit_generator.state, discrete_env.task._next_index
    with pytest.raises(ValueError, match="episode index 1000000 out of range"):
        discrete_env.reset(seed=7, options={"episode_index": 10**6})
    assert (discrete_env.np_random.bit_generator.state, discrete_env.task._next_index) == before
    assert discrete_env.task.seed == 3
    # a good option with a seed still picks that episode
    episodes = discrete_env.task.source.episodes
    assert discrete_env.reset(seed=7, options={"episode_index": 2})[1]["episode_id"] == episodes[2].episode_id


def test_render_of_a_state_task_draws_the_hulls_for_walls():
    """A state-mode model has no visual mesh: its walls and furniture are the collision hulls (geom group 3,
    hidden by default), which the frame must show; a depth task draws its visual mesh instead."""
    from mjsocial.constants import GROUP_COLLISION

    env = SocialNavEnv("medium_state", render_mode="rgb_array")
    try:
        env.reset(seed=0)
        frame = env.render()
        option = env._renderer.option
        assert option.geomgroup[GROUP_COLLISION] == 1
        option.geomgroup[GROUP_COLLISION] = 0
        assert np.abs(env.render().astype(int) - frame).mean() > 5   # without them: bare floor
    finally:
        env.close()
    depth = SocialNavEnv("small", render_mode="rgb_array")
    try:
        depth.reset(seed=0)
        depth.render()
        assert depth._renderer.option.geomgroup[GROUP_COLLISION] == 0
    finally:
        depth.close()


def test_render_follows_the_robot(discrete_env):
    discrete_env.reset(seed=0)
    frame = discrete_env.render()
    assert frame.shape == (240, 320, 3) and frame.dtype == np.uint8 and frame.std() > 0
    camera = discrete_env._renderer.camera
    x, y, yaw = discrete_env.physics.robot_pose()
    np.testing.assert_allclose(camera.lookat, [x, y, discrete_env.physics.scene.asset.floor_height + 0.5])
    assert camera.azimuth == pytest.approx(np.degrees(yaw)) and camera.elevation < 0   # behind, looking down
    env = SocialNavEnv.from_dm_env(discrete_env.dm_env)
    with pytest.warns(UserWarning, match="render_mode"):   # Gymnasium's envs: a warning and None
        assert env.render() is None
    with pytest.raises(ValueError, match="render_mode"):
        SocialNavEnv.from_dm_env(discrete_env.dm_env, render_mode="human")


def test_close_frees_every_gl_context_and_later_use_is_an_error(monkeypatch):
    """dm_env's close is a no-op: the depth camera's context used to live on after close(), and step,
    reset and render carried on (render making a new context)."""
    from mjsocial.sensors import gl

    made = []
    init = gl.OffscreenContext.__init__

    def recording_init(self, *args, **kwargs):
        init(self, *args, **kwargs)
        made.append(self)

    monkeypatch.setattr(gl.OffscreenContext, "__init__", recording_init)
    live = lambda: sum(context.gl is not None for context in made)  # noqa: E731

    env = suite.load("socialnav", "small", task_kwargs={"seed": 0})
    env.reset()
    env.step(1)
    assert live() == 1
    env.close()
    env.close()
    assert live() == 0
    for use in (env.reset, lambda: env.step(1)):
        with pytest.raises(RuntimeError, match="this socialnav environment is closed"):
            use()

    genv = SocialNavEnv("small", task_kwargs={"seed": 0}, render_mode="rgb_array", render_size=(32, 24))
    genv.reset(seed=0)
    genv.step(1)
    genv.render()
    assert live() == 2
    genv.close()
    genv.close()
    assert live() == 0 and len(made) == 3
    for use in (genv.reset, lambda: genv.step(1), genv.render):
        with pytest.raises(RuntimeError, match="this SocialNavEnv is closed"):
            use()
    assert len(made) == 3


def test_environments_do_not_outlive_their_last_reference():
    """EpisodeSource.asset was a class-level lru_cache: every source and its scene assets stayed alive for
    the life of the process (about 6.5 MB per medium environment)."""
    import gc
    import weakref

    refs = []
    for _ in range(3):
        env = suite.load("socialnav", "medium_state", task_kwargs={"seed": 0})
        env.reset()
        env.step(1)
        refs.append((weakref.ref(env.task.source), weakref.ref(env.task.source.asset(env.task.episode.scene_id))))
        env.close()
        del env
    gc.collect()
    assert [(source(), asset()) for source, asset in refs] == [(None, None)] * 3


def _make_state_env(seed_offset):
    return SocialNavEnv("medium_state", task_kwargs={"seed": seed_offset})


def test_async_vector_env_with_spawn_matches_the_sync_one_bit_for_bit():
    """The README's way to run envs in processes: `AsyncVectorEnv(..., context="spawn")` (a depth env
    renders in each worker; state envs keep this fast). Same seeds, same rollouts as in this process."""
    import functools

    from gymnasium.vector import AsyncVectorEnv, SyncVectorEnv

    factories = [functools.partial(_make_state_env, i) for i in range(2)]
    actions = np.array([[1, 2], [1, 1], [3, 1]])
    rollouts = []
    for make in (lambda: SyncVectorEnv(factories), lambda: AsyncVectorEnv(factories, context="spawn")):
        envs = make()
        try:
            obs, _ = envs.reset(seed=5)
            steps = [obs] + [envs.step(a)[:2] for a in actions]
        finally:
            envs.close()
        rollouts.append(steps)
    (sync_obs, *sync_steps), (async_obs, *async_steps) = rollouts
    assert sync_obs.keys() == async_obs.keys()
    for key in sync_obs:
        np.testing.assert_array_equal(sync_obs[key], async_obs[key])
    for (obs_s, reward_s), (obs_a, reward_a) in zip(sync_steps, async_steps):
        np.testing.assert_array_equal(reward_s, reward_a)
        for key in obs_s:
            np.testing.assert_array_equal(obs_s[key], obs_a[key])
