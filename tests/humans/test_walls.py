"""Walls as ORCA obstacles: polygons from the navmap's occupancy, their orientation, coverage and form."""

import numpy as np
import pytest
import shapely

from mjsocial.asset.navmap import NavMap
from mjsocial.humans.obstacles import ObstacleSet
from mjsocial.humans.walls import wall_polygons

RES = 0.05  # m per cell


def _navmap(free):
    return NavMap(free=free, origin=(-1.0, 2.0), resolution=RES, robot_radius=0.25)


def _cells(x0, y0, x1, y1):
    """Row/column slices of the cells covering [x0, x1] x [y0, y1] m (origin (-1, 2))."""
    return slice(round((y0 - 2.0) / RES), round((y1 - 2.0) / RES)), slice(round((x0 + 1.0) / RES),
                                                                          round((x1 + 1.0) / RES))


def _box_room_with_pillar():
    """A 4 m x 3 m room (x in [0, 4], y in [3, 6]) inside a 5 m x 4 m grid, a 0.5 m pillar in the middle."""
    free = np.zeros((80, 100), dtype=bool)
    free[_cells(0.0, 3.0, 4.0, 6.0)] = True
    free[_cells(1.75, 4.25, 2.25, 4.75)] = False
    return free


def _two_rooms():
    """Two rooms joined by a 0.9 m door in a 0.15 m wall, a T-junction stub wall, a slanted wall, a speck."""
    free = np.zeros((100, 160), dtype=bool)
    free[_cells(0.0, 3.0, 6.5, 6.5)] = True
    free[_cells(3.0, 3.0, 3.15, 6.5)] = False                # wall between the rooms
    free[_cells(3.0, 4.5, 3.15, 5.4)] = True                 # its door
    free[_cells(3.15, 5.8, 4.5, 5.95)] = False               # stub wall meeting it (a T)
    rows, cols = np.mgrid[: free.shape[0], : free.shape[1]]
    x, y = -1.0 + (cols + 0.5) * RES, 2.0 + (rows + 0.5) * RES
    free &= ~((np.abs((x - 1.0) - (y - 3.0)) < 0.1) & (x < 2.2))  # a slanted wall from the corner
    free[_cells(5.0, 4.0, 5.05, 4.05)] = False               # a one-cell speck
    return free


def _signed_area(polygon):
    x, y = polygon[:, 0], polygon[:, 1]
    return 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y)


def _check_convex_ccw(polygons):
    for polygon in polygons:
        assert _signed_area(polygon) > 0
        edge = np.roll(polygon, -1, axis=0) - polygon
        turn = edge[:, 0] * np.roll(edge, -1, axis=0)[:, 1] - edge[:, 1] * np.roll(edge, -1, axis=0)[:, 0]
        assert np.all(turn > 0), "every vertex is a strict left turn"


def test_box_room_with_pillar_gives_the_pillar_and_the_walls():
    navmap = _navmap(_box_room_with_pillar())
    polygons = wall_polygons(navmap, tolerance=0.0)  # exact: the room is axis-aligned
    _check_convex_ccw(polygons)
    corners = {(1.75, 4.25), (2.25, 4.25), (2.25, 4.75), (1.75, 4.75)}
    pillar = [p for p in polygons if {tuple(v) for v in np.round(p, 9).tolist()} == corners]
    assert len(pillar) == 1 and len(pillar[0]) == 4  # exactly the pillar's square, CCW (checked above)
    # The other pieces are the walls around the room: they cover the grid (plus its one-cell border)
    # outside the room, and nothing inside it.
    union = shapely.union_all([shapely.Polygon(p) for p in polygons])
    frame = shapely.box(-1.0 - RES, 2.0 - RES, 4.0 + RES, 6.0 + RES).difference(shapely.box(0.0, 3.0, 4.0, 6.0))
    assert union.symmetric_difference(frame.union(shapely.box(1.75, 4.25, 2.25, 4.75))).area < 1e-9
    assert sum(len(p) for p in polygons) <= 28  # the pillar and six convex wall pieces
    ObstacleSet.from_polygons(polygons)  # RVO2's preprocessing accepts them


def test_two_rooms_free_cells_outside_blocked_cells_inside():
    navmap = _navmap(_two_rooms())
    polygons = wall_polygons(navmap, tolerance=0.05)
    _check_convex_ccw(polygons)
    union = shapely.union_all([shapely.Polygon(p) for p in polygons])
    rows, cols = np.mgrid[: navmap.shape[0], : navmap.shape[1]]
    centres = navmap.cell_to_world(np.stack([rows, cols], axis=-1)).reshape(-1, 2)
    free = navmap.free.ravel()
    # Free cell centres lie outside every polygon, give or take a cell.
    assert not shapely.contains_xy(union.buffer(-RES), centres[free, 0], centres[free, 1]).any()
    # Blocked cell centres lie inside (the speck excepted: dropped), give or take the tolerance.
    speck = np.all(np.abs(centres - [5.025, 4.025]) < 1e-9, axis=1)
    inside = shapely.contains_xy(union.buffer(0.05 + 1e-9), centres[:, 0], centres[:, 1])
    assert inside[~free & ~speck].all()
    assert not inside[speck].any()
    # The slanted wall is simplified to a few straight edges, not a staircase.
    assert sum(len(p) for p in polygons) < 100
    ObstacleSet.from_polygons(polygons)


def test_pieces_tile_without_overlap_and_the_door_stays_open():
    navmap = _navmap(_two_rooms())
    polygons = [shapely.Polygon(p) for p in wall_polygons(navmap, tolerance=0.0)]
    assert sum(p.area for p in polygons) == pytest.approx(shapely.union_all(polygons).area, abs=1e-9)
    door = shapely.box(3.0, 4.5, 3.15, 5.4)
    assert all(p.intersection(door).area < 1e-12 for p in polygons)


def test_no_free_space_gives_no_obstacles_and_bad_arguments_raise():
    assert wall_polygons(_navmap(np.zeros((10, 10), dtype=bool))) == []
    with pytest.raises(ValueError, match="tolerance"):
        wall_polygons(_navmap(_box_room_with_pillar()), tolerance=-1.0)
    with pytest.raises(ValueError, match="min_area"):
        wall_polygons(_navmap(_box_room_with_pillar()), min_area=-1.0)
