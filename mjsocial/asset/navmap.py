"""The 2-D navigability map: where the robot's centre may be, and how far it is to anywhere else.

A `NavMap` is a grid over the scene's floor in the MuJoCo world frame (x, y in metres). Cell ``(i, j)``
(row ``i`` along +y, column ``j`` along +x) covers ``origin + [j, j+1) x [i, i+1) * resolution``.

- ``free``: floor beneath and no geometry in the robot's height band (uninflated occupancy).
- ``navigable``: ``free`` eroded by a disk of the robot's radius: cells where the robot's centre fits.

Geodesic distances run over ``navigable`` on a 16-connected grid (the 8 neighbours plus the 8 knight
moves), whose worst-case error against the true Euclidean shortest path is under 3 %; `shortest_path`
string-pulls the grid path with line-of-sight checks, so `geodesic_distance` is tighter still.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from pathlib import Path

import numba
import numpy as np
from scipy import ndimage
from scipy.sparse import csgraph, csr_matrix

_OFFSETS = np.array(
    [(di, dj) for di in range(-2, 3) for dj in range(-2, 3)
     if (di, dj) != (0, 0) and (max(abs(di), abs(dj)) == 1 or abs(di) + abs(dj) == 3)],
    dtype=np.int64,
)  # 8 neighbours + 8 knight moves


def disk(radius_cells: float) -> np.ndarray:
    """A boolean disk structuring element of the given radius in cells (cells at exactly the radius in)."""
    # A radius in metres over a resolution is often a hair under a whole number of cells (0.3 / 0.05 is
    # 5.999999999999999), which would leave out the cells at that distance along the axes.
    radius_cells = round(radius_cells, 6)
    r = int(np.ceil(radius_cells))
    yy, xx = np.mgrid[-r:r + 1, -r:r + 1]
    return xx**2 + yy**2 <= radius_cells**2


@numba.njit(cache=True)
def _through_neighbours(field, navigable, i, j, x, y, origin_x, origin_y, resolution) -> float:
    """`NavMap.distance_to_goal` off the line of sight: the least, over cell (i, j) and its 8 neighbours that
    are navigable, of the field there plus the straight distance from (x, y) to that cell's centre."""
    h, w = navigable.shape
    best = math.inf
    for a in range(max(i - 1, 0), min(i + 2, h)):
        for b in range(max(j - 1, 0), min(j + 2, w)):
            if navigable[a, b]:
                dx = x - (origin_x + (b + 0.5) * resolution)
                dy = y - (origin_y + (a + 0.5) * resolution)
                best = min(best, field[a, b] + math.sqrt(dx * dx + dy * dy))
    return best


def _segment_clears(a, b, x: float, y: float, r: float) -> bool:
    """Whether the segment a -> b (world x, y, metres) keeps r from (x, y), or, from an ``a`` already
    within r, comes no nearer than ``a`` (it may leave)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    d = b - a
    t = 0.0 if not d.any() else min(max(float(np.dot((x, y) - a, d) / np.dot(d, d)), 0.0), 1.0)
    closest = math.hypot(*(a + t * d - (x, y)))
    return closest >= min(r, math.hypot(a[0] - x, a[1] - y))


@numba.njit(cache=True)
def _segment_navigable(navigable, free, origin_x, origin_y, resolution, ax, ay, bx, by, max_margin) -> bool:
    """Whether the points ``a + t (b - a)`` at ``t = k / (n - 1)`` (numpy's linspace, every quarter cell),
    each looked up in its cell as `NavMap.is_navigable` does, are navigable; those up to the first navigable
    one may instead lie on ``free`` cells for at most ``max_margin`` m (an ``a`` in the inflation margin,
    where a robot touching a wall has its centre; bounded so that the way in cannot run through a doorway
    too narrow for the robot, all margin). ``max_margin`` < 0: every point navigable (`NavMap.line_of_sight`)."""
    dx, dy = bx - ax, by - ay
    length = math.sqrt(dx * dx + dy * dy)
    n = max(2, int(math.ceil(length / (0.25 * resolution))) + 1)
    step = 1.0 / (n - 1)
    h, w = navigable.shape
    entered = False
    for k in range(n):
        t = k * step if k < n - 1 else 1.0
        j = math.floor((ax + t * dx - origin_x) / resolution)
        i = math.floor((ay + t * dy - origin_y) / resolution)
        if not (0 <= i < h and 0 <= j < w):
            return False
        if navigable[int(i), int(j)]:
            entered = True
        elif entered or not free[int(i), int(j)] or t * length > max_margin:
            return False
    return entered


@numba.njit(cache=True)
def _astar(indptr, indices, weights, width, resolution, landmarks, source, target, avoid):
    """Cells (flat indices) of a shortest path source -> target over the CSR graph of a `NavMap` grid
    ``width`` cells wide, by A*; empty if target is unreachable.

    ``avoid`` = (x, y, r, origin_x, origin_y): no cell whose centre lies closer than r to (x, y) is entered,
    except outward (a source within r leaves); r <= 0 avoids nothing. Leaving edges out only lengthens
    paths, so the heuristic below stays a lower bound.

    The heuristic is the larger of the straight-line distance (m; every edge costs at least its length)
    and the landmark bound max_k |d(k, target) - d(k, v)| (ALT: Goldberg & Harrelson, SODA 2005) over the
    rows of ``landmarks`` ((K, cells) geodesic distances from K landmark cells, inf where unreachable).
    Both are consistent, so the first path to reach the target is a shortest one.
    """
    n = len(indptr) - 1
    cost = np.full(n, np.inf)
    pred = np.full(n, -1, np.int64)
    done = np.zeros(n, np.bool_)
    keys, nodes, size = np.empty(256), np.empty(256, np.int64), 0
    ti, tj = target // width, target % width
    to_target = landmarks[:, target]
    cost[source] = 0.0
    keys, nodes, size = _heap_push(keys, nodes, size, 0.0, source)
    while size:
        _, u, size = _heap_pop(keys, nodes, size)
        if done[u]:
            continue  # a stale entry: u was reached more cheaply since
        done[u] = True
        if u == target:
            break
        u_inside = 0.0   # u's squared distance from the disc's centre
        if avoid[2] > 0:
            ux = avoid[3] + (u % width + 0.5) * resolution - avoid[0]
            uy = avoid[4] + (u // width + 0.5) * resolution - avoid[1]
            u_inside = ux * ux + uy * uy
        for e in range(indptr[u], indptr[u + 1]):
            v = indices[e]
            if avoid[2] > 0:
                vx = avoid[3] + (v % width + 0.5) * resolution - avoid[0]
                vy = avoid[4] + (v // width + 0.5) * resolution - avoid[1]
                inside = vx * vx + vy * vy
                if inside < avoid[2] * avoid[2] and inside <= u_inside:
                    continue
            c = cost[u] + weights[e]
            if c < cost[v]:
                cost[v], pred[v] = c, u
                di, dj = v // width - ti, v % width - tj
                h = resolution * math.sqrt(di * di + dj * dj)
                for k in range(len(to_target)):
                    bound = abs(to_target[k] - landmarks[k, v])
                    if bound > h and bound < np.inf:  # inf (or nan): the landmark sees only one of them
                        h = bound
                keys, nodes, size = _heap_push(keys, nodes, size, c + h, v)
    if not done[target]:
        return np.empty(0, np.int64)
    length, v = 1, target
    while v != source:
        v, length = pred[v], length + 1
    cells = np.empty(length, np.int64)
    v = target
    for k in range(length - 1, -1, -1):
        cells[k], v = v, pred[v]
    return cells


@numba.njit(cache=True)
def _heap_push(keys, nodes, size, key, node):
    """Push onto the binary min-heap ``keys[:size]`` (growing the arrays when full)."""
    if size == len(keys):
        keys, nodes = np.concatenate((keys, np.empty(size))), np.concatenate((nodes, np.empty(size, np.int64)))
    k = size
    while k > 0:
        parent = (k - 1) // 2
        if keys[parent] <= key:
            break
        keys[k], nodes[k] = keys[parent], nodes[parent]
        k = parent
    keys[k], nodes[k] = key, node
    return keys, nodes, size + 1


@numba.njit(cache=True)
def _heap_pop(keys, nodes, size):
    """Pop the smallest key of the heap: (key, node, new size)."""
    key, node = keys[0], nodes[0]
    size -= 1
    last_key, last_node = keys[size], nodes[size]
    k = 0
    while True:
        child = 2 * k + 1
        if child >= size:
            break
        if child + 1 < size and keys[child + 1] < keys[child]:
            child += 1
        if last_key <= keys[child]:
            break
        keys[k], nodes[k] = keys[child], nodes[child]
        k = child
    if size > 0:
        keys[k], nodes[k] = last_key, last_node
    return key, node, size


_NUM_LANDMARKS = 8  # A*'s landmarks per map: 8 Dijkstra searches once, then much tighter bounds than straight lines


class _LRU:
    """A small least-recently-used cache (dict order is recency)."""

    def __init__(self, size: int):
        self.size, self._items = size, {}

    def get(self, key):
        value = self._items.pop(key, None)
        if value is not None:
            self._items[key] = value
        return value

    def put(self, key, value) -> None:
        self._items[key] = value
        while len(self._items) > self.size:
            del self._items[next(iter(self._items))]


@dataclasses.dataclass
class NavMap:
    """Navigability of one scene at the robot's height.

    free:         (H, W) bool, uninflated free floor.
    origin:       (2,) x, y of the corner of cell (0, 0), metres, world frame.
    resolution:   cell size, metres.
    robot_radius: inflation radius, metres.
    """

    free: np.ndarray
    origin: np.ndarray
    resolution: float
    robot_radius: float

    def __post_init__(self):
        self.free = np.asarray(self.free, dtype=bool)
        self.origin = np.asarray(self.origin, dtype=np.float64).reshape(2)
        if self.free.ndim != 2:
            raise ValueError(f"NavMap.free must be a 2-D array, got shape {self.free.shape}")
        if not self.resolution > 0:
            raise ValueError(f"NavMap.resolution must be > 0 m, got {self.resolution!r}")
        # Erode the free space by the robot disk; cells outside the grid count as blocked.
        self.navigable = ndimage.binary_erosion(
            self.free, structure=disk(self.robot_radius / self.resolution), border_value=0)
        # 4-connected: the path graph moves diagonally only past a navigable side cell, so two cells that
        # touch at a corner alone are not connected for it either.
        self.labels, self.num_components = ndimage.label(self.navigable)
        self._clearance_graphs: dict[float, csr_matrix] = {}
        self._reinflated: dict[float, NavMap] = {}
        # Per goal cell, the Dijkstra results recent queries needed (people re-plan toward the same
        # waypoints, training revisits the same episodes); bounded, least recently used dropped first.
        self._fields = _LRU(32)         # goal cell -> distance field
        self._predecessors = _LRU(64)   # (goal cell, clearance) -> shortest-path tree
        self._paths = _LRU(4096)        # (start, goal, clearance) -> path
        self._landmark_fields: dict[float, np.ndarray] = {}  # clearance -> A*'s landmark distances

    # ----------------------------------------------------------------------------------------------
    # Frames
    @property
    def shape(self) -> tuple[int, int]:
        return self.free.shape

    def world_to_cell(self, xy) -> np.ndarray:
        """(..., 2) world x, y in metres -> (..., 2) integer (row, col); may lie outside the grid."""
        xy = np.asarray(xy, dtype=np.float64)
        jf = np.floor((xy[..., 0] - self.origin[0]) / self.resolution)
        if_ = np.floor((xy[..., 1] - self.origin[1]) / self.resolution)
        return np.stack([if_, jf], axis=-1).astype(np.int64)

    def cell_to_world(self, ij) -> np.ndarray:
        """(..., 2) (row, col) -> (..., 2) world x, y of the cell centres, metres."""
        ij = np.asarray(ij, dtype=np.float64)
        return np.stack([self.origin[0] + (ij[..., 1] + 0.5) * self.resolution,
                         self.origin[1] + (ij[..., 0] + 0.5) * self.resolution], axis=-1)

    def _inside(self, ij: np.ndarray) -> np.ndarray:
        h, w = self.shape
        return (ij[..., 0] >= 0) & (ij[..., 0] < h) & (ij[..., 1] >= 0) & (ij[..., 1] < w)

    def _lookup(self, grid: np.ndarray, xy, outside):
        ij = self.world_to_cell(xy)
        inside = self._inside(ij)
        ij = np.where(inside[..., None], ij, 0)
        return np.where(inside, grid[ij[..., 0], ij[..., 1]], outside)

    def is_navigable(self, xy) -> np.ndarray:
        """Whether the robot's centre fits at world x, y (metres); False outside the map."""
        return self._lookup(self.navigable, xy, False)

    def component(self, xy) -> np.ndarray:
        """Navigable component label at world x, y (0 = not navigable)."""
        return self._lookup(self.labels, xy, 0)

    @property
    def navigable_area(self) -> float:
        """Area in m² where the robot's centre fits."""
        return float(self.navigable.sum()) * self.resolution**2

    @property
    def free_area(self) -> float:
        """Area in m² of uninflated free floor."""
        return float(self.free.sum()) * self.resolution**2

    def component_areas(self) -> np.ndarray:
        """(num_components + 1,) area in m² of each label; index 0 is the non-navigable cells."""
        return np.bincount(self.labels.ravel(), minlength=self.num_components + 1) * self.resolution**2

    def largest_component(self) -> int:
        if self.num_components == 0:
            raise ValueError("the navigability map has no navigable cell")
        return int(np.argmax(self.component_areas()[1:]) + 1)

    def robot_footprint(self) -> np.ndarray:
        """(H, W) bool: the floor the robot's body can cover (navigable dilated by its radius)."""
        return ndimage.binary_dilation(self.navigable, structure=disk(self.robot_radius / self.resolution)) & self.free

    # ----------------------------------------------------------------------------------------------
    # Geodesics
    @functools.cached_property
    def _graph(self) -> csr_matrix:
        return self._build_graph(None)

    def _clearance_graph(self, clearance: float) -> csr_matrix:
        """Edges near obstacles cost up to 5x their length: within ``clearance`` m of non-navigable cells."""
        if clearance not in self._clearance_graphs:
            room = ndimage.distance_transform_edt(self.navigable) * self.resolution
            self._clearance_graphs[clearance] = self._build_graph(1.0 + 4.0 * np.clip(1.0 - room / clearance, 0.0, 1.0))
        return self._clearance_graphs[clearance]

    def _build_graph(self, cell_cost: np.ndarray | None) -> csr_matrix:
        # Symmetric by construction (every move's corner rule checks the same cells both ways, and an
        # edge's cost is the mean of its two cells'), so Dijkstra may run it as directed: no transpose.
        h, w = self.shape
        flat = np.flatnonzero(self.navigable.ravel())
        ii, jj = np.divmod(flat, w)
        rows, cols, weights = [], [], []
        for di, dj in _OFFSETS:
            ti, tj = ii + di, jj + dj
            ok = (ti >= 0) & (ti < h) & (tj >= 0) & (tj < w)
            ok[ok] = self.navigable[ti[ok], tj[ok]]
            if abs(di) + abs(dj) == 3:  # a knight move must not cut a blocked corner
                mi, mj = ii + np.sign(di) * (abs(di) == 2), jj + np.sign(dj) * (abs(dj) == 2)
                ok[ok] &= self.navigable[mi[ok], mj[ok]]
                ok[ok] &= self.navigable[ii[ok] + np.sign(di), jj[ok] + np.sign(dj)]
            elif abs(di) + abs(dj) == 2:  # a diagonal must not squeeze between two blocked cells
                ok[ok] &= self.navigable[ii[ok] + di, jj[ok]] | self.navigable[ii[ok], jj[ok] + dj]
            rows.append(flat[ok])
            cols.append(ti[ok] * w + tj[ok])
            length = np.full(int(ok.sum()), np.hypot(di, dj) * self.resolution)
            if cell_cost is not None:
                length *= 0.5 * (cell_cost[ii[ok], jj[ok]] + cell_cost[ti[ok], tj[ok]])
            weights.append(length)
        n = h * w
        return csr_matrix((np.concatenate(weights), (np.concatenate(rows), np.concatenate(cols))), shape=(n, n))

    def _cell_index(self, xy, what: str) -> int:
        ij = self.world_to_cell(xy)
        if not (self._inside(ij) and self.navigable[ij[0], ij[1]]):
            raise ValueError(f"{what} {np.asarray(xy).tolist()} (m, world x, y) is not on the navigable map")
        return int(ij[0] * self.shape[1] + ij[1])

    def distance_field(self, goal_xy) -> np.ndarray:
        """(H, W) geodesic distance in metres from every cell to ``goal_xy``; inf where unreachable.

        Read-only: the recent fields are kept and handed out again.
        """
        src = self._cell_index(goal_xy, "goal")
        field = self._fields.get(src)
        if field is None:
            field = csgraph.dijkstra(self._graph, directed=True, indices=src).reshape(self.shape)
            field.flags.writeable = False
            self._fields.put(src, field)
        return field

    @functools.cached_property
    def _nearest_navigable(self) -> np.ndarray:
        """(2, H, W) row and column of the nearest navigable cell to every cell."""
        if self.num_components == 0:
            raise ValueError("the navigability map has no navigable cell")
        return ndimage.distance_transform_edt(~self.navigable, return_distances=False, return_indices=True)

    @functools.cached_property
    def _clearance(self) -> np.ndarray:
        """(H, W) m from each cell's centre to the nearest blocked (not free) cell's centre; 0 on blocked cells."""
        return ndimage.distance_transform_edt(self.free) * self.resolution

    def clearance(self, xy) -> float:
        """m from the cell of world x, y to the nearest blocked cell, between cell centres (0 if blocked, or off
        the map). A cell is navigable where this is at least about the robot's radius (the erosion's disk)."""
        i, j = self.world_to_cell(xy)
        return float(self._clearance[i, j]) if self._inside(np.array([i, j])) else 0.0

    def nearest_navigable(self, xy) -> np.ndarray:
        """World x, y (m) itself if navigable, else the centre of the nearest navigable cell."""
        xy = np.asarray(xy, dtype=np.float64)
        if self.is_navigable(xy):
            return xy
        i, j = np.clip(self.world_to_cell(xy), 0, np.array(self.shape) - 1)
        return self.cell_to_world(self._nearest_navigable[:, i, j])

    def with_robot_radius(self, robot_radius: float) -> "NavMap":
        """The same free space inflated by another radius (e.g. a person's), built once and kept."""
        key = float(robot_radius)
        if key not in self._reinflated:
            self._reinflated[key] = NavMap(self.free, self.origin, self.resolution, key)
        return self._reinflated[key]

    def distance_from_field(self, field: np.ndarray, xy, *, snap_to_reachable: bool = False) -> float:
        """A `distance_field` at world x, y (metres).

        Off the navigable map (the robot pushed into the inflation margin, or outside the grid) it is the
        field at the nearest navigable cell plus the straight distance to that cell's centre, so the
        distance stays continuous where the robot's centre leaves the map.

        Where that is inf (a component cut off from the goal, e.g. a sliver of free space that the
        inflation separated from the rest), ``snap_to_reachable`` measures the same way from the nearest
        cell that reaches the goal instead, so that a robot squeezed onto such a sliver still has a finite
        distance to make progress on; without it the result is inf.
        """
        # world_to_cell, clipped to the grid, and cell_to_world, in scalars: this runs every control step
        x, y = float(xy[0]), float(xy[1])
        (h, w), (x0, y0), res = self.shape, self.origin, self.resolution
        i = min(max(math.floor((y - y0) / res), 0), h - 1)
        j = min(max(math.floor((x - x0) / res), 0), w - 1)
        if self.navigable[i, j]:
            ni, nj = i, j
        else:
            nearest = self._nearest_navigable
            ni, nj = int(nearest[0, i, j]), int(nearest[1, i, j])
        if snap_to_reachable and math.isinf(field[ni, nj]):
            # Computed here and not kept: only a robot off the goal's component gets here.
            nearest = ndimage.distance_transform_edt(~np.isfinite(field), return_distances=False, return_indices=True)
            ni, nj = int(nearest[0, i, j]), int(nearest[1, i, j])
        if (ni, nj) == (i, j):
            return float(field[i, j])
        return float(field[ni, nj]) + math.hypot(x - (x0 + (nj + 0.5) * res), y - (y0 + (ni + 0.5) * res))

    def distance_to_goal(self, field: np.ndarray, xy, goal_xy, *, snap_to_reachable: bool = False) -> float:
        """Geodesic distance (m) from world x, y to ``goal_xy``, whose `distance_field` is ``field``: the
        straight-line distance where the goal is in line of sight (then it is exact); else, on the map, the
        least over the point's cell and its neighbours of the field there plus the straight distance to
        that cell's centre. Off it (in the inflation margin), the straight line where the segment to the
        goal crosses only free cells (for at most the robot's radius) until it enters the map, and stays on
        it from there; else the straight way into the nearest navigable cell plus the distance from where it
        enters (`distance_from_field` where that cell does not reach the goal). Never less than the
        straight-line distance.

        The field runs between cell centres: read alone, it is up to about a cell off either way (the
        robot's and the goal's offsets in their cells), which near the goal turned a STOP 0.22 m from it in
        plain sight into one "within 0.2 m"; and it is constant over a cell, so that a step within one
        (0.05 m) made no progress and the next one a cell's worth. Through the neighbours it is the field
        at cell centres and changes smoothly between them.
        """
        x, y = float(xy[0]), float(xy[1])
        straight = math.hypot(x - float(goal_xy[0]), y - float(goal_xy[1]))
        if self.line_of_sight(xy, goal_xy):
            return straight
        (h, w), (x0, y0), res = self.shape, self.origin, self.resolution
        i, j = math.floor((y - y0) / res), math.floor((x - x0) / res)
        if 0 <= i < h and 0 <= j < w and self.navigable[i, j] and math.isfinite(field[i, j]):
            return max(straight, _through_neighbours(field, self.navigable, i, j, x, y, float(x0), float(y0),
                                                     float(res)))
        if not (0 <= i < h and 0 <= j < w and self.navigable[i, j]):
            # Off the map (the robot's centre in the margin by a wall it touches): straight where the goal is in
            # sight once the way enters the map; else the way in to the nearest navigable cell, then on from
            # there as on the map. The field at that cell plus the offset
            # (`distance_from_field`) is the grid's 8-neighbour length, up to 8 % over the straight line:
            # a STOP 0.183 m from the goal in plain sight read 0.208 m, and touching a wall made the
            # distance jump by several centimetres (the progress reward by 1.5 times that).
            if _segment_navigable(self.navigable, self.free, float(x0), float(y0), float(res), x, y,
                                  float(goal_xy[0]), float(goal_xy[1]), float(self.robot_radius)):
                return straight   # the goal in sight once the way has entered the map
            ni, nj = self._nearest_navigable[:, min(max(i, 0), h - 1), min(max(j, 0), w - 1)]
            if math.isfinite(field[ni, nj]):
                inset = 1e-6 * res    # the point of that cell nearest to (x, y), inside it
                ex = min(max(x, x0 + nj * res + inset), x0 + (nj + 1) * res - inset)
                ey = min(max(y, y0 + ni * res + inset), y0 + (ni + 1) * res - inset)
                on = (math.hypot(ex - float(goal_xy[0]), ey - float(goal_xy[1]))
                      if self.line_of_sight((ex, ey), goal_xy) else
                      _through_neighbours(field, self.navigable, int(ni), int(nj), ex, ey, float(x0), float(y0),
                                          float(res)))
                return max(straight, math.hypot(x - ex, y - ey) + on)
        return max(straight, self.distance_from_field(field, xy, snap_to_reachable=snap_to_reachable))

    def line_of_sight(self, a, b) -> bool:
        """Whether the straight segment a -> b (world x, y, metres) stays on navigable cells (sampled every
        quarter cell, both ends included)."""
        return _segment_navigable(self.navigable, self.navigable, self.origin[0], self.origin[1],
                                  float(self.resolution), float(a[0]), float(a[1]), float(b[0]), float(b[1]), -1.0)

    def shortest_path(self, start_xy, goal_xy, clearance: float = 0.0, search: str = "dijkstra",
                      avoid=None) -> np.ndarray:
        """(K, 2) waypoints in metres from start to goal (both included).

        With ``clearance`` = 0 the geodesic shortest path, string-pulled (it grazes corners). With
        ``clearance`` > 0 m, a path that keeps away from obstacles where it can (edges within
        ``clearance`` of the map's edge cost more), as the unsmoothed chain of cell centres: what a
        physical robot can follow without grinding on table legs.
        ``search``: ``"dijkstra"`` grows the goal's whole shortest-path tree (kept: another start toward the
        same goal then costs no search; the dataset sampler's choice), ``"astar"`` searches from this
        start only, several times faster (people planning their legs). Both find a shortest grid path;
        where several are equally short they may pick different ones.
        ``avoid`` = (x, y, r), metres (``search="astar"``, ``clearance`` 0 only): the path keeps r from the
        point (x, y) too, as if a disc stood there (people going round a robot that blocks their way); its
        first segment may start nearer, from a start within r.
        Raises ValueError if either point is off the navigable map or the goal is unreachable.
        Recent paths are kept, so asking again costs no search.
        """
        if search not in ("dijkstra", "astar"):
            raise ValueError(f"search must be 'dijkstra' or 'astar', got {search!r}")
        if avoid is not None:
            avoid = tuple(float(v) for v in avoid)
            if len(avoid) != 3 or not all(math.isfinite(v) for v in avoid) or avoid[2] <= 0:
                raise ValueError(f"avoid must be (x, y, r) in metres, finite, r > 0, got {avoid!r}")
            if search != "astar" or clearance > 0:
                raise ValueError("avoid needs search='astar' and clearance 0")
        key = (*np.asarray(start_xy, float).tolist(), *np.asarray(goal_xy, float).tolist(), float(clearance), search,
               avoid)
        path = self._paths.get(key)
        if path is None:
            path = self._shortest_path(start_xy, goal_xy, clearance, search, avoid)
            path.flags.writeable = False
            self._paths.put(key, path)
        return path.copy()

    def _shortest_path(self, start_xy, goal_xy, clearance: float, search: str, avoid=None) -> np.ndarray:
        s = self._cell_index(start_xy, "start")
        g = self._cell_index(goal_xy, "goal")
        graph = self._graph if clearance <= 0 else self._clearance_graph(float(clearance))
        if search == "astar":
            disc = np.array([*(avoid or (0.0, 0.0, 0.0)), *self.origin])
            cells = _astar(graph.indptr, graph.indices, graph.data, self.shape[1], float(self.resolution),
                           self._landmarks(clearance), s, g, disc)
        else:
            pred = self._predecessors.get((g, clearance))
            if pred is None:
                _, pred = csgraph.dijkstra(graph, directed=True, indices=g, return_predecessors=True)
                self._predecessors.put((g, clearance), pred)
            cells = [s]
            while pred[cells[-1]] >= 0:
                cells.append(int(pred[cells[-1]]))
            cells = np.array(cells) if cells[-1] == g else np.empty(0, np.int64)
        if not len(cells):
            raise ValueError(f"goal {np.asarray(goal_xy).tolist()} is not reachable from "
                             f"start {np.asarray(start_xy).tolist()}" + (f" keeping clear of {avoid}" if avoid else ""))
        ij = np.stack(np.divmod(cells, self.shape[1]), axis=-1)
        grid_path = self.cell_to_world(ij)
        grid_path[0] = np.asarray(start_xy, float)
        grid_path[-1] = np.asarray(goal_xy, float)
        return self._string_pull(grid_path, avoid) if clearance <= 0 else grid_path

    def _landmarks(self, clearance: float) -> np.ndarray:
        """(K, cells) geodesic distances from `_NUM_LANDMARKS` cells of the largest navigable region, spread
        by farthest-point selection from its first cell (A*'s landmark heuristic); built once per map."""
        if clearance not in self._landmark_fields:
            graph = self._graph if clearance <= 0 else self._clearance_graph(float(clearance))
            region = np.flatnonzero((self.labels == self.largest_component()).ravel())
            fields, nearest = [], np.full(len(region), np.inf)
            landmark = region[0]
            for _ in range(min(_NUM_LANDMARKS, len(region))):
                field = csgraph.dijkstra(graph, directed=True, indices=int(landmark))
                fields.append(field)
                nearest = np.minimum(nearest, field[region])
                landmark = region[int(np.argmax(nearest))]
            self._landmark_fields[clearance] = np.array(fields)
        return self._landmark_fields[clearance]

    def _string_pull(self, path: np.ndarray, avoid=None) -> np.ndarray:
        def visible(a, b) -> bool:
            return self.line_of_sight(a, b) and (avoid is None or _segment_clears(a, b, *avoid))

        out = [path[0]]
        k = 0
        while k < len(path) - 1:
            # Farthest point still visible from path[k], by galloping then bisection.
            step, best = 1, k + 1
            while best + step < len(path) and visible(path[k], path[best + step]):
                best += step
                step *= 2
            lo, hi = best, min(best + step, len(path) - 1)
            while hi - lo > 1:
                mid = (lo + hi) // 2
                if visible(path[k], path[mid]):
                    lo = mid
                else:
                    hi = mid
            k = hi if hi != lo and visible(path[k], path[hi]) else lo
            out.append(path[k])
        return np.array(out)

    def geodesic_distance(self, start_xy, goal_xy, search: str = "dijkstra") -> float:
        """Shortest-path length in metres between two navigable points; inf if not connected. ``search``: see
        `shortest_path` (A* is faster; where paths tie, its string-pulled length may differ, by up to 10 cm on
        an 8 m path measured)."""
        if self.component(start_xy) != self.component(goal_xy) or self.component(start_xy) == 0:
            return float("inf")
        path = self.shortest_path(start_xy, goal_xy, search=search)
        return float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum())

    def sample_navigable(self, rng: np.random.Generator, component: int | None = None) -> np.ndarray:
        """A uniformly random navigable point (world x, y, metres), optionally in one component."""
        mask = self.navigable if component is None else self.labels == component
        cells = np.flatnonzero(mask.ravel())
        if cells.size == 0:
            raise ValueError(f"no navigable cell{'' if component is None else f' in component {component}'}")
        i, j = np.divmod(cells[rng.integers(cells.size)], self.shape[1])
        jitter = rng.uniform(-0.5, 0.5, size=2) * 0.5 * self.resolution  # stay inside the cell
        return self.cell_to_world(np.array([i, j])) + jitter

    # ----------------------------------------------------------------------------------------------
    # Storage
    def save(self, path: str | Path) -> None:
        np.savez_compressed(path, free=np.packbits(self.free), shape=np.array(self.shape),
                            origin=self.origin, resolution=self.resolution, robot_radius=self.robot_radius)

    @classmethod
    def load(cls, path: str | Path) -> "NavMap":
        with np.load(path) as f:
            shape = tuple(int(s) for s in f["shape"])
            free = np.unpackbits(f["free"])[: shape[0] * shape[1]].reshape(shape).astype(bool)
            return cls(free=free, origin=f["origin"], resolution=float(f["resolution"]),
                       robot_radius=float(f["robot_radius"]))
