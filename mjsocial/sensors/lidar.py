"""Planar 2-D lidar from ``mujoco.mj_multiRay``: ranges in metres, no GL needed.

Beams start at one point, the lidar origin: a site, or a body's frame plus a local ``offset``. They lie in
the x-y plane of that frame (so they tilt with the robot, as a real lidar does) at angles ``angles``
(radians, counter-clockwise about the frame's +z, 0 along its +x = the robot's forward). For ``fov < 2π``
the beams span ``[-fov/2, +fov/2]`` inclusive; for a full circle they are ``2π k / n``, k = 0..n-1.

A beam that hits nothing within ``max_range`` reads ``max_range``. Geoms of the lidar's own body
(``bodyexclude``) and of ``hidden_groups`` are not seen (default as the depth camera: robot visuals,
collision hulls, groups 4-5). Geoms with ``rgba`` alpha 0 are not seen either (MuJoCo's rule). Mesh geoms
are hit on their triangles, not their convex hulls (MuJoCo 4.0.1, checked in tests/sensors).

Cost (2-core CPU machine, tests/sensors/bench_sensors.py): 360 beams take ~0.07 ms in an 11-geom scene and
~0.5 ms among 200 boxes plus an 80k-face mesh.
"""

from __future__ import annotations

import math
from typing import Sequence

import mujoco
import numpy as np

from mjsocial import checks
from mjsocial.constants import DEPTH_MAX
from mjsocial.sensors.depth import DEFAULT_HIDDEN_GROUPS


class PlanarLidar:
    """A planar lidar; ``scan(data)`` returns ``(n_beams,)`` float64 ranges in metres.

    Args:
        model: the MjModel.
        body: name of the body that carries the lidar (its geoms are excluded), or None if ``site``.
        site: name of a site to use as origin and frame instead (its body is excluded).
        offset: origin in the body frame, metres (only with ``body``), e.g. ``(0, 0, 0.3)``.
        n_beams: number of beams.
        fov_deg: angular span, degrees, centred on the frame's +x; 360 for a full circle.
        max_range: metres; also the value of a beam that hits nothing.
        hidden_groups: geom groups the beams pass through.
    """

    def __init__(self, model: mujoco.MjModel, body: str | None = None, site: str | None = None,
                 offset: Sequence[float] = (0.0, 0.0, 0.0), n_beams: int = 180, fov_deg: float = 360.0,
                 max_range: float = DEPTH_MAX, hidden_groups: Sequence[int] = DEFAULT_HIDDEN_GROUPS):
        if (body is None) == (site is None):
            raise ValueError("give exactly one of body= or site= for the lidar origin")
        if not checks.is_integer(n_beams) or n_beams < 1:
            raise ValueError(f"n_beams must be a whole number >= 1, got {n_beams!r}")
        if not (checks.is_finite(fov_deg) and 0.0 < fov_deg <= 360.0):
            raise ValueError(f"fov_deg must be in (0, 360] degrees, got {fov_deg!r}")
        if not (checks.is_finite(max_range) and max_range > 0.0):
            raise ValueError(f"max_range must be a finite number > 0 m, got {max_range!r}")
        for g in hidden_groups:
            if not (checks.is_integer(g) and 0 <= g < mujoco.mjNGROUP):
                raise ValueError(f"hidden_groups: geom group {g!r} out of range [0, {mujoco.mjNGROUP})")
        self.model = model
        if site is not None:
            self.site_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, site)
            if self.site_id < 0:
                raise ValueError(f"site {site!r} not in the model")
            self.body_id = int(model.site_bodyid[self.site_id])
        else:
            self.site_id = -1
            self.body_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, body)
            if self.body_id < 0:
                raise ValueError(f"body {body!r} not in the model")
        self.offset = np.asarray(offset, np.float64).reshape(3)
        self.n_beams, self.max_range = int(n_beams), float(max_range)
        fov = math.radians(fov_deg)
        if fov_deg == 360.0:
            self.angles = np.arange(self.n_beams) * (2.0 * math.pi / self.n_beams)
        elif self.n_beams == 1:
            self.angles = np.zeros(1)
        else:
            self.angles = np.linspace(-fov / 2.0, fov / 2.0, self.n_beams)
        self._local_dirs = np.stack([np.cos(self.angles), np.sin(self.angles), np.zeros(self.n_beams)], 1)
        self.geomgroup = np.array([0 if g in tuple(hidden_groups) else 1 for g in range(mujoco.mjNGROUP)],
                                  np.uint8)
        self._dirs = np.empty((self.n_beams, 3), np.float64)
        self._geomid = np.empty(self.n_beams, np.int32)
        self._dist = np.empty(self.n_beams, np.float64)
        self._origin = np.empty(3, np.float64)

    def origin_and_rotation(self, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray]:
        """Lidar origin (world, metres) and frame rotation (3×3, columns = frame axes in world)."""
        if self.site_id >= 0:
            return data.site_xpos[self.site_id], data.site_xmat[self.site_id].reshape(3, 3)
        rot = data.xmat[self.body_id].reshape(3, 3)
        np.dot(rot, self.offset, out=self._origin)
        self._origin += data.xpos[self.body_id]
        return self._origin, rot

    def scan(self, data: mujoco.MjData, out: np.ndarray | None = None) -> np.ndarray:
        """Ranges (metres) for the poses in ``data``, one per beam of ``angles``.

        Poses come from ``mj_forward``/``mj_kinematics``; after a bare ``mj_step`` they are one timestep old
        (see :meth:`DepthCamera.render <mjsocial.sensors.depth.DepthCamera.render>`).

        Returns a new float64 ``(n_beams,)`` array unless ``out`` is given.
        """
        origin, rot = self.origin_and_rotation(data)
        np.dot(self._local_dirs, rot.T, out=self._dirs)
        mujoco.mj_multiRay(self.model, data, np.ascontiguousarray(origin), self._dirs.reshape(-1),
                           self.geomgroup, 1, self.body_id, self._geomid, self._dist, None, self.n_beams,
                           self.max_range)
        if out is None:
            out = np.empty(self.n_beams, np.float64)
        elif not (isinstance(out, np.ndarray) and out.shape == (self.n_beams,) and out.dtype == np.float64):
            raise ValueError(f"out must be a float64 array of shape ({self.n_beams},), got "
                             f"{getattr(out, 'dtype', type(out).__name__)} {getattr(out, 'shape', '')}")
        miss = (self._geomid < 0) | (self._dist < 0) | (self._dist > self.max_range)
        np.copyto(out, self._dist)
        out[miss] = self.max_range
        return out

    @property
    def last_geom_ids(self) -> np.ndarray:
        """Geom id hit by each beam of the last scan (-1: nothing within range); overwritten by scan."""
        return self._geomid
