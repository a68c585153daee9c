"""The people of one episode: waypoint tours along geodesic paths, with ORCA avoidance, in numpy.

Frame and units: MuJoCo world frame (x, y), metres, seconds, m/s, radians (yaw about +z, 0 faces +x).
One `Crowd` per episode; the task calls `Crowd.step` once per control step (``CONTROL_DT``) and places the
mocap bodies at the physics rate with `Crowd.poses_at_substeps`. No MuJoCo inside.

Behaviour of person ``i`` (`HumanSpec`: start, waypoints ``w_1 .. w_K``):

- **Tour.** It walks the closed tour ``start -> w_1 -> ... -> w_K -> start -> w_1 -> ...`` for as long as the
  episode lasts. Each leg follows a geodesic path (`NavMap.shortest_path` by A*, string-pulled corners),
  planned when the person (or a look-ahead, `planned_positions`) first needs it, on the *walk map*: the
  scene's free space eroded by the person's radius plus a cell, so that a path clears walls and furniture for
  a person, not only for the robot. Where a leg has no such path (a gap the robot fits through but a person
  does not) the leg follows the scene navmap's path instead, and ORCA and the stuck rule below sort it out.
  Endpoints off the walk map are moved to its nearest cell where the straight way there stays on the scene
  navmap; where it does not (that cell beyond a wall, or beyond a gap the person does not fit), the leg
  follows the scene navmap's path too.
- **Speed.** ``robot_speed * U(speed_factor)``, drawn once per person per episode.
- **Pauses.** On reaching a waypoint (the start included, on later laps) it stops walking for
  ``U(pause)`` seconds, rounded up to whole control steps: its preferred velocity is zero, but like any
  RVO2 agent it still does its half of the avoidance, so it steps out of the robot's way, and someone
  squeezing past in a passage can push it back along it (over a metre in a long pause, measured). The pause
  at the end of a leg is drawn when the leg begins.
- **Preferred velocity.** Toward the point ``speed * CONTROL_DT`` further along its path (so it rounds a
  corner within the step and arrives at a waypoint exactly), plus a random nudge of ``perturbation`` m/s
  (RVO2's examples do this to break symmetric deadlocks); zero while pausing.
- **Avoidance.** One ORCA step (`orca_step`: `orca_velocities` unchecked, ``dt = CONTROL_DT``) over all
  people, the walls (`walls.wall_polygons`) and, if ``robot_visible``, the robot as one more agent at its
  measured position and velocity. Its ORCA velocity is discarded: the policy drives it. People share the
  avoidance of each other half and half (RVO2), but take all of the avoidance of the robot, which does not
  reciprocate. Where ORCA's answer would still bring a person into contact with the robot (its program
  infeasible between the robot and a wall), that person holds still for the step; and whoever would then
  walk into a person held still holds still too. That keeps people off a robot at rest (0 contacts in 1.08 M
  person-steps, measured); a robot driving at people can still reach one held still, even one fleeing it
  that was held because a neighbour was (10 of 189 contacts in a chase, measured).
- **Being stuck.** A person whose remaining path has not shrunk by ``reach_tolerance`` for ``stuck_time``
  seconds re-plans the leg from where it stands (nearest walk-map cell if pushed off it); stuck again on the
  same leg, it gives up that waypoint and heads for the next one. With the visible robot within
  ``give_way_distance`` of it, the plan goes round where the robot stands (contact distance less a cell),
  and where no way round reaches the waypoint, it gives that one up at once, for the next one's way round
  (else it plans on the map alone, as without a robot): people held still before a robot at rest stood
  there up to 82 s, their plans leading past it again.
- **Giving way.** Two people face to face in a passage too narrow for both stop each other, and every
  re-plan sends them through each other again (in a 1.1 m corridor of a small scene, two stood so for the
  whole episode). So a stuck person within ``give_way_distance`` of another, each ahead of the other along
  its path, sorts it out with that one: the other re-plans its leg from where it stands, and one of them
  (the later in the episode's list, unless only the earlier can) walks to the nearest spot it reaches
  without touching the other (or the robot, or a third person standing still) from which the other's new
  path is clear (`giving_way.refuge`), waits there about as long as the other takes to walk past (its way
  to the spot beside the refuge, at its speed, counted from the decision), then re-plans its leg. Two who
  gave way to each other do not do so again until both have started another leg, whoever else either gave
  way with meanwhile; stuck again, they re-plan and give up waypoints as above (the stuck one's re-plan in
  the give-way counts as its re-plan).
- **Yaw.** Relaxes toward its walking direction with time constant ``yaw_time_constant``; unchanged while
  standing.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import numba
import numpy as np

from mjsocial.asset.navmap import NavMap
from mjsocial.checks import is_bool, is_finite, is_integer
from mjsocial.constants import CONTROL_DT, HUMAN_RADIUS, ROBOT_RADIUS
from mjsocial.episodes.episode import HumanSpec
from mjsocial.humans import giving_way, path_following
from mjsocial.humans.orca import ObstacleSet, obstacle_arrays, solve_uniform

__all__ = ["Crowd", "CrowdParams"]

_PASSING_GAP = 0.1   # m, beyond contact: how far a refuge lies from the path of the one it gives way to
_STANDING_SPEED = 0.05  # m/s: a third person slower than this stands in the way of a refuge


@dataclasses.dataclass(frozen=True)
class CrowdParams:
    """How the people walk. Defaults: the seed paper's speeds, ORCA tuned for indoor walking."""

    speed_factor: tuple[float, float] = (0.8, 1.2)  # walking speed range, x robot speed (seed paper)
    pause: tuple[float, float] = (0.0, 3.0)         # s, standing time at each waypoint
    radius: float = HUMAN_RADIUS                    # m, a person's ORCA radius (the capsule's)
    # m, the robot's ORCA radius as people see it: 10 cm more than its body, so that they keep clear of
    # it instead of settling at the contact distance (where a turning robot touches them).
    robot_radius: float = ROBOT_RADIUS + 0.1
    robot_visible: bool = True                      # people avoid the robot (else they ignore it)
    # ORCA. RVO2's examples use 5-10 s horizons in open fields; indoors that makes people shy of every
    # wall and doorway (a person walking toward a wall slows down once it is within time_horizon_obst x
    # speed + radius, even when its waypoint lies before the wall). So: react to people 2 s ahead, to walls
    # 0.5 s ahead (>= CONTROL_DT, which keeps them out of walls in discrete time).
    time_horizon: float = 2.0                       # s
    time_horizon_obst: float = 0.5                  # s
    neighbor_dist: float = 5.0                      # m
    max_neighbors: int = 10
    perturbation: float = 0.01                      # m/s, random nudge of preferred velocities (symmetry)
    reach_tolerance: float = 0.1                    # m, a corner or waypoint within this is reached
    stuck_time: float = 8.0                         # s without progress before re-planning
    give_way_distance: float = 1.0                  # m between centres: stuck face to face within it, one gives way
    yaw_time_constant: float = 0.3                  # s

    def __post_init__(self):
        for name in ("speed_factor", "pause"):
            lo, hi = getattr(self, name)
            if not (is_finite(lo) and is_finite(hi) and 0 <= lo <= hi):
                raise ValueError(f"CrowdParams.{name} must be (low, high), finite, with 0 <= low <= high, "
                                 f"got {(lo, hi)}")
        for name in ("radius", "robot_radius", "time_horizon", "reach_tolerance", "stuck_time",
                     "give_way_distance", "yaw_time_constant"):
            if not (is_finite(getattr(self, name)) and getattr(self, name) > 0):
                raise ValueError(f"CrowdParams.{name} must be finite and > 0, got {getattr(self, name)!r}")
        for name in ("neighbor_dist", "perturbation"):
            if not (is_finite(getattr(self, name)) and getattr(self, name) >= 0):
                raise ValueError(f"CrowdParams.{name} must be finite and >= 0, got {getattr(self, name)!r}")
        if not (is_integer(self.max_neighbors) and self.max_neighbors >= 0):
            raise ValueError(f"CrowdParams.max_neighbors must be a whole number >= 0, got {self.max_neighbors!r}")
        if not is_bool(self.robot_visible):
            raise ValueError(f"CrowdParams.robot_visible must be True or False, got {self.robot_visible!r}")
        if not (is_finite(self.time_horizon_obst) and self.time_horizon_obst >= CONTROL_DT):
            raise ValueError(f"CrowdParams.time_horizon_obst must be >= CONTROL_DT = {CONTROL_DT} s (or people "
                             f"can step into walls), got {self.time_horizon_obst!r}")


class Crowd:
    """The people of one episode (see the module docstring for how they behave).

    Args:
      navmap: the scene's navigability map (the robot's); people plan on its free space eroded by their
        own radius.
      humans: the episode's people.
      rng: the episode's generator; speeds, pauses and the ORCA nudges are drawn from it, nothing else.
      robot_speed: m/s, the robot's nominal speed (FORWARD_STEP / CONTROL_DT for discrete actions).
      params: behaviour parameters.
      obstacles: the walls for ORCA, from `walls.wall_polygons` (build the `ObstacleSet` once per scene;
        a list of polygons is preprocessed here).

    Raises:
      ValueError naming the person and point when its start or a waypoint is off the scene's navigable map,
      or a leg of its tour is not connected there.
    """

    def __init__(self, navmap: NavMap, humans: Sequence[HumanSpec], rng: np.random.Generator,
                 robot_speed: float, params: CrowdParams, obstacles: ObstacleSet | Sequence):
        if not (is_finite(robot_speed) and robot_speed > 0):
            raise ValueError(f"robot_speed must be a positive number of m/s, got {robot_speed!r}")
        if not all(isinstance(h, HumanSpec) for h in humans):
            raise ValueError("humans must be a sequence of HumanSpec")
        self.params = params
        self._obstacles = obstacles if isinstance(obstacles, ObstacleSet) else ObstacleSet.from_polygons(obstacles)
        self._walk = navmap.with_robot_radius(params.radius + navmap.resolution)  # kept across episodes
        self._scene = navmap

        n = len(humans)
        self._stops = [self._tour(i, h) for i, h in enumerate(humans)]  # stops[i]: start, w_1 .. w_K
        self._legs: list[dict[int, np.ndarray]] = [{} for _ in range(n)]  # legs[i][l]: (M, 2) corners, planned
        self._speed = robot_speed * rng.uniform(*params.speed_factor, size=n)
        self._rng = rng
        self._position = np.array([h.start_position[:2] for h in humans], dtype=float).reshape(n, 2)
        self._previous = self._position.copy()
        self._velocity = np.zeros((n, 2))
        self._yaw = np.array([h.start_yaw for h in humans], dtype=float)
        self._previous_yaw = self._yaw.copy()
        self._leg = np.zeros(n, dtype=int)
        self._path = [self._leg_path(i, 0) for i in range(n)]  # the path being walked (a leg, or a re-plan)
        self._corners, self._offsets = path_following.pack(self._path)  # the same, packed for the kernels
        self._corner = np.zeros(n, dtype=int)           # index in _path of the next corner to head for
        self._pause_left = np.zeros(n)                  # s of standing still left
        self._end_pause = rng.uniform(*params.pause, size=n)  # s, the pause at the end of the current leg
        self._best_remaining = np.full(n, np.inf)       # m, shortest remaining path length on this leg
        self._stalled = np.zeros(n)                     # s since the remaining path last shrank
        self._replanned = np.zeros(n, dtype=bool)       # re-planned on this leg already
        self._refuge_wait = np.full(n, np.nan)          # s to wait at the refuge it walks to; NaN: not giving way
        self._gave_way_with = [set() for _ in range(n)]  # with whom it gave way, either side, on this leg
        self._robot_position = np.full(2, np.nan)       # m, world x, y of the robot at the last step

    def _tour(self, index: int, human: HumanSpec) -> list[np.ndarray]:
        """The stops of person ``index``'s tour, checked: all navigable, each leg connected."""
        points = [np.asarray(human.start_position[:2], float), *np.asarray(human.waypoints[:, :2], float)]
        for k, point in enumerate(points):
            if not self._scene.is_navigable(point):
                name = "start_position" if k == 0 else f"waypoint {k}"
                raise ValueError(f"human {index}: {name} {point.tolist()} (m, world x, y) is not on the scene's "
                                 "navigable map")
        for k, (a, b) in enumerate(zip(points, points[1:] + points[:1])):
            if self._scene.component(a) != self._scene.component(b):
                name = "the start" if k == len(points) - 1 else f"waypoint {k + 1}"
                raise ValueError(f"human {index}: no path to {name} {b.tolist()} (m, world x, y) on the scene "
                                 f"navmap: it lies in another navigable region than {a.tolist()}")
        return points

    def _leg_path(self, i: int, leg: int) -> np.ndarray:
        """Corners of leg ``leg`` (counted round the tour) of person ``i``, planned on first use."""
        stops = self._stops[i]
        leg %= len(stops)
        if leg not in self._legs[i]:
            self._legs[i][leg] = self._plan(stops[leg], stops[(leg + 1) % len(stops)])
        return self._legs[i][leg]

    def _plan(self, a, b) -> np.ndarray:
        """Corners from ``a`` to ``b`` for a person, else for the robot; ValueError if neither connects.

        An endpoint off the walk map moves to its nearest cell only if the straight way there stays on the
        scene navmap: a person starting in a gap only the robot fits through was moved beyond a wall it could
        not pass, walked into it for the whole episode, and every re-plan moved it there again."""
        path = self._plan_on_walk_map(a, b)
        if path is not None:
            return path
        scene = self._scene
        return scene.shortest_path(scene.nearest_navigable(a), scene.nearest_navigable(b), search="astar")

    def _plan_on_walk_map(self, a, b, avoid=None) -> np.ndarray | None:
        """`_plan`'s walk-map path from ``a`` to ``b`` (keeping clear of ``avoid``, `NavMap.shortest_path`'s
        disc), or None where the endpoint rule bars it or none connects."""
        walk, scene = self._walk, self._scene
        a_walk, b_walk = walk.nearest_navigable(a), walk.nearest_navigable(b)
        if not (scene.line_of_sight(a, a_walk) and scene.line_of_sight(b_walk, b)):
            return None
        try:
            return walk.shortest_path(a_walk, b_walk, search="astar", avoid=avoid)
        except ValueError:
            return None

    # --- State ------------------------------------------------------------------------------------------

    @property
    def count(self) -> int:
        """Number of people in the episode (all active)."""
        return len(self._position)

    @property
    def positions(self) -> np.ndarray:
        """(N, 2) world x, y of the people's centres, m, after the last `step`."""
        return self._position.copy()

    @property
    def velocities(self) -> np.ndarray:
        """(N, 2) world-frame velocities over the last control step, m/s."""
        return self._velocity.copy()

    @property
    def yaws(self) -> np.ndarray:
        """(N,) headings, rad about +z from world +x."""
        return self._yaw.copy()

    @property
    def radii(self) -> np.ndarray:
        """(N,) ORCA radii, m."""
        return np.full(self.count, self.params.radius)

    @property
    def speeds(self) -> np.ndarray:
        """(N,) preferred walking speeds drawn for this episode, m/s."""
        return self._speed.copy()

    @property
    def paused(self) -> np.ndarray:
        """(N,) bool: pausing at a waypoint (not walking on) during the next step."""
        return self._pause_left > 0

    # --- Simulation -------------------------------------------------------------------------------------

    def step(self, robot_position, robot_velocity) -> None:
        """Advance everyone by one control step (``CONTROL_DT``).

        Args:
          robot_position: (2,) world x, y of the robot's centre, m.
          robot_velocity: (2,) its measured world-frame velocity, m/s.
        """
        robot_position = _vector("robot_position", robot_position)
        robot_velocity = _vector("robot_velocity", robot_velocity)
        n, p = self.count, self.params
        if n == 0:
            return
        # RVO2's examples: perturb the preferred velocities a little, or perfectly symmetric encounters (two
        # people head-on on one line) deadlock.
        nudge_angle = self._rng.uniform(0.0, 2.0 * np.pi, size=n)
        self._previous, self._previous_yaw = self._position, self._yaw
        self._robot_position = robot_position   # whoever gives way keeps clear of it
        self._position, self._velocity, self._yaw, events = _advance_crowd(
            self._position, self._velocity, self._yaw, self._speed, self._pause_left, self._corners, self._offsets,
            self._corner, self._best_remaining, self._stalled, nudge_angle, p.perturbation, robot_position,
            robot_velocity, p.robot_visible, p.radius, p.robot_radius, p.time_horizon, p.time_horizon_obst,
            p.neighbor_dist, min(p.max_neighbors, n + 1), p.reach_tolerance, p.stuck_time,   # n + 1: all, robot too
            1.0 - math.exp(-CONTROL_DT / p.yaw_time_constant), CONTROL_DT, *obstacle_arrays(self._obstacles))
        paths = list(self._path) if events.any() else None
        for i in np.flatnonzero(events):
            if self._path[i] is not paths[i]:   # someone's give-way earlier in this loop gave it a new path
                continue
            if events[i] == path_following.ARRIVED and self._giving_way(i):   # at the refuge: wait, then the leg
                self._start_leg(i, self._leg[i], self._plan_from_here(i, self._leg[i]), pause=self._refuge_wait[i])
            elif events[i] == path_following.ARRIVED:
                self._start_leg(i, self._leg[i] + 1, self._leg_path(i, self._leg[i] + 1), pause=self._end_pause[i])
            else:
                self._replan(i)

    def _replan(self, i: int) -> None:
        """Person ``i`` is stuck (`path_following.follow_all`): sort it out with whoever it stands face to
        face with (one gives way); else plan its leg again from where it stands, or, stuck again on the same
        leg, give up that waypoint and head for the next one. With the robot near, the plan goes round it
        (`_plan_round_robot`), giving up the waypoint at once where no way round it reaches it."""
        j = self._face_to_face(i)
        barred = j is not None and (j in self._gave_way_with[i] or i in self._gave_way_with[j])
        if j is not None and not barred and self._give_way(i, j):
            return
        leg = self._leg[i] + (1 if self._replanned[i] else 0)
        replanned = leg == self._leg[i]
        if self._robot_near(i):
            for candidate in (leg, self._leg[i] + 1) if replanned else (leg,):
                path = self._plan_round_robot(i, candidate)
                if path is not None:
                    same_leg = candidate == self._leg[i]   # stuck again on it, it gives the waypoint up
                    self._start_leg(i, candidate, path, pause=0.0)
                    self._replanned[i] = same_leg
                    return
        self._start_leg(i, leg, self._plan_from_here(i, leg), pause=0.0)
        self._replanned[i] = replanned

    def _robot_near(self, i: int) -> bool:
        """Whether person ``i`` stands within ``give_way_distance`` of the robot's edge (as people see it)."""
        p = self.params
        if not p.robot_visible:
            return False
        gap = math.hypot(*(self._position[i] - self._robot_position)) - p.robot_radius - p.radius
        return gap < p.give_way_distance

    def _plan_round_robot(self, i: int, leg: int) -> np.ndarray | None:
        """Corners from person ``i``'s position to the end of leg ``leg`` on the walk map that keep a cell
        less than contact from where the robot stands (people held still beside a robot at rest stood a
        minute or more: their plans, on the map alone, led past it); None where no such way exists.
        `_plan`'s fallback to the scene navmap is not taken: a way round the robot there led people into
        gaps only the robot fits (on val, 3 seeds, a robot at rest: standstills over 8 s 73 -> 85, the
        longest 43 -> 75 s)."""
        p = self.params
        keep = p.robot_radius + p.radius - self._walk.resolution
        return self._plan_on_walk_map(self._position[i], self._leg_path(i, leg)[-1],
                                      avoid=(*self._robot_position, keep))

    def _plan_from_here(self, i: int, leg: int) -> np.ndarray:
        """Corners from person ``i``'s position to the end of leg ``leg``; the leg's own path where none
        connects (pushed somewhere cut off from it: it tries again when stuck next)."""
        try:
            return self._plan(self._position[i], self._leg_path(i, leg)[-1])
        except ValueError:
            return self._leg_path(i, leg)

    def _face_to_face(self, i: int) -> int | None:
        """The nearest person within ``give_way_distance`` of person ``i``, each ahead of the other (in the
        half-plane toward the corner of its path it heads for); None if nobody is."""
        offsets = self._position - self._position[i]
        distances = np.hypot(offsets[:, 0], offsets[:, 1])
        for j in np.argsort(distances):
            if distances[j] >= self.params.give_way_distance:
                return None
            if j != i and offsets[j] @ self._heading(i) > 0 and -offsets[j] @ self._heading(int(j)) > 0:
                return int(j)
        return None

    def _heading(self, i: int) -> np.ndarray:
        """(2,) from person ``i`` to the corner of its path it heads for, m (zeros once at the end)."""
        path = self._path[i]
        return path[min(self._corner[i], len(path) - 1)] - self._position[i]

    def _give_way(self, i: int, j: int) -> bool:
        """Persons ``i`` and ``j`` stand face to face: the later in the list gives way, else the earlier,
        to the other's leg re-planned from where it stands. False if neither has anywhere to go."""
        p = self.params
        robot = [(self._robot_position, p.robot_radius + p.radius)] if p.robot_visible else []
        # Third people standing still, within reach of the search (a refuge lies within MAX_DETOUR of the
        # one giving way, who stands within give_way_distance of person i).
        speeds = np.hypot(self._velocity[:, 0], self._velocity[:, 1])
        reach = giving_way.MAX_DETOUR + p.give_way_distance + 2.0 * p.radius
        near = np.hypot(*(self._position - self._position[i]).T) < reach
        standing = robot + [(self._position[k], 2.0 * p.radius) for k in range(self.count)
                            if k != i and k != j and near[k] and speeds[k] < _STANDING_SPEED]
        for yielder, other in ((max(i, j), min(i, j)), (min(i, j), max(i, j))):
            other_path = self._plan_from_here(other, self._leg[other])
            found = giving_way.refuge(self._walk, self._scene, self._position[yielder], self._position[other],
                                      other_path, p.radius, 2.0 * p.radius + _PASSING_GAP, standing=standing)
            if found is None:
                continue
            pause, replanned = max(self._pause_left[other], 0.0), self._replanned[other] or other == i
            self._start_leg(other, self._leg[other], other_path, pause=pause)
            self._replanned[other] = replanned   # a stuck one's re-plan: stuck again, it gives up the waypoint
            self._start_leg(yielder, self._leg[yielder], found.path, pause=0.0)
            self._refuge_wait[yielder] = found.passing_distance / self._speed[other] + pause
            self._gave_way_with[yielder].add(other)
            self._gave_way_with[other].add(yielder)
            return True
        return False

    def _giving_way(self, i: int) -> bool:
        """Whether person ``i`` is on its way to a refuge (`_give_way`)."""
        return not math.isnan(self._refuge_wait[i])

    def _start_leg(self, i: int, leg: int, path: np.ndarray, pause: float) -> None:
        """Person ``i`` stands for ``pause`` s, then walks ``path`` (leg ``leg`` of its tour)."""
        if leg != self._leg[i]:
            self._end_pause[i] = self._rng.uniform(*self.params.pause)
            self._gave_way_with[i].clear()
        self._leg[i], self._path[i], self._corner[i] = leg, path, 0
        self._corners, self._offsets = path_following.pack(self._path)
        self._pause_left[i] = pause
        self._best_remaining[i], self._stalled[i], self._replanned[i] = np.inf, 0.0, False
        self._refuge_wait[i] = np.nan

    def poses_at_substeps(self, substeps: int) -> tuple[np.ndarray, np.ndarray]:
        """Poses for the physics substeps of the last control step, interpolated linearly.

        Substep ``k`` (1-based) of ``substeps`` lies a fraction ``k / substeps`` of the way from the pose
        before the last `step` to the pose after it, so the last substep is the current pose.

        Returns:
          positions: (substeps, N, 2) world x, y, m.
          yaws: (substeps, N) rad, turning the short way round.
        """
        if not is_integer(substeps) or substeps < 1:
            raise ValueError(f"substeps must be a whole number >= 1, got {substeps!r}")
        return _interpolate_poses(self._previous, self._position, self._previous_yaw, self._yaw, int(substeps))

    def planned_positions(self, horizon: int = 4) -> np.ndarray:
        """(N, horizon, 2) where each person plans to be after each of the next ``horizon`` control steps.

        Its own walk along its path at its speed, pauses included, with no one to avoid. A pause not drawn
        yet (at the end of the leg after the current one), and the wait of someone giving way, count as
        standing there to the horizon.
        """
        if not is_integer(horizon) or horizon < 1:
            raise ValueError(f"horizon must be a whole number >= 1, got {horizon!r}")
        plan = np.empty((self.count, horizon, 2))
        filled = path_following.walk_ahead_all(self._position, self._corners, self._offsets, self._corner,
                                               self._pause_left, self._speed * CONTROL_DT,
                                               self.params.reach_tolerance, CONTROL_DT, plan)
        for i in np.flatnonzero(filled < horizon):  # the path ends within the horizon: go on along the next legs
            k, leg, end_pause = int(filled[i]), int(self._leg[i]), self._end_pause[i]
            position = plan[i, k - 1]
            if self._giving_way(i):
                plan[i, k:] = position
                continue
            while k < horizon:
                leg += 1  # after the pause at the end of the last one
                path, pause_left, end_pause = self._leg_path(i, leg), end_pause, math.inf
                k, position, _ = path_following.walk_ahead(
                    position, path, 0, pause_left, self._speed[i] * CONTROL_DT, self.params.reach_tolerance,
                    CONTROL_DT, plan[i], k)
        return plan


@numba.njit(cache=True)
def _advance_crowd(position, velocity, yaw, speed, pause_left, corners, offsets, corner, best_remaining, stalled,
                   nudge_angle, perturbation, robot_position, robot_velocity, robot_visible, radius, robot_radius,
                   time_horizon, time_horizon_obst, neighbor_dist, max_neighbors, tolerance, stuck_time, yaw_gain,
                   dt, *obstacles):
    """One control step of ``dt`` s for everyone (the behaviour in the module docstring).

    Returns the new ``(position, velocity, yaw)`` arrays and the `path_following.follow_all` events;
    updates ``pause_left``, ``corner``, ``best_remaining`` and ``stalled`` in place. ``obstacles``: the
    ORCA obstacle arrays (`orca.obstacle_arrays`).
    """
    n = len(position)
    walking = pause_left <= 0
    targets, corner_after = path_following.walk_all(position, corners, offsets, corner, speed * dt, walking)
    m = n + 1 if robot_visible else n
    agents, agent_velocity, preferred = np.empty((m, 2)), np.empty((m, 2)), np.empty((m, 2))
    radii, max_speeds, share = np.full(m, radius), np.empty(m), np.full(m, 0.5)
    agents[:n], agent_velocity[:n], max_speeds[:n] = position, velocity, speed
    preferred[:n] = (targets - position) / dt
    for i in range(n):
        if walking[i]:  # pausing people stay still
            preferred[i, 0] += perturbation * math.cos(nudge_angle[i])
            preferred[i, 1] += perturbation * math.sin(nudge_angle[i])
    if robot_visible:
        # The robot is an ORCA agent people see, driven by its policy: it does not do its half of the
        # avoidance, so people take all of it (share 1).
        agents[n], agent_velocity[n], preferred[n] = robot_position, robot_velocity, robot_velocity
        radii[n], max_speeds[n], share[n] = robot_radius, math.hypot(robot_velocity[0], robot_velocity[1]), 1.0
    new_velocity = solve_uniform(agents, agent_velocity, preferred, radii, max_speeds, share, time_horizon,
                                 time_horizon_obst, neighbor_dist, max_neighbors, dt, *obstacles)[:n].copy()
    if robot_visible:
        # People do not walk into the robot: where ORCA's fallback (a person squeezed between the robot and
        # a wall, its program infeasible) would bring someone into contact with it, that person stands
        # still for the step (which enters no wall, nor a robot at rest: one driving at them can still reach
        # them) and waits for room.
        held = np.zeros(n, dtype=np.bool_)
        for i in range(n):
            held[i] = _walks_into(position[i], new_velocity[i], robot_position, radius + robot_radius, dt)
        # A person held still does not do the half of the avoidance the others counted on: whoever would then
        # walk into them holds still too (and so on, as holding passes on). People stood 22 cm deep in a
        # held person before.
        passed_on = True
        while passed_on:
            passed_on = False
            for i in range(n):
                for j in range(n):
                    if held[j] and not held[i] and _walks_into(position[i], new_velocity[i], position[j],
                                                                2.0 * radius, dt):
                        held[i] = passed_on = True
        for i in range(n):
            if held[i]:
                new_velocity[i] = 0.0
    new_position = position + new_velocity * dt
    for i in range(n):
        if not walking[i]:
            pause_left[i] -= dt
    events = path_following.follow_all(new_position, targets, corner_after, corners, offsets, corner,
                                       best_remaining, stalled, walking, tolerance, dt, stuck_time)
    # Yaw relaxes toward the walking direction; people standing still keep theirs.
    new_yaw = np.empty(n)
    for i in range(n):
        turn = 0.0
        if math.hypot(new_velocity[i, 0], new_velocity[i, 1]) > 0.1 * speed[i]:
            turn = _wrap(math.atan2(new_velocity[i, 1], new_velocity[i, 0]) - yaw[i])
        new_yaw[i] = _wrap(yaw[i] + yaw_gain * turn)
    return new_position, new_velocity, new_yaw, events


@numba.njit(cache=True)
def _walks_into(position, velocity, other, contact_distance, dt):
    """Whether moving at ``velocity`` for ``dt`` brings ``position`` within ``contact_distance`` of a point
    standing at ``other`` and closer to it than now."""
    dx, dy = other[0] - position[0], other[1] - position[1]
    distance = math.sqrt(dx * dx + dy * dy)
    ax, ay = dx - velocity[0] * dt, dy - velocity[1] * dt
    after = math.sqrt(ax * ax + ay * ay)
    return after < contact_distance and after < distance and distance > 0


@numba.njit(cache=True)
def _interpolate_poses(position0, position1, yaw0, yaw1, substeps):
    """`Crowd.poses_at_substeps`: ((substeps, N, 2) positions, (substeps, N) yaws)."""
    n = len(position0)
    positions, yaws = np.empty((substeps, n, 2)), np.empty((substeps, n))
    for k in range(substeps):
        fraction = (k + 1) / substeps
        for i in range(n):
            positions[k, i, 0] = position0[i, 0] + fraction * (position1[i, 0] - position0[i, 0])
            positions[k, i, 1] = position0[i, 1] + fraction * (position1[i, 1] - position0[i, 1])
            yaws[k, i] = _wrap(yaw0[i] + fraction * _wrap(yaw1[i] - yaw0[i]))
    return positions, yaws


@numba.njit(cache=True)
def _wrap(angle: float) -> float:
    """`mjsocial.frames.wrap_angle` of one angle: radians in (-pi, pi]."""
    return np.pi - np.mod(np.pi - angle, 2.0 * np.pi)


def _vector(name: str, value) -> np.ndarray:
    array = np.asarray(value, dtype=float)
    # math.isfinite on the two scalars: a tenth of np.isfinite's cost, and this runs twice a control step
    if array.shape != (2,) or not (math.isfinite(array[0]) and math.isfinite(array[1])):
        raise ValueError(f"{name} must be 2 finite numbers (world x, y), got {value!r}")
    return array
