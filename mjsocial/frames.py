"""Angles and planar frames shared by the robot, the people, the task and the baselines.

World frame: MuJoCo's, Z up, metres; a planar heading is radians counter-clockwise from world +x.
"""

from __future__ import annotations

import numpy as np


def wrap_angle(angle):
    """Angle(s) in radians wrapped to (-pi, pi]; a float for a float, an array for an array."""
    wrapped = np.pi - np.mod(np.pi - np.asarray(angle, dtype=float), 2.0 * np.pi)
    return float(wrapped) if np.ndim(wrapped) == 0 else wrapped
