"""Episodes: where the robot starts, where it must go, and where the people walk.

Frame: MuJoCo world, metres, radians, Z up. Every position lies on the floor (z = the scene's floor
height). A yaw is a rotation about +z; yaw 0 faces +x, yaw π/2 faces +y. The Y-up Habitat frame of the
episode files is converted at the file boundary (`mjsocial.episodes.schema`), never here.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from mjsocial.checks import is_finite


def _point(name: str, value) -> np.ndarray:
    p = np.array(value, dtype=np.float64)
    if p.shape != (3,) or not np.all(np.isfinite(p)):
        raise ValueError(f"{name} must be 3 finite numbers (x, y, z in metres), got {value!r}")
    return p


def _angle(name: str, value) -> float:
    if not is_finite(value):
        raise ValueError(f"{name} must be a finite number of radians, got {value!r}")
    return float(value)


def _distance(name: str, value) -> float:
    if not is_finite(value) or value < 0:
        raise ValueError(f"{name} must be a finite number of metres >= 0, got {value!r}")
    return float(value)


@dataclasses.dataclass(eq=False)
class HumanSpec:
    """One person of an episode.

    start_position: (3,) m, where the person stands at the start.
    start_yaw:      rad about +z, the direction the person faces at the start.
    waypoints:      (K, 3) m, K ≥ 2, the points the person walks to in order after the start.
    """

    start_position: np.ndarray
    start_yaw: float
    waypoints: np.ndarray

    def __post_init__(self):
        self.start_position = _point("HumanSpec.start_position", self.start_position)
        self.start_yaw = _angle("HumanSpec.start_yaw", self.start_yaw)
        self.waypoints = np.array(self.waypoints, dtype=np.float64)
        if self.waypoints.ndim != 2 or self.waypoints.shape[1] != 3 or len(self.waypoints) < 2 \
                or not np.all(np.isfinite(self.waypoints)):
            raise ValueError(f"HumanSpec.waypoints must be (K, 3) finite metres with K >= 2, "
                             f"got shape {self.waypoints.shape}")

    def __eq__(self, other) -> bool:
        if not isinstance(other, HumanSpec):
            return NotImplemented
        return (np.array_equal(self.start_position, other.start_position) and self.start_yaw == other.start_yaw
                and np.array_equal(self.waypoints, other.waypoints))


@dataclasses.dataclass(eq=False)
class Episode:
    """A point-goal episode with people.

    episode_id:        unique within its scene.
    scene_id:          the scene it runs in (an asset name, or a Habitat-style path to a mesh).
    start_position:    (3,) m, the robot's start.
    start_yaw:         rad about +z, the robot's heading at the start (0 = facing +x).
    goal_position:     (3,) m, the point goal.
    goal_radius:       m, the success radius stored with the goal (None when a file gives none);
                       evaluation protocols apply their own success radii.
    geodesic_distance: m, shortest navigable path from start to goal, measured when the episode was made.
    humans:            the people, in order (human i of the file is ``humans[i]``).
    info:              further ``info`` fields of the file, carried through unchanged.
    extra:             further top-level fields of the file (e.g. ``shortest_paths``), carried through
                       unchanged.
    """

    episode_id: str
    scene_id: str
    start_position: np.ndarray
    start_yaw: float
    goal_position: np.ndarray
    goal_radius: float | None
    geodesic_distance: float
    humans: list[HumanSpec] = dataclasses.field(default_factory=list)
    info: dict = dataclasses.field(default_factory=dict)
    extra: dict = dataclasses.field(default_factory=dict)

    def __post_init__(self):
        for name in ("episode_id", "scene_id"):
            if not isinstance(getattr(self, name), str) or not getattr(self, name):
                raise ValueError(f"Episode.{name} must be a non-empty string, got {getattr(self, name)!r}")
        self.start_position = _point("Episode.start_position", self.start_position)
        self.goal_position = _point("Episode.goal_position", self.goal_position)
        self.start_yaw = _angle("Episode.start_yaw", self.start_yaw)
        if self.goal_radius is not None:
            self.goal_radius = _distance("Episode.goal_radius", self.goal_radius)
        self.geodesic_distance = _distance("Episode.geodesic_distance", self.geodesic_distance)
        if not all(isinstance(h, HumanSpec) for h in self.humans):
            raise ValueError("Episode.humans must be a list of HumanSpec")
        self.humans = list(self.humans)

    @property
    def num_humans(self) -> int:
        return len(self.humans)

    def __eq__(self, other) -> bool:
        if not isinstance(other, Episode):
            return NotImplemented
        return (self.episode_id == other.episode_id and self.scene_id == other.scene_id
                and np.array_equal(self.start_position, other.start_position)
                and self.start_yaw == other.start_yaw
                and np.array_equal(self.goal_position, other.goal_position)
                and self.goal_radius == other.goal_radius and self.geodesic_distance == other.geodesic_distance
                and self.humans == other.humans and self.info == other.info and self.extra == other.extra)
