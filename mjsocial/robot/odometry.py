"""Robot odometry: the planar pose estimate behind the GPS+compass sensor.

Two modes:

- ``"ground_truth"`` (default, as in habitat's GPS+compass): the estimate is the simulator's true pose.
- ``"wheels"``: dead reckoning. Each `Odometry.update` takes the wheel-joint angle increments since the
  last update, turns them into travelled arc lengths ``d_l = r * dtheta_l``, ``d_r = r * dtheta_r``
  (optionally corrupted by `OdometryNoise`), and integrates the unicycle model
  ``ds = (d_l + d_r) / 2``, ``dyaw = (d_r - d_l) / b`` along a constant-curvature arc. The planar base
  has no wheels: its virtual wheel arcs are derived from its joint increments (``dyaw`` the yaw
  increment, ``ds`` the length of the constant-curvature arc whose chord is the displacement along the
  mid-interval heading), so the same noise model applies.

Accuracy without noise (``tests/robot``; drifts measured over a few metres without contacts):

- diffdrive: steady driving matches the wheels to 0.2 %; each change of command adds a small transient
  creep of the sphere wheels (MuJoCo's implicit treatment of the wheel velocity servos is not exactly
  consistent with the no-slip contact). Over 2-8 m of random actions on a flat floor: discrete, median
  2.2 % of the distance (90th percentile 5 %, worst 7 %) and up to 6 deg; continuous, a new command every
  step, median 3.5 % (worst 10.5 %) and up to 14 deg.
- planar: exact up to rounding for a control step along a constant-curvature arc; in a step where the
  servos are still settling after a change of command the path is slightly off one arc and that sideways
  part is lost (5-6 mm in a FORWARD then TURN): 0.07-0.8 % over 2-8 m of discrete actions.
- contacts: pushing along a wall, a diffdrive wheel slips and the estimate drifts fast, as real wheel
  odometry does (1.7 m and 117 deg after 80 random steps, 55 of them at a wall); the planar base loses the
  sideways push (0.46 m, no yaw error, after 80 steps, 52 at a wall).

Poses are ``(x [m], y [m], yaw [rad, in [-pi, pi]])`` in the MuJoCo world frame. Call `reset` at the
start of an episode (the estimate starts at the true pose) and `update` once per control step: noise is
drawn per update, so its size is defined per control step.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from mjsocial import checks
from mjsocial.frames import wrap_angle
from mjsocial.robot.model import Robot

MODES = ("ground_truth", "wheels")


@dataclass(frozen=True)
class OdometryNoise:
    """Gaussian noise on each wheel's arc length per update (standard deviations).

    ``d' = d * (1 + multiplicative * n1) + additive * n2`` with ``n1, n2 ~ N(0, 1)`` independent per
    wheel and per update. ``multiplicative`` is dimensionless (0.02 = 2 % of the distance), ``additive``
    is in metres per update.
    """

    multiplicative: float = 0.0
    additive: float = 0.0

    def __post_init__(self):
        for field in ("multiplicative", "additive"):
            value = getattr(self, field)
            if not (checks.is_finite(value) and value >= 0.0):
                raise ValueError(f"OdometryNoise.{field} must be a finite number >= 0, got {value!r}")
            object.__setattr__(self, field, float(value))

    @property
    def is_zero(self) -> bool:
        return self.multiplicative == 0.0 and self.additive == 0.0


class Odometry:
    """Pose estimate of one robot, by ground truth or by integrating wheel increments.

    Args:
      robot: the robot accessor (`Robot.from_model`).
      mode: ``"ground_truth"`` or ``"wheels"``.
      noise: wheel-arc noise for ``"wheels"`` mode; None or all-zero for none.
      rng: the episode's ``numpy.random.Generator``; required when the noise is nonzero.
    """

    def __init__(self, robot: Robot, mode: str = "ground_truth", noise: OdometryNoise | None = None,
                 rng: np.random.Generator | None = None):
        if mode not in MODES:
            raise ValueError(f"unknown odometry mode {mode!r}; valid modes: {', '.join(MODES)}")
        noise = noise if noise is not None else OdometryNoise()
        if not isinstance(noise, OdometryNoise):
            raise ValueError(f"noise must be an OdometryNoise or None, got {noise!r}")
        if mode == "ground_truth" and not noise.is_zero:
            raise ValueError(f"odometry noise {noise} needs mode='wheels' (ground truth has no noise)")
        if not noise.is_zero and not isinstance(rng, np.random.Generator):
            raise ValueError(f"odometry noise {noise} needs rng, a numpy.random.Generator; got {rng!r}")
        self.robot, self.mode, self.noise, self.rng = robot, mode, noise, rng
        self._pose: np.ndarray | None = None
        self._last: np.ndarray | None = None       # wheel angles (diffdrive) or true pose (planar)

    @property
    def pose(self) -> np.ndarray:
        """The current estimate ``(x [m], y [m], yaw [rad])`` (a copy)."""
        if self._pose is None:
            raise RuntimeError("Odometry.reset(data) must be called before reading the pose")
        return self._pose.copy()

    def reset(self, data: mujoco.MjData) -> np.ndarray:
        """Start the estimate at the robot's true pose in ``data``; returns it."""
        self._pose = self.robot.pose(data)
        self._last = self._reading(data)
        return self.pose

    def update(self, data: mujoco.MjData) -> np.ndarray:
        """Advance the estimate to the state in ``data`` (once per control step); returns it."""
        if self._pose is None:
            raise RuntimeError("Odometry.reset(data) must be called before update(data)")
        if self.mode == "ground_truth":
            self._pose = self.robot.pose(data)
            return self.pose
        reading = self._reading(data)
        d_l, d_r = self._wheel_arcs(self._last, reading)
        self._last = reading
        if not self.noise.is_zero:
            n = self.rng.standard_normal(4)
            d_l = d_l * (1.0 + self.noise.multiplicative * n[0]) + self.noise.additive * n[1]
            d_r = d_r * (1.0 + self.noise.multiplicative * n[2]) + self.noise.additive * n[3]
        self._pose = integrate_unicycle(self._pose, (d_l + d_r) / 2.0, (d_r - d_l) / self.robot.wheel_track)
        return self.pose

    def _reading(self, data: mujoco.MjData) -> np.ndarray:
        if self.robot.base == "diffdrive":
            return self.robot.wheel_angles(data)
        return self.robot.pose(data)

    def _wheel_arcs(self, last: np.ndarray, now: np.ndarray) -> tuple[float, float]:
        """Arc lengths [m] travelled by the left and right wheel between two readings."""
        if self.robot.base == "diffdrive":
            d_l, d_r = (now - last) * self.robot.wheel_radius
            return float(d_l), float(d_r)
        dyaw = wrap_angle(now[2] - last[2])
        mid = last[2] + dyaw / 2.0
        # The displacement along the mid-interval heading is the chord of the arc; `integrate_unicycle`
        # takes the arc length, chord / sinc(dyaw / 2), so that re-integrating gives back `now` exactly.
        chord = math.cos(mid) * (now[0] - last[0]) + math.sin(mid) * (now[1] - last[1])
        ds = chord / _sinc(dyaw / 2.0)
        half = dyaw * self.robot.wheel_track / 2.0
        return ds - half, ds + half


def _sinc(x: float) -> float:
    """sin(x) / x, with its Taylor expansion near 0."""
    return math.sin(x) / x if abs(x) > 1e-9 else 1.0 - x * x / 6.0


def integrate_unicycle(pose: np.ndarray, ds: float, dyaw: float) -> np.ndarray:
    """Move ``pose`` (x [m], y [m], yaw [rad]) by arc length ``ds`` [m] with heading change ``dyaw`` [rad].

    Exact for a constant-curvature arc: the chord of length ``ds * sinc(dyaw / 2)`` along the
    mid-arc heading.
    """
    x, y, yaw = pose
    half = dyaw / 2.0
    chord = ds * _sinc(half)
    heading = yaw + half
    return np.array([x + chord * math.cos(heading), y + chord * math.sin(heading), wrap_angle(yaw + dyaw)])
