"""Observation and training-target builders: world-frame quantities turned egocentric.

Robot frame: origin at the robot, x forward, y left (metres, m/s, radians). A pose is ``(x, y, yaw)`` in
the world frame.
"""

from __future__ import annotations

import math

import mujoco
import numba
import numpy as np

from mjsocial import constants

#: m above the floor: the points on a person's axis (their capsule spans 0 to HUMAN_HEIGHT) that
#: `LineOfSight` casts a ray to, from the robot's depth camera (legs, chest, head).
SIGHT_HEIGHTS = (0.5, 1.0, 1.6)
#: Geom groups that block the line of sight: the collision hulls, a state-mode model's walls and furniture.
SIGHT_GROUPS = (constants.GROUP_COLLISION,)


def to_robot_frame(pose: np.ndarray, points: np.ndarray) -> np.ndarray:
    """(..., 2) world points (m) -> the robot frame of ``pose``."""
    c, s = np.cos(pose[2]), np.sin(pose[2])
    d = np.asarray(points, float) - pose[:2]
    return np.stack([c * d[..., 0] + s * d[..., 1], -s * d[..., 0] + c * d[..., 1]], axis=-1)


def pointgoal(pose_estimate: np.ndarray, goal_xy: np.ndarray) -> np.ndarray:
    """Habitat's pointgoal_with_gps_compass: (rho m, phi rad) of the goal in the estimated robot frame.

    phi is counter-clockwise from the robot's forward axis, in [-pi, pi] (``math.atan2``'s range: a
    goal straight behind may read either end).
    """
    x, y, yaw = pose_estimate
    c, s = math.cos(yaw), math.sin(yaw)
    dx, dy = goal_xy[0] - x, goal_xy[1] - y
    forward, left = c * dx + s * dy, -s * dx + c * dy
    return np.array([math.hypot(forward, left), math.atan2(left, forward)], np.float32)


def _visible_flags(visible, n: int) -> np.ndarray:
    """(n,) bool from ``visible`` ((n,) bools, or None: everyone)."""
    if visible is None:
        return np.ones(n, np.bool_)
    visible = np.asarray(visible, np.bool_).reshape(-1)
    if len(visible) != n:
        raise ValueError(f"visible must hold one flag per person ({n}), got {len(visible)}")
    return visible


def humans_in_robot_frame(pose, positions, velocities, radii, max_humans: int, sensor_range: float,
                          visible=None):
    """State-mode people: (max_humans, 5) rows [x, y, vx, vy, radius] in the robot frame and a mask.

    People beyond ``sensor_range`` metres (planar distance from the robot's origin) and people whose
    ``visible`` flag ((N,) bools, e.g. `LineOfSight.visible`; None: everyone) is False are left out; rows
    are sorted nearest first, padded with zeros, mask 0 (`human_row_ids` says which person each row is).
    """
    positions = np.asarray(positions, float).reshape(-1, 2)
    rows, mask, _ = _humans_in_robot_frame(
        np.asarray(pose, float), positions, np.asarray(velocities, float).reshape(-1, 2),
        np.asarray(radii, float).reshape(-1), int(max_humans), float(sensor_range),
        _visible_flags(visible, len(positions)))
    return rows, mask


def human_row_ids(pose, positions, max_humans: int, sensor_range: float, visible=None) -> np.ndarray:
    """(max_humans,) int64: the index (in ``positions``' order) of the person each row of
    `humans_in_robot_frame` (with the same ``visible``) describes, -1 for a padding row."""
    positions = np.asarray(positions, float).reshape(-1, 2)
    return _humans_in_robot_frame(np.asarray(pose, float), positions, np.zeros_like(positions),
                                  np.zeros(len(positions)), int(max_humans), float(sensor_range),
                                  _visible_flags(visible, len(positions)))[2]


@numba.njit(cache=True)
def _humans_in_robot_frame(pose, positions, velocities, radii, max_humans, sensor_range, visible):
    out = np.zeros((max_humans, 5), np.float32)
    mask = np.zeros(max_humans, np.float32)
    ids = np.full(max_humans, -1, np.int64)
    c, s = math.cos(pose[2]), math.sin(pose[2])
    n = len(positions)
    local = np.empty((n, 2))
    dist = np.empty(n)
    for i in range(n):
        dx, dy = positions[i, 0] - pose[0], positions[i, 1] - pose[1]
        local[i, 0], local[i, 1] = c * dx + s * dy, -s * dx + c * dy
        dist[i] = math.hypot(local[i, 0], local[i, 1])
    row = 0
    for i in np.argsort(dist, kind="mergesort"):  # stable: ties keep the people's order
        if row == max_humans or dist[i] > sensor_range:
            break
        if not visible[i]:
            continue
        vx, vy = velocities[i, 0], velocities[i, 1]
        out[row, 0], out[row, 1] = local[i, 0], local[i, 1]
        out[row, 2], out[row, 3], out[row, 4] = c * vx + s * vy, -s * vx + c * vy, radii[i]
        mask[row] = 1.0
        ids[row] = i
        row += 1
    return out, mask, ids


def privileged(pose, crowd, max_humans: int, horizon: int, sensor_range: float, visible=None) -> dict:
    """Training targets (Falcon's auxiliary tasks and the risk head), egocentric, zero-padded.

    human_count: int; human_positions: (max_humans, 2) m; human_future_positions: (max_humans, horizon, 2)
    m, each person's planned position at the next ``horizon`` control steps; human_mask: (max_humans,);
    all in the people's order, and every person, seen or not (neither the sensor range nor the line of
    sight filters them: Falcon's targets count every person). human_rows: (max_humans,) int64, for each
    row of the state observation ``humans`` (nearest first, within ``sensor_range``, and among the people
    whose ``visible`` flag is set, None: all) the index of its person in those arrays, -1 for padding: a
    per-row head's target for row k is ``human_positions[human_rows[k]]``. robot_pose: (3,) world (x m,
    y m, yaw rad).
    """
    n = min(len(crowd.positions), max_humans)
    positions = np.zeros((max_humans, 2), np.float32)
    future = np.zeros((max_humans, horizon, 2), np.float32)
    mask = np.zeros(max_humans, np.float32)
    if n:
        positions[:n] = to_robot_frame(pose, crowd.positions[:n])
        future[:n] = to_robot_frame(pose, crowd.planned_positions(horizon)[:n])
        mask[:n] = 1.0
    rows = human_row_ids(pose, crowd.positions[:n], max_humans, sensor_range,
                         None if visible is None else np.asarray(visible, np.bool_)[:n])
    return {"human_count": np.int64(n), "human_positions": positions, "human_future_positions": future,
            "human_mask": mask, "human_rows": rows, "robot_pose": np.asarray(pose, np.float32)}


class LineOfSight:
    """Which people the robot's depth camera has in line of sight: one `mujoco.mj_multiRay` call, no GL.

    From the camera's position (``data.cam_xpos``: on the robot's vertical axis, `constants.CAMERA_HEIGHT`
    above its floor origin) one ray goes to each of `SIGHT_HEIGHTS` on the axis of each person within the
    sensor range, in every direction (line of sight only: no field-of-view limit). A person is visible when
    any of their rays reaches them before the static scene: it meets no geom of `SIGHT_GROUPS` (the
    collision hulls) before the person's near surface, the point where the ray's planar distance to their
    axis falls to their radius; a hull hit beyond that point counts as reaching them. Only the static scene
    occludes: not other people (group `GROUP_HUMANS` is not cast against), not the floor (below every ray's
    end), not the robot itself (its geoms are in `GROUP_ROBOT`, and its body is excluded besides).

    Cost (2-core CPU machine): about 0.07 ms a step in the large val scene (5 people, 15 rays, 167 hulls),
    most of it mj_multiRay's set-up of every hull within its cutoff (the farthest near surface), whatever
    the number of rays. Asked again with the same inputs (the gym wrapper's privileged targets, after the
    observation) it answers from its last call.

    Args:
        model: the MjModel.
        body_id: the robot's body (its geoms are never hit).
        camera_id: the robot's depth camera: the rays' origin.
        heights: m above the floor, the points on each person's axis the rays aim at.
        groups: geom groups that block the line of sight.
    """

    def __init__(self, model: mujoco.MjModel, body_id: int, camera_id: int, heights=SIGHT_HEIGHTS,
                 groups=SIGHT_GROUPS):
        self.model, self.body_id, self.camera_id = model, int(body_id), int(camera_id)
        self.heights = np.asarray(heights, np.float64).reshape(-1)
        self.geomgroup = np.array([g in tuple(groups) for g in range(mujoco.mjNGROUP)], np.uint8)
        self._buffers(0)
        self._nray = 0
        self._last = (None, None)   # the last call's inputs and answer (the gym wrapper asks twice a step)

    def _buffers(self, people: int) -> None:
        nray = people * len(self.heights)
        self._dirs, self._surface = np.empty(3 * nray), np.empty(nray)
        self._geomid, self._dist = np.empty(nray, np.int32), np.empty(nray)
        self._people = np.empty(people, np.int64)

    def visible(self, data: mujoco.MjData, robot_xy, positions, radii, floor_height: float,
                sensor_range: float) -> np.ndarray:
        """(N,) bool: whether each person (world ``positions`` (N, 2) m of their axes, ``radii`` (N,) m, on
        the floor at world z ``floor_height`` m) is in line of sight. People farther than ``sensor_range``
        m (planar, from world ``robot_xy``; plus 1 mm, leaving the boundary to `humans_in_robot_frame`'s
        own range test) are False and cast no ray. Positions come from the last
        ``mj_kinematics``/``mj_camlight`` (the task's step leaves them at its final state)."""
        positions = np.asarray(positions, np.float64).reshape(-1, 2)
        robot_xy = np.asarray(robot_xy, np.float64)[:2]
        radii = np.asarray(radii, np.float64).reshape(-1)
        origin = data.cam_xpos[self.camera_id]
        # Only the static scene is cast against: the answer is a function of these inputs alone.
        key = (origin.tobytes(), robot_xy.tobytes(), positions.tobytes(), radii.tobytes(), float(floor_height),
               float(sensor_range))
        if key == self._last[0]:
            return self._last[1].copy()
        if len(self._people) < len(positions):
            self._buffers(len(positions))
        nray, cutoff = _sight_rays(origin, robot_xy, positions, radii, float(floor_height), self.heights,
                                   float(sensor_range), self._dirs, self._surface, self._people)
        self._nray = nray
        if nray:
            # Hits beyond the farthest near surface change nothing: the cutoff leaves out the geoms past it.
            mujoco.mj_multiRay(self.model, data, origin, self._dirs[:3 * nray], self.geomgroup, 1, self.body_id,
                               self._geomid[:nray], self._dist[:nray], None, nray, cutoff)
        out = _sight_verdict(len(positions), nray, len(self.heights), self._people, self._geomid, self._dist,
                             self._surface)
        self._last = (key, out.copy())
        return out

    @property
    def last_geom_ids(self) -> np.ndarray:
        """(rays,) geom id each ray of the last `visible` call hit (-1: none), rays person-major in
        `SIGHT_HEIGHTS` order; overwritten by the next call."""
        return self._geomid[:self._nray]


@numba.njit(cache=True)
def _sight_rays(origin, robot_xy, positions, radii, floor_height, heights, sensor_range, dirs, surface, people):
    """`LineOfSight.visible`'s rays: for each person within ``sensor_range`` (listed in ``people``), unit
    directions (into ``dirs``, flat) from ``origin`` to their axis at ``heights`` and the distance along
    each to their near surface (into ``surface``: 0 where the origin is within their radius). Returns the
    number of rays and the farthest near surface plus 1 cm (mj_multiRay's cutoff)."""
    nray, far, k = 0, 0.0, len(heights)
    for i in range(len(positions)):
        if math.hypot(positions[i, 0] - robot_xy[0], positions[i, 1] - robot_xy[1]) > sensor_range + 1e-3:
            continue
        people[nray // k] = i
        dx, dy = positions[i, 0] - origin[0], positions[i, 1] - origin[1]
        planar = math.sqrt(dx * dx + dy * dy)
        for h in heights:
            dz = floor_height + h - origin[2]
            length = math.sqrt(planar * planar + dz * dz)
            inv = 1.0 / max(length, 1e-9)
            dirs[3 * nray], dirs[3 * nray + 1], dirs[3 * nray + 2] = dx * inv, dy * inv, dz * inv
            surface[nray] = length * max(planar - radii[i], 0.0) / max(planar, 1e-9)
            far = max(far, surface[nray])
            nray += 1
    return nray, far + 0.01


@numba.njit(cache=True)
def _sight_verdict(n, nray, k, people, geomid, dist, surface):
    """(n,) bool: a person is visible when any of their ``k`` rays hit nothing or hit beyond their surface."""
    out = np.zeros(n, np.bool_)
    for r in range(nray):
        if geomid[r] < 0 or dist[r] >= surface[r]:
            out[people[r // k]] = True
    return out
