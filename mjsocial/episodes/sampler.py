"""A PointNav-style episode generator with people, on a scene's navigability map.

Robot episodes follow habitat-lab's PointNav generator: draw a goal, then up to ``retries_per_goal``
starts on the same navigable component, and keep the first pair whose geodesic distance lies in
[``min_geodesic``, ``max_geodesic``] and whose geodesic-to-Euclidean ratio is at least
``min_geodesic_to_euclid_ratio`` -- except that, like habitat-lab, a pair under that ratio is still kept
with probability 20 (ratio - 0.98)² (0.8 % at ratio 1, 29 % just under 1.1) so that a few near-straight episodes
remain; ``strict_ratio=True`` keeps none. The start yaw is uniform.

People (seed paper, fig. 3): a number drawn uniformly from ``HUMANS_PER_AREA_CLASS[area_class]``, each
with a start and ``waypoints_per_human`` waypoints on the robot's component where a person's body fits
(at least ``human_clearance`` m from non-free floor), starting at least ``min_human_robot_distance`` m
from the robot's start and ``min_human_separation`` m from the other people's starts, consecutive
waypoints at least ``min_waypoint_spacing`` m apart, facing the first waypoint.

Deterministic: one ``numpy.random.Generator`` seeded with (seed, a sha256 of the scene id), so the same
seed gives the same episodes on any machine and process. Frame: MuJoCo world, metres, radians, Z up.
"""

from __future__ import annotations

import collections
import dataclasses
import hashlib
import math

import numpy as np
from scipy import ndimage

from mjsocial import checks, constants
from mjsocial.asset.navmap import NavMap
from mjsocial.episodes.episode import Episode, HumanSpec
from mjsocial.episodes.schema import scene_name


class EpisodeSamplingError(ValueError):
    """A scene that cannot yield the episodes asked for under the given `EpisodeParams`."""


@dataclasses.dataclass(frozen=True)
class EpisodeParams:
    """Everything that shapes the sampled episodes. Lengths in metres."""

    min_geodesic: float = 1.5                   # start-goal geodesic distance range
    max_geodesic: float = 12.0
    min_geodesic_to_euclid_ratio: float = 1.1   # habitat-lab PointNav
    strict_ratio: bool = False                  # False: habitat-lab's few near-straight episodes; True: none
    goal_radius: float = 0.2                    # stored with the goal; protocols set their own success radii
    start_goal_clearance: float = 0.0           # start and goal at least this far from non-navigable cells
    waypoints_per_human: int = 3                # after the start; Falcon walks each person to waypoints 1, 2
    human_clearance: float = constants.HUMAN_RADIUS  # human points this far from non-free floor
    min_human_robot_distance: float = 1.5       # human starts from the robot's start, Euclidean
    min_human_separation: float = 2 * constants.HUMAN_RADIUS  # between human starts
    min_waypoint_spacing: float = 2.0           # between a person's consecutive points (Falcon: 3 m)
    retries_per_goal: int = 10                  # starts drawn per goal (habitat-lab)
    max_tries: int = 2000                       # goals per episode, points per person; then give up

    def __post_init__(self):
        for name in ("min_geodesic", "max_geodesic", "min_geodesic_to_euclid_ratio", "goal_radius",
                     "start_goal_clearance", "human_clearance", "min_human_robot_distance", "min_human_separation",
                     "min_waypoint_spacing"):
            value = getattr(self, name)
            if not (checks.is_finite(value) and value >= 0) or (name == "goal_radius" and not value > 0):
                raise ValueError(f"EpisodeParams.{name} must be a finite number >= 0"
                                 f"{' (m)' if name != 'min_geodesic_to_euclid_ratio' else ''}"
                                 f"{', > 0' if name == 'goal_radius' else ''}, got {value!r}")
        if not self.min_geodesic <= self.max_geodesic:
            raise ValueError(f"need 0 <= min_geodesic <= max_geodesic, got {self.min_geodesic}, {self.max_geodesic}")
        for name, least in (("waypoints_per_human", 2), ("retries_per_goal", 1), ("max_tries", 1)):
            value = getattr(self, name)
            if not checks.is_integer(value) or value < least:
                raise ValueError(f"EpisodeParams.{name} must be an integer >= {least}, got {value!r}")
        if not checks.is_bool(self.strict_ratio):
            raise ValueError(f"EpisodeParams.strict_ratio must be True or False, got {self.strict_ratio!r}")


def stable_hash(text: str) -> int:
    """A 64-bit hash of ``text`` that is the same in every process (unlike the salted built-in `hash`)."""
    return int.from_bytes(hashlib.sha256(text.encode("utf-8")).digest()[:8], "little")


class _Sampler:
    """Draws points and episodes on one map; all randomness comes from ``rng``."""

    def __init__(self, navmap: NavMap, scene_id: str, params: EpisodeParams, rng: np.random.Generator,
                 floor_height: float):
        self.navmap, self.scene_id, self.params, self.rng = navmap, scene_id, params, rng
        self.floor_height = floor_height
        self.component = navmap.largest_component()
        on_component = navmap.labels == self.component
        res = navmap.resolution
        self.robot_cells = np.flatnonzero(
            on_component & (ndimage.distance_transform_edt(navmap.navigable) * res >= params.start_goal_clearance))
        self.human_cells = np.flatnonzero(
            on_component & (ndimage.distance_transform_edt(navmap.free) * res >= params.human_clearance))
        for cells, what in ((self.robot_cells, "start/goal"), (self.human_cells, "human")):
            if cells.size == 0:
                raise EpisodeSamplingError(f"scene {scene_id!r}: no cell of the largest navigable component "
                                           f"({navmap.component_areas()[self.component]:.1f} m²) has the "
                                           f"clearance asked for {what} points")
        _check_reach(navmap, self.component, self.robot_cells, scene_id, params)

    def point(self, cells: np.ndarray) -> np.ndarray:
        """A uniform point (x, y, m) in a random cell of ``cells``, kept inside the cell."""
        i, j = np.divmod(cells[self.rng.integers(cells.size)], self.navmap.shape[1])
        jitter = self.rng.uniform(-0.25, 0.25, size=2) * self.navmap.resolution
        return self.navmap.cell_to_world(np.array([i, j])) + jitter

    def on_floor(self, xy: np.ndarray) -> np.ndarray:
        return np.array([xy[0], xy[1], self.floor_height])

    def too_straight(self, ratio: float, keep: float) -> bool:
        """Whether to drop a pair of geodesic-to-Euclidean ``ratio``, given a uniform draw ``keep`` in [0, 1).

        habitat-lab's rule (``_ratio_sample_rate``): under the threshold, keep with probability
        20 (ratio - 0.98)²; with ``strict_ratio``, never.
        """
        p = self.params
        return ratio < p.min_geodesic_to_euclid_ratio and (p.strict_ratio or keep > 20.0 * (ratio - 0.98) ** 2)

    def start_and_goal(self, rejected: collections.Counter) -> tuple[np.ndarray, np.ndarray, float]:
        p = self.params
        slack = self.navmap.resolution  # grid distances run between cell centres
        for _ in range(p.max_tries):
            goal = self.point(self.robot_cells)
            field = self.navmap.distance_field(goal)
            for _ in range(p.retries_per_goal):
                start = self.point(self.robot_cells)
                euclid = float(np.linalg.norm(start - goal))
                # Cheap rejections first. The grid distance plus a cell (the points sit off the cell centres)
                # bounds the exact string-pulled distance from above, and the 16-connected grid overestimates
                # by under 3 %, so a pair rejected here fails on the exact distance too (with the same draw
                # `keep`: the chance of keeping a near-straight pair grows with its ratio).
                grid = float(self.navmap.distance_from_field(field, start))
                if not p.min_geodesic <= grid + slack or grid / 1.05 - slack > p.max_geodesic:
                    rejected["geodesic out of range"] += 1
                    continue
                keep = self.rng.random()
                if euclid == 0 or self.too_straight((grid + slack) / euclid, keep):
                    rejected["geodesic/euclid ratio"] += 1
                    continue
                geodesic = self.navmap.geodesic_distance(start, goal)
                if not p.min_geodesic <= geodesic <= p.max_geodesic:
                    rejected["geodesic out of range"] += 1
                elif self.too_straight(geodesic / euclid, keep):
                    rejected["geodesic/euclid ratio"] += 1
                else:
                    return self.on_floor(start), self.on_floor(goal), geodesic
        raise self.failure("start and goal", rejected)

    def human(self, robot_start: np.ndarray, others: list[HumanSpec], rejected: collections.Counter) -> HumanSpec:
        p = self.params
        for _ in range(p.max_tries):
            start = self.point(self.human_cells)
            if np.linalg.norm(start - robot_start[:2]) < p.min_human_robot_distance:
                rejected["human start near the robot"] += 1
            elif any(np.linalg.norm(start - h.start_position[:2]) < p.min_human_separation for h in others):
                rejected["human start near another"] += 1
            else:
                break
        else:
            raise self.failure(f"start for human {len(others)}", rejected)
        points = [start]
        for _ in range(p.waypoints_per_human):
            for _ in range(p.max_tries):
                waypoint = self.point(self.human_cells)
                if np.linalg.norm(waypoint - points[-1]) >= p.min_waypoint_spacing:
                    points.append(waypoint)
                    break
                rejected["waypoint near the previous one"] += 1
            else:
                raise self.failure(f"waypoint {len(points)} of human {len(others)}", rejected)
        heading = points[1] - points[0]
        return HumanSpec(start_position=self.on_floor(start), start_yaw=math.atan2(heading[1], heading[0]),
                         waypoints=np.stack([self.on_floor(w) for w in points[1:]]))

    def failure(self, what: str, rejected: collections.Counter) -> EpisodeSamplingError:
        area = self.navmap.component_areas()[self.component]
        reasons = ", ".join(f"{reason}: {n}" for reason, n in rejected.most_common()) or "none"
        return EpisodeSamplingError(
            f"scene {self.scene_id!r}: no {what} found in {self.params.max_tries} tries on the largest navigable "
            f"component ({area:.1f} m²); rejections: {reasons}. Relax EpisodeParams (e.g. the geodesic range "
            f"[{self.params.min_geodesic}, {self.params.max_geodesic}] m) or use a larger scene.")


def check_room_for_episodes(navmap: NavMap, scene_id: str, params: EpisodeParams = EpisodeParams()) -> None:
    """EpisodeSamplingError naming ``scene_id``, its largest navigable region's area and ``params.min_geodesic``
    if `sample_episodes` cannot draw one episode on ``navmap``, for certain: no start/goal cell pair it draws
    from is far enough apart along the floor; or no cell has the clearance asked for. Exact for those two
    rules (the sampler's own cells and its first test, `_check_reach`); a scene it passes may still fail on
    people's points or the geodesic/Euclidean ratio. It takes a Dijkstra or two on a map whose region spans
    under ``min_geodesic``, none on a larger one."""
    if navmap.num_components == 0:
        raise EpisodeSamplingError(f"scene {scene_id!r}: no navigable cell: the robot fits nowhere on its floor")
    _Sampler(navmap, scene_id, params, np.random.default_rng(0), 0.0)


def _check_reach(navmap: NavMap, component: int, cells: np.ndarray, scene_id: str, params: EpisodeParams) -> None:
    """EpisodeSamplingError unless two of ``cells`` (flat indices on ``component``) can pass `start_and_goal`'s
    first test, grid distance + one cell >= ``min_geodesic``. The grid's edges are as long as the moves, so the
    grid distance is at least the straight one: cells as far apart as that need no search. Else, with ``p``
    the component's cell farthest from its edges, d(a, b) <= d(a, p) + d(p, b) <= 2 max d(p, .), by one Dijkstra
    (the graph is symmetric): under ``min_geodesic`` less a cell, no pair passes."""
    res = navmap.resolution
    ii, jj = np.divmod(cells, navmap.shape[1])
    if max(np.ptp(ii), np.ptp(jj)) * res + res >= params.min_geodesic:
        return
    on_component = navmap.labels == component
    centre = int(np.argmax(np.where(on_component, ndimage.distance_transform_edt(on_component), -1.0)))
    field = navmap.distance_field(navmap.cell_to_world(np.array(np.divmod(centre, navmap.shape[1]))))
    reach = 2.0 * float(field.ravel()[cells].max()) + res
    if reach < params.min_geodesic:
        raise EpisodeSamplingError(
            f"scene {scene_id!r}: too small for episodes: its largest navigable region "
            f"({navmap.component_areas()[component]:.2f} m² where the robot's centre fits, of "
            f"{navmap.navigable_area:.2f} m² in all) has no two points more than {reach:.2f} m apart along the "
            f"floor, and an episode's start and goal must be EpisodeParams.min_geodesic = {params.min_geodesic} m "
            f"apart. Use a larger scene.")


def sample_episodes(navmap: NavMap, scene_id: str, area_class: str, num_episodes: int, seed: int,
                    floor_height: float, params: EpisodeParams = EpisodeParams()) -> list[Episode]:
    """``num_episodes`` episodes on ``navmap``'s largest navigable component, ids ``"{scene}_{k:04d}"``.

    navmap:       the scene's navigability map (MuJoCo world x, y in metres).
    scene_id:     stored in each episode (an asset name, or a Habitat-style mesh path).
    area_class:   "small" | "medium" | "large", picks the number of people (`constants.HUMANS_PER_AREA_CLASS`).
    seed:         with the scene id, seeds the one generator used; same inputs give the same episodes.
    floor_height: m, MuJoCo z of every position.
    Raises EpisodeSamplingError, saying what was rejected how often, when the scene cannot yield them; at
    once, naming its area, for a scene too small for any (`check_room_for_episodes`).
    """
    if area_class not in constants.HUMANS_PER_AREA_CLASS:
        raise ValueError(f"area_class must be one of {sorted(constants.HUMANS_PER_AREA_CLASS)}, got {area_class!r}")
    rng = np.random.default_rng([seed, stable_hash(scene_id)])
    sampler = _Sampler(navmap, scene_id, params, rng, floor_height)
    lo, hi = constants.HUMANS_PER_AREA_CLASS[area_class]
    name = scene_name(scene_id)
    episodes = []
    for k in range(num_episodes):
        rejected = collections.Counter()
        start, goal, geodesic = sampler.start_and_goal(rejected)
        start_yaw = float(rng.uniform(-math.pi, math.pi))
        humans: list[HumanSpec] = []
        for _ in range(int(rng.integers(lo, hi + 1))):
            humans.append(sampler.human(start, humans, rejected))
        episodes.append(Episode(episode_id=f"{name}_{k:04d}", scene_id=scene_id, start_position=start,
                                start_yaw=start_yaw, goal_position=goal, goal_radius=params.goal_radius,
                                geodesic_distance=geodesic, humans=humans))
    return episodes
