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


def _arc_end(start, ds, dyaw):
    """End pose of the constant-curvature arc of length ``ds`` [m] turning by ``dyaw`` [rad] from ``start``.

    Circle geometry, independent of the code under test: radius ``r = ds / dyaw``, so the chord is
    ``2 r sin(dyaw / 2)`` (``ds`` when straight) and points along the mid-arc heading (the end is
    checked against the circle's centre too)."""
    x, y, yaw = start
    chord = ds if dyaw == 0.0 else 2.0 * (ds / dyaw) * math.sin(dyaw / 2.0)
    end = np.array([x + chord * math.cos(yaw + dyaw / 2.0), y + chord * math.sin(yaw + dyaw / 2.0),
                    (yaw + dyaw + math.pi) % (2 * math.pi) - math.pi])
    if abs(dyaw) > 1e-3:                      # centre ~ r to the left; both ends are r from it
        radius = ds / dyaw
        centre = np.array([x - radius * math.sin(yaw), y + radius * math.cos(yaw)])
        assert np.linalg.norm(end[:2] - centre) == pytest.approx(abs(radius), abs=1e-12)
        assert end[:2] - centre == pytest.approx(radius * np.array([math.sin(end[2]), -math.cos(end[2])]),
                                                 abs=1e-12)
    return end


# (start pose, arc length ds [m], yaw change dyaw [rad]) of one control step of the planar base.
ARCS = [
    ((1.0, 0.0, math.pi / 2), 0.5, 0.5),       # radius 1 m, 0.5 rad: the old code gave a chord ~1 % short
    ((0.3, -2.0, 0.0), 0.25, 0.0),             # straight
    ((-1.0, 0.5, 1.0), 0.4, 1e-12),            # almost straight (the sinc series branch)
    ((2.0, 1.0, -0.7), 0.0, 0.6),              # rotation in place, left
    ((2.0, 1.0, 2.5), 0.0, -1.2),              # rotation in place, right
    ((0.0, 0.0, -2.0), 0.3, -0.8),             # right arc
    ((0.5, 0.5, 3.0), 0.2, 0.5),               # left arc whose heading wraps through pi
    ((0.0, 1.0, 0.4), -0.3, 0.4),              # reversing arc
    ((4.0, -3.0, -math.pi / 2), 1.5, 2.5),     # sharp turn (|dyaw| < pi)
]


@pytest.mark.parametrize("start, ds, dyaw", ARCS)
def test_planar_wheel_arcs_round_trip_exact_arcs(start, ds, dyaw):
    """Planar base: integrating the virtual wheel arcs of one exact constant-curvature step gives back its end
    pose (the module docstring promises the planar base exact up to rounding)."""
    _, _, robot = flat_world("planar")
    odometry = Odometry(robot, mode="wheels")
    last = np.array(start)
    now = _arc_end(last, ds, dyaw)
    d_l, d_r = odometry._wheel_arcs(last, now)
    half = dyaw * robot.wheel_track / 2.0
    assert (d_l, d_r) == pytest.approx((ds - half, ds + half), abs=1e-9)
    pose = integrate_unicycle(last, (d_l + d_r) / 2.0, (d_r - d_l) / robot.wheel_track)
    assert pose[:2] == pytest.approx(now[:2], abs=1e-9)
    assert abs(yaw_diff(pose[2], now[2])) < 1e-9


def test_multiplicative_noise_alone_changes_the_estimate():
    """OdometryNoise(multiplicative=...) with no additive part still corrupts the wheel arcs."""
    model, data, robot = flat_world()
    exact, _, _ = _drive(Odometry(robot, "wheels"), model, data, robot)
    noisy, _, _ = _drive(Odometry(robot, "wheels", OdometryNoise(multiplicative=0.05, additive=0.0),
                                  np.random.default_rng(3)), *flat_world())
    assert np.linalg.norm(noisy[:2] - exact[:2]) > 0.01
    assert abs(yaw_diff(noisy[2], exact[2])) > 1e-3


@pytest.mark.parametrize("base", BASES)
def test_multiplicative_noise_is_independent_per_wheel(base):
    """Driving straight, multiplicative noise on the two wheels with independent draws turns the estimated
    heading (with one draw shared by both wheels equal arcs would stay equal and the yaw error vanish)."""
    def straight(noise=None, seed=None):
        model, data, robot = flat_world(base)
        odometry = Odometry(robot, "wheels", noise, None if seed is None else np.random.default_rng(seed))
        odometry.reset(data)
        for _ in range(10):
            act(model, data, robot, A.MOVE_FORWARD)
            odometry.update(data)
        return odometry.pose

    exact = straight()
    for seed in (0, 1):
        noisy = straight(OdometryNoise(multiplicative=0.05), seed)
        assert abs(yaw_diff(noisy[2], exact[2])) > 1e-4
