"""Static ORCA obstacles from a scene's navigability map: the blocked cells as convex CCW polygons.

The input is the map's **uninflated** occupancy (``~navmap.free``, cells outside the grid count as
blocked); the output is a list of (M, 2) vertex arrays in the MuJoCo world frame (x, y in metres), each a
simple counter-clockwise polygon whose inside is blocked, as RVO2's ``addObstacle`` and
:meth:`mjsocial.humans.obstacles.ObstacleSet.from_polygons` take them.

RVO2 models free space enclosed by walls with a *clockwise* "negative" polygon, which `ObstacleSet` does not
accept. So a blocked region that encloses free space (the walls of an apartment around its rooms) is cut
along a grid column through each enclosed free pocket until no piece encloses any; every piece is then an
ordinary CCW polygon. The cut edges lie between two blocked cells, inside the walls, where no person ever
stands. Pieces meet along cuts without gaps.

Steps:
1. drop blocked specks and fill free pockets smaller than ``min_area`` (scan noise, slivers no person fits
   in);
2. label the blocked region (4-connected) and cut pieces with holes as above;
3. trace each piece's outline along the cell edges (the polygon covers exactly its cells), CCW;
4. simplify with Douglas-Peucker at ``tolerance`` (shapely's topology-preserving variant, so a thin wall
   never collapses), which also turns the cell staircases of slanted walls into straight edges;
5. split each piece into convex polygons (ear clipping, then Hertel-Mehlhorn merging). RVO2 misjudges
   non-convex obstacles whose far faces an agent can see through a thin part (a person below a thin wall
   seeing the inside corner of a room beyond it gets a constraint that is neither needed nor safe, and
   can be steered into the wall); with convex pieces every edge an agent faces is a real boundary.
"""

from __future__ import annotations

import numpy as np
import shapely
import shapely.geometry
from scipy import ndimage

from mjsocial.asset.navmap import NavMap

__all__ = ["wall_polygons"]

_FOUR_CONNECTED = ndimage.generate_binary_structure(2, 1)


def wall_polygons(navmap: NavMap, *, tolerance: float = 0.05, min_area: float = 0.02) -> list[np.ndarray]:
    """ORCA obstacles for the blocked cells of ``navmap`` (``~navmap.free``; the outside of the grid too).

    Args:
      navmap: the scene's map; only ``free``, ``origin`` and ``resolution`` are used.
      tolerance: m, Douglas-Peucker tolerance: no simplified edge strays farther than this from the cell
        outline.
      min_area: m², blocked specks and enclosed free pockets smaller than this are ignored (filled).

    Returns:
      A list of (M, 2) float arrays, M >= 3: convex counter-clockwise polygons in world x, y (metres), whose
      insides are blocked and whose union covers the blocked cells (up to ``tolerance``). Pieces touch only
      along their edges. Empty if the map has no free cell.
    """
    if not tolerance >= 0:
        raise ValueError(f"tolerance must be >= 0 m, got {tolerance!r}")
    if not min_area >= 0:
        raise ValueError(f"min_area must be >= 0 m², got {min_area!r}")
    min_cells = min_area / navmap.resolution**2
    # One blocked cell of border all round, so that free space touching the grid's edge is enclosed.
    blocked = np.pad(~navmap.free, 1, constant_values=True)
    blocked = _drop_small(blocked, min_cells)
    blocked = ~_drop_small(~blocked, min_cells)
    if blocked.all():
        return []

    polygons = []
    for piece in _hole_free_pieces(blocked):
        outline = _trace_outline(piece)  # corners (x, y) of the padded grid, in cells
        simplified = shapely.Polygon(outline).simplify(tolerance / navmap.resolution, preserve_topology=True)
        ring = np.asarray(shapely.geometry.polygon.orient(simplified, 1.0).exterior.coords)[:-1]
        for convex in _convex_parts(np.rint(ring).astype(np.int64)):
            polygons.append(navmap.origin + (convex - 1.0) * navmap.resolution)
    return polygons


def _drop_small(mask: np.ndarray, min_cells: float) -> np.ndarray:
    """``mask`` without its 4-connected components of fewer than ``min_cells`` cells, except the one
    touching the border (the padding)."""
    labels, count = ndimage.label(mask, structure=_FOUR_CONNECTED)
    sizes = np.bincount(labels.ravel(), minlength=count + 1)
    keep = sizes >= min_cells
    keep[labels[0, 0]] = True  # the component touching the border
    keep[0] = False  # cells outside the mask
    return keep[labels]


def _hole_free_pieces(blocked: np.ndarray) -> list[np.ndarray]:
    """Split the blocked cells into 4-connected pieces none of which encloses a cell outside it.

    A piece that encloses cells (its holes, in the 4-connected sense, which also catches two of its cells
    touching only at a corner around a pocket) is cut between two columns through the middle of its first
    hole; both sides are split again until no piece has holes. Returns full-size boolean masks.
    """
    pending, pieces = [blocked], []
    while pending:
        mask = pending.pop()
        labels, count = ndimage.label(mask, structure=_FOUR_CONNECTED)
        for index in range(1, count + 1):
            piece = labels == index
            holes = ndimage.binary_fill_holes(piece, structure=_FOUR_CONNECTED) & ~piece
            if not holes.any():
                pieces.append(piece)
                continue
            hole_labels, _ = ndimage.label(holes, structure=_FOUR_CONNECTED)
            columns = np.flatnonzero((hole_labels == 1).any(axis=0))
            cut = (columns[0] + columns[-1] + 1) // 2  # columns < cut go left, the others right
            left = piece.copy()
            left[:, cut:] = False
            pending += [left, piece & ~left]
    return pieces


def _trace_outline(piece: np.ndarray) -> np.ndarray:
    """The boundary of a hole-free 4-connected ``piece`` along cell edges, CCW, collinear corners removed.

    Cell (row i, col j) spans x in [j, j+1], y in [i, i+1] (grid units; rows along +y, columns along +x).
    Each edge between a piece cell and a non-piece cell is directed with the piece on its left; without
    holes or corner-touching cells every corner has exactly one outgoing edge, so the edges form one loop.
    Returns (M, 2) corner coordinates (x, y) in grid units.
    """
    padded = np.pad(piece, 1)
    inside = padded[1:-1, 1:-1]
    rows, cols = np.nonzero(inside)
    starts, ends = [], []
    # Neighbour (below, right, above, left) outside the piece -> edge from corner a to corner b.
    for neighbour, a, b in (
        (padded[:-2, 1:-1], (0, 0), (1, 0)),
        (padded[1:-1, 2:], (1, 0), (1, 1)),
        (padded[2:, 1:-1], (1, 1), (0, 1)),
        (padded[1:-1, :-2], (0, 1), (0, 0)),
    ):
        edge = ~neighbour[rows, cols]
        starts.append(np.stack([cols[edge] + a[0], rows[edge] + a[1]], axis=1))
        ends.append(np.stack([cols[edge] + b[0], rows[edge] + b[1]], axis=1))
    starts, ends = np.concatenate(starts), np.concatenate(ends)
    width = piece.shape[1] + 1
    successor = dict(zip((starts[:, 1] * width + starts[:, 0]).tolist(), (ends[:, 1] * width + ends[:, 0]).tolist()))
    if len(successor) != len(starts):
        raise AssertionError("a traced piece has a corner with two outgoing edges (holes were not cut)")
    first = min(successor)
    loop = [first]
    while (corner := successor[loop[-1]]) != first:
        loop.append(corner)
    corners = np.array(np.divmod(loop, width)[::-1], dtype=float).T  # (x, y)
    turn = np.roll(corners, -1, axis=0) - corners
    keep = np.any(turn != np.roll(turn, 1, axis=0), axis=1)  # direction changes here
    return corners[keep]


def _convex_parts(ring: np.ndarray) -> list[np.ndarray]:
    """Split a simple CCW polygon with integer vertices into convex CCW polygons (Hertel-Mehlhorn).

    Ear-clip it into triangles, then drop every diagonal whose removal leaves both neighbouring pieces'
    union convex. Integer coordinates make every orientation test exact. Returns (M, 2) integer arrays.
    """
    triangles = _ear_clip(ring)
    pieces: dict[int, list[int]] = dict(enumerate(triangles))
    owner = {(a, b): p for p, tri in pieces.items() for a, b in zip(tri, tri[1:] + tri[:1])}
    for a, b in sorted(owner):
        if (b, a) not in owner or owner[a, b] == owner[b, a]:
            continue
        first, second = pieces[owner[a, b]], pieces[owner[b, a]]
        first = _rotate(first, first.index(b))      # b ... a, then back to b along the diagonal
        second = _rotate(second, second.index(a))   # a ... b
        merged = first + second[1:-1]
        if _cross(ring[first[-2]], ring[a], ring[second[1]]) < 0 or \
                _cross(ring[second[-2]], ring[b], ring[first[1]]) < 0:
            continue  # the union would be concave at a or b
        keep, drop = owner[a, b], owner[b, a]
        del pieces[drop], owner[a, b], owner[b, a]
        pieces[keep] = merged
        for u, v in zip(merged, merged[1:] + merged[:1]):
            owner[u, v] = keep
    parts = []
    for piece in pieces.values():
        corners = ring[piece]
        turn = _cross(np.roll(corners, 1, axis=0), corners, np.roll(corners, -1, axis=0))
        parts.append(corners[turn != 0])  # no collinear vertices where two pieces merged along a line
    return parts


def _ear_clip(ring: np.ndarray) -> list[list[int]]:
    """Triangles (CCW vertex indices) of a simple CCW polygon with integer vertices, by ear clipping."""
    remaining = list(range(len(ring)))
    triangles = []
    while len(remaining) > 3:
        m = len(remaining)
        for k in range(m):
            prev, here, nxt = remaining[k - 1], remaining[k], remaining[(k + 1) % m]
            turn = _cross(ring[prev], ring[here], ring[nxt])
            if turn == 0:  # collinear: not a corner at all
                remaining.pop(k)
                break
            if turn < 0:
                continue
            others = ring[[v for v in remaining if v not in (prev, here, nxt)]]
            inside = ((_cross(ring[prev], ring[here], others) >= 0) & (_cross(ring[here], ring[nxt], others) >= 0)
                      & (_cross(ring[nxt], ring[prev], others) >= 0))
            if not inside.any():
                triangles.append([prev, here, nxt])
                remaining.pop(k)
                break
        else:
            raise AssertionError("ear clipping found no ear: the traced polygon is not simple")
    triangles.append(remaining)
    return triangles


def _rotate(cycle: list[int], start: int) -> list[int]:
    return cycle[start:] + cycle[:start]


def _cross(a, b, c):
    """z of (b - a) x (c - b): > 0 where a -> b -> c turns left."""
    a, b, c = np.asarray(a), np.asarray(b), np.asarray(c)
    return (b[..., 0] - a[..., 0]) * (c[..., 1] - b[..., 1]) - (b[..., 1] - a[..., 1]) * (c[..., 0] - b[..., 0])
