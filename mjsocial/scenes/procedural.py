"""Procedural HM3D-like apartments: a floor plan, furnished, as one scene mesh.

``generate_apartment(seed, area_class)`` draws a plan (``floorplan``), places furniture (``furniture``)
in each room against its walls, keeping every doorway's approach clear and every room navigable, and
concatenates floor slab, walls and furniture into one mesh like a scanned reconstruction. With
``scan_like=True`` the mesh is densified, noised and holed (``scan``). Frame: MuJoCo world, Z up,
metres; the floor's top is at z = 0.
"""

from __future__ import annotations

import numpy as np
import trimesh
from scipy import ndimage

from mjsocial.checks import is_integer
from mjsocial.constants import AREA_CLASSES, ROBOT_HEIGHT, STEP_HEIGHT
from mjsocial.scenes import furniture, scan
from mjsocial.scenes.floorplan import INTERIOR_WALL, Plan, Rect, generate_plan
from mjsocial.scenes.types import SceneMesh

VERSION = 1               # bump when the same seed would give a different scene
FLOOR_THICKNESS = 0.05    # m, the floor slab spans z in [-FLOOR_THICKNESS, 0]
DOOR_CLEARANCE = 1.0      # m kept free of furniture in front of each doorway, on both sides
CORRIDOR_HALF = 0.40      # m, free paths through a room are at least twice this wide
WALL_GAP = 0.02           # m between a piece and the wall it backs onto
PIECE_GAP = 0.10          # m, least gap between two pieces
FREE_MARGIN = 0.90        # m, least distance from a free-standing piece to the room's walls
REACHABLE_SHARE = 0.97    # least share of a room's open floor reachable from its doorways
SCAN_MIN_FACES = {"small": 120_000, "medium": 240_000, "large": 520_000}
_TRIES = 40               # placement candidates per piece
_GRID = 0.05              # m, resolution of the navigability check


def generate_apartment(seed: int, area_class: str = "medium", scan_like: bool = False,
                       name: str | None = None) -> SceneMesh:
    """A furnished multi-room apartment, bit-identical for the same arguments.

    seed:       non-negative int; the only source of randomness.
    area_class: "small" (< 40 m² of floor), "medium" (40-80 m²) or "large" (> 80 m²).
    scan_like:  densify to HM3D-like triangle counts, add ~5 mm noise along normals and a few holes;
                the result is not watertight and has ``solid_parts=None``.
    name:       scene name; default ``apt-{area_class}-{seed}`` (``-scan`` appended if scan-like).
    """
    if not is_integer(seed) or seed < 0:
        raise ValueError(f"seed must be a non-negative int, got {seed!r}")
    if area_class not in AREA_CLASSES:
        raise ValueError(f"area_class must be one of {AREA_CLASSES}, got {area_class!r}")
    plan_seq, scan_seq = np.random.SeedSequence(int(seed)).spawn(2)
    rng = np.random.default_rng(plan_seq)
    plan = generate_plan(rng, area_class)
    pieces = furnish(plan, rng)

    o = plan.outer
    floor = trimesh.creation.box(bounds=[[o.x0, o.y0, -FLOOR_THICKNESS], [o.x1, o.y1, 0.0]])
    walls = [trimesh.creation.box(bounds=[[w.rect.x0, w.rect.y0, w.z0], [w.rect.x1, w.rect.y1, w.z1]])
             for w in plan.walls]
    solids = walls + [s for p in pieces for s in p.solids()]
    doorways = [d.doorway for d in plan.doors]
    if scan_like:
        mesh = scan.degrade([floor] + solids, np.random.default_rng(scan_seq),
                            min_faces=SCAN_MIN_FACES[area_class],
                            protected_xy=np.array([d.center for d in doorways]))
    else:
        mesh = trimesh.util.concatenate([floor] + solids)
    default_name = f"apt-{area_class}-{int(seed)}" + ("-scan" if scan_like else "")
    return SceneMesh(
        name=name or default_name, mesh=mesh, floor_height=0.0,
        solid_parts=None if scan_like else solids, doorways=doorways,
        floor_area=plan.floor_area, scan_like=scan_like,
        source={"generator": "procedural", "seed": int(seed), "area_class": area_class,
                "scan_like": bool(scan_like), "version": VERSION})


def _program(kind: str, has_kitchen: bool, rng: np.random.Generator) -> list[tuple[furniture.Piece, str]]:
    """The pieces a room of ``kind`` gets, largest first, each with "wall" or "free" placement."""
    if kind == "living":
        items = [(furniture.sofa(rng), "wall")]
        if not has_kitchen:
            items.append((furniture.counter(rng, l_shaped=bool(rng.random() < 0.5)), "wall"))
        items += [(furniture.dining_set(rng), "free"), (furniture.shelf(rng), "wall"),
                  (furniture.table(rng, coffee=True), "free")]
        return items
    if kind == "kitchen":
        return [(furniture.counter(rng, l_shaped=bool(rng.random() < 0.6)), "wall"),
                (furniture.table(rng), "free"), (furniture.chair(), "wall")]
    if kind == "bedroom":
        return [(furniture.bed(rng), "wall"), (furniture.shelf(rng), "wall"), (furniture.chair(), "wall")]
    if kind == "bathroom":
        return [(furniture.counter(rng, l_shaped=False, length=(0.8, 1.2)), "wall"),
                (furniture.shelf(rng), "wall")]
    return []                                   # corridors stay empty


def furnish(plan: Plan, rng: np.random.Generator) -> list[furniture.Piece]:
    """Furniture for every room of ``plan``, placed in the world frame (see module docstring)."""
    has_kitchen = any(r.kind == "kitchen" for r in plan.rooms)
    placed = []
    for index, room in enumerate(plan.rooms):
        keep_out = [_door_zone(d.gap, d.doorway.normal) for d in plan.doors if index in d.rooms]
        approach = [_approach_point(d.doorway.center, d.doorway.normal, room.rect)
                    for d in plan.doors if index in d.rooms]
        footprints: list[Rect] = []     # bounding rectangles of the pieces placed so far
        blocking: list[Rect] = []       # their boxes that block the robot
        for piece, mode in _program(room.kind, has_kitchen, rng):
            for _ in range(_TRIES):
                candidate = _candidate(piece, mode, room.rect, rng)
                if candidate is None:
                    continue
                fp = Rect(*candidate.footprint())
                if not room.rect.contains(fp) or any(fp.overlaps(z) for z in keep_out) \
                        or any(fp.overlaps(f, PIECE_GAP) for f in footprints):
                    continue
                boxes = [Rect(*r) for r in candidate.blocking_rects(STEP_HEIGHT, ROBOT_HEIGHT)]
                if _navigable(room.rect, blocking + boxes, approach):
                    footprints.append(fp)
                    blocking += boxes
                    placed.append(candidate)
                    break
    return placed


def _candidate(piece: furniture.Piece, mode: str, room: Rect,
               rng: np.random.Generator) -> furniture.Piece | None:
    """``piece`` at a random pose in ``room``: back to a random wall, or free-standing."""
    w, d = piece.size[0], piece.size[1]
    mirror = bool(rng.random() < 0.5)
    if mode == "free":
        turns = int(rng.integers(2))
        fw, fd = (w, d) if turns == 0 else (d, w)
        m = FREE_MARGIN
        if room.width - 2 * m < fw or room.depth - 2 * m < fd:
            return None
        x = rng.uniform(room.x0 + m, room.x1 - m - fw)
        y = rng.uniform(room.y0 + m, room.y1 - m - fd)
        return piece.placed(turns, (x, y), mirror)
    side = int(rng.integers(4))                  # 0: south wall, 1: east, 2: north, 3: west
    along = room.width if side in (0, 2) else room.depth
    if along - 2 * WALL_GAP < w:
        return None
    u = rng.uniform(WALL_GAP, along - WALL_GAP - w)
    if rng.random() < 0.5:                      # snap into a corner half the time
        u = WALL_GAP if rng.random() < 0.5 else along - WALL_GAP - w
    g = WALL_GAP
    offset = [(room.x0 + u, room.y0 + g), (room.x1 - g - d, room.y0 + u),
              (room.x0 + u, room.y1 - g - d), (room.x0 + g, room.y0 + u)][side]
    return piece.placed(side, offset, mirror)


def _door_zone(gap: Rect, normal: np.ndarray) -> Rect:
    """The floor kept free in front of a door gap: the gap plus 0.1 m each side along the wall, and
    ``DOOR_CLEARANCE`` metres out from the wall faces on both sides."""
    side, out = 0.1, DOOR_CLEARANCE
    if normal[0] != 0.0:
        return Rect(gap.x0 - out, gap.y0 - side, gap.x1 + out, gap.y1 + side)
    return Rect(gap.x0 - side, gap.y0 - out, gap.x1 + side, gap.y1 + out)


def _approach_point(center: np.ndarray, normal: np.ndarray, room: Rect) -> np.ndarray:
    """The point 0.6 m in front of a doorway on ``room``'s side, metres."""
    for sign in (1.0, -1.0):
        p = center + sign * (INTERIOR_WALL / 2 + 0.6) * normal
        if room.x0 < p[0] < room.x1 and room.y0 < p[1] < room.y1:
            return p
    raise AssertionError(f"doorway at {center} does not open into room {room}")


def _navigable(room: Rect, blocked: list[Rect], approach: list[np.ndarray]) -> bool:
    """Whether a ``2 * CORRIDOR_HALF`` wide disc can reach, from every doorway of ``room``, the
    doorways and at least ``REACHABLE_SHARE`` of the open floor, with ``blocked`` rectangles."""
    nx, ny = int(round(room.width / _GRID)), int(round(room.depth / _GRID))
    xs = room.x0 + (np.arange(nx) + 0.5) * _GRID
    ys = room.y0 + (np.arange(ny) + 0.5) * _GRID
    free = np.ones((nx + 2, ny + 2), dtype=bool)          # a blocked frame of one cell: the walls
    free[0, :] = free[-1, :] = free[:, 0] = free[:, -1] = False
    for f in blocked:
        ix = np.nonzero((xs > f.x0) & (xs < f.x1))[0] + 1
        iy = np.nonzero((ys > f.y0) & (ys < f.y1))[0] + 1
        if ix.size and iy.size:
            free[ix[0]:ix[-1] + 1, iy[0]:iy[-1] + 1] = False
    core = ndimage.distance_transform_edt(free) * _GRID > CORRIDOR_HALF
    labels, _ = ndimage.label(core)
    door_labels = {labels[int((p[0] - room.x0) / _GRID) + 1, int((p[1] - room.y0) / _GRID) + 1]
                   for p in approach}
    if 0 in door_labels or len(door_labels) != 1:
        return False
    return np.count_nonzero(labels == door_labels.pop()) >= REACHABLE_SHARE * np.count_nonzero(core)
