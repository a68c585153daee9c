"""Static obstacles for ORCA, preprocessed once as RVO2's ``addObstacle`` + ``processObstacles`` do.

An obstacle is a simple polygon given by its vertices in counter-clockwise order (x, y in metres, MuJoCo
world frame); a two-vertex polygon is a line segment, seen from both sides. Each vertex ``v`` starts the
directed edge ``v -> next[v]``; the polygon's inside lies to the left of its edges.

Like RVO2, building the set also builds RVO2's obstacle k-d tree, which splits edges that straddle a
splitting line into collinear pieces (new vertices, flagged convex). ORCA works on those pieces, so we keep
them: they change the ORCA lines a little, and exact equivalence with RVO2 needs them. Every vertex (its
edge) is one tree node; the tree is kept as flat arrays (``tree_root``, ``tree_left``, ``tree_right``).

Neighbour lookup (:func:`query_obstacle_tree`, compiled with numba) walks the tree as RVO2's
``queryObstacleTreeRecursive`` does, the agent's side of each splitting line first, and inserts the edges in
order of distance as ``insertObstacleNeighbor`` does, so that edges at equal distance keep the walk's
order. RVO2 skips the far side of a splitting line when the line is out of range; but the build put edges
up to RVO_EPSILON (in ``leftOf`` units) across the line on its far side, so RVO2 can miss one of them at
the range's edge. We skip the far side only when it is out of range with that margin, and so find exactly
the edges that a test of every edge finds.

Algorithm and constants from RVO2 2.0.x (J. van den Berg, S. J. Guy, J. Snape, M. C. Lin, D. Manocha;
Apache-2.0): ``RVOSimulator::addObstacle``, ``KdTree::buildObstacleTreeRecursive``,
``KdTree::queryObstacleTreeRecursive`` and ``Agent::insertObstacleNeighbor``.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

import numba
import numpy as np

from mjsocial.checks import real_array

RVO_EPSILON = 1e-5  # RVO2's tolerance on determinants (m²) and on near-parallel lines


def _det(u, v):
    """RVO2's ``det``: the 2-D cross product u.x v.y - u.y v.x."""
    return u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0]


def _left_of(a, b, c):
    """RVO2's ``leftOf(a, b, c)``: > 0 where c lies left of the directed line a -> b (units m²)."""
    return _det(a - c, b - a)


def _check_polygon(index: int, polygon) -> np.ndarray:
    where = f"obstacles[{index}]"
    vertices = real_array(where, polygon)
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
      points: (V, 2) float64 vertex positions, m.
      next, previous: (V,) int64 indices of the neighbouring vertices along the polygon.
      directions: (V, 2) float64 unit direction of edge ``v``.
      convex: (V,) bool, whether the polygon is convex at vertex ``v`` (always true for segments and split
        points).
      tree_root: the vertex whose edge is the k-d tree's root (-1 when there are no obstacles).
      tree_left, tree_right: (V,) int64, the roots of node ``v``'s left subtree (edges left of the line
        through edge ``v``, or within RVO_EPSILON of it) and right subtree (the others); -1 where empty.
    All arrays are C-contiguous, as the compiled ORCA code takes them.
    """

    def __init__(self, points, next, previous, directions, convex, tree_root, tree_left, tree_right):
        self.points = np.ascontiguousarray(np.asarray(points, dtype=np.float64).reshape(-1, 2))
        self.next = np.ascontiguousarray(next, dtype=np.int64)
        self.previous = np.ascontiguousarray(previous, dtype=np.int64)
        self.directions = np.ascontiguousarray(np.asarray(directions, dtype=np.float64).reshape(-1, 2))
        self.convex = np.ascontiguousarray(convex, dtype=np.bool_)
        self.tree_root = int(tree_root)
        self.tree_left = np.ascontiguousarray(tree_left, dtype=np.int64)
        self.tree_right = np.ascontiguousarray(tree_right, dtype=np.int64)

    def __len__(self) -> int:
        """Number of edges (= vertices), split pieces included."""
        return len(self.points)

    @classmethod
    def from_polygons(cls, polygons: Sequence) -> ObstacleSet:
        """Preprocess ``polygons``, a sequence of (M, 2) counter-clockwise vertex arrays in metres.

        Raises ValueError naming the polygon if one has fewer than 2 vertices, non-finite or repeated
        consecutive vertices, or (for M >= 3) is not counter-clockwise.
        """
        if isinstance(polygons, (str, bytes)) or not isinstance(polygons, Iterable):
            raise ValueError(f"obstacles must be a sequence of (M, 2) vertex arrays, got {polygons!r:.80}")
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
        left: dict[int, int] = {}
        right: dict[int, int] = {}
        root = _build_tree(points, nxt, prev, directions, convex, list(range(len(points))), left, right)
        count = len(points)
        return cls(points, nxt, prev, directions, convex, root,
                   [left[v] for v in range(count)], [right[v] for v in range(count)])

    def neighbours(self, positions: np.ndarray, range_sq: np.ndarray) -> list[list[int]]:
        """Edges near each agent, in RVO2's order (:func:`query_obstacle_tree` for each agent).

        Args:
          positions: (N, 2) agent positions, m.
          range_sq: (N,) squared search range per agent, m² (RVO2: ``(time_horizon_obst * max_speed +
            radius)²``).

        Returns:
          Per agent, the edges (their start vertex) that the agent sees from outside (strictly right of the
          edge's line) at squared distance ``< range_sq``, sorted by distance; ties in RVO2's tree order.
        """
        positions = np.asarray(positions, dtype=np.float64).reshape(-1, 2)
        range_sq = np.asarray(range_sq, dtype=np.float64).reshape(len(positions))
        edges, dist_sq = np.empty(len(self), np.int64), np.empty(len(self))
        stack = np.empty(len(self), np.int64)
        result = []
        for (x, y), reach_sq in zip(positions.tolist(), range_sq.tolist()):
            count = query_obstacle_tree(x, y, reach_sq, self.points, self.next, self.tree_root,
                                        self.tree_left, self.tree_right, edges, dist_sq, stack)
            result.append(edges[:count].tolist())
        return result


@numba.njit(cache=True)
def query_obstacle_tree(x, y, range_sq, points, next_vertex, tree_root, tree_left, tree_right, edges, dist_sqs,
                        stack):
    """The obstacle edges near an agent at (x, y) (m) in RVO2's order: RVO2's ``queryObstacleTreeRecursive``
    with ``insertObstacleNeighbor`` (see the module docstring for which subtrees it skips).

    Finds the edges whose line has the agent strictly on its right (outside) at squared distance from the
    segment ``< range_sq`` (m²), sorted by that distance, ties in the order of the tree walk. Writes their
    start vertices to ``edges[:count]`` and squared distances to ``dist_sqs[:count]``; returns ``count``.
    ``edges``, ``dist_sqs`` and ``stack`` are scratch arrays of at least V entries (int64, float64, int64);
    ``points``, ``next_vertex`` (:attr:`ObstacleSet.next`) and ``tree_*`` as in :class:`ObstacleSet`.
    """
    count = 0
    top = 0  # stack[:top]: nodes whose near subtree is being walked, each still to visit itself
    node = tree_root
    while True:
        # Go down the agent's side of each splitting line, remembering the nodes on the way.
        while node >= 0:
            stack[top] = node
            top += 1
            node = tree_left[node] if _agent_left_of(x, y, points, next_vertex, node) >= 0.0 else tree_right[node]
        if top == 0:
            return count
        top -= 1
        node = stack[top]
        start_x, start_y = points[node, 0], points[node, 1]
        end_x, end_y = points[next_vertex[node], 0], points[next_vertex[node], 1]
        edge_x, edge_y = end_x - start_x, end_y - start_y
        length_sq = edge_x * edge_x + edge_y * edge_y
        side = (start_x - x) * edge_y - (start_y - y) * edge_x  # = _agent_left_of

        # The node's edge, if the agent sees it from outside and in range: inserted by distance, after those
        # at the same distance.
        if side < 0.0:
            # RVO2's distSqPointLineSegment.
            from_start_x, from_start_y = x - start_x, y - start_y
            r = (from_start_x * edge_x + from_start_y * edge_y) / length_sq
            if r < 0.0:
                dist_sq = from_start_x * from_start_x + from_start_y * from_start_y
            elif r > 1.0:
                dist_sq = (x - end_x) * (x - end_x) + (y - end_y) * (y - end_y)
            else:
                foot_x, foot_y = from_start_x - r * edge_x, from_start_y - r * edge_y
                dist_sq = foot_x * foot_x + foot_y * foot_y
            if dist_sq < range_sq:
                k = count
                count += 1
                while k > 0 and dist_sq < dist_sqs[k - 1]:
                    edges[k], dist_sqs[k] = edges[k - 1], dist_sqs[k - 1]
                    k -= 1
                edges[k], dist_sqs[k] = node, dist_sq

        # The far side, unless even edges RVO_EPSILON (leftOf units, m²) across the line are out of range
        # (with twice that margin, for rounding).
        gap = abs(side) - 2.0 * RVO_EPSILON
        if gap > 0.0 and gap * gap >= range_sq * length_sq:
            node = -1
        else:
            node = tree_right[node] if side >= 0.0 else tree_left[node]


@numba.njit(cache=True)
def _agent_left_of(x, y, points, next_vertex, vertex):
    """RVO2's ``leftOf(start, end, agent)`` for edge ``vertex``: > 0 where the agent at (x, y) lies left of
    the edge's line (m², |edge| times the signed distance)."""
    start_x, start_y = points[vertex, 0], points[vertex, 1]
    edge_x, edge_y = points[next_vertex[vertex], 0] - start_x, points[next_vertex[vertex], 1] - start_y
    return (start_x - x) * edge_y - (start_y - y) * edge_x


def _build_tree(points, nxt, prev, directions, convex, ids, left, right) -> int:
    """RVO2's ``buildObstacleTreeRecursive``: pick the edge whose line splits ``ids`` most evenly, split the
    edges that straddle it (appending the new vertices to the lists), recurse left then right. Returns the
    subtree's root vertex (-1 for no ``ids``) and records each node's children in ``left`` and ``right``."""
    if not ids:
        return -1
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
    left[node] = _build_tree(points, nxt, prev, directions, convex, left_ids, left, right)
    right[node] = _build_tree(points, nxt, prev, directions, convex, right_ids, left, right)
    return node
