"""Observation and training-target builders: world-frame quantities turned egocentric.

Robot frame: origin at the robot, x forward, y left (metres, m/s, radians). A pose is ``(x, y, yaw)`` in
the world frame.
"""

from __future__ import annotations

import numpy as np


def to_robot_frame(pose: np.ndarray, points: np.ndarray) -> np.ndarray:
    """(..., 2) world points (m) -> the robot frame of ``pose``."""
    c, s = np.cos(pose[2]), np.sin(pose[2])
    d = np.asarray(points, float) - pose[:2]
    return np.stack([c * d[..., 0] + s * d[..., 1], -s * d[..., 0] + c * d[..., 1]], axis=-1)


def rotate_to_robot_frame(yaw: float, vectors: np.ndarray) -> np.ndarray:
    """(..., 2) world vectors (e.g. m/s) -> robot-frame axes (no translation)."""
    c, s = np.cos(yaw), np.sin(yaw)
    v = np.asarray(vectors, float)
    return np.stack([c * v[..., 0] + s * v[..., 1], -s * v[..., 0] + c * v[..., 1]], axis=-1)


def pointgoal(pose_estimate: np.ndarray, goal_xy: np.ndarray) -> np.ndarray:
    """Habitat's pointgoal_with_gps_compass: (rho m, phi rad) of the goal in the estimated robot frame.

    phi is counter-clockwise from the robot's forward axis, in (-pi, pi].
    """
    local = to_robot_frame(pose_estimate, goal_xy)
    return np.array([np.hypot(local[0], local[1]), np.arctan2(local[1], local[0])], np.float32)


def humans_in_robot_frame(pose, positions, velocities, radii, max_humans: int, sensor_range: float):
    """State-mode people: (max_humans, 5) rows [x, y, vx, vy, radius] in the robot frame and a mask.

    People beyond ``sensor_range`` metres are left out; rows are sorted nearest first, padded with zeros.
    """
    out = np.zeros((max_humans, 5), np.float32)
    mask = np.zeros(max_humans, np.float32)
    if len(positions):
        local = to_robot_frame(pose, positions)
        dist = np.hypot(local[:, 0], local[:, 1])
        order = np.argsort(dist, kind="stable")
        order = order[dist[order] <= sensor_range][:max_humans]
        n = len(order)
        out[:n, :2] = local[order]
        out[:n, 2:4] = rotate_to_robot_frame(pose[2], np.asarray(velocities, float)[order])
        out[:n, 4] = np.asarray(radii, float)[order]
        mask[:n] = 1.0
    return out, mask


def privileged(pose, crowd, max_humans: int, horizon: int) -> dict:
    """Training targets (Falcon's auxiliary tasks and the risk head), egocentric, zero-padded.

    human_count: int; human_positions: (max_humans, 2) m; human_future_positions: (max_humans, horizon, 2)
    m, each person's planned position at the next ``horizon`` control steps; human_mask: (max_humans,);
    robot_pose: (3,) world (x m, y m, yaw rad).
    """
    n = min(len(crowd.positions), max_humans)
    positions = np.zeros((max_humans, 2), np.float32)
    future = np.zeros((max_humans, horizon, 2), np.float32)
    mask = np.zeros(max_humans, np.float32)
    if n:
        positions[:n] = to_robot_frame(pose, crowd.positions[:n])
        future[:n] = to_robot_frame(pose, crowd.planned_positions(horizon)[:n])
        mask[:n] = 1.0
    return {"human_count": np.int64(n), "human_positions": positions, "human_future_positions": future,
            "human_mask": mask, "robot_pose": np.asarray(pose, np.float32)}
