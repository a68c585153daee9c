"""The forward baseline: drive straight, turn in place while something is close ahead.

Observations only (not privileged). "Something close ahead": in depth mode, a pixel of the depth image's
central band (the columns that see the robot's own width at ``blocked_distance``, all rows) nearer than
``blocked_distance``; in state mode, a lidar beam within the same half-angle. Both sensors sit on the
robot's vertical axis, so ``blocked_distance`` is measured from the robot's centre (0.75 m: 0.5 m in front
of the 0.25 m chassis). The depth camera (1.25 m up, 90° field of view) cannot see what is lower than
1.25 m - d at planar distance d, e.g. below 0.5 m within 0.75 m.

When blocked it turns toward the goal's side (the sign of the pointgoal's phi) and keeps turning that way
until the way ahead is clear. It calls STOP only within the protocol's success distance of the goal (by
the pointgoal's rho) on tasks that need a STOP; it never stops otherwise.
"""

from __future__ import annotations

import math

import numpy as np

from eval.policy import EpisodeContext, Policy
from mjsocial.constants import DEPTH_MAX, ROBOT_RADIUS
from mjsocial.robot import OMEGA_MAX, V_MAX, DiscreteAction


class ForwardPolicy(Policy):
    """Straight ahead; turn toward the goal's side while blocked (see the module docstring).

    blocked_distance: m from the robot's centre; an obstacle nearer than this ahead blocks the way.
    """

    name = "forward"
    privileged = False

    def __init__(self, blocked_distance: float = ROBOT_RADIUS + 0.5):
        self.blocked_distance = float(blocked_distance)
        self._turn = 0    # +1 turning left, -1 turning right, 0 driving
        self._config = None

    def reset(self, context: EpisodeContext) -> None:
        task = context.env.task
        self._config = task.config
        if self._config.observation == "state" and self._config.lidar_beams == 0:
            raise ValueError("the forward baseline needs an obstacle sensor: a depth task, or a state task "
                             "with lidar_beams > 0")
        self._stop_distance = task.protocol.success_distance if task.protocol.requires_stop else None
        self._turn = 0

    def half_angle(self) -> float:
        """rad, half the angle the robot's width subtends at ``blocked_distance``."""
        return math.atan2(ROBOT_RADIUS, self.blocked_distance)

    def blocked(self, observation: dict) -> bool:
        """Whether an obstacle lies within ``blocked_distance`` ahead, by depth or lidar."""
        if "depth" in observation:
            depth = observation["depth"][..., 0]
            width = depth.shape[1]
            # Square image, hfov 90°: column offset from the centre, in half-widths, is tan(angle).
            half = max(1, round(0.5 * width * math.tan(self.half_angle())))
            band = depth[:, width // 2 - half: width // 2 + half]
            return bool(band.min() * DEPTH_MAX < self.blocked_distance)
        ranges = observation["lidar"]
        angles = np.arange(len(ranges)) * (2.0 * math.pi / len(ranges))
        ahead = np.abs((angles + math.pi) % (2.0 * math.pi) - math.pi) <= self.half_angle()
        return bool(ranges[ahead].min() < self.blocked_distance)

    def act(self, observation: dict):
        if self._config is None:
            raise RuntimeError("ForwardPolicy.act called before reset")
        rho, phi = observation["pointgoal_with_gps_compass"]
        if self._stop_distance is not None and rho < self._stop_distance:
            return int(DiscreteAction.STOP)
        if not self.blocked(observation):
            self._turn = 0
        elif self._turn == 0:
            self._turn = 1 if phi >= 0 else -1
        discrete = self._config.action == "discrete"
        if self._turn == 0:
            return int(DiscreteAction.MOVE_FORWARD) if discrete else np.array([V_MAX, 0.0])
        if discrete:
            return int(DiscreteAction.TURN_LEFT if self._turn > 0 else DiscreteAction.TURN_RIGHT)
        return np.array([0.0, self._turn * OMEGA_MAX])
