"""Fixtures for the sensor tests. Renders headless through EGL (Mesa llvmpipe on CPU machines)."""

import os
import sys

os.environ.setdefault("MUJOCO_GL", "egl")
sys.path.insert(0, os.path.dirname(__file__))  # for `import sensor_scenes`

import mujoco  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

import sensor_scenes as scenes  # noqa: E402


@pytest.fixture(scope="module")
def scene():
    model = scenes.sensor_scene()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    return model, data
