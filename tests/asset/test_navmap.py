import numpy as np
import pytest

from mjsocial.asset.navmap import NavMap


def corridor_map():
    """Two 4 m x 4 m rooms side by side joined by a 1 m gap at y in [1.5, 2.5]; 5 cm cells."""
    free = np.zeros((80, 170), bool)
    free[:, :80] = True
    free[:, 90:] = True
    free[30:50, 80:90] = True
    return NavMap(free=free, origin=(0.0, 0.0), resolution=0.05, robot_radius=0.25)


def test_inflation_by_robot_radius():
    nm = corridor_map()
    assert not nm.is_navigable([0.1, 2.0])          # within 0.25 m of the map's edge
    assert nm.is_navigable([0.4, 2.0])
    assert nm.num_components == 1                   # the 1 m gap keeps a 0.5 m passage
    narrow = nm.free.copy()
    narrow[:38, 80:90] = False
    narrow[42:, 80:90] = False                      # a 0.2 m gap is closed for a 0.25 m robot
    assert NavMap(narrow, nm.origin, nm.resolution, nm.robot_radius).num_components == 2



def test_cells_touching_at_a_corner_only_are_not_connected():
    """Two navigable cells meeting at one corner: the path graph does not squeeze diagonally between two
    blocked cells, so the components must not join them either, and the geodesic is inf, not an error."""
    free = np.zeros((20, 20), bool)
    free[2:10, 2:10] = True
    free[10:18, 10:18] = True                       # meets the first square at one corner only
    nm = NavMap(free, (0.0, 0.0), 0.05, 0.0)        # radius 0: navigable = free
    assert np.array_equal(nm.navigable, free)
    a, b = [0.3, 0.3], [0.7, 0.7]
    assert nm.num_components == 2 and nm.component(a) != nm.component(b)
    assert nm.geodesic_distance(a, b) == float("inf")
    assert np.isinf(nm.distance_field(a)[tuple(nm.world_to_cell(b))])


@pytest.mark.parametrize("radius, resolution, cells", [(0.3, 0.05, 6), (0.35, 0.05, 7), (0.3, 0.1, 3), (0.25, 0.05, 5)])
def test_inflation_reaches_a_whole_number_of_cells_despite_rounding(radius, resolution, cells):
    """radius / resolution is often a hair under a whole number (0.3 / 0.05 = 5.999999999999999): the cells
    at that distance from a wall must still be blocked."""
    free = np.ones((40, 40), bool)
    free[:, :10] = False                            # a wall along the left; free from column 10 on
    nm = NavMap(free, (0.0, 0.0), resolution, radius)
    row = nm.navigable[20]
    assert not row[10 + cells - 1] and row[10 + cells]

def test_geodesic_straight_and_around_a_corner():
    nm = corridor_map()
    assert nm.geodesic_distance([1.0, 2.0], [3.0, 2.0]) == pytest.approx(2.0, abs=0.03)
    a, b = np.array([2.0, 0.5]), np.array([6.5, 0.5])
    d = nm.geodesic_distance(a, b)
    # Around the gap's corners at about (4, 1.75) and (4.5, 1.75), within the grid's precision.
    corner_a, corner_b = np.array([3.75, 1.75]), np.array([4.75, 1.75])
    expected = np.linalg.norm(corner_a - a) + 1.0 + np.linalg.norm(b - corner_b)
    assert d == pytest.approx(expected, rel=0.03)
    assert d > np.linalg.norm(b - a) + 0.5
    path = nm.shortest_path(a, b)
    assert np.allclose(path[0], a) and np.allclose(path[-1], b)
    assert all(nm.line_of_sight(p, q) for p, q in zip(path[:-1], path[1:]))


def test_distance_to_goal_is_exact_in_sight_and_never_below_the_straight_line():
    """The field alone runs between cell centres: in plain sight of the goal it read up to about a cell
    short or long (a point 0.22 m away read 0.18 m)."""
    nm = corridor_map()
    goal = np.array([6.52, 3.47])   # off its cell's centre
    field = nm.distance_field(goal)
    rng = np.random.default_rng(0)
    in_sight = behind = 0
    for _ in range(400):
        xy = nm.sample_navigable(rng)
        straight = float(np.linalg.norm(xy - goal))
        d = nm.distance_to_goal(field, xy, goal)
        if nm.line_of_sight(xy, goal):
            assert d == pytest.approx(straight, abs=1e-12)
            in_sight += 1
        else:
            assert d >= straight
            assert d == pytest.approx(nm.geodesic_distance(xy, goal), rel=0.03, abs=0.08)
            behind += 1
    assert in_sight > 20 and behind > 20
    for r in (0.17, 0.22):   # the two sides of falcon's 0.2 m, in the open
        near = goal + [r, 0.0]
        assert nm.line_of_sight(near, goal) and nm.distance_to_goal(field, near, goal) == pytest.approx(r, abs=1e-12)


def test_distance_to_goal_out_of_sight_changes_smoothly_and_is_the_field_at_cell_centres():
    """Read off the cell alone it was constant over each 5 cm cell: 1 cm steps toward the goal made no
    progress 4 times in 5, then a cell's worth at once (the progress reward in steps of 1.5 x 5 cm)."""
    nm = corridor_map()
    goal = np.array([6.5, 3.5])
    field = nm.distance_field(goal)
    # 1 cm steps straight at the gap's corner, from the far corner of the left room: the wall hides the goal,
    # and the geodesic (around that corner) falls by about a step each
    start, corner = np.array([0.5, 3.5]), np.array([3.7, 2.2])
    points = start + np.arange(0.0, 1.0, 0.01 / np.linalg.norm(corner - start))[:, None] * (corner - start)
    assert not any(nm.line_of_sight(p, goal) for p in points)
    d = np.array([nm.distance_to_goal(field, p, goal) for p in points])
    steps = -np.diff(d)
    assert (steps > 0.004).all() and steps.max() < 0.025, (steps.min(), steps.max())   # 0.0057-0.0184
    centres = 0
    for i, j in ((20, 30), (60, 12), (10, 60), (40, 20)):
        centre = nm.cell_to_world([i, j])
        assert nm.navigable[i, j]
        if not nm.line_of_sight(centre, goal):
            assert nm.distance_to_goal(field, centre, goal) == pytest.approx(field[i, j], abs=1e-12)
            centres += 1
    assert centres >= 3


def test_distance_to_goal_from_the_margin_in_sight_is_the_straight_line():
    """A robot touching a wall has its centre in the inflation margin, off the map. Measured from the field
    at the nearest cell, the goal in plain sight read the grid's 8-neighbour length, up to 8 % long: a STOP
    0.183 m from the goal read 0.208 m (a falcon failure), and the distance jumped as the robot touched a
    wall. Now it is the straight line where the way enters the map and stays on it."""
    nm = corridor_map()
    for xy, goal in (([0.2, 1.0], [3.0, 2.2]),     # 22.6 degrees off the grid's axes: 8 % long on the grid
                     ([0.24, 1.05], [0.4, 1.0])):  # 0.168 m from the goal, inside falcon's 0.2 m
        xy, goal = np.array(xy), np.array(goal)
        assert not nm.is_navigable(xy) and nm.is_navigable(goal) and not nm.line_of_sight(xy, goal)
        d = nm.distance_to_goal(nm.distance_field(goal), xy, goal)
        assert d == pytest.approx(np.linalg.norm(goal - xy), abs=1e-12)


def test_distance_to_goal_from_the_margin_out_of_sight_is_continuous_and_never_through_a_narrow_gap():
    nm = corridor_map()
    goal = np.array([6.5, 0.5])                   # in the other room: behind the wall from the left room's floor
    field = nm.distance_field(goal)
    # 5 mm steps from the floor into the margin by the wall at x = 0: the distance grows as the way back does
    xs = np.arange(0.3, 0.199, -0.005)
    d = np.array([nm.distance_to_goal(field, [x, 1.0], goal) for x in xs])
    assert not nm.is_navigable([xs[-1], 1.0]) and nm.is_navigable([xs[0], 1.0])
    assert np.all(np.abs(np.diff(d)) <= 0.005 + 1e-9), np.abs(np.diff(d)).max()
    assert d[-1] == pytest.approx(nm.distance_to_goal(field, [0.25 + 1e-9, 1.0], goal) + 0.05, abs=1e-6)
    # A 0.3 m gap between two rooms, too narrow for the robot: all margin. From its mouth the goal beyond is
    # in sight through free cells only, but not reachable: the way in may cross the margin for the robot's
    # radius at most.
    free = np.zeros((80, 170), bool)
    free[:, :80], free[:, 90:], free[37:43, 80:90] = True, True, True
    narrow = NavMap(free, (0.0, 0.0), 0.05, 0.25)
    mouth, beyond = np.array([3.95, 2.0]), np.array([5.0, 2.0])
    assert narrow.num_components == 2 and not narrow.is_navigable(mouth)
    assert narrow.distance_to_goal(narrow.distance_field(beyond), mouth, beyond) == float("inf")


def test_distance_field_agrees_with_geodesic_within_grid_error():
    nm = corridor_map()
    goal = np.array([6.5, 3.5])
    field = nm.distance_field(goal)
    for start in ([1.0, 1.0], [2.0, 3.5], [7.5, 0.5]):
        g = nm.geodesic_distance(start, goal)
        assert nm.distance_from_field(field, start) == pytest.approx(g, rel=0.03, abs=0.08)
    # Off the map: the nearest navigable cell's distance plus the offset to it (continuous at the edge).
    edge = nm.distance_from_field(field, [0.3, 2.0])
    off = nm.distance_from_field(field, [0.1, 2.0])
    assert off == pytest.approx(edge + 0.2, abs=0.06)
    assert np.isfinite(nm.distance_from_field(field, [-5.0, -5.0]))


def test_off_map_points_are_errors():
    nm = corridor_map()
    with pytest.raises(ValueError, match="not on the navigable map"):
        nm.shortest_path([0.05, 0.05], [3.0, 2.0])
    with pytest.raises(ValueError, match="goal"):
        nm.distance_field([100.0, 0.0])
    assert nm.geodesic_distance([0.05, 0.05], [3.0, 2.0]) == float("inf")


def test_unreachable_goal():
    free = np.zeros((40, 100), bool)
    free[:, :40] = True
    free[:, 60:] = True
    nm = NavMap(free, (0, 0), 0.05, 0.25)
    assert nm.geodesic_distance([1.0, 1.0], [4.0, 1.0]) == float("inf")
    with pytest.raises(ValueError, match="not reachable"):
        nm.shortest_path([1.0, 1.0], [4.0, 1.0])



def test_distance_from_a_sliver_cut_off_from_the_goal():
    """A 0.6 m patch of free space 0.3 m from a room: its cells are navigable but cannot reach the goal.
    By default the distance there is inf; snapped, it is measured from the nearest cell that can."""
    free = np.zeros((60, 60), bool)
    free[:, :40] = True                               # the room, x in [0, 2] m
    free[20:32, 46:58] = True                         # the sliver, x in [2.3, 2.9] m
    nm = NavMap(free, (0, 0), 0.05, 0.25)
    assert nm.num_components == 2
    field = nm.distance_field([1.0, 1.0])
    sliver = [2.6, 1.3]
    assert nm.is_navigable(sliver) and nm.distance_from_field(field, sliver) == float("inf")
    snapped = nm.distance_from_field(field, sliver, snap_to_reachable=True)
    room_edge = [1.725, 1.325]                        # the nearest cell centre that reaches the goal
    assert nm.is_navigable(room_edge)
    assert snapped == pytest.approx(nm.distance_from_field(field, room_edge) + (2.6 - 1.725), abs=0.03)
    inside = [1.5, 1.0]                               # reachable cells read the same either way
    assert nm.distance_from_field(field, inside, snap_to_reachable=True) == nm.distance_from_field(field, inside)


def test_sampling_is_deterministic_and_navigable():
    nm = corridor_map()
    a = [nm.sample_navigable(np.random.default_rng(7)) for _ in range(3)]
    b = [nm.sample_navigable(np.random.default_rng(7)) for _ in range(3)]
    assert np.array_equal(a, b)
    pts = np.array([nm.sample_navigable(np.random.default_rng(s)) for s in range(50)])
    assert nm.is_navigable(pts).all()


def test_save_load_round_trip(tmp_path):
    nm = corridor_map()
    nm.save(tmp_path / "nav.npz")
    back = NavMap.load(tmp_path / "nav.npz")
    assert np.array_equal(back.free, nm.free) and np.array_equal(back.navigable, nm.navigable)
    assert np.array_equal(back.origin, nm.origin) and back.resolution == nm.resolution


def test_bad_arrays():
    with pytest.raises(ValueError, match="2-D"):
        NavMap(np.zeros(5, bool), (0, 0), 0.05, 0.25)
    with pytest.raises(ValueError, match="resolution"):
        NavMap(np.zeros((5, 5), bool), (0, 0), 0.0, 0.25)


def test_nearest_navigable_and_reinflation():
    nm = corridor_map()
    assert np.array_equal(nm.nearest_navigable([2.0, 2.0]), [2.0, 2.0])   # navigable: itself
    snapped = nm.nearest_navigable([0.05, 2.0])                            # inside the 0.25 m margin
    assert nm.is_navigable(snapped) and snapped[0] == pytest.approx(0.275, abs=0.03)
    assert nm.is_navigable(nm.nearest_navigable([-3.0, -3.0]))             # off the grid
    wide = nm.with_robot_radius(0.35)
    assert wide is nm.with_robot_radius(0.35)                              # built once
    assert np.array_equal(wide.free, nm.free) and wide.navigable.sum() < nm.navigable.sum()


def _path_length(path):
    return float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum())


def _grid_cost(nm, cells):
    """Cost of a chain of flat cell indices along the navmap's grid graph (m)."""
    return sum(nm._graph[a, b] for a, b in zip(cells[:-1], cells[1:]))


def test_astar_finds_a_path_as_short_as_dijkstra():
    from scipy.sparse import csgraph

    from mjsocial.asset.navmap import _astar

    nm = corridor_map()
    rng = np.random.default_rng(0)
    for _ in range(30):
        a, b = nm.sample_navigable(rng), nm.sample_navigable(rng)
        s, g = nm._cell_index(a, "start"), nm._cell_index(b, "goal")
        cells = _astar(nm._graph.indptr, nm._graph.indices, nm._graph.data, nm.shape[1], nm.resolution,
                       nm._landmarks(0.0), s, g, np.array([0.0, 0.0, 0.0, *nm.origin]))   # avoiding nothing
        assert cells[0] == s and cells[-1] == g
        assert _grid_cost(nm, cells) == pytest.approx(csgraph.dijkstra(nm._graph, indices=g)[s], abs=1e-9)
        by_astar = nm.shortest_path(a, b, search="astar")
        assert np.allclose(by_astar[[0, -1]], [a, b])
        assert _path_length(by_astar) == pytest.approx(_path_length(nm.shortest_path(a, b)), rel=0.03)


def _closest_approach(path, point) -> float:
    """Least distance (m) from ``point`` to the polyline ``path``, sampled every 5 mm."""
    samples = np.vstack([a + np.linspace(0, 1, max(2, int(np.hypot(*(b - a)) / 0.005)))[:, None] * (b - a)
                         for a, b in zip(path[:-1], path[1:])])
    return float(np.hypot(*(samples - point).T).min())


def test_a_path_avoiding_a_disc_goes_round_it_or_fails_where_it_blocks_the_way():
    """Two 4 m rooms joined by a 1 m gap: a disc in the room is gone round; in the gap it cuts the rooms
    apart (people do not plan through a robot that stands in a doorway)."""
    nm = NavMap(free=np.ones((80, 80), bool), origin=(0.0, 0.0), resolution=0.05, robot_radius=0.25)
    a, b, robot = np.array([0.5, 2.0]), np.array([3.5, 2.0]), np.array([2.0, 2.0])
    assert _closest_approach(nm.shortest_path(a, b, search="astar"), robot) < 0.01   # straight through it
    around = nm.shortest_path(a, b, search="astar", avoid=(*robot, 0.6))
    assert np.allclose(around[[0, -1]], [a, b]) and _closest_approach(around, robot) >= 0.6
    assert 3.0 < _path_length(around) < 3.0 + 0.6 * (np.pi - 2) + 0.1   # about half round the disc
    # A start within the disc may leave it; no segment comes nearer than where it starts.
    near = nm.shortest_path([2.3, 2.0], b, search="astar", avoid=(*robot, 0.6))
    assert _closest_approach(near, robot) == pytest.approx(0.3, abs=1e-6)
    # String pulling's test of a segment: one that ends within the disc does not clear it
    from mjsocial.asset.navmap import _segment_clears

    assert not _segment_clears((0.5, 2.0), (1.9, 2.0), *robot, 0.6)
    assert _segment_clears((2.3, 2.0), (3.5, 2.0), *robot, 0.6)        # from within, leaving
    assert not _segment_clears((2.3, 2.0), (1.9, 2.0), *robot, 0.6)    # from within, nearer
    corridor = corridor_map()
    with pytest.raises(ValueError, match="not reachable .* keeping clear of"):
        corridor.shortest_path([2.0, 2.0], [6.5, 2.0], search="astar", avoid=(4.25, 2.0, 0.6))
    corridor.shortest_path([2.0, 2.0], [6.5, 2.0], search="astar")   # the way the disc closed
    for bad, match in (((4.25, 2.0), "avoid must be"), ((4.25, 2.0, 0.0), "r > 0"), ((np.nan, 2.0, 0.6), "finite")):
        with pytest.raises(ValueError, match=match):
            corridor.shortest_path([2.0, 2.0], [6.5, 2.0], search="astar", avoid=bad)
    with pytest.raises(ValueError, match="avoid needs search='astar'"):
        corridor.shortest_path([2.0, 2.0], [6.5, 2.0], avoid=(4.25, 2.0, 0.6))


def test_astar_unreachable_and_bad_search():
    free = np.zeros((40, 100), bool)
    free[:, :40] = True
    free[:, 60:] = True
    nm = NavMap(free, (0, 0), 0.05, 0.25)
    with pytest.raises(ValueError, match="not reachable"):
        nm.shortest_path([1.0, 1.0], [4.0, 1.0], search="astar")
    with pytest.raises(ValueError, match="search must be"):
        nm.shortest_path([1.0, 1.0], [1.5, 1.0], search="bfs")


def test_kept_paths_and_fields_are_not_shared_mutable_state():
    nm = corridor_map()
    a, b = [1.0, 1.0], [7.0, 3.0]
    first = nm.shortest_path(a, b)
    first[:] = 0.0                                   # the caller's copy
    assert np.allclose(nm.shortest_path(a, b)[[0, -1]], [a, b])
    field = nm.distance_field(b)
    assert nm.distance_field(b) is field             # kept
    with pytest.raises(ValueError):
        field[0, 0] = 1.0                            # read-only


def test_line_of_sight_matches_sampling_the_segment():
    nm = corridor_map()
    rng = np.random.default_rng(1)
    for _ in range(300):
        a = nm.sample_navigable(rng)
        b = a + rng.normal(0.0, 2.0, size=2)
        n = max(2, int(np.ceil(np.linalg.norm(b - a) / (0.25 * nm.resolution))) + 1)
        samples = a + np.linspace(0.0, 1.0, n)[:, None] * (b - a)
        assert nm.line_of_sight(a, b) == bool(nm.is_navigable(samples).all())


def test_diagonal_moves_pass_a_blocked_cell_when_the_other_side_is_free():
    """A diagonal step is allowed past one blocked side cell (only two blocked ones close it)."""
    free = np.ones((3, 3), bool)
    free[1, 1] = False
    nm = NavMap(free, (0, 0), 0.05, 0.0)
    assert nm.distance_field(nm.cell_to_world([0, 1]))[1, 2] == pytest.approx(np.sqrt(2) * 0.05)


def test_distance_beyond_the_top_of_a_wide_map_snaps_to_its_top_row():
    """A point above a map wider than tall: clipped to the top row (not the last column), plus the offset."""
    nm = corridor_map()
    field = nm.distance_field([6.5, 3.5])
    assert nm.distance_from_field(field, [2.0, 10.0]) == pytest.approx(
        nm.distance_from_field(field, [2.0, 3.99]) + 6.01, abs=0.01)


def test_kept_paths_are_kept_per_clearance():
    """A path planned without clearance is not handed out again for the same ends with clearance."""
    nm = corridor_map()
    a, b = [2.0, 0.5], [6.5, 0.5]
    nm.shortest_path(a, b)
    assert np.array_equal(nm.shortest_path(a, b, clearance=0.3), corridor_map().shortest_path(a, b, clearance=0.3))


def test_string_pulling_leaves_no_corner_it_could_cut():
    """Points in sight of each other give a two-point path; around a door, no waypoint sees the one after next."""
    nm = corridor_map()
    assert nm.shortest_path([1.0, 1.0], [3.0, 3.5]).shape == (2, 2)
    path = nm.shortest_path([2.0, 0.5], [6.5, 0.5])
    assert len(path) > 2 and not any(nm.line_of_sight(path[i], path[i + 2]) for i in range(len(path) - 2))
