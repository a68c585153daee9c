"""Odometry: ground truth by default; wheel dead reckoning drifts little; noise is seeded and bounded."""

import math

import numpy as np
import pytest

from mjsocial.robot import BASES, DiscreteAction, Odometry, OdometryNoise, integrate_unicycle
from robot_world import act, flat_world, yaw_diff

A = DiscreteAction
# A few metres of driving: forward, left arc, forward, right turn in place, forward (discrete actions).
ROUTE = [A.MOVE_FORWARD] * 6 + [A.TURN_LEFT, A.MOVE_FORWARD] * 6 + [A.MOVE_FORWARD] * 4 \
    + [A.TURN_RIGHT] * 9 + [A.MOVE_FORWARD] * 6 + [A.STOP] * 2


def _drive(odometry, model, data, robot):
    odometry.reset(data)
    travelled = 0.0
    for action in ROUTE:
        before = robot.pose(data)
        act(model, data, robot, action)
        travelled += float(np.linalg.norm(robot.pose(data)[:2] - before[:2]))
        odometry.update(data)
    return odometry.pose, robot.pose(data), travelled


def test_ground_truth_is_default():
    model, data, robot = flat_world()
    odometry = Odometry(robot)
    assert odometry.mode == "ground_truth"
    estimate, truth, _ = _drive(odometry, model, data, robot)
    assert np.array_equal(estimate, truth)


@pytest.mark.parametrize("base", BASES)
def test_wheel_odometry_drift_is_small(base):
    """Over ~5.5 m of discrete actions dead reckoning stays within 2 % of the distance and 2 deg.

    Measured: diffdrive 0.7 % / 0.7 deg (wheels creep briefly at each change of command, see
    mjsocial/robot/odometry.py), planar 0.04 % / 0 deg."""
    model, data, robot = flat_world(base)
    estimate, truth, travelled = _drive(Odometry(robot, mode="wheels"), model, data, robot)
    assert travelled > 5.0
    assert np.linalg.norm(estimate[:2] - truth[:2]) < 0.02 * travelled
    assert abs(yaw_diff(estimate[2], truth[2])) < math.radians(2.0)


def test_noise_is_seeded_and_grows_error():
    model, data, robot = flat_world()
    noise = OdometryNoise(multiplicative=0.05, additive=0.002)
    runs = []
    for seed in (7, 7, 8):
        odometry = Odometry(robot, "wheels", noise, np.random.default_rng(seed))
        runs.append(_drive(odometry, *flat_world())[0])
    assert np.array_equal(runs[0], runs[1]) and not np.array_equal(runs[0], runs[2])
    exact, truth, _ = _drive(Odometry(robot, "wheels"), model, data, robot)
    assert np.linalg.norm(runs[0][:2] - truth[:2]) > np.linalg.norm(exact[:2] - truth[:2])
    assert np.linalg.norm(runs[0][:2] - truth[:2]) < 1.0


def test_bad_configuration():
    _, data, robot = flat_world()
    with pytest.raises(ValueError, match="'gps'.*ground_truth, wheels"):
        Odometry(robot, mode="gps")
    with pytest.raises(ValueError, match="needs rng"):
        Odometry(robot, "wheels", OdometryNoise(multiplicative=0.1))
    with pytest.raises(ValueError, match="needs mode='wheels'"):
        Odometry(robot, "ground_truth", OdometryNoise(additive=0.1), np.random.default_rng(0))
    with pytest.raises(ValueError, match="multiplicative must be .*-0.1"):
        OdometryNoise(multiplicative=-0.1)
    with pytest.raises(ValueError, match="additive must be .*nan"):
        OdometryNoise(additive=float("nan"))
    with pytest.raises(RuntimeError, match="reset"):
        Odometry(robot).update(data)


def test_integrate_unicycle_quarter_circle():
    pose = integrate_unicycle(np.array([1.0, 0.0, math.pi / 2]), math.pi / 2, math.pi / 2)   # r = 1 about 0
    assert pose == pytest.approx([0.0, 1.0, math.pi])
    assert integrate_unicycle(np.zeros(3), 2.0, 0.0) == pytest.approx([2.0, 0.0, 0.0])
