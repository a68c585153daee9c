"""Giving way: where a person stuck face to face with another in a narrow passage steps aside to.

Two people meeting in a passage too narrow for both (a 1.1 m corridor) stop each other: ORCA gives both
about 0 m/s between the walls, and re-planning sends them through each other again. One of them has to
leave the passage first. `refuge` finds where that one goes: the nearest spot it reaches without coming
within contact of the other, from which the other's remaining path is far enough away for it to walk past.

Frame and units: MuJoCo world frame (x, y), metres. The search is a compiled Dijkstra over the walk map's
cells within ``MAX_DETOUR`` of the person, stopping at the first refuge; it runs only when someone is stuck.
"""

from __future__ import annotations

import dataclasses
import heapq
import math

import numba
import numpy as np

from mjsocial.asset.navmap import NavMap

__all__ = ["MAX_DETOUR", "Refuge", "refuge"]

#: m, the longest way to a refuge that is searched: a detour stays local, and the search small (about 1 ms).
MAX_DETOUR = 6.0


@dataclasses.dataclass(frozen=True)
class Refuge:
    """Where a person gives way to."""

    path: np.ndarray         # (K, 2) corners from the person's position to the refuge, m
    passing_distance: float  # m the other walks along its path until it is past the refuge


def refuge(walk: NavMap, scene: NavMap, position, other_position, other_path, radius: float,
           clearance: float, standing=()) -> Refuge | None:
    """The nearest refuge of a person at ``position`` from one at ``other_position``, or None.

    Args:
      walk: the people's walk map (free space eroded by a person's radius and a cell: `Crowd`).
      scene: the scene's navmap: the first step, from ``position`` onto the walk map, must stay on it (a
        person pushed off the walk map may stand nearer a wall than it allows).
      position, other_position: (2,) the two centres, m.
      other_path: (K, 2) the corners the other walks, after ``other_position``.
      radius: a person's radius, m: on the way, the centres stay 2 ``radius`` apart (the cells the way is
        searched over, a cell more), or, for a person already closer, come no closer than at the start.
      clearance: m, how far from the other's path (its centre line) the refuge must be.
      standing: ``(xy, distance)`` pairs: whatever else stands in the way for now (the robot, people
        standing still), and how far (m, centre to centre) the person keeps from it on the way and at the
        refuge, as from the other.

    Returns None where no refuge lies within `MAX_DETOUR` (a dead end behind the person), or the person
    cannot step onto the walk map out of reach (within 1 m, by a straight way that keeps those distances
    and stays on ``scene``: so never for a person standing off ``scene``, nearer a wall than it allows).
    """
    position, other_position = np.asarray(position, float), np.asarray(other_position, float)
    contact = 2.0 * radius
    keep = np.array([(*other_position, contact),
                     *((*np.asarray(xy, float), d) for xy, d in standing)]).reshape(-1, 3)
    cells = keep + np.array([0.0, 0.0, walk.resolution])   # the searched cells keep a cell more
    route = np.vstack([other_position, np.asarray(other_path, float).reshape(-1, 2)])
    start = _first_step(walk, scene, cells, keep, position)
    if start is None:
        return None
    found, predecessor = _search(walk.navigable, float(walk.origin[0]), float(walk.origin[1]),
                                 float(walk.resolution), cells, route, float(clearance), int(start[0]),
                                 int(start[1]), MAX_DETOUR)
    if found < 0:
        return None
    trail = [found]
    while predecessor[trail[-1]] >= 0:
        trail.append(int(predecessor[trail[-1]]))
    grid_path = walk.cell_to_world(np.stack(np.divmod(np.array(trail[::-1]), walk.shape[1]), axis=-1))
    path = _string_pull(np.vstack([position, grid_path]), walk, keep)
    return Refuge(path, _nearest_on_polyline(route, path[-1][0], path[-1][1])[1] + contact)


def _first_step(walk: NavMap, scene: NavMap, cells: np.ndarray, keep: np.ndarray, point: np.ndarray,
                within: float = 1.0):
    """(row, col) of the nearest walk-map cell within ``within`` m of ``point`` and outside the ``cells``
    discs whose straight way from ``point`` keeps clear of the ``keep`` discs (`_clear`) and stays on
    ``scene``; None if there is none."""
    reach = int(math.ceil(within / walk.resolution))
    i, j = walk.world_to_cell(point)
    rows = np.arange(max(i - reach, 0), min(i + reach + 1, walk.shape[0]))
    cols = np.arange(max(j - reach, 0), min(j + reach + 1, walk.shape[1]))
    ij = np.stack(np.meshgrid(rows, cols, indexing="ij"), axis=-1).reshape(-1, 2)
    centres = walk.cell_to_world(ij)
    distance = np.hypot(*(point - centres).T)
    open_ = walk.navigable[ij[:, 0], ij[:, 1]] & (distance <= within)
    for x, y, d in cells:
        open_ &= np.hypot(centres[:, 0] - x, centres[:, 1] - y) >= d
    for k in np.flatnonzero(open_)[np.argsort(distance[open_], kind="stable")]:
        if _clear(point, centres[k], keep) and scene.line_of_sight(point, centres[k]):
            return ij[k]
    return None


def _clear(a: np.ndarray, b: np.ndarray, discs: np.ndarray) -> bool:
    """Whether the segment a -> b keeps out of every disc (x, y, distance), or, where ``a`` lies inside
    one, comes no closer to its centre than ``a``."""
    segment = np.array([a, b])
    for x, y, distance in discs:
        if _nearest_on_polyline(segment, x, y)[0] < min(distance, math.hypot(a[0] - x, a[1] - y)) - 1e-9:
            return False
    return True


@numba.njit(cache=True)
def _search(navigable, origin_x, origin_y, resolution, discs, route, clearance, start_i, start_j, max_distance):
    """Dijkstra from cell (start_i, start_j) over 8-connected navigable cells outside the discs (x, y,
    distance), a diagonal only past a navigable side cell, up to ``max_distance`` m; stops at the first
    cell at least ``clearance`` from the polyline ``route``. Returns (that cell's flat index or -1,
    flat predecessors: -1 at the start and where not reached)."""
    h, w = navigable.shape
    distance = np.full(h * w, np.inf)
    predecessor = np.full(h * w, -1, dtype=np.int64)
    done = np.zeros(h * w, dtype=np.bool_)
    start = start_i * w + start_j
    distance[start] = 0.0
    heap = [(0.0, start)]
    while heap:
        d, cell = heapq.heappop(heap)
        if done[cell]:
            continue
        done[cell] = True
        i, j = cell // w, cell % w
        x, y = origin_x + (j + 0.5) * resolution, origin_y + (i + 0.5) * resolution
        if _nearest_on_polyline(route, x, y)[0] >= clearance:
            return cell, predecessor
        for di in range(-1, 2):
            for dj in range(-1, 2):
                ti, tj = i + di, j + dj
                if (di == 0 and dj == 0) or ti < 0 or tj < 0 or ti >= h or tj >= w or not navigable[ti, tj]:
                    continue
                if di != 0 and dj != 0 and not (navigable[i + di, j] or navigable[i, j + dj]):
                    continue
                tx, ty = origin_x + (tj + 0.5) * resolution, origin_y + (ti + 0.5) * resolution
                if _in_a_disc(discs, tx, ty):
                    continue
                nd = d + resolution * math.sqrt(di * di + dj * dj)
                target = ti * w + tj
                if nd < distance[target] and nd <= max_distance:
                    distance[target] = nd
                    predecessor[target] = cell
                    heapq.heappush(heap, (nd, target))
    return -1, predecessor


@numba.njit(cache=True)
def _in_a_disc(discs, x, y) -> bool:
    for k in range(len(discs)):
        if math.hypot(x - discs[k, 0], y - discs[k, 1]) < discs[k, 2]:
            return True
    return False


@numba.njit(cache=True)
def _nearest_on_polyline(route, x, y):
    """The distance (m) from (x, y) to the polyline through the rows of ``route``, and the distance along
    the polyline to its point nearest (x, y), m."""
    best, at, walked = math.hypot(x - route[0, 0], y - route[0, 1]), 0.0, 0.0
    for k in range(len(route) - 1):
        ax, ay = route[k, 0], route[k, 1]
        dx, dy = route[k + 1, 0] - ax, route[k + 1, 1] - ay
        length2 = dx * dx + dy * dy
        t = 0.0 if length2 == 0.0 else min(max(((x - ax) * dx + (y - ay) * dy) / length2, 0.0), 1.0)
        gap = math.hypot(x - ax - t * dx, y - ay - t * dy)
        if gap < best:
            best, at = gap, walked + t * math.sqrt(length2)
        walked += math.sqrt(length2)
    return best, at


def _string_pull(path: np.ndarray, walk: NavMap, discs: np.ndarray) -> np.ndarray:
    """``path`` without the corners that a straight way past them makes unnecessary: on the walk map and
    clear of the discs (`_clear`)."""
    out, k = [path[0]], 0
    while k < len(path) - 1:
        m = k + 1
        while m + 1 < len(path) and _clear(path[k], path[m + 1], discs) and walk.line_of_sight(path[k], path[m + 1]):
            m += 1
        out.append(path[m])
        k = m
    return np.array(out)
