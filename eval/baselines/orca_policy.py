"""The ORCA baseline (after Falcon's): the robot as one more ORCA agent among the people, privileged.

Frame and units: MuJoCo world frame (x, y), metres, seconds, m/s, radians.

Every step the robot solves one ORCA problem (`mjsocial.humans.orca.orca_velocities`) with itself as an
agent of radius ``ROBOT_RADIUS + margin`` at its measured position and velocity, every person at their
true position and velocity with their radius plus ``social_margin``, and the scene's walls as obstacles.
Its preferred velocity points at the oracle's pure-pursuit point on the clearance path
(`eval.baselines.oracle.PathTracker`) at full speed (slower within one step of the goal, so as not to pass
it); where that deadlocks (aimed straight at someone standing still, ORCA answers a crawl), it tries the
preferred velocity turned 45° and 90° to the right, then the left (`OrcaPolicy.velocity`). The ORCA
velocity becomes the action:

- continuous: omega from the heading error of the ORCA velocity (`heading_twist`); v its projection on
  the heading where that is negative (backing off), else the ORCA speed falling with the heading error
  to 0 at 45° (at most the projection: the robot turns in place rather than sweep an arc).
- discrete: when ORCA asks the robot to (nearly) stand still it waits: STOP, or, where STOP ends the
  episode (falcon), a turn in place toward its path; else a turn while the ORCA velocity's heading error exceeds
  12°, else forward. STOP within the protocol's success distance of the goal, as the oracle does.

ORCA is reciprocal: it leaves half of each avoidance to the other agent. People who see the robot
(``TaskConfig.robot_visible``) take their half; people who do not, or who stand still, take none, so the
margins are what keeps the robot clear of them.
"""

from __future__ import annotations

import math

import numpy as np

from eval.baselines.oracle import OraclePolicy, heading_action, heading_error, heading_twist
from eval.policy import EpisodeContext
from mjsocial.constants import CONTROL_DT, ROBOT_RADIUS
from mjsocial.frames import wrap_angle
from mjsocial.humans.crowd import CrowdParams
from mjsocial.humans.orca import orca_velocities
from mjsocial.robot import V_MAX, DiscreteAction

#: rad, turns of the preferred velocity tried when ORCA deadlocks (right first), see `OrcaPolicy.velocity`
SIDESTEP_ANGLES = (-math.pi / 4, math.pi / 4, -math.pi / 2, math.pi / 2)


class OrcaPolicy(OraclePolicy):
    """ORCA toward the next point of the oracle's path (see the module docstring).

    margin: m added to the robot's radius for ORCA (walls and people).
    social_margin: m added to every person's radius for ORCA.
    stand_speed: m/s; an ORCA velocity slower than this makes the discrete robot wait.
    lookahead, clearance: m, the path tracker's pursuit distance and path clearance.
    params: the ORCA horizons and neighbour limits; the people's own by default (`CrowdParams`).
    """

    name = "orca"
    privileged = True

    def __init__(self, margin: float = 0.05, social_margin: float = 0.15, stand_speed: float = 0.3,
                 lookahead: float = 0.5, clearance: float = 0.3, params: CrowdParams = CrowdParams()):
        super().__init__(lookahead=lookahead, clearance=clearance)
        self.margin = float(margin)
        self.social_margin = float(social_margin)
        self.stand_speed = float(stand_speed)
        self.params = params

    def reset(self, context: EpisodeContext) -> None:
        super().reset(context)  # the oracle's path tracker and goal test
        self._stop_to_wait = not context.env.task.protocol.requires_stop

    def velocity(self, pose: np.ndarray, target: np.ndarray) -> np.ndarray:
        """(2,) the robot's ORCA velocity (world m/s) at ``pose`` (x m, y m, yaw rad) heading for ``target``.

        A preferred velocity aimed straight at someone who stands still (or at a robot standing still) is
        a symmetric deadlock: ORCA's answer is a crawl toward them. When the answer is slower than
        ``stand_speed``, the preferred velocity is turned by each of `SIDESTEP_ANGLES` in turn (the right
        first: pass on the right) and the first answer that moves is taken.
        """
        offset = target - pose[:2]
        distance = float(np.linalg.norm(offset))
        if distance == 0:
            return self._orca(pose, np.zeros(2))
        preferred = offset * (min(V_MAX, distance / CONTROL_DT) / distance)
        velocity = self._orca(pose, preferred)
        if np.linalg.norm(velocity) >= self.stand_speed or np.linalg.norm(preferred) < self.stand_speed:
            return velocity
        for angle in SIDESTEP_ANGLES:
            c, s = math.cos(angle), math.sin(angle)
            turned = self._orca(pose, np.array([c * preferred[0] - s * preferred[1],
                                                s * preferred[0] + c * preferred[1]]))
            if np.linalg.norm(turned) >= self.stand_speed:
                return turned
        return velocity

    def _orca(self, pose: np.ndarray, preferred: np.ndarray) -> np.ndarray:
        """(2,) ORCA's new velocity (world m/s) for the robot at ``pose`` preferring ``preferred`` (m/s)."""
        physics, crowd, p = self._env.physics, self._env.task.crowd, self.params
        return orca_velocities(
            np.vstack([pose[:2], crowd.positions]),
            np.vstack([physics.robot_world_velocity(), crowd.velocities]),
            np.vstack([preferred, crowd.velocities]),
            np.concatenate([[ROBOT_RADIUS + self.margin], crowd.radii + self.social_margin]),
            np.concatenate([[V_MAX], crowd.speeds]),
            physics.scene.obstacles, time_horizon=p.time_horizon, time_horizon_obst=p.time_horizon_obst,
            neighbor_dist=p.neighbor_dist, max_neighbors=p.max_neighbors, dt=CONTROL_DT)[0]

    def act(self, observation: dict):
        if self._env is None:
            raise RuntimeError("OrcaPolicy.act called before reset")
        pose = self._env.physics.robot_pose()
        target = self._tracker.target(pose[:2])
        velocity = self.velocity(pose, target)
        speed = float(np.linalg.norm(velocity))
        error = wrap_angle(math.atan2(velocity[1], velocity[0]) - pose[2]) if speed > 0 else 0.0
        signals = {"orca_speed": speed}
        if not self._discrete:
            along = float(velocity @ (math.cos(pose[2]), math.sin(pose[2])))
            if along < 0:  # ORCA says back off: reverse along the heading while turning
                return np.array([max(along, -V_MAX), heading_twist(error)[1]]), signals
            return heading_twist(error, speed=speed), signals
        if self._at_goal(self._env.physics):
            return int(DiscreteAction.STOP), signals
        if speed < self.stand_speed:
            if self._stop_to_wait:
                return int(DiscreteAction.STOP), signals
            left = heading_error(pose, target) >= 0
            return int(DiscreteAction.TURN_LEFT if left else DiscreteAction.TURN_RIGHT), signals
        return heading_action(error), signals
