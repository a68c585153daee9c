"""The oracle baseline: pure pursuit along the geodesic shortest path, with privileged knowledge.

It ignores people. Frame and units: MuJoCo world frame (x, y), metres, seconds, radians (yaw about +z,
0 faces +x); robot frame x forward, y left.

Pieces shared with the ORCA baseline (`eval.baselines.orca_policy`):

- `PathTracker`: the path to the goal on the scene's navmap, planned with clearance (a string-pulled path
  grazes corners, and the physical robot grinds on table legs there), re-planned when the robot drifts
  off it, and the pure-pursuit point a look-ahead distance along it.
- `GoalStop`: when to call STOP: within the protocol's success distance of the goal (geodesic or
  Euclidean, as the protocol measures it).
- `heading_action` / `heading_twist`: a heading error turned into a discrete action or a (v, omega) twist.
"""

from __future__ import annotations

import math

import numpy as np

from eval.policy import EpisodeContext, Policy
from mjsocial.asset.navmap import NavMap
from mjsocial.frames import wrap_angle
from mjsocial.robot import OMEGA_MAX, V_MAX, DiscreteAction

TURN_TOLERANCE = math.radians(12.0)  # rad; a larger heading error turns in place (discrete actions)
HEADING_GAIN = 3.0                   # 1/s; omega = gain x heading error, saturated at OMEGA_MAX
DRIVE_CONE = math.radians(45.0)      # rad; a larger heading error turns in place (continuous actions)


def heading_error(pose: np.ndarray, point: np.ndarray) -> float:
    """rad, counter-clockwise, from the heading of ``pose`` (x m, y m, yaw rad) to the world ``point``."""
    return wrap_angle(math.atan2(point[1] - pose[1], point[0] - pose[0]) - pose[2])


def heading_action(error: float) -> int:
    """Discrete action for a heading error (rad): turn toward it beyond `TURN_TOLERANCE`, else forward."""
    if error > TURN_TOLERANCE:
        return int(DiscreteAction.TURN_LEFT)
    if error < -TURN_TOLERANCE:
        return int(DiscreteAction.TURN_RIGHT)
    return int(DiscreteAction.MOVE_FORWARD)


def heading_twist(error: float, speed: float = V_MAX) -> np.ndarray:
    """(v m/s, omega rad/s) steering toward a heading error (rad).

    omega = `HEADING_GAIN` x error; v = ``speed`` facing the point, falling with cos(error) to 0 at
    `DRIVE_CONE` and beyond (turning in place: an arc started facing away sweeps the chassis into whatever
    is beside it); both saturated at the action bounds.
    """
    omega = float(np.clip(HEADING_GAIN * error, -OMEGA_MAX, OMEGA_MAX))
    cone = math.cos(DRIVE_CONE)
    v = float(np.clip(speed * max(math.cos(error) - cone, 0.0) / (1.0 - cone), 0.0, V_MAX))
    return np.array([v, omega])


class PathTracker:
    """A clearance path from the robot to the goal and its pure-pursuit point.

    Args:
      navmap: the scene's navigability map.
      goal: (2,) world x, y of the goal, m (on the navigable map).
      clearance: m, the path keeps this far from obstacles where it can (`NavMap.shortest_path`).
      lookahead: m, the pursuit point is the first path point at least this far from the robot, searching
        forward from the last one (the goal at the end).
      replan_distance: m, a robot farther than this from every path point gets a new path from where it is
        (from the nearest navigable cell if it was pushed off the map).
    """

    def __init__(self, navmap: NavMap, goal, clearance: float = 0.3, lookahead: float = 0.5,
                 replan_distance: float = 0.5):
        self.navmap = navmap
        self.goal = np.asarray(goal, dtype=float)
        self.clearance = float(clearance)
        self.lookahead = float(lookahead)
        self.replan_distance = float(replan_distance)
        self.path = None    # (K, 2) world m
        self.replans = 0    # plans made after the first
        self._index = 0     # index of the pursuit point in path

    def _plan(self, position: np.ndarray) -> None:
        if self.path is not None:
            self.replans += 1
        self.path = self.navmap.shortest_path(self.navmap.nearest_navigable(position), self.goal, clearance=self.clearance)
        self._index = 0

    def target(self, position) -> np.ndarray:
        """(2,) world x, y (m) of the pursuit point for the robot at ``position`` (m)."""
        position = np.asarray(position, dtype=float)
        if self.path is None or np.min(np.linalg.norm(self.path - position, axis=1)) > self.replan_distance:
            self._plan(position)
        last = len(self.path) - 1
        while self._index < last and np.linalg.norm(self.path[self._index] - position) < self.lookahead:
            self._index += 1
        return self.path[self._index]


class GoalStop:
    """Whether a STOP now ends the episode within the protocol's success distance of the goal (geodesic
    along the navmap, or straight, as the protocol measures it).

    The robot rolls on through the STOP step (0.12 m on average, up to 0.15 m from 1 m/s): the test is on
    where it comes to rest, predicted `COAST` m × (forward speed / 1 m/s)² ahead along its heading (a
    braking distance, quadratic in the speed). Tested on where the robot stood, STOPs called 0.06 m from
    the goal at full speed ended 0.204 m away, outside falcon's 0.2 m.
    """

    COAST = 0.149  # m, how far the robot rolls after a STOP at 1 m/s (measured on the val split)

    def __init__(self, task):
        self.task = task
        self.distance = task.protocol.success_distance  # m

    def __call__(self, physics) -> bool:
        x, y, yaw = physics.robot_pose()
        forward = float(physics.robot_velocity()[0])
        roll = self.COAST * forward * abs(forward)
        rest = np.array([x + roll * math.cos(yaw), y + roll * math.sin(yaw)])
        task = self.task
        if task.protocol.success_distance_kind == "geodesic":
            distance = physics.scene.asset.navmap.distance_to_goal(task.distance_field, rest, task.goal,
                                                                   snap_to_reachable=True)
        else:
            distance = float(np.linalg.norm(task.goal - rest))
        return distance < self.distance


class OraclePolicy(Policy):
    """Privileged shortest-path follower that ignores people.

    Plans once at reset (`PathTracker`, clearance 0.3 m, re-planned beyond 0.5 m of drift) and heads for
    the path point ``lookahead`` m ahead. Discrete: turn while the heading error exceeds 12°, else forward;
    STOP within the protocol's success distance of the goal (`GoalStop`). Continuous: `heading_twist` at
    full speed (the continuous tasks end on arrival; they have no STOP).

    lookahead: m, pure-pursuit distance.
    clearance: m, how far the planned path keeps from obstacles.
    """

    name = "oracle"
    privileged = True

    def __init__(self, lookahead: float = 0.5, clearance: float = 0.3):
        self.lookahead = float(lookahead)
        self.clearance = float(clearance)
        self._env = None

    def reset(self, context: EpisodeContext) -> None:
        env = self._env = context.env
        task = env.task
        self._tracker = PathTracker(task.source.asset(task.episode.scene_id).navmap, task.goal,
                                    clearance=self.clearance, lookahead=self.lookahead)
        self._at_goal = GoalStop(task)
        self._discrete = task.config.action == "discrete"

    def act(self, observation: dict):
        if self._env is None:
            raise RuntimeError("OraclePolicy.act called before reset")
        pose = self._env.physics.robot_pose()
        error = heading_error(pose, self._tracker.target(pose[:2]))
        if not self._discrete:
            return heading_twist(error)
        if self._at_goal(self._env.physics):
            return int(DiscreteAction.STOP)
        return heading_action(error)
