"""Static obstacles for ORCA, preprocessed once as RVO2's ``addObstacle`` + ``processObstacles`` do.

An obstacle is a simple polygon given by its vertices in counter-clockwise order (x, y in metres, MuJoCo
world frame); a two-vertex polygon is a line segment, seen from both sides. Each vertex ``v`` starts the
directed edge ``v -> next[v]``; the polygon's inside lies to the left of its edges.

Like RVO2, building the set also builds RVO2's obstacle k-d tree, which splits edges that straddle a
splitting line into collinear pieces (new vertices, flagged convex). ORCA works on those pieces, so we keep
them: they change the ORCA lines a little, and exact equivalence with RVO2 needs them. Neighbour lookup is a
vectorised distance test over all edges instead of a tree walk; the tree is only used to order neighbours at
equal distance as RVO2's walk visits them.

Algorithm and constants from RVO2 2.0.x (J. van den Berg, S. J. Guy, J. Snape, M. C. Lin, D. Manocha;
Apache-2.0): ``RVOSimulator::addObstacle``, ``KdTree::buildObstacleTreeRecursive``,
``KdTree::queryObstacleTreeRecursive`` and ``Agent::insertObstacleNeighbor``.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

RVO_EPSILON = 1e-5  # RVO2's tolerance on determinants (m²) and on near-parallel lines


def _det(u, v):
    """RVO2's ``det``: the 2-D cross product u.x v.y - u.y v.x."""
    return u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0]


def _left_of(a, b, c):
    """RVO2's ``leftOf(a, b, c)``: > 0 where c lies left of the directed line a -> b (units m²)."""
    return _det(a - c, b - a)


def _check_polygon(index: int, polygon) -> np.ndarray:
    vertices = np.asarray(polygon, dtype=float)
    where = f"obstacles[{index}]"
    if vertices.ndim != 2 or vertices.shape[1] != 2 or vertices.shape[0] < 2:
        raise ValueError(f"{where} must be an (M, 2) vertex array with M >= 2, got shape {vertices.shape}")
    if not np.all(np.isfinite(vertices)):
        raise ValueError(f"{where} has non-finite vertices: {vertices.tolist()}")
    edges = np.roll(vertices, -1, axis=0) - vertices
    if np.any(np.hypot(edges[:, 0], edges[:, 1]) == 0.0):
        raise ValueError(f"{where} has repeated consecutive vertices: {vertices.tolist()}")
    if len(vertices) > 2:
        doubled_area = np.sum(vertices[:, 0] * edges[:, 1] - vertices[:, 1] * edges[:, 0])
        if doubled_area <= 0.0:
            raise ValueError(f"{where} must be counter-clockwise (signed area {0.5 * doubled_area:.6g} m² <= 0)")
    return vertices


class ObstacleSet:
    """Linked obstacle vertices plus RVO2's obstacle k-d tree. Build with :meth:`from_polygons`.

    Attributes (V vertices, split pieces included; vertex ``v`` starts edge ``v -> next[v]``):
      points: (V, 2) vertex positions, m.
      next, previous: (V,) indices of the neighbouring vertices along the polygon.
      directions: (V, 2) unit direction of edge ``v``.
      convex: (V,) whether the polygon is convex at vertex ``v`` (always true for segments and split points).
      tree_path: per vertex, its k-d tree ancestors as ``(ancestor vertex, 0 if in its left subtree else 1)``.
    The same data is also kept as lists of plain floats (``point_list``, ...), which the per-agent ORCA code
    reads one vertex at a time, faster than from numpy.
    """

    def __init__(self, points, next, previous, directions, convex, tree_path):
        self.points = np.asarray(points, dtype=float).reshape(-1, 2)
        self.next = np.asarray(next, dtype=int)
        self.previous = np.asarray(previous, dtype=int)
        self.directions = np.asarray(directions, dtype=float).reshape(-1, 2)
        self.convex = np.asarray(convex, dtype=bool)
        self.tree_path = tuple(tree_path)
        self.point_list = [tuple(p) for p in self.points.tolist()]
        self.direction_list = [tuple(d) for d in self.directions.tolist()]
        self.next_list = self.next.tolist()
        self.previous_list = self.previous.tolist()
        self.convex_list = self.convex.tolist()
        self._start, self._end = self.points, self.points[self.next]
        self._vector = self._end - self._start
        self._length_sq = np.sum(self._vector**2, axis=1)

    def __len__(self) -> int:
        """Number of edges (= vertices), split pieces included."""
        return len(self.points)

    @classmethod
    def from_polygons(cls, polygons: Sequence) -> ObstacleSet:
        """Preprocess ``polygons``, a sequence of (M, 2) counter-clockwise vertex arrays in metres.

        Raises ValueError naming the polygon if one has fewer than 2 vertices, non-finite or repeated
        consecutive vertices, or (for M >= 3) is not counter-clockwise.
        """
        points, nxt, prev, directions, convex = [], [], [], [], []
        for index, polygon in enumerate(polygons):
            vertices = _check_polygon(index, polygon)
            m, first = len(vertices), len(points)
            for i in range(m):
                before, here, after = vertices[i - 1], vertices[i], vertices[(i + 1) % m]
                points.append(here.tolist())
                nxt.append(first + (i + 1) % m)
                prev.append(first + (i - 1) % m)
                edge = after - here
                directions.append((edge / np.sqrt(edge @ edge)).tolist())
                convex.append(m == 2 or bool(_left_of(before, here, after) >= 0.0))
        ids = list(range(len(points)))
        paths: dict[int, tuple] = {}
        _build_tree(points, nxt, prev, directions, convex, ids, (), paths)
        return cls(points, nxt, prev, directions, convex, [paths[v] for v in range(len(points))])

    def neighbours(self, positions: np.ndarray, range_sq: np.ndarray) -> list[list[int]]:
        """Edges near each agent, in RVO2's order.

        Args:
          positions: (N, 2) agent positions, m.
          range_sq: (N,) squared search range per agent, m² (RVO2: ``(time_horizon_obst * max_speed +
            radius)²``).

        Returns:
          Per agent, the edges (their start vertex) that the agent sees from outside (strictly right of the
          edge's line) at squared distance ``< range_sq``, sorted by distance; ties in RVO2's tree order.
        """
        (sx, sy), (ex, ey), (dx, dy) = self._start.T, self._end.T, self._vector.T  # (E,) each
        px, py = positions[:, :1], positions[:, 1:]  # (N, 1)
        side = (sx - px) * dy - (sy - py) * dx  # RVO2's leftOf(start, end, position), (N, E)
        ps_x, ps_y, pe_x, pe_y = px - sx, py - sy, px - ex, py - ey
        r = (ps_x * dx + ps_y * dy) / self._length_sq
        dist_sq = np.where(
            r < 0.0,
            ps_x**2 + ps_y**2,
            np.where(r > 1.0, pe_x**2 + pe_y**2, (ps_x - r * dx) ** 2 + (ps_y - r * dy) ** 2),
        )
        agent, edge = np.nonzero((side < 0.0) & (dist_sq < range_sq[:, None]))
        distance = dist_sq[agent, edge]
        order = np.lexsort((distance, agent))  # stable: by agent, then distance
        agent, edge, distance = agent[order], edge[order], distance[order]
        bounds = np.cumsum(np.bincount(agent, minlength=len(positions))).tolist()
        result = [edge[a:b].tolist() for a, b in zip([0, *bounds[:-1]], bounds)]
        # Edges at exactly the same distance (those meeting at the nearest vertex): RVO2 keeps them in the
        # order its tree walk meets them, near side of each splitting line first.
        for i in np.unique(agent[1:][(distance[1:] == distance[:-1]) & (agent[1:] == agent[:-1])]).tolist():
            near_is_left = (side[i] >= 0.0).tolist()
            edges, d = result[i], dist_sq[i, result[i]].tolist()
            first = 0
            for last in range(1, len(d) + 1):
                if last < len(d) and d[last] == d[first]:
                    continue
                if last - first > 1:
                    edges[first:last] = sorted(edges[first:last], key=lambda v: self._visit_key(v, near_is_left))
                first = last
        return result

    def _visit_key(self, vertex: int, near_is_left: list[bool]) -> tuple[int, ...]:
        """Sort key of ``vertex`` in RVO2's tree walk: near subtree (0), the node (1), far subtree (2)."""
        key = [0 if (side == 0) == near_is_left[ancestor] else 2 for ancestor, side in self.tree_path[vertex]]
        return (*key, 1)


def _build_tree(points, nxt, prev, directions, convex, ids, path, paths) -> None:
    """RVO2's ``buildObstacleTreeRecursive``: pick the edge whose line splits ``ids`` most evenly, split the
    edges that straddle it (appending the new vertices to the lists), recurse left then right. Records each
    vertex's ancestor path in ``paths``."""
    if not ids:
        return
    start = np.array([points[i] for i in ids])
    end = np.array([points[nxt[i]] for i in ids])
    # [i, j]: where edge j's endpoints lie relative to edge i's line.
    start_side = _left_of(start[:, None], end[:, None], start[None, :])
    end_side = _left_of(start[:, None], end[:, None], end[None, :])
    is_left = (start_side >= -RVO_EPSILON) & (end_side >= -RVO_EPSILON)
    is_right = ~is_left & (start_side <= RVO_EPSILON) & (end_side <= RVO_EPSILON)
    off_diagonal = ~np.eye(len(ids), dtype=bool)
    left_size = np.sum(~is_right & off_diagonal, axis=1)
    right_size = np.sum(~is_left & off_diagonal, axis=1)
    larger, smaller = np.maximum(left_size, right_size), np.minimum(left_size, right_size)
    best = int(np.argmin(larger * (len(ids) + 1) + smaller))  # first of the lexicographic minima

    node = ids[best]
    a, b = np.array(points[node]), np.array(points[nxt[node]])
    left_ids, right_ids = [], []
    for j, other in enumerate(ids):
        if j == best:
            continue
        if is_left[best, j]:
            left_ids.append(other)
        elif is_right[best, j]:
            right_ids.append(other)
        else:
            after = nxt[other]
            p1, p2 = np.array(points[other]), np.array(points[after])
            t = _det(b - a, p1 - a) / _det(b - a, p1 - p2)
            piece = len(points)
            points.append((p1 + t * (p2 - p1)).tolist())
            directions.append(directions[other])
            convex.append(True)
            nxt.append(after)
            prev.append(other)
            nxt[other] = piece
            prev[after] = piece
            if start_side[best, j] > 0.0:
                left_ids.append(other)
                right_ids.append(piece)
            else:
                right_ids.append(other)
                left_ids.append(piece)
    paths[node] = path
    _build_tree(points, nxt, prev, directions, convex, left_ids, (*path, (node, 0)), paths)
    _build_tree(points, nxt, prev, directions, convex, right_ids, (*path, (node, 1)), paths)
