"""Drivers and geometry shared by the suite tests (privileged: they read the simulator's state)."""

import numpy as np

from mjsocial import constants
from mjsocial.robot import DiscreteAction


def follow_shortest_path(env, max_steps=400, stop_at=None, on_step=None):
    """Drive the robot along a shortest path to the goal with discrete actions (privileged).

    The path keeps 0.3 m of clearance where it can (a string-pulled path grazes corners, and a physical
    robot grazing a table leg stops there); the robot heads for the path point 0.5 m ahead. ``on_step`` is
    called after every step with its timestep. Returns the last timestep.
    """
    task = env.task
    navmap = task.source.asset(task.episode.scene_id).navmap
    path = navmap.shortest_path(env.physics.robot_pose()[:2], task.goal, clearance=0.3)
    corner = 1
    timestep = None
    for _ in range(max_steps):
        x, y, yaw = env.physics.robot_pose()
        while corner < len(path) - 1 and np.hypot(*(path[corner] - (x, y))) < 0.5:
            corner += 1
        dx, dy = path[corner] - (x, y)
        if stop_at is not None and np.hypot(*(task.goal - (x, y))) < stop_at:
            action = DiscreteAction.STOP
        else:
            err = (np.arctan2(dy, dx) - yaw + np.pi) % (2 * np.pi) - np.pi
            action = (DiscreteAction.TURN_LEFT if err > np.radians(12) else
                      DiscreteAction.TURN_RIGHT if err < -np.radians(12) else DiscreteAction.MOVE_FORWARD)
        timestep = env.step(int(action))
        if on_step is not None:
            on_step(timestep)
        if timestep.last():
            break
    return timestep


def occupancy_ray(navmap, x, y, heading, max_range=constants.DEPTH_MAX, step=0.01):
    """Metres from (x, y) along ``heading`` (rad) to the first occupied cell of the navmap's free grid."""
    r = 0.0
    while r < max_range:
        i, j = navmap.world_to_cell((x + r * np.cos(heading), y + r * np.sin(heading)))
        if not (0 <= i < navmap.free.shape[0] and 0 <= j < navmap.free.shape[1]) or not navmap.free[i, j]:
            return r
        r += step
    return max_range
