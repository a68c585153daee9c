"""PlanarLidar against a box room of known size."""

import math

import mujoco
import numpy as np
import pytest

import sensor_scenes as scenes
from mjsocial.sensors.lidar import PlanarLidar

HALF_X, HALF_Y, ROBOT_XY = 2.0, 1.5, (0.5, -0.25)


def _room_range(angle):
    """Distance from ROBOT_XY along world angle ``angle`` (rad) to the inner walls of the room."""
    c, s = math.cos(angle), math.sin(angle)
    ts = []
    if abs(c) > 1e-12:
        ts.append(((HALF_X if c > 0 else -HALF_X) - ROBOT_XY[0]) / c)
    if abs(s) > 1e-12:
        ts.append(((HALF_Y if s > 0 else -HALF_Y) - ROBOT_XY[1]) / s)
    return min(ts)


@pytest.fixture(scope="module")
def room():
    model = scenes.room_scene(HALF_X, HALF_Y, ROBOT_XY)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    return model, data


def test_ranges_match_room_geometry(room):
    model, data = room
    lidar = PlanarLidar(model, body=scenes.ROBOT_BODY, offset=(0, 0, 0.3), n_beams=360)
    ranges = lidar.scan(data)
    assert ranges.shape == (360,)
    expected = np.array([_room_range(a) for a in lidar.angles])
    np.testing.assert_allclose(ranges, expected, atol=1e-9)   # robot column (r 0.25) is excluded
    site = PlanarLidar(model, site="lidar", n_beams=360)
    np.testing.assert_allclose(site.scan(data), expected, atol=1e-9)


def test_fov_max_range_and_groups(room):
    model, data = room
    lidar = PlanarLidar(model, body=scenes.ROBOT_BODY, n_beams=5, fov_deg=90.0, max_range=1.6)
    np.testing.assert_allclose(lidar.angles, np.radians([-45, -22.5, 0, 22.5, 45]))
    ranges = lidar.scan(data)
    assert ranges[2] == pytest.approx(1.5)          # wall at x = 2 from x = 0.5
    assert np.all(ranges[[0, 1, 3, 4]] == 1.6)      # farther than max_range
    blind = PlanarLidar(model, body=scenes.ROBOT_BODY, n_beams=8, hidden_groups=(0, 2, 3))
    assert np.all(blind.scan(data) == 10.0)          # walls are group 0
    everything = PlanarLidar(model, body="marker", offset=ROBOT_XY + (0.3,), n_beams=8, hidden_groups=())
    np.testing.assert_allclose(everything.scan(data), 0.25, atol=1e-9)   # sees the robot column


def test_bad_arguments(room):
    model, _ = room
    with pytest.raises(ValueError, match="exactly one"):
        PlanarLidar(model)
    with pytest.raises(ValueError, match="nowhere"):
        PlanarLidar(model, body="nowhere")


@pytest.mark.parametrize("field, value", [("n_beams", 2.5), ("n_beams", True), ("n_beams", 0),
                                          ("max_range", float("nan")), ("max_range", float("inf")),
                                          ("fov_deg", float("nan")), ("hidden_groups", (9,)),
                                          ("hidden_groups", (1.5,))])
def test_bad_arguments_are_refused_not_truncated(room, field, value):
    """n_beams 2.5 gave 2 beams and True 1; a NaN or inf max_range NaN or inf ranges; group 9 was ignored."""
    model, _ = room
    with pytest.raises(ValueError, match=field):
        PlanarLidar(model, body=scenes.ROBOT_BODY, **{field: value})


def test_scan_out_buffer_is_checked(room):
    model, data = room
    lidar = PlanarLidar(model, body=scenes.ROBOT_BODY, n_beams=8)
    out = np.empty(8)
    assert lidar.scan(data, out=out) is out
    for bad in (np.empty(7), np.empty(8, np.float32), [0.0] * 8):
        with pytest.raises(ValueError, match=r"out must be a float64 array of shape \(8,\)"):
            lidar.scan(data, out=bad)
