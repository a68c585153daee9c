"""Observation and training-target builders: world-frame quantities turned egocentric.

Robot frame: origin at the robot, x forward, y left (metres, m/s, radians). A pose is ``(x, y, yaw)`` in
the world frame.
"""

from __future__ import annotations

import math

import numba
import numpy as np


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


def humans_in_robot_frame(pose, positions, velocities, radii, max_humans: int, sensor_range: float):
    """State-mode people: (max_humans, 5) rows [x, y, vx, vy, radius] in the robot frame and a mask.

    People beyond ``sensor_range`` metres are left out; rows are sorted nearest first, padded with zeros
    (`human_row_ids` says which person each row is).
    """
    rows, mask, _ = _humans_in_robot_frame(
        np.asarray(pose, float), np.asarray(positions, float).reshape(-1, 2),
        np.asarray(velocities, float).reshape(-1, 2), np.asarray(radii, float).reshape(-1),
        int(max_humans), float(sensor_range))
    return rows, mask


def human_row_ids(pose, positions, max_humans: int, sensor_range: float) -> np.ndarray:
    """(max_humans,) int64: the index (in ``positions``' order) of the person each row of
    `humans_in_robot_frame` describes, -1 for a padding row."""
    positions = np.asarray(positions, float).reshape(-1, 2)
    return _humans_in_robot_frame(np.asarray(pose, float), positions, np.zeros_like(positions),
                                  np.zeros(len(positions)), int(max_humans), float(sensor_range))[2]


@numba.njit(cache=True)
def _humans_in_robot_frame(pose, positions, velocities, radii, max_humans, sensor_range):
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
        vx, vy = velocities[i, 0], velocities[i, 1]
        out[row, 0], out[row, 1] = local[i, 0], local[i, 1]
        out[row, 2], out[row, 3], out[row, 4] = c * vx + s * vy, -s * vx + c * vy, radii[i]
        mask[row] = 1.0
        ids[row] = i
        row += 1
    return out, mask, ids


def privileged(pose, crowd, max_humans: int, horizon: int, sensor_range: float) -> dict:
    """Training targets (Falcon's auxiliary tasks and the risk head), egocentric, zero-padded.

    human_count: int; human_positions: (max_humans, 2) m; human_future_positions: (max_humans, horizon, 2)
    m, each person's planned position at the next ``horizon`` control steps; human_mask: (max_humans,);
    all in the people's order. human_rows: (max_humans,) int64, for each row of the state observation
    ``humans`` (nearest first, within ``sensor_range``) the index of its person in those arrays, -1 for
    padding: a per-row head's target for row k is ``human_positions[human_rows[k]]``. robot_pose: (3,)
    world (x m, y m, yaw rad).
    """
    n = min(len(crowd.positions), max_humans)
    positions = np.zeros((max_humans, 2), np.float32)
    future = np.zeros((max_humans, horizon, 2), np.float32)
    mask = np.zeros(max_humans, np.float32)
    if n:
        positions[:n] = to_robot_frame(pose, crowd.positions[:n])
        future[:n] = to_robot_frame(pose, crowd.planned_positions(horizon)[:n])
        mask[:n] = 1.0
    rows = human_row_ids(pose, crowd.positions[:n], max_humans, sensor_range)
    return {"human_count": np.int64(n), "human_positions": positions, "human_future_positions": future,
            "human_mask": mask, "human_rows": rows, "robot_pose": np.asarray(pose, np.float32)}
