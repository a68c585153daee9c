"""Egocentric depth camera: metric planar depth, clipped and normalised, rendered offscreen with OpenGL.

Output. ``DepthCamera.render(data)`` returns a float32 array of shape ``(height, width, 1)``: planar depth
(distance along the camera's optical axis, metres, *not* the Euclidean ray length) clipped to
``[0, far]`` and divided by ``far``, so values lie in ``[0, 1]``. Pixels that see no geometry within
``far`` (background, a hole in a mesh, or geometry beyond ``far``) are exactly 1.0: habitat-sim reads a
mesh hole as 0 ("no depth value"), a difference that shows with scanned meshes. Row 0 is the top of the
image; column 0
its left, as seen looking along the camera's -z axis (MuJoCo cameras look along their local -z, +y up).

Clipping planes. MuJoCo's ``model.vis.map.znear/zfar`` are fractions of ``model.stat.extent``, so the
absolute near plane moves with the scene size (default 1 % of the extent: ~0.3 m in a 30 m apartment,
which would cut away a person standing in front of the robot). This camera does not touch those model
fields: after ``mjv_updateScene`` it rescales the OpenGL frustum of the scene's camera so that the near
plane lies at ``near`` metres and the far plane at ``far_plane = far * (1 + FAR_MARGIN)`` metres.
Other renderers of the same model are unaffected.

Multisampling. ``mjr_makeContext`` allocates the offscreen framebuffer with
``model.vis.quality.offsamples`` MSAA samples (default 4). Resolving a multisampled depth buffer mixes
samples at edges: with MSAA on and ordinary shading only ~85 % of the pixels of the test scene are within
1 % of ray-cast depth (this is dm_control's ``Physics.render(depth=True)`` case). ``mjRND_SEGMENT``
rendering disables multisampling, which is why ``mujoco.Renderer``'s depth mode (it turns segmentation
on) is accurate even with ``offsamples = 4`` (99.9 %). This camera does both: it creates its
``MjrContext`` with ``offsamples = 0`` (the model's value is restored right after; the offscreen buffer
is also enlarged to the render size if needed) and renders with ``mjRND_SEGMENT``.

Field of view. A MuJoCo camera's ``fovy`` is *vertical*. With an image aspect ``a = width / height`` the
horizontal field of view is ``hfov = 2 atan(a tan(fovy / 2))``; :func:`fovy_for_hfov` gives the ``fovy``
to put in the MJCF for a wanted ``hfov`` (the robot's camera: hfov 90°). For a square image hfov = fovy.

Pooling (Falcon). Falcon renders 256² and resizes to 128². ``DepthCamera(..., pool=2)`` renders
``pool × (height, width)`` pixels and reduces each ``pool × pool`` block of *normalised* depth to one
output pixel. ``pool_mode="mean"`` (the default) matches habitat-baselines' area interpolation, which is
what a Falcon policy sees; ``"min"`` keeps the nearest surface in each block (conservative: thin
obstacles never fade, and no "flying pixels" of intermediate depth appear at depth edges).
:func:`falcon_depth_camera` is that preset.

Visibility. Geoms whose group is in ``hidden_groups`` are not drawn (default: the robot's own visuals,
group 2, collision hulls, group 3, and groups 4-5); sites, tendons, decorations, the skybox and lighting
are never drawn. Flat ID-colour (segmentation) shading is also the cheapest: ~25 % faster than lit
shading on the 80k-face benchmark scene in software GL, and textures are never sampled.

GL. The context comes from :mod:`mjsocial.sensors.gl` (``MUJOCO_GL``: egl or osmesa). Create cameras
inside worker processes started with ``spawn``/``forkserver``; forking after GL use hangs.
"""

from __future__ import annotations

import math
from typing import Sequence

import mujoco
import numpy as np

from mjsocial import checks
from mjsocial.constants import DEPTH_MAX, GROUP_COLLISION, GROUP_ROBOT
from mjsocial.sensors import gl

DEFAULT_HIDDEN_GROUPS = (GROUP_ROBOT, GROUP_COLLISION, 4, 5)
#: m, the nearest near plane: the depth buffer's precision runs out below it (near 1e-5 m read a wall 3 m
#: away 1.7 % off, 1e-7 m 22 %; 1e-4 m 0.04 %).
MIN_NEAR = 1e-4
FAR_MARGIN = 0.05            # far clipping plane = far * (1 + FAR_MARGIN); anything beyond far reads 1.0
POOL_MODES = ("mean", "min")


def hfov_from_fovy(fovy_deg: float, aspect: float) -> float:
    """Horizontal field of view (degrees) of a camera with vertical ``fovy_deg`` and aspect width/height."""
    return math.degrees(2.0 * math.atan(aspect * math.tan(math.radians(fovy_deg) / 2.0)))


def fovy_for_hfov(hfov_deg: float, aspect: float) -> float:
    """The vertical ``fovy`` (degrees) to give a MuJoCo camera for horizontal fov ``hfov_deg`` at aspect w/h.

    ``fovy_for_hfov(90, 1) == 90``; ``fovy_for_hfov(90, 16 / 9) ≈ 58.7``.
    """
    if not 0.0 < hfov_deg < 180.0:
        raise ValueError(f"hfov_deg must be in (0, 180) degrees, got {hfov_deg!r}")
    if aspect <= 0.0:
        raise ValueError(f"aspect (width / height) must be positive, got {aspect!r}")
    return math.degrees(2.0 * math.atan(math.tan(math.radians(hfov_deg) / 2.0) / aspect))


def camera_id(model: mujoco.MjModel, camera: str | int) -> int:
    """The id of camera ``camera`` (name or id); raises ValueError naming the model's cameras if absent."""
    if isinstance(camera, str):
        cam_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera)
    elif checks.is_integer(camera):
        cam_id = int(camera)
    else:
        raise ValueError(f"camera must be a camera name or an integer id, got {camera!r}")
    if not 0 <= cam_id < model.ncam:
        names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_CAMERA, i) for i in range(model.ncam)]
        raise ValueError(f"camera {camera!r} not in the model; its cameras are {names}")
    return cam_id


def camera_intrinsics(model: mujoco.MjModel, camera: str | int, width: int, height: int
                      ) -> tuple[float, float, float, float]:
    """Pinhole intrinsics ``(fx, fy, cx, cy)`` in pixels of the rendered image, from the camera's ``fovy``.

    Pixel ``(row r, col c)`` has its centre at image coordinates ``u = c + 0.5``, ``v = r + 0.5``; its ray
    in the camera frame (x right, y up, looking along -z) is ``((u - cx) / fx, -(v - cy) / fy, -1)``.
    """
    cam_id = camera_id(model, camera)
    if np.any(model.cam_sensorsize[cam_id] > 0):
        raise ValueError(f"camera {camera!r} is defined by sensorsize/focal intrinsics; only fovy cameras "
                         "are supported")
    fy = 0.5 * height / math.tan(math.radians(model.cam_fovy[cam_id]) / 2.0)
    return fy, fy, 0.5 * width, 0.5 * height


def set_clip_planes(scene: mujoco.MjvScene, near: float, far: float) -> None:
    """Move the near/far clipping planes of ``scene``'s (perspective) cameras to ``near``/``far`` metres.

    Call after ``mjv_updateScene`` (which sets them from ``model.vis.map`` × ``model.stat.extent``). The
    frustum's window at the near plane is scaled with it, so the field of view is unchanged.
    """
    for cam in scene.camera:
        if cam.orthographic:
            raise ValueError("orthographic cameras are not supported")
        s = near / cam.frustum_near
        cam.frustum_center *= s
        cam.frustum_width *= s
        cam.frustum_bottom *= s
        cam.frustum_top *= s
        cam.frustum_near = near
        cam.frustum_far = far


def _visible_option(hidden_groups: Sequence[int]) -> mujoco.MjvOption:
    """An MjvOption that draws geoms of every group but ``hidden_groups`` and no sites/tendons/etc."""
    for g in hidden_groups:
        if not 0 <= int(g) < mujoco.mjNGROUP:
            raise ValueError(f"geom group {g!r} out of range [0, {mujoco.mjNGROUP})")
    opt = mujoco.MjvOption()
    opt.geomgroup[:] = [0 if g in hidden_groups else 1 for g in range(mujoco.mjNGROUP)]
    for groups in (opt.sitegroup, opt.jointgroup, opt.tendongroup, opt.actuatorgroup, opt.flexgroup,
                   opt.skingroup):
        groups[:] = 0
    opt.flags[:] = 0
    opt.flags[mujoco.mjtVisFlag.mjVIS_STATIC] = 1   # draw static (worldbody) geoms
    return opt


class DepthCamera(gl.ContextOwner):
    """Normalised planar depth from a named camera of ``model``; see the module docstring.

    Args:
        model: the MjModel (not copied, not modified).
        camera: camera name (or id).
        width, height: output image size, pixels.
        near: near clipping plane, metres from the camera centre; nearer surfaces are not seen.
        far: depth clip, metres (``DEPTH_MAX`` = 10 m); output = min(depth, far) / far.
        hidden_groups: geom groups not drawn.
        pool: render ``pool``× larger in each axis and reduce ``pool × pool`` blocks (1 = no pooling).
        pool_mode: ``"mean"`` or ``"min"`` (only used when ``pool > 1``).

    One GL context per camera; create it in the process that renders. Call :meth:`close` (or use it as
    a context manager) to free GL resources deterministically.
    """

    def __init__(self, model: mujoco.MjModel, camera: str | int, width: int = 128, height: int = 128,
                 near: float = 0.05, far: float = DEPTH_MAX,
                 hidden_groups: Sequence[int] = DEFAULT_HIDDEN_GROUPS,
                 pool: int = 1, pool_mode: str = "mean"):
        if not (checks.is_integer(width) and checks.is_integer(height) and width >= 1 and height >= 1):
            raise ValueError(f"width and height must be whole numbers of pixels >= 1, got {width!r}×{height!r}")
        if not (checks.is_finite(near) and checks.is_finite(far) and MIN_NEAR <= near < far):
            raise ValueError(f"need {MIN_NEAR} <= near < far, both finite (metres), got near={near!r}, far={far!r}")
        if int(pool) != pool or pool < 1:
            raise ValueError(f"pool must be a positive integer, got {pool!r}")
        if pool_mode not in POOL_MODES:
            raise ValueError(f"pool_mode must be one of {POOL_MODES}, got {pool_mode!r}")
        self.model = model
        self.camera_id = camera_id(model, camera)
        if model.cam_projection[self.camera_id] == mujoco.mjtProjection.mjPROJ_ORTHOGRAPHIC:
            raise ValueError(f"camera {camera!r} is orthographic; only perspective cameras are supported")
        self.width, self.height, self.near, self.far = int(width), int(height), float(near), float(far)
        self.far_plane = self.far * (1.0 + FAR_MARGIN)
        self.pool, self.pool_mode = int(pool), pool_mode
        self.render_width, self.render_height = self.width * self.pool, self.height * self.pool
        self.hidden_groups = tuple(int(g) for g in hidden_groups)

        self.option = _visible_option(self.hidden_groups)
        self._cam = mujoco.MjvCamera()
        self._cam.type = mujoco.mjtCamera.mjCAMERA_FIXED
        self._cam.fixedcamid = self.camera_id
        self._scene = mujoco.MjvScene(model, maxgeom=max(1000, model.ngeom + 100))
        flags = self._scene.flags
        for f in (mujoco.mjtRndFlag.mjRND_SHADOW, mujoco.mjtRndFlag.mjRND_REFLECTION,
                  mujoco.mjtRndFlag.mjRND_SKYBOX, mujoco.mjtRndFlag.mjRND_FOG, mujoco.mjtRndFlag.mjRND_HAZE,
                  mujoco.mjtRndFlag.mjRND_POST_PROCESSING):
            flags[f] = 0
        flags[mujoco.mjtRndFlag.mjRND_SEGMENT] = 1
        flags[mujoco.mjtRndFlag.mjRND_IDCOLOR] = 1
        self._rect = mujoco.MjrRect(0, 0, self.render_width, self.render_height)
        self._ctx = gl.OffscreenContext(model, self.render_width, self.render_height, offsamples=0)
        # Reverse-Z ("zero is far") depth readback: window depth z in [0, 1], 1 at near, 0 at far.
        self._ctx.mjr.readDepthMap = mujoco.mjtDepthMap.mjDEPTH_ZEROFAR
        self._raw = np.empty((self.render_height, self.render_width), np.float32)
        self._full = self._raw if self.pool == 1 else np.empty_like(self._raw)
        # Metric depth from window z: d = f n / (z (f - n) + n); normalised d / far.
        n, f = self.near, self.far_plane
        self._scale = np.float32(f - n)
        self._offset = np.float32(n)
        self._numerator = np.float32(f * n / self.far)

    # -- public ------------------------------------------------------------------------------------
    @property
    def hfov_deg(self) -> float:
        """Horizontal field of view, degrees."""
        return hfov_from_fovy(float(self.model.cam_fovy[self.camera_id]), self.width / self.height)

    def intrinsics(self) -> tuple[float, float, float, float]:
        """``(fx, fy, cx, cy)`` in pixels of the output image; see :func:`camera_intrinsics`."""
        return camera_intrinsics(self.model, self.camera_id, self.width, self.height)

    def render(self, data: mujoco.MjData, out: np.ndarray | None = None) -> np.ndarray:
        """Render normalised depth for the poses in ``data`` (``geom_xpos/xmat``, ``cam_xpos/xmat``).

        Those are computed by ``mj_forward`` (or ``mj_kinematics`` + ``mj_camlight``). A bare ``mj_step``
        leaves them at the state *before* its integration, one timestep old; dm_control's
        ``Physics.step`` keeps them current.

        Args:
            data: MjData of ``self.model``.
            out: optional C-contiguous float32 array of shape ``(height, width, 1)`` to write into.
        Returns:
            float32 ``(height, width, 1)``, planar depth / far in [0, 1]; a new array unless ``out``.
        """
        shape = (self.height, self.width, 1)
        if out is None:
            out = np.empty(shape, np.float32)
        elif out.shape != shape or out.dtype != np.float32 or not out.flags.c_contiguous:
            raise ValueError(f"out must be a C-contiguous float32 array of shape {shape}, "
                             f"got {out.dtype} {out.shape}")
        self.render_raw(data)
        full = out[..., 0] if self.pool == 1 else self._full
        # Flip rows (OpenGL's origin is bottom-left) while converting: no extra copy.
        np.multiply(self._raw[::-1], self._scale, out=full)
        full += self._offset
        np.divide(self._numerator, full, out=full)
        np.minimum(full, 1.0, out=full)
        if self.pool > 1:
            blocks = full.reshape(self.height, self.pool, self.width, self.pool)
            if self.pool_mode == "min":
                np.min(blocks, axis=(1, 3), out=out[..., 0])
            else:
                np.mean(blocks, axis=(1, 3), out=out[..., 0])
        return out

    def render_raw(self, data: mujoco.MjData) -> np.ndarray:
        """Render and read back raw reverse-Z window depth into an internal buffer (overwritten by the next
        call). Shape ``(render_height, render_width)``, bottom row first; 1 at ``near``, 0 at ``far_plane``.
        """
        if self._ctx is None:
            raise RuntimeError("DepthCamera.render called after close()")
        mujoco.mjv_updateScene(self.model, data, self.option, None, self._cam,
                               mujoco.mjtCatBit.mjCAT_STATIC | mujoco.mjtCatBit.mjCAT_DYNAMIC, self._scene)
        set_clip_planes(self._scene, self.near, self.far_plane)
        self._ctx.make_current()
        mujoco.mjr_render(self._rect, self._scene, self._ctx.mjr)
        mujoco.mjr_readPixels(None, self._raw, self._rect, self._ctx.mjr)
        return self._raw


def falcon_depth_camera(model: mujoco.MjModel, camera: str | int, **kwargs) -> DepthCamera:
    """Falcon's depth observation: rendered at 256², area-pooled ("mean") to 128², clipped at 10 m.

    ``kwargs`` override any other :class:`DepthCamera` argument (e.g. ``pool_mode="min"``).
    """
    args = dict(width=128, height=128, pool=2, pool_mode="mean", far=DEPTH_MAX)
    args.update(kwargs)
    return DepthCamera(model, camera, **args)
