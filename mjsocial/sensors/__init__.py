"""Sensors: the egocentric depth camera, a planar lidar, and an RGB renderer for videos.

- :class:`~mjsocial.sensors.depth.DepthCamera`: normalised planar depth, ``(H, W, 1)`` float32 in [0, 1].
  :func:`~mjsocial.sensors.depth.falcon_depth_camera` is the Falcon preset (256² area-pooled to 128²).
- :class:`~mjsocial.sensors.lidar.PlanarLidar`: ranges in metres from ``mj_multiRay``.
- :class:`~mjsocial.sensors.rgb.RgbCamera`: uint8 ``(H, W, 3)`` frames.
- :mod:`mjsocial.sensors.gl`: the offscreen GL backend (``MUJOCO_GL`` = egl | osmesa).

Importing this package validates ``MUJOCO_GL`` (value, and that its library is installed) before mujoco is
imported: ``import mujoco`` itself fails on a bad value or a missing OSMesa, with a less helpful message.
The backend is resolved (EGL probe, OSMesa fallback) when the first renderer is created; mjsocial's
renderers do not depend on import order. Programs that also render through ``mujoco.Renderer`` or
dm_control should call ``mjsocial.sensors.gl.setup()`` before importing those (``import mjsocial.suite``
does so for dm_control on a headless machine: ``MUJOCO_GL`` and ``DISPLAY`` unset). Worker processes must
be started with ``spawn`` or ``forkserver``: forking after GL use hangs.
"""

from mjsocial.sensors import gl

gl.check_environment()  # raises GLBackendError on a bad MUJOCO_GL, before mujoco is imported

from mjsocial.sensors.depth import (  # noqa: E402
    DepthCamera, camera_intrinsics, falcon_depth_camera, fovy_for_hfov, hfov_from_fovy)
from mjsocial.sensors.lidar import PlanarLidar  # noqa: E402
from mjsocial.sensors.rgb import RgbCamera, free_camera  # noqa: E402

__all__ = ["DepthCamera", "PlanarLidar", "RgbCamera", "camera_intrinsics", "falcon_depth_camera",
           "fovy_for_hfov", "free_camera", "gl", "hfov_from_fovy"]
