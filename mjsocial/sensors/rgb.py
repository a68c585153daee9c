"""RGB renderer for videos and debugging: uint8 images from a named camera or a free camera.

Shadows are off where a CPU rasteriser draws (they roughly double the cost of a frame in software GL) and
on where a GPU does (``shadows`` forces either); reflections are off. MSAA follows the model's
``vis.quality.offsamples`` (anti-aliased edges look better in videos). By default the geom
groups of a default ``MjvOption`` are drawn (0, 1, 2: scene, humans, robot), so the robot appears in
third-person views; collision hulls (group 3) stay hidden.

GL. The context comes from :mod:`mjsocial.sensors.gl`; create renderers inside worker processes started
with ``spawn``/``forkserver``.
"""

from __future__ import annotations

import mujoco
import numpy as np

from mjsocial import checks
from mjsocial.sensors import gl
from mjsocial.sensors.depth import camera_id, set_clip_planes


def free_camera(model: mujoco.MjModel, lookat=None, distance: float | None = None,
                azimuth: float = 90.0, elevation: float = -45.0) -> mujoco.MjvCamera:
    """A free ``MjvCamera`` orbiting ``lookat`` (world frame, metres; default: the model's centre).

    ``distance`` in metres (default: 1.5 × the model's extent); ``azimuth`` and ``elevation`` in degrees,
    as in MuJoCo's viewer (elevation < 0 looks down).
    """
    cam = mujoco.MjvCamera()
    mujoco.mjv_defaultFreeCamera(model, cam)
    if lookat is not None:
        cam.lookat[:] = lookat
    if distance is not None:
        cam.distance = distance
    cam.azimuth, cam.elevation = azimuth, elevation
    return cam


class RgbCamera(gl.ContextOwner):
    """RGB frames of ``width × height`` pixels.

    Args:
        model: the MjModel (not copied, not modified).
        camera: a camera name or id, an ``MjvCamera`` (e.g. :func:`free_camera`, may be changed between
            frames), or None for MuJoCo's default free camera.
        width, height: image size, pixels.
        scene_option: the ``MjvOption`` (geom groups, visual flags); default ``MjvOption()``.
        near: the near clipping distance, m; None: the model's (``vis.map.znear`` × extent). Geometry
            nearer is cut away (a top-down view sees through a ceiling above the cut).
        shadows: draw shadows; None (default) where a GPU draws, not on a CPU. A model made without a shadow
            map (``vis.quality.shadowsize`` 0, as the scene models are) has every light cast them; another
            keeps its lights' ``castshadow``.
    """

    def __init__(self, model: mujoco.MjModel, camera: str | int | mujoco.MjvCamera | None = None,
                 width: int = 320, height: int = 240, scene_option: mujoco.MjvOption | None = None,
                 shadows: bool | None = None, near: float | None = None):
        if width < 1 or height < 1:
            raise ValueError(f"width and height must be positive pixels, got {width}×{height}")
        self.model = model
        self.width, self.height = int(width), int(height)
        if isinstance(camera, mujoco.MjvCamera):
            self.camera = camera
        elif camera is None:
            self.camera = free_camera(model)
        else:
            self.camera = mujoco.MjvCamera()
            self.camera.type = mujoco.mjtCamera.mjCAMERA_FIXED
            self.camera.fixedcamid = camera_id(model, camera)
        self.option = scene_option if scene_option is not None else mujoco.MjvOption()
        if near is not None and not (checks.is_finite(near) and near > 0):
            raise ValueError(f"near must be a clipping distance > 0 m or None, got {near!r}")
        self.near = near
        self._scene = mujoco.MjvScene(model, maxgeom=max(1000, 2 * model.ngeom + 100))
        self._rect = mujoco.MjrRect(0, 0, self.width, self.height)
        self._ctx = gl.OffscreenContext(model, self.width, self.height, shadows=shadows)
        self.shadows = self._ctx.shadows
        self._cast_from_every_light = self.shadows and model.vis.quality.shadowsize == 0
        self._scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = self.shadows
        self._scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = 0
        self._raw = np.empty((self.height, self.width, 3), np.uint8)

    @property
    def scene(self) -> mujoco.MjvScene:
        """The ``MjvScene`` (its ``flags`` may be changed, e.g. to turn shadows back on)."""
        return self._scene

    def render(self, data: mujoco.MjData, out: np.ndarray | None = None) -> np.ndarray:
        """Render the poses in ``data`` (as for the depth camera: current after ``mj_forward``). Returns uint8 ``(height, width, 3)``, row 0
        at the top; a new array unless ``out`` (C-contiguous uint8 of that shape) is given."""
        if self._ctx is None:
            raise RuntimeError("RgbCamera.render called after close()")
        shape = (self.height, self.width, 3)
        if out is None:
            out = np.empty(shape, np.uint8)
        elif out.shape != shape or out.dtype != np.uint8:
            raise ValueError(f"out must be a uint8 array of shape {shape}, got {out.dtype} {out.shape}")
        mujoco.mjv_updateScene(self.model, data, self.option, None, self.camera, mujoco.mjtCatBit.mjCAT_ALL,
                               self._scene)
        if self.near is not None:
            set_clip_planes(self._scene, self.near, max(self._scene.camera[0].frustum_far, 2.0 * self.near))
        if self._cast_from_every_light:   # the scene models' lights are made not to cast (for the CPU)
            for light in self._scene.lights[:self._scene.nlight]:
                light.castshadow = not light.headlight
        self._ctx.make_current()
        mujoco.mjr_render(self._rect, self._scene, self._ctx.mjr)
        mujoco.mjr_readPixels(self._raw, None, self._rect, self._ctx.mjr)
        np.copyto(out, self._raw[::-1])
        return out
