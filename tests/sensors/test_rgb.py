"""RgbCamera: shape, dtype, flags, named and free cameras."""

import mujoco
import numpy as np

import sensor_scenes as scenes
from mjsocial.sensors.rgb import RgbCamera, free_camera


def test_named_and_free_camera(scene):
    model, data = scene
    with RgbCamera(model, scenes.CAMERA, width=64, height=48) as cam:
        assert cam.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] == 0
        img = cam.render(data)
        assert img.shape == (48, 64, 3) and img.dtype == np.uint8
        assert img.std() > 5   # not a blank frame
        out = np.empty_like(img)
        assert cam.render(data, out=out) is out
        np.testing.assert_array_equal(out, img)
    with RgbCamera(model, free_camera(model, lookat=[3, 0, 0.5], distance=8.0), width=40, height=30) as cam:
        img = cam.render(data)
    assert img.shape == (30, 40, 3) and img.std() > 5
