"""The obstacle k-d tree: its flat arrays, and the neighbour query against a walk of the whole tree.

RVO2's order of obstacle neighbours decides the order of the ORCA lines (tests/humans/test_orca.py compares
it with RVO2 itself); here the compiled query, which skips subtrees out of range, must find exactly what a
walk of every node finds, in the same order, also where the range ends right at an edge.
"""

import numpy as np
import pytest

from mjsocial.asset.scene_asset import SceneAsset
from mjsocial.humans.obstacles import ObstacleSet
from mjsocial.humans.walls import wall_polygons
from mjsocial.paths import assets_dir

SCENES = assets_dir() / "splits" / "scenes"


def _boxes_and_segments(rng, count):
    """Random obstacles: boxes on a 0.5 m grid (collinear edges, shared corners) and segments, in metres."""
    polygons = []
    for _ in range(count):
        low = np.round(rng.uniform(-4, 4, 2) * 2) / 2
        if rng.uniform() < 0.6:
            high = low + rng.integers(1, 4, 2) / 2
            polygons.append(np.array([low, [high[0], low[1]], high, [low[0], high[1]]]))
        else:
            polygons.append(low + rng.uniform(-1.5, 1.5, (2, 2)))
    return polygons


def _full_walk(obstacles: ObstacleSet, position, range_sq) -> list[int]:
    """RVO2's query without skipping anything: visit every node (the agent's side of each splitting line
    first), keep the edges seen from outside within range, sort by distance, ties in visit order."""
    x, y = position.tolist()
    points, nxt = obstacles.points.tolist(), obstacles.next.tolist()
    found = []

    def visit(node):
        if node < 0:
            return
        (start_x, start_y), (end_x, end_y) = points[node], points[nxt[node]]
        edge_x, edge_y = end_x - start_x, end_y - start_y
        side = (start_x - x) * edge_y - (start_y - y) * edge_x
        near, far = (obstacles.tree_left, obstacles.tree_right) if side >= 0.0 else (obstacles.tree_right,
                                                                                      obstacles.tree_left)
        visit(near[node])
        # RVO2's distSqPointLineSegment, in the same operations as the query (the ranges below end at edges).
        r = ((x - start_x) * edge_x + (y - start_y) * edge_y) / (edge_x * edge_x + edge_y * edge_y)
        if r < 0.0:
            dist_sq = (x - start_x) ** 2 + (y - start_y) ** 2
        elif r > 1.0:
            dist_sq = (x - end_x) ** 2 + (y - end_y) ** 2
        else:
            dist_sq = (x - start_x - r * edge_x) ** 2 + (y - start_y - r * edge_y) ** 2
        if side < 0.0 and dist_sq < range_sq:
            found.append((dist_sq, len(found), node))
        visit(far[node])

    visit(obstacles.tree_root)
    return [node for _, _, node in sorted(found)]


def _check_tree(obstacles: ObstacleSet):
    """Every vertex is one node; children are valid vertices or -1."""
    count = len(obstacles)
    seen = []
    stack = [obstacles.tree_root] if count else []
    assert count or obstacles.tree_root == -1
    while stack:
        node = stack.pop()
        seen.append(node)
        stack += [c for c in (obstacles.tree_left[node], obstacles.tree_right[node]) if c >= 0]
    assert sorted(seen) == list(range(count))


def _closest_distances_sq(obstacles: ObstacleSet, position) -> np.ndarray:
    start, end = obstacles.points, obstacles.points[obstacles.next]
    edge = end - start
    r = np.clip(np.sum((position - start) * edge, axis=1) / np.sum(edge**2, axis=1), 0.0, 1.0)
    return np.sum((position - (start + r[:, None] * edge)) ** 2, axis=1)


def test_query_finds_what_a_full_walk_finds():
    sets = [ObstacleSet.from_polygons(_boxes_and_segments(np.random.default_rng(seed), 8)) for seed in range(60)]
    sets += [ObstacleSet.from_polygons(wall_polygons(SceneAsset.load(SCENES / name).navmap))
             for name in ("val-000-small", "val-001-medium", "val-002-large")]
    rng = np.random.default_rng(0)
    checked = 0
    for obstacles in sets:
        _check_tree(obstacles)
        low, high = obstacles.points.min(axis=0) - 1.0, obstacles.points.max(axis=0) + 1.0
        positions = rng.uniform(low, high, (40, 2))
        ranges_sq = rng.uniform(0.0, 3.0, 40) ** 2
        # Ranges ending just before, at and just past an edge: where skipping a subtree could lose it.
        for k in range(20):
            d = _closest_distances_sq(obstacles, positions[k])[rng.integers(len(obstacles))]
            ranges_sq[k] = d * (1.0 + [-1e-9, 0.0, 1e-9, 1e-12][k % 4])
        found = obstacles.neighbours(positions, ranges_sq)
        for position, range_sq, edges in zip(positions, ranges_sq, found):
            assert edges == _full_walk(obstacles, position, range_sq)
            checked += bool(edges)
    assert checked > 500


def test_query_keeps_an_edge_that_the_build_tolerance_put_across_the_splitting_line():
    """The root's line is y = 0 (edge 0 -> 1); edge 2 -> 3 lies 5e-7 m below it, within RVO_EPSILON, so the
    build puts it left (above) with the rest. An agent below sees it at a distance just under its range
    while the root's line lies just beyond it: RVO2 would skip the whole left subtree and miss the edge."""
    polygons = [np.array([[-5.0, 0.0], [5.0, 0.0]]), np.array([[1.0, -5e-7], [2.0, -5e-7]])]
    obstacles = ObstacleSet.from_polygons(polygons)
    assert obstacles.tree_root == 0 and obstacles.tree_right[0] == -1
    range_sq = (1.0 - 2.5e-7) ** 2
    assert obstacles.neighbours(np.array([[1.5, -1.0]]), np.array([range_sq])) == [[2]]


@pytest.mark.parametrize("polygons", [[], [np.array([[0.0, 0.0], [1.0, 0.0]])]])
def test_small_sets(polygons):
    obstacles = ObstacleSet.from_polygons(polygons)
    _check_tree(obstacles)
    assert obstacles.neighbours(np.zeros((0, 2)), np.zeros(0)) == []
    expected = [[0]] if polygons else [[]]  # below the segment: it sees edge 0 (left to right) from outside
    assert obstacles.neighbours(np.array([[0.5, -0.5]]), np.array([1.0])) == expected


def test_convexity_flags_follow_rvo2_straight_vertices_included():
    """RVO2's ``isConvex = leftOf(previous, vertex, next) >= 0``: a vertex in the middle of a straight edge
    counts as convex, a reflex corner does not."""
    square_with_midpoint = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [2.0, 2.0], [0.0, 2.0]])
    assert ObstacleSet.from_polygons([square_with_midpoint]).convex[:5].tolist() == [True] * 5
    ell = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 1.0], [1.0, 1.0], [1.0, 2.0], [0.0, 2.0]])  # reflex at (1, 1)
    assert ObstacleSet.from_polygons([ell]).convex[:6].tolist() == [True, True, True, False, True, True]


def test_a_polygon_without_area_is_refused():
    with pytest.raises(ValueError, match=r"obstacles\[0\] must be counter-clockwise \(signed area 0"):
        ObstacleSet.from_polygons([np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]])])
    clockwise_square = np.array([[0.0, 0.0], [0.0, 2.0], [2.0, 2.0], [2.0, 0.0]])       # 2 m x 2 m
    with pytest.raises(ValueError, match=r"obstacles\[1\] must be counter-clockwise \(signed area -4 m"):
        ObstacleSet.from_polygons([np.array([[0.0, 0.0], [1.0, 0.0]]), clockwise_square])
