"""The baselines (`eval.baselines`): registry, determinism, and what each one is for, on the shipped val split.

Privileged baselines run in state mode where they read no observation but the goal (no depth rendering:
the same physics, faster).
"""

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from eval.baselines import BASELINES, ForwardPolicy, OraclePolicy, make_baseline  # noqa: E402
from eval.policy import EpisodeContext, episode_seed  # noqa: E402
from mjsocial import suite  # noqa: E402
from mjsocial.constants import DEPTH_MAX  # noqa: E402
from mjsocial.episodes.episode import HumanSpec  # noqa: E402
from mjsocial.humans.crowd import Crowd, CrowdParams  # noqa: E402
from mjsocial.robot import OMEGA_MAX, V_MAX, DiscreteAction  # noqa: E402


def load(task="all", **kwargs):
    return suite.load("socialnav", task, task_kwargs={"split": "val", "seed": 0, **kwargs})


def start(env, policy, index):
    """Reset ``env`` to episode ``index`` and ``policy`` with that episode's seed; the first timestep."""
    env.task.set_next_episode(index)
    timestep = env.reset()
    ep = env.task.episode
    policy.reset(EpisodeContext(env, episode_seed(0, ep.scene_id, ep.episode_id)))
    return timestep


def rollout(env, policy, index, max_steps=500):
    """Run episode ``index``: (actions, the episode's metrics or None if cut at ``max_steps``)."""
    timestep = start(env, policy, index)
    actions = []
    while not timestep.last() and len(actions) < max_steps:
        action = policy.act(timestep.observation)
        action = action[0] if isinstance(action, tuple) else action
        actions.append(np.asarray(action).tolist())
        timestep = env.step(action)
    return actions, env.task.episode_metrics


def test_registry_builds_every_baseline_and_names_the_valid_ones():
    assert set(BASELINES) == {"random", "forward", "oracle", "orca"}
    for name in BASELINES:
        policy = make_baseline(name, seed=3)
        assert policy.name == name and isinstance(policy, BASELINES[name])
    assert make_baseline("oracle").privileged and make_baseline("orca").privileged
    assert not make_baseline("random").privileged and not make_baseline("forward").privileged
    with pytest.raises(ValueError, match="unknown baseline 'nope'.*random, forward, oracle, orca"):
        make_baseline("nope")


@pytest.mark.parametrize("name, task, kwargs", [
    ("random", "small", {}), ("random", "small_continuous", {}), ("forward", "small", {}),
    ("forward", "medium_state", {}), ("oracle", "medium", {"observation": "state"}),
    ("orca", "medium", {"observation": "state"}), ("orca", "medium_continuous", {"observation": "state"})])
def test_same_seed_same_actions(name, task, kwargs):
    env = load(task, **kwargs)
    runs = [rollout(env, make_baseline(name, seed=1), index=1, max_steps=40)[0] for _ in range(2)]
    assert runs[0] == runs[1] and len(runs[0]) > 0


def test_random_is_uniform_over_the_spec_and_seeded():
    env = load("small_continuous")
    policy = make_baseline("random", seed=0)
    start(env, policy, 0)
    twists = np.array([policy.act({}) for _ in range(2000)])
    assert np.all(np.abs(twists[:, 0]) <= V_MAX) and np.all(np.abs(twists[:, 1]) <= OMEGA_MAX)
    assert twists[:, 0].min() < -0.9 * V_MAX and twists[:, 1].max() > 0.9 * OMEGA_MAX
    env = load("small")
    policy.reset(EpisodeContext(env, 5))
    first = [policy.act({}) for _ in range(400)]
    assert np.bincount(first, minlength=4).min() > 70          # all four ids, about equally
    policy.reset(EpisodeContext(env, 5))
    assert [policy.act({}) for _ in range(400)] == first      # reset re-seeds
    policy.reset(EpisodeContext(env, 6))
    assert [policy.act({}) for _ in range(400)] != first


def test_random_rarely_succeeds():
    env = load("all", observation="state", lidar_beams=0)
    results = [rollout(env, make_baseline("random"), index)[1] for index in (0, 10, 20, 25)]
    assert np.mean([m["success"] for m in results]) <= 0.25


def test_forward_drives_when_clear_and_turns_to_the_goal_side_until_clear():
    env = load("small")
    policy = ForwardPolicy()
    start(env, policy, 0)
    clear = np.ones((128, 128, 1), np.float32)
    wall = clear.copy()
    wall[:, 60:68] = 0.5 / DEPTH_MAX                          # 0.5 m ahead, in the central band
    side = clear.copy()
    side[:, :20] = 0.3 / DEPTH_MAX                            # close, but off to the left: not ahead

    def obs(depth, phi):
        return {"depth": depth, "pointgoal_with_gps_compass": np.array([5.0, phi], np.float32)}

    assert policy.act(obs(clear, 1.0)) == DiscreteAction.MOVE_FORWARD
    assert policy.act(obs(side, 1.0)) == DiscreteAction.MOVE_FORWARD
    assert policy.act(obs(wall, -0.5)) == DiscreteAction.TURN_RIGHT   # goal on the right
    assert policy.act(obs(wall, 0.5)) == DiscreteAction.TURN_RIGHT    # keeps turning the same way
    assert policy.act(obs(clear, 0.5)) == DiscreteAction.MOVE_FORWARD
    assert policy.act(obs(wall, 0.5)) == DiscreteAction.TURN_LEFT


def test_forward_turns_when_facing_a_wall_in_a_scene():
    env = load("small", humans=False)
    policy = ForwardPolicy()
    timestep = start(env, policy, 0)
    for _ in range(60):
        action = policy.act(timestep.observation)
        if action != DiscreteAction.MOVE_FORWARD:
            break
        timestep = env.step(action)
    assert action in (DiscreteAction.TURN_LEFT, DiscreteAction.TURN_RIGHT)
    ahead = timestep.observation["depth"][:, 44:84] * DEPTH_MAX    # +-17° of straight ahead
    assert 0.4 < ahead.min() < policy.blocked_distance            # a wall, seen before it is touched
    assert not any(env.task.recorder.static_collisions)


def test_forward_in_state_mode_reads_the_lidar_and_needs_one():
    env = load("medium_state")
    policy = ForwardPolicy()
    start(env, policy, 0)
    ranges = np.full(180, 10.0, np.float32)
    goal = np.array([5.0, 0.3], np.float32)
    assert policy.act({"lidar": ranges, "pointgoal_with_gps_compass": goal}) == DiscreteAction.MOVE_FORWARD
    ranges[178] = 0.6                                          # 4° to the right of straight ahead
    assert policy.act({"lidar": ranges, "pointgoal_with_gps_compass": goal}) == DiscreteAction.TURN_LEFT
    with pytest.raises(ValueError, match="obstacle sensor"):
        policy.reset(EpisodeContext(load("all_state"), 0))


@pytest.mark.parametrize("action", ["discrete", "continuous"])
def test_oracle_reaches_the_goal_without_people_on_all_of_val(action):
    env = load("all", humans=False, observation="state", action=action)
    results = [rollout(env, OraclePolicy(), index)[1] for index in range(len(env.task.source.episodes))]
    assert len(results) == 30 and np.mean([m["success"] for m in results]) >= 0.9


def test_oracle_calls_stop_within_the_falcon_distance():
    env = load("falcon", humans=False, observation="state")
    for index in (2, 14, 21):
        actions, metrics = rollout(env, OraclePolicy(), index)
        assert actions[-1] == DiscreteAction.STOP
        assert metrics["success"] == 1 and env.task.geodesic < 0.2


@pytest.mark.parametrize("name", ["oracle", "orca"])
def test_the_privileged_baselines_stop_where_the_robot_comes_to_rest_within_falcons_distance(name):
    """They tested the distance before the STOP step, through which the robot rolls on up to 0.15 m: STOPs
    0.04-0.06 m from the goal at full speed ended 0.204-0.208 m away (val-000-small_0006 and
    val-002-large_0007 failed, SR 0.933 and 0.967 without people)."""
    env = load("falcon", humans=False, observation="state")
    episodes = env.task.source.episodes
    failed = []
    for index in range(len(episodes)):
        actions, metrics = rollout(env, make_baseline(name, seed=0), index)
        if not metrics["success"]:
            failed.append((episodes[index].episode_id, round(env.task.geodesic, 3)))
    assert failed == []


def stand_person_on_the_path(env, along=2.0):
    """Replace the (empty) crowd with one person standing on the oracle's path, ``along`` m from the start.

    The person does not see the robot and stands for the whole episode (a pause of 1000 s after a 2 cm
    walk), so avoiding them is all the robot's work.
    """
    task = env.task
    navmap = task.source.asset(task.episode.scene_id).navmap
    path = navmap.shortest_path(env.physics.robot_pose()[:2], task.goal, clearance=0.3)
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))])
    assert arc[-1] > along + 1.5, "the episode is too short for this test"
    point = np.append(path[np.searchsorted(arc, along)], 0.0)
    person = HumanSpec(start_position=point, start_yaw=0.0,
                       waypoints=[point + (0.02, 0.0, 0.0), point + (0.0, 0.02, 0.0)])
    task.crowd = Crowd(navmap, [person], np.random.default_rng(0), robot_speed=1.0,
                       params=CrowdParams(pause=(1e3, 1e3), robot_visible=False),
                       obstacles=env.physics.scene.obstacles)


@pytest.mark.parametrize("task", ["medium", "medium_continuous"])
def test_orca_avoids_a_person_standing_in_its_path_where_the_oracle_runs_into_them(task):
    env = load(task, humans=False, observation="state")
    distances = {}
    for name in ("oracle", "orca"):
        policy = make_baseline(name)
        timestep = start(env, policy, 3)
        stand_person_on_the_path(env)
        for _ in range(60):
            action = policy.act(timestep.observation)
            timestep = env.step(action[0] if isinstance(action, tuple) else action)
            if timestep.last():
                break
        distances[name] = min(d[0] for d in env.task.recorder.human_distances)
        if name == "oracle":
            assert any(env.task.recorder.human_collisions)
        else:
            assert not any(env.task.recorder.human_collisions)
    assert distances["orca"] > 0.8 > distances["oracle"]
