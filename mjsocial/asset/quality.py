"""Measured quality of a decomposition: stolen free floor, doorway passability, connectivity.

The collision hulls are compared against the navigability of the original mesh, on the same grid:
- stolen floor: the share of the floor the robot's body can cover in the original mesh
  (`NavMap.robot_footprint`) that the hulls occupy;
- doorways: each known doorway must still let the robot's centre pass from one side to the other with a
  path of about the doorway's depth (not a detour through another door);
- connectivity: no navigable component of the original mesh (≥ 0.5 m²) may be split by the hulls.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from mjsocial.asset.navmap import NavMap
from mjsocial.scenes.types import Doorway

DOORWAY_PROBE = 0.6        # m, probe points on either side of a doorway's centre line
MIN_COMPONENT_AREA = 0.5   # m², smaller navigable pockets are ignored by the connectivity check


@dataclasses.dataclass
class Quality:
    stolen_floor: float                  # share in [0, 1]
    doorways_total: int
    doorways_passable: int
    blocked_doorways: list[int]          # indices into the scene's doorways
    split_components: int                # original components split in two or more by the hulls
    max_stolen_floor: float

    @property
    def ok(self) -> bool:
        return (self.stolen_floor <= self.max_stolen_floor and not self.blocked_doorways
                and self.split_components == 0)

    def problems(self) -> list[str]:
        out = []
        if self.stolen_floor > self.max_stolen_floor:
            out.append(f"hulls steal {100 * self.stolen_floor:.2f} % of the free floor "
                       f"(limit {100 * self.max_stolen_floor:.1f} %)")
        if self.blocked_doorways:
            out.append(f"doorways {self.blocked_doorways} are closed for the robot")
        if self.split_components:
            out.append(f"{self.split_components} navigable region(s) split by the hulls")
        return out

    def to_dict(self) -> dict:
        d = dataclasses.asdict(self)
        d["ok"] = self.ok
        return d


def doorway_passable(navmap: NavMap, door: Doorway) -> bool:
    """Whether the robot's centre can cross ``door`` on ``navmap`` by a short path through it."""
    normal = np.asarray(door.normal, float) / np.linalg.norm(door.normal)
    a = np.asarray(door.center, float) + DOORWAY_PROBE * normal
    b = np.asarray(door.center, float) - DOORWAY_PROBE * normal
    if not (navmap.is_navigable(a) and navmap.is_navigable(b)):
        return False
    return navmap.geodesic_distance(a, b) <= 2 * DOORWAY_PROBE + 0.5


def split_components(original: NavMap, decomposed: NavMap) -> int:
    """How many of ``original``'s components (≥ MIN_COMPONENT_AREA) fall apart on ``decomposed``."""
    cell = original.resolution**2
    count = 0
    areas = original.component_areas()
    for label in np.flatnonzero(areas >= MIN_COMPONENT_AREA):
        if label == 0:
            continue
        inside = decomposed.labels[original.labels == label]
        pieces = np.bincount(inside[inside > 0]) * cell
        if np.sum(pieces >= MIN_COMPONENT_AREA) != 1:
            count += 1
    return count


def measure(original: NavMap, decomposed: NavMap, doorways: list[Doorway], max_stolen_floor: float) -> Quality:
    footprint = original.robot_footprint()
    stolen = float((footprint & ~decomposed.free).sum()) / max(1, int(footprint.sum()))
    blocked = [i for i, d in enumerate(doorways) if not doorway_passable(decomposed, d)]
    return Quality(stolen_floor=stolen, doorways_total=len(doorways),
                   doorways_passable=len(doorways) - len(blocked), blocked_doorways=blocked,
                   split_components=split_components(original, decomposed), max_stolen_floor=max_stolen_floor)
