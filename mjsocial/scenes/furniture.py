"""Furniture models built from boxes: L-shaped sofas, tables, chairs, beds, shelves, kitchen counters.

A ``Piece`` lives in its own frame: x along the wall it backs onto, y away from that wall (its back at
y = 0), z up from the floor (z = 0), metres; it fills ``[0, w] x [0, d] x [0, h]``. Each piece has one or
more parts (a dining set: a table and its chairs); each part is a list of boxes that overlap where they
join and becomes one watertight, generally non-convex solid by boolean union (``Piece.solids``).
"""

from __future__ import annotations

import dataclasses

import manifold3d
import numpy as np
import trimesh

_JOIN = 0.01   # m, how far a box reaches into the one it joins, so the union is one connected solid


def _box(x0, y0, z0, x1, y1, z1) -> np.ndarray:
    """One box as its (2, 3) [min corner, max corner], metres."""
    return np.array([[x0, y0, z0], [x1, y1, z1]], dtype=float)


@dataclasses.dataclass(frozen=True)
class Piece:
    """A furniture piece: ``parts[i]`` is an (n_i, 2, 3) array of box corners in the piece frame."""

    name: str
    parts: tuple[np.ndarray, ...]

    @property
    def size(self) -> np.ndarray:
        """(3,) extent (w, d, h) in metres; the piece fills [0, w] x [0, d] x [0, h]."""
        return np.max([p[:, 1].max(axis=0) for p in self.parts], axis=0)

    def placed(self, quarter_turns: int, offset_xy, mirror: bool = False) -> Piece:
        """This piece turned by ``quarter_turns`` x 90 deg about z (counter-clockwise seen from above),
        optionally mirrored in x first, then moved so its footprint's min corner is at ``offset_xy`` (m)."""
        w = self.size[0]
        c, s = [(1, 0), (0, 1), (-1, 0), (0, -1)][quarter_turns % 4]
        rot = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]], dtype=float)
        parts = []
        for boxes in self.parts:
            pts = boxes.copy()
            if mirror:
                pts[:, :, 0] = w - pts[:, :, 0]
            pts = pts @ rot.T
            parts.append(np.stack([pts.min(axis=1), pts.max(axis=1)], axis=1))
        lo = np.min([p[:, 0].min(axis=0) for p in parts], axis=0)
        shift = np.array([offset_xy[0] - lo[0], offset_xy[1] - lo[1], 0.0])
        return Piece(self.name, tuple(p + shift for p in parts))

    def footprint(self) -> tuple[float, float, float, float]:
        """(x0, y0, x1, y1) of the piece's bounding rectangle on the floor, metres."""
        lo = np.min([p[:, 0].min(axis=0) for p in self.parts], axis=0)
        hi = np.max([p[:, 1].max(axis=0) for p in self.parts], axis=0)
        return float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1])

    def blocking_rects(self, z0: float, z1: float) -> list[tuple[float, float, float, float]]:
        """(x0, y0, x1, y1) floor rectangles of the boxes that reach into heights [z0, z1], metres."""
        boxes = np.concatenate(self.parts)
        hit = (boxes[:, 0, 2] < z1) & (boxes[:, 1, 2] > z0)
        return [tuple(map(float, (lo[0], lo[1], hi[0], hi[1]))) for lo, hi in boxes[hit]]

    def solids(self) -> list[trimesh.Trimesh]:
        """One watertight trimesh per part: the boolean union of its boxes."""
        return [union_of_boxes(boxes) for boxes in self.parts]


def union_of_boxes(boxes: np.ndarray) -> trimesh.Trimesh:
    """The boolean union of (n, 2, 3) boxes [min corner, max corner] as one watertight trimesh."""
    cubes = [manifold3d.Manifold.cube(hi - lo).translate(lo) for lo, hi in boxes]
    mesh = manifold3d.Manifold.batch_boolean(cubes, manifold3d.OpType.Add).to_mesh()
    return trimesh.Trimesh(vertices=np.asarray(mesh.vert_properties[:, :3], dtype=float),
                           faces=np.asarray(mesh.tri_verts, dtype=np.int64), process=False)


def _legs(x0, y0, x1, y1, side, height) -> list[np.ndarray]:
    """Four square legs of ``side`` metres at the corners of [x0, x1] x [y0, y1], from the floor up."""
    return [_box(x, y, 0.0, x + side, y + side, height)
            for x in (x0, x1 - side) for y in (y0, y1 - side)]


def table(rng: np.random.Generator, coffee: bool = False) -> Piece:
    """A table: a top on four legs (a low coffee table if ``coffee``)."""
    w = rng.uniform(0.9, 1.2) if coffee else rng.uniform(1.2, 1.6)
    d = rng.uniform(0.5, 0.65) if coffee else rng.uniform(0.8, 0.95)
    h, top, leg = (0.45, 0.04, 0.05) if coffee else (0.75, 0.04, 0.06)
    return Piece("coffee_table" if coffee else "table", (_table_boxes(w, d, h, top, leg),))


def _table_boxes(w, d, h, top, leg) -> np.ndarray:
    inset = 0.05
    return np.array([_box(0, 0, h - top, w, d, h)]
                    + _legs(inset, inset, w - inset, d - inset, leg, h - top + _JOIN))


def chair() -> Piece:
    """A chair: four legs, a seat and a back (two tall rear posts joined by a backrest panel)."""
    return Piece("chair", (_chair_boxes(),))


def _chair_boxes() -> np.ndarray:
    w, d, seat, top, leg = 0.45, 0.45, 0.45, 0.88, 0.04
    boxes = [_box(0, 0, seat - 0.04, w, d, seat)]
    boxes += [_box(x, d - leg, 0, x + leg, d, seat - 0.04 + _JOIN) for x in (0, w - leg)]  # front legs
    boxes += [_box(x, 0, 0, x + leg, leg, top) for x in (0, w - leg)]                   # rear posts
    boxes += [_box(leg - _JOIN, 0.005, 0.62, w - leg + _JOIN, 0.03, top - 0.02)]         # backrest
    return np.array(boxes)


def dining_set(rng: np.random.Generator) -> Piece:
    """A dining table with chairs along both long sides, pushed halfway in (one part per item)."""
    w, d = rng.uniform(1.2, 1.6), rng.uniform(0.8, 0.9)
    reach = 0.30                          # m of each chair left outside the table's edge
    n_side = 2 if w >= 1.4 else 1
    tab = _table_boxes(w, d, 0.75, 0.04, 0.06) + np.array([0.0, reach, 0.0])
    parts = [tab]
    cw = 0.45
    for k in range(n_side):
        x = (k + 0.5) * w / n_side - cw / 2
        # chair frame: back at y = 0, facing +y; front side: turn 180 deg about the chair centre.
        near = _chair_boxes() + np.array([x, 0.0, 0.0])
        far = _chair_boxes() * np.array([-1.0, -1.0, 1.0]) + np.array([x + cw, d + 2 * reach, 0.0])
        far = np.stack([far.min(axis=1), far.max(axis=1)], axis=1)
        parts += [near, far]
    return Piece("dining_set", tuple(parts))


def sofa(rng: np.random.Generator) -> Piece:
    """An L-shaped sofa: a seat run along the wall with a back and an arm, and a chaise at x = 0."""
    length, depth, chaise = rng.uniform(2.0, 2.6), rng.uniform(0.85, 0.95), rng.uniform(1.5, 1.8)
    seat, back, arm = 0.42, 0.82, 0.60
    boxes = [
        _box(0, 0, 0, length, depth, seat),                        # seat run
        _box(0, 0, 0, depth, chaise, seat),                        # chaise
        _box(0, 0, 0, length, 0.22, back),                         # back
        _box(length - 0.20, 0, 0, length, depth, arm),             # arm at the open end
        _box(0, 0, 0, 0.15, chaise, arm),                          # chaise's outer side
    ]
    return Piece("sofa", (np.array(boxes),))


def bed(rng: np.random.Generator) -> Piece:
    """A bed: headboard against the wall, a frame on four legs, and a mattress."""
    w, length = rng.choice([0.9, 1.4, 1.6, 1.8]), rng.uniform(2.0, 2.15)
    head = 0.08
    boxes = [_box(0, 0, 0, w, head, 1.0),                                  # headboard
             _box(0, head - _JOIN, 0.20, w, length, 0.35),                 # frame
             _box(0.03, head, 0.35 - _JOIN, w - 0.03, length - 0.03, 0.58)]  # mattress
    boxes += _legs(0, head, w, length, 0.08, 0.20 + _JOIN)
    return Piece("bed", (np.array(boxes),))


def shelf(rng: np.random.Generator) -> Piece:
    """An open shelf: back panel, two sides, plinth, top and inner boards; open towards +y."""
    w, d, h = rng.uniform(0.8, 1.6), 0.35, rng.uniform(1.6, 2.0)
    t = 0.02
    n_boards = int(rng.integers(2, 5))
    boxes = [_box(0, 0, 0, w, t, h),                    # back
             _box(0, 0, 0, t, d, h), _box(w - t, 0, 0, w, d, h),  # sides
             _box(0, 0, 0, w, d, 0.08),                 # plinth
             _box(0, 0, h - t, w, d, h)]                # top
    for k in range(1, n_boards + 1):
        z = 0.08 + k * (h - 0.08) / (n_boards + 1)
        boxes.append(_box(t - _JOIN, t - _JOIN, z, w - t + _JOIN, d, z + t))
    return Piece("shelf", (np.array(boxes),))


def counter(rng: np.random.Generator, l_shaped: bool, length=(1.8, 3.0)) -> Piece:
    """A kitchen counter: cabinets on a recessed plinth (toe kick) under an overhanging top.

    Straight along the wall, or L-shaped with a second run going out from the wall at x = 0.
    length: (min, max) of the run along the wall, metres.
    """
    length = rng.uniform(*length)
    boxes = _counter_run(length)
    if l_shaped:
        run = _counter_run(rng.uniform(1.4, 2.2))       # along x, front at +y
        run = run[:, :, [1, 0, 2]]                      # along y, front at +x
        boxes = np.concatenate([boxes, run])
    return Piece("counter_l" if l_shaped else "counter", (boxes,))


def _counter_run(length: float) -> np.ndarray:
    depth, kick, toe = 0.60, 0.10, 0.07
    return np.array([_box(0, 0, 0, length, depth - toe, kick + _JOIN),   # plinth, set back
                     _box(0, 0, kick, length, depth, 0.86 + _JOIN),      # cabinets
                     _box(0, 0, 0.86, length, depth + 0.03, 0.90)])      # worktop with overhang
