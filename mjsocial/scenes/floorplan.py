"""A 2-D apartment plan: rooms, walls with door gaps, doorways.

The plan is made by recursive splitting of a rectangle (binary space partitioning). The interior spans
``[0, width] x [0, height]`` in the MuJoCo world frame (x, y in metres, Z up); exterior walls lie outside
it, interior walls are the split lines thickened by ``INTERIOR_WALL``. Medium and large apartments may
have a corridor strip across the long axis. Doors are cut along a random spanning tree of the room
adjacency graph (plus a few extra), so every room is reachable from every other.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from mjsocial.constants import AREA_CLASSES, area_class
from mjsocial.scenes.types import Doorway

EXTERIOR_WALL = 0.20      # m, thickness
INTERIOR_WALL = 0.10      # m, thickness
WALL_HEIGHT = 2.50        # m
DOOR_HEIGHT = 2.10        # m, underside of the lintel
DOOR_WIDTH = (0.90, 1.20)  # m, clear width range
DOOR_JAMB = 0.30          # m, least wall left between a door and the end of the shared wall
MIN_ROOM_SIDE = 2.20      # m, no split makes a room narrower than this
CORRIDOR_WIDTH = (1.20, 1.45)  # m
EXTRA_DOOR_PROB = 0.25    # chance of a door on an adjacency outside the spanning tree

# Interior area targets per class (m², before interior walls) and room counts (corridor excluded).
_TARGET_AREA = {"small": (26.0, 36.0), "medium": (50.0, 70.0), "large": (96.0, 125.0)}
_ROOM_COUNT = {"small": (2, 3), "medium": (3, 5), "large": (6, 8)}
_CORRIDOR_PROB = {"small": 0.0, "medium": 0.5, "large": 1.0}
_GRID = 0.05              # m, plan coordinates are snapped to this
_EPS = 1e-6
_MAX_ATTEMPTS = 50


@dataclasses.dataclass(frozen=True)
class Rect:
    """Axis-aligned rectangle [x0, x1] x [y0, y1], metres, world frame."""

    x0: float
    y0: float
    x1: float
    y1: float

    @property
    def width(self) -> float:
        return self.x1 - self.x0

    @property
    def depth(self) -> float:
        return self.y1 - self.y0

    @property
    def area(self) -> float:
        return self.width * self.depth

    def overlaps(self, other: Rect, margin: float = 0.0) -> bool:
        """True if the interiors overlap after growing ``self`` by ``margin`` metres on every side."""
        return (self.x0 - margin < other.x1 and other.x0 < self.x1 + margin
                and self.y0 - margin < other.y1 and other.y0 < self.y1 + margin)

    def contains(self, other: Rect) -> bool:
        return (self.x0 - _EPS <= other.x0 and other.x1 <= self.x1 + _EPS
                and self.y0 - _EPS <= other.y0 and other.y1 <= self.y1 + _EPS)


@dataclasses.dataclass(frozen=True)
class Room:
    """A room's free floor rectangle (between wall faces) and its kind.

    kind: one of "living", "kitchen", "bedroom", "bathroom", "corridor".
    """

    rect: Rect
    kind: str


@dataclasses.dataclass(frozen=True)
class Wall:
    """A wall box: footprint ``rect`` extruded from ``z0`` to ``z1`` metres."""

    rect: Rect
    z0: float
    z1: float


@dataclasses.dataclass(frozen=True)
class Door:
    """A door gap between rooms ``rooms[0]`` and ``rooms[1]``; ``gap`` is its footprint in the wall."""

    rooms: tuple[int, int]
    gap: Rect
    doorway: Doorway


@dataclasses.dataclass(frozen=True)
class Plan:
    """An apartment plan. The interior is ``[0, width] x [0, height]`` metres."""

    width: float
    height: float
    rooms: list[Room]
    walls: list[Wall]
    doors: list[Door]
    floor_area: float   # m², interior minus interior-wall footprints (door gaps count as floor)

    @property
    def outer(self) -> Rect:
        """Footprint of the whole apartment, exterior walls included."""
        t = EXTERIOR_WALL
        return Rect(-t, -t, self.width + t, self.height + t)


@dataclasses.dataclass(frozen=True)
class _Split:
    """An interior wall line: along ``axis`` (0: wall runs along y at x=coord; 1: along x at y=coord)."""

    axis: int
    coord: float
    lo: float
    hi: float


def generate_plan(rng: np.random.Generator, size_class: str) -> Plan:
    """A random plan whose interior floor area falls in ``size_class`` ("small", "medium", "large")."""
    if size_class not in AREA_CLASSES:
        raise ValueError(f"area_class must be one of {AREA_CLASSES}, got {size_class!r}")
    for _ in range(_MAX_ATTEMPTS):
        plan = _try_plan(rng, size_class)
        if plan is not None:
            if area_class(plan.floor_area) != size_class:
                raise AssertionError(
                    f"generated a {plan.floor_area:.1f} m² plan for area class {size_class!r}")
            return plan
    raise RuntimeError(f"no connected {size_class} plan in {_MAX_ATTEMPTS} attempts")


def _snap(v: float) -> float:
    return round(v / _GRID) * _GRID


def _split(cell: Rect, axis: int, s: float) -> tuple[Rect, Rect, _Split]:
    """Split ``cell`` by a wall centred on coordinate ``s`` along ``axis``."""
    h = INTERIOR_WALL / 2
    if axis == 0:
        a, b = Rect(cell.x0, cell.y0, s - h, cell.y1), Rect(s + h, cell.y0, cell.x1, cell.y1)
        return a, b, _Split(0, s, cell.y0, cell.y1)
    a, b = Rect(cell.x0, cell.y0, cell.x1, s - h), Rect(cell.x0, s + h, cell.x1, cell.y1)
    return a, b, _Split(1, s, cell.x0, cell.x1)


def _side(rect: Rect, axis: int) -> tuple[float, float]:
    return (rect.x0, rect.x1) if axis == 0 else (rect.y0, rect.y1)


def _try_plan(rng: np.random.Generator, size_class: str) -> Plan | None:
    area = rng.uniform(*_TARGET_AREA[size_class])
    aspect = rng.uniform(1.0, 1.6)
    width = _snap(np.sqrt(area * aspect))
    height = _snap(area / width)
    cells = [Rect(0.0, 0.0, width, height)]
    corridor = None
    splits: list[_Split] = []

    if rng.random() < _CORRIDOR_PROB[size_class]:
        axis = 1 if height < width else 0          # the corridor runs along the long side
        lo, hi = _side(cells[0], axis)
        cw = _snap(rng.uniform(*CORRIDOR_WIDTH))
        s1 = _snap(lo + rng.uniform(0.35, 0.55) * (hi - lo - cw))
        a, rest, w1 = _split(cells[0], axis, s1)
        corridor, b, w2 = _split(rest, axis, s1 + INTERIOR_WALL + cw)
        cells, splits = [a, b], [w1, w2]

    n_rooms = int(rng.integers(_ROOM_COUNT[size_class][0], _ROOM_COUNT[size_class][1] + 1))
    while len(cells) < n_rooms:
        order = sorted(range(len(cells)), key=lambda i: -cells[i].area)
        for i in order:
            cell = cells[i]
            ratio = cell.width / cell.depth
            axis = 0 if ratio > 1.25 else 1 if ratio < 0.8 else int(rng.integers(2))
            lo, hi = _side(cell, axis)
            if hi - lo >= 2 * MIN_ROOM_SIDE + INTERIOR_WALL:
                s = _snap(rng.uniform(lo + MIN_ROOM_SIDE + INTERIOR_WALL / 2,
                                      hi - MIN_ROOM_SIDE - INTERIOR_WALL / 2))
                a, b, w = _split(cell, axis, s)
                cells[i:i + 1] = [a, b]
                splits.append(w)
                break
        else:
            break                                  # nothing left to split

    rects = cells + ([corridor] if corridor is not None else [])
    kinds = _room_kinds(cells) + (["corridor"] if corridor is not None else [])
    doors = _cut_doors(rng, rects, splits, corridor_index=len(cells) if corridor is not None else None)
    if doors is None:
        return None
    walls = _walls(width, height, splits, doors)
    interior_walls = sum(w.rect.area for w in walls[4:] if w.z0 == 0.0)   # walls[:4] are exterior
    return Plan(width=width, height=height, rooms=[Room(r, k) for r, k in zip(rects, kinds)],
                walls=walls, doors=doors, floor_area=float(width * height - interior_walls))


def _room_kinds(cells: list[Rect]) -> list[str]:
    """Largest room is the living room; then kitchen (4+ rooms), a small bathroom (3+), bedrooms."""
    order = sorted(range(len(cells)), key=lambda i: -cells[i].area)
    kinds = ["bedroom"] * len(cells)
    kinds[order[0]] = "living"
    if len(cells) >= 3 and cells[order[-1]].area < 9.0:
        kinds[order[-1]] = "bathroom"
    if len(cells) >= 4:
        kinds[order[1]] = "kitchen"
    return kinds


def _shared_wall(a: Rect, b: Rect) -> tuple[int, float, float, float] | None:
    """If ``a`` and ``b`` face each other across one interior wall: (axis, coord, lo, hi)."""
    t = INTERIOR_WALL
    for axis in (0, 1):
        a0, a1 = _side(a, axis)
        b0, b1 = _side(b, axis)
        o0, o1 = _side(a, 1 - axis)
        p0, p1 = _side(b, 1 - axis)
        lo, hi = max(o0, p0), min(o1, p1)
        if hi - lo <= 0:
            continue
        if abs(a1 + t - b0) < _EPS:
            return axis, a1 + t / 2, lo, hi
        if abs(b1 + t - a0) < _EPS:
            return axis, b1 + t / 2, lo, hi
    return None


def _cut_doors(rng, rects, splits, corridor_index) -> list[Door] | None:
    """Doors on a random spanning tree of the adjacency graph (corridor edges preferred) plus extras."""
    edges = []
    for i in range(len(rects)):
        for j in range(i + 1, len(rects)):
            shared = _shared_wall(rects[i], rects[j])
            if shared is not None and shared[3] - shared[2] >= DOOR_WIDTH[0] + 2 * DOOR_JAMB:
                weight = rng.random() + (0.0 if corridor_index in (i, j) else 1.0)
                edges.append((weight, i, j, shared))
    edges.sort(key=lambda e: e[0])
    parent = list(range(len(rects)))

    def root(k):
        while parent[k] != k:
            k = parent[k]
        return k

    chosen = []
    for weight, i, j, shared in edges:
        if root(i) != root(j):
            parent[root(i)] = root(j)
            chosen.append((i, j, shared))
        elif corridor_index not in (i, j) and rng.random() < EXTRA_DOOR_PROB:
            chosen.append((i, j, shared))
    if len({root(k) for k in range(len(rects))}) != 1:
        return None

    doors = []
    for i, j, (axis, coord, lo, hi) in sorted(chosen, key=lambda c: (c[0], c[1])):
        width = min(_snap(rng.uniform(*DOOR_WIDTH)), _snap(hi - lo - 2 * DOOR_JAMB - _GRID / 2))
        mid = _snap(rng.uniform(lo + DOOR_JAMB + width / 2, hi - DOOR_JAMB - width / 2))
        h = INTERIOR_WALL / 2
        if axis == 0:
            gap = Rect(coord - h, mid - width / 2, coord + h, mid + width / 2)
            center, normal = (coord, mid), (1.0, 0.0)
        else:
            gap = Rect(mid - width / 2, coord - h, mid + width / 2, coord + h)
            center, normal = (mid, coord), (0.0, 1.0)
        doors.append(Door(rooms=(i, j), gap=gap,
                          doorway=Doorway(center=np.array(center), normal=np.array(normal),
                                          width=float(width))))
    return doors


def _walls(width: float, height: float, splits: list[_Split], doors: list[Door]) -> list[Wall]:
    """Exterior walls, interior walls with door gaps cut out, and a lintel over each door."""
    t, h = EXTERIOR_WALL, INTERIOR_WALL / 2
    rects = [Rect(-t, -t, width + t, 0.0), Rect(-t, height, width + t, height + t),
             Rect(-t, 0.0, 0.0, height), Rect(width, 0.0, width + t, height)]
    walls = [Wall(r, 0.0, WALL_HEIGHT) for r in rects]
    for sp in splits:
        gaps = sorted(_side(d.gap, 1 - sp.axis) for d in doors
                      if abs(_side(d.gap, sp.axis)[0] + h - sp.coord) < _EPS
                      and sp.lo - _EPS <= _side(d.gap, 1 - sp.axis)[0]
                      and _side(d.gap, 1 - sp.axis)[1] <= sp.hi + _EPS)
        cuts = [sp.lo] + [v for g in gaps for v in g] + [sp.hi]
        for k in range(0, len(cuts), 2):
            if cuts[k + 1] - cuts[k] > _EPS:
                walls.append(Wall(_run_rect(sp, cuts[k], cuts[k + 1]), 0.0, WALL_HEIGHT))
        walls += [Wall(_run_rect(sp, g0, g1), DOOR_HEIGHT, WALL_HEIGHT) for g0, g1 in gaps]
    return walls


def _run_rect(sp: _Split, lo: float, hi: float) -> Rect:
    h = INTERIOR_WALL / 2
    if sp.axis == 0:
        return Rect(sp.coord - h, lo, sp.coord + h, hi)
    return Rect(lo, sp.coord - h, hi, sp.coord + h)
