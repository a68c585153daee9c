"""Falcon's reward terms on hand-made numbers."""

import dataclasses
import math

import numpy as np
import pytest

from mjsocial import rewards
from mjsocial.rewards import PRESETS, RewardConfig, get_reward_config, step_reward

FAR = np.full((4, 2), np.inf)   # an absent human's predicted points, 1 .. 4 steps ahead


def _step(cfg=RewardConfig(), **overrides):
    args = dict(prev_geodesic=5.0, geodesic=5.0, success=False, static_collision=False, human_collision=False,
                human_distances=np.zeros(0), human_future_positions=np.zeros((0, 4, 2)),
                robot_position=np.zeros(2), goal_distance=5.0)
    args.update(overrides)
    return step_reward(cfg, **args)


def test_defaults_are_falcons_yaml():
    cfg = RewardConfig()
    assert (cfg.progress_weight, cfg.slack, cfg.success) == (1.5, -0.002, 10.0)
    assert (cfg.static_collision, cfg.human_collision) == (-0.005, -0.015)
    assert (cfg.proximity, cfg.proximity_distance) == (-0.003, 2.0)
    assert (cfg.path_blocking, cfg.path_blocking_radius, cfg.path_blocking_horizon) == (-0.0005, 0.05, 4)
    assert cfg.social_goal_distance == 2.0


def test_idle_step_is_slack_only():
    terms = _step()
    assert set(terms) == {"progress", "slack", "success", "static_collision", "human_collision",
                          "proximity", "path_blocking", "total"}
    assert terms["slack"] == -0.002
    assert terms["total"] == pytest.approx(-0.002)
    assert all(terms[k] == 0.0 for k in terms if k not in ("slack", "total"))


def test_progress_is_weighted_geodesic_decrease():
    assert _step(prev_geodesic=5.0, geodesic=4.75)["progress"] == pytest.approx(1.5 * 0.25)
    assert _step(prev_geodesic=4.75, geodesic=5.0)["progress"] == pytest.approx(-1.5 * 0.25)


def test_event_terms():
    terms = _step(success=True, static_collision=True, human_collision=True)
    assert (terms["success"], terms["static_collision"], terms["human_collision"]) == (10.0, -0.005, -0.015)
    assert terms["total"] == pytest.approx(10.0 - 0.005 - 0.015 - 0.002)


def test_proximity_sums_over_humans_closer_than_2m():
    distances = np.array([0.5, 1.0, 1.999, 2.0, 3.0, np.inf])
    futures = np.broadcast_to(FAR, (6, 4, 2))
    expected = -0.003 * (math.exp(-0.25) + math.exp(-0.5) + math.exp(-1.999 / 2))
    terms = _step(human_distances=distances, human_future_positions=futures)
    assert terms["proximity"] == pytest.approx(expected)
    assert rewards.proximity_reward(RewardConfig(), np.array([0.0])) == pytest.approx(-0.003)


def test_path_blocking_counts_first_point_per_human_with_weight_one_over_one_plus_t():
    """Falcon's weights 1 / (1 + t) for the position t steps ahead: the next one weighs 1/2, as in the seed
    paper's 1 / (k - t + 1); the first match per human counts (Falcon's ``break``)."""
    robot = np.array([1.0, 2.0])
    futures = np.stack([FAR] * 4)
    futures[0, 0] = robot + [0.03, 0.0]          # t = 1: weight 1/2
    futures[1, 2] = robot + [0.0, -0.049]        # t = 3: weight 1/4
    futures[1, 3] = robot                        # same human, later point: not counted
    futures[2, 3] = robot + [0.04, 0.04]         # 0.057 m away: outside the 0.05 m radius
    futures[3] = robot + [10.0, 10.0]
    terms = _step(robot_position=robot, human_future_positions=futures, human_distances=np.full(4, 9.0))
    assert terms["path_blocking"] == pytest.approx(-0.0005 * (1.0 / 2.0 + 1.0 / 4.0))
    futures[3, 3] = robot                        # t = 4, the last: weight 1/5
    terms = _step(robot_position=robot, human_future_positions=futures, human_distances=np.full(4, 9.0))
    assert terms["path_blocking"] == pytest.approx(-0.0005 * (1.0 / 2.0 + 1.0 / 4.0 + 1.0 / 5.0))


def test_social_terms_only_while_goal_farther_than_2m():
    futures = np.zeros((1, 4, 2))                # the human's path runs through the robot
    near = dict(human_distances=np.array([1.0]), human_future_positions=futures)
    far_goal = _step(goal_distance=2.01, **near)
    assert far_goal["proximity"] < 0 and far_goal["path_blocking"] == pytest.approx(-0.0005 / 2)
    for goal_distance in (2.0, 0.5):
        close_goal = _step(goal_distance=goal_distance, **near)
        assert close_goal["proximity"] == 0.0 and close_goal["path_blocking"] == 0.0
    # Collisions are not social terms: they count near the goal too.
    assert _step(goal_distance=0.5, human_collision=True, **near)["human_collision"] == -0.015


def test_presets():
    assert PRESETS["falcon"] == RewardConfig()
    assert get_reward_config("sparse") is PRESETS["sparse"]
    busy = dict(prev_geodesic=5.0, geodesic=4.0, success=True, static_collision=True, human_collision=True,
                human_distances=np.array([0.5]), human_future_positions=np.zeros((1, 4, 2)))
    sparse = _step(PRESETS["sparse"], **busy)
    assert sparse["total"] == sparse["success"] == 10.0
    pointnav = _step(PRESETS["pointnav"], **busy)
    assert pointnav["total"] == pytest.approx(1.5 - 0.002 + 10.0)
    with pytest.raises(ValueError, match="valid presets.*falcon"):
        get_reward_config("nope")


@pytest.mark.parametrize("field, value, match", [
    ("human_distances", np.array([np.nan]), "human_distances"),
    ("human_distances", np.array([-1.0]), "human_distances"),
    ("human_future_positions", np.zeros((2, 4, 2)), "human_future_positions.*shape"),
    ("human_future_positions", np.zeros((1, 5, 2)), "human_future_positions.*shape"),
    ("robot_position", np.array([0.0, np.nan]), "robot_position"),
    ("geodesic", float("nan"), "geodesic"),
    ("goal_distance", float("inf"), "goal_distance"),
    ("prev_geodesic", None, "prev_geodesic must be a finite distance"),   # not numpy's isfinite TypeError
    ("prev_geodesic", "5", "prev_geodesic must be a finite distance"),
    ("success", "no", "success must be True or False"),                   # a truthy string paid the +10
    ("static_collision", 1, "static_collision must be True or False"),
    ("human_collision", None, "human_collision must be True or False"),
])
def test_bad_input_names_the_field(field, value, match):
    good = dict(human_distances=np.array([3.0]), human_future_positions=np.zeros((1, 4, 2)))
    good[field] = value
    with pytest.raises(ValueError, match=match):
        _step(**good)


def test_config_rejects_nonpositive_lengths():
    with pytest.raises(ValueError, match="proximity_distance"):
        dataclasses.replace(RewardConfig(), proximity_distance=0.0)


def test_total_is_the_sum_of_every_term_path_blocking_included():
    """A step with every term nonzero: the total adds them all, each rebuilt from Falcon's numbers."""
    robot = np.array([3.0, -1.0])
    futures = np.stack([FAR, FAR])
    futures[0, 1] = robot + [0.0, 0.02]          # human 0 on the robot 2 steps ahead: -0.0005 / 3
    terms = _step(prev_geodesic=6.0, geodesic=5.8, success=True, static_collision=True, human_collision=True,
                  human_distances=np.array([1.0, 5.0]), human_future_positions=futures, robot_position=robot,
                  goal_distance=5.8)
    expected = {"progress": 1.5 * 0.2, "slack": -0.002, "success": 10.0, "static_collision": -0.005,
                "human_collision": -0.015, "proximity": -0.003 * math.exp(-0.5), "path_blocking": -0.0005 / 3}
    for name, value in expected.items():
        assert terms[name] == pytest.approx(value), name
    assert terms["total"] == pytest.approx(sum(expected.values()))
    unchecked = rewards.reward_terms(RewardConfig(), prev_geodesic=6.0, geodesic=5.8, success=True,
                                     static_collision=True, human_collision=True,
                                     human_distances=np.array([1.0, 5.0]), human_future_positions=futures,
                                     robot_position=robot, goal_distance=5.8)
    assert unchecked["total"] == pytest.approx(sum(expected.values()))
