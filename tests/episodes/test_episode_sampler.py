"""The PointNav-style episode sampler: determinism, the geodesic rules, people per area class."""

import re

import numpy as np
import pytest

from mjsocial.asset.navmap import NavMap
from mjsocial.constants import HUMAN_RADIUS
from mjsocial.episodes import (
    EpisodeParams,
    EpisodeSamplingError,
    sample_episodes,
    stable_hash,
    validate_episodes,
    write_episode_file,
)


def test_same_seed_same_episodes_and_bytes(tmp_path, two_rooms):
    a = sample_episodes(two_rooms, "two_rooms", "medium", 6, seed=11, floor_height=0.3)
    b = sample_episodes(two_rooms, "two_rooms", "medium", 6, seed=11, floor_height=0.3)
    assert a == b
    assert write_episode_file(tmp_path / "a.json.gz", a).read_bytes() == \
        write_episode_file(tmp_path / "b.json.gz", b).read_bytes()
    assert [e.episode_id for e in a] == [f"two_rooms_{k:04d}" for k in range(6)]
    assert sample_episodes(two_rooms, "two_rooms", "medium", 6, seed=12, floor_height=0.3) != a
    other_scene = sample_episodes(two_rooms, "two_rooms_b", "medium", 6, seed=11, floor_height=0.3)
    assert [e.start_position.tolist() for e in other_scene] != [e.start_position.tolist() for e in a]


def test_stable_hash_does_not_depend_on_the_process():
    assert stable_hash("two_rooms") == 3277686746346606852  # changing it would change every sampled dataset


@pytest.mark.parametrize("navmap_name", ["two_rooms", "l_corridor"])
def test_geodesic_range_and_strict_ratio(request, navmap_name):
    navmap = request.getfixturevalue(navmap_name)
    params = EpisodeParams(min_geodesic=2.0, max_geodesic=9.0, strict_ratio=True)
    episodes = sample_episodes(navmap, navmap_name, "small", 15, seed=0, floor_height=0.0, params=params)
    for e in episodes:
        assert 2.0 <= e.geodesic_distance <= 9.0
        assert e.geodesic_distance == navmap.geodesic_distance(e.start_position[:2], e.goal_position[:2])
        assert e.geodesic_distance / np.linalg.norm(e.start_position - e.goal_position) >= 1.1
        assert e.goal_radius == 0.2


def test_habitat_ratio_rule_lets_a_few_straight_episodes_through(two_rooms):
    episodes = sample_episodes(two_rooms, "two_rooms", "small", 40, seed=5, floor_height=0.0)
    ratios = [e.geodesic_distance / np.linalg.norm(e.start_position - e.goal_position) for e in episodes]
    assert all(1.5 <= e.geodesic_distance <= 12.0 for e in episodes)
    assert 0 < sum(r < 1.1 for r in ratios) < len(ratios) // 2


def test_people_per_area_class_and_spacing(l_corridor):
    counts = {}
    for area_class in ("small", "medium", "large"):
        episodes = sample_episodes(l_corridor, "l_corridor", area_class, 12, seed=1, floor_height=0.0)
        counts[area_class] = {e.num_humans for e in episodes}
        for e in episodes:
            for i, h in enumerate(e.humans):
                assert np.linalg.norm(h.start_position - e.start_position) >= 1.5
                assert h.waypoints.shape == (3, 3)
                points = np.vstack([h.start_position, h.waypoints])
                assert np.all(np.linalg.norm(np.diff(points, axis=0), axis=1) >= 2.0)
                for other in e.humans[:i]:
                    assert np.linalg.norm(h.start_position - other.start_position) >= 2 * HUMAN_RADIUS
    assert counts == {"small": {0, 1, 2}, "medium": {4}, "large": {6}}


def test_every_position_navigable_on_the_largest_component(islands):
    episodes = sample_episodes(islands, "islands", "large", 8, seed=2, floor_height=0.5)
    validate_episodes(episodes, islands, 0.5, "islands")
    largest = islands.largest_component()
    for e in episodes:
        points = [e.start_position, e.goal_position] + [p for h in e.humans for p in [h.start_position, *h.waypoints]]
        assert all(p[2] == 0.5 and islands.component(p[:2]) == largest for p in points)


def test_impossible_scene_says_why(two_rooms):
    # 8.5 m at most between two points: 9 m passes the bound (12.38 m, twice the reach from the middle) and fails
    params = EpisodeParams(min_geodesic=9.0, max_geodesic=40.0, max_tries=20)
    with pytest.raises(EpisodeSamplingError, match=r"'two_rooms'.*20 tries.*geodesic out of range: 200"):
        sample_episodes(two_rooms, "two_rooms", "small", 1, seed=0, floor_height=0.0, params=params)
    params = EpisodeParams(min_geodesic=30.0, max_geodesic=40.0, max_tries=20)   # refused before any try
    with pytest.raises(EpisodeSamplingError, match=r"'two_rooms': too small for episodes: .*24\.25 m².* no two "
                                                   r"points more than 12\.38 m apart.*min_geodesic = 30\.0 m"):
        sample_episodes(two_rooms, "two_rooms", "small", 1, seed=0, floor_height=0.0, params=params)
    with pytest.raises(ValueError, match="area_class"):
        sample_episodes(two_rooms, "two_rooms", "huge", 1, seed=0, floor_height=0.0)


def test_people_keep_a_persons_clearance_from_walls(two_rooms):
    """Every person's start and waypoints are at least a person's radius from blocked floor (less the
    half-diagonal of a cell, the grid's precision), though the navmap is inflated by the robot's 0.25 m."""
    from scipy.spatial import cKDTree

    episodes = sample_episodes(two_rooms, "two_rooms", "large", 20, seed=3, floor_height=0.0)
    points = np.array([p[:2] for e in episodes for h in e.humans for p in [h.start_position, *h.waypoints]])
    blocked = cKDTree(two_rooms.cell_to_world(np.argwhere(~two_rooms.free)))
    assert blocked.query(points)[0].min() >= HUMAN_RADIUS - 0.5 * np.sqrt(2) * two_rooms.resolution


def test_people_face_their_first_waypoint_and_robots_any_way(two_rooms):
    for episode in sample_episodes(two_rooms, "two_rooms", "large", 5, seed=3, floor_height=0.0):
        for human in episode.humans:
            dx, dy = (human.waypoints[0] - human.start_position)[:2]
            assert human.start_yaw == pytest.approx(np.arctan2(dy, dx), abs=1e-12)
    yaws = np.array([e.start_yaw for e in sample_episodes(two_rooms, "two_rooms", "small", 40, seed=5,
                                                          floor_height=0.0)])
    assert 0.25 < np.mean(yaws < 0) < 0.75          # drawn over the whole circle, not half of it


def _small_maps():
    """Free floor (5 cm cells) from 0.8 to 2.2 m across: squares, oblongs, an L and a U, each just under or over
    what one episode needs (the robot's centre keeps 0.25 m from the edges)."""
    maps = {}
    for side in (0.8, 1.2, 1.4, 1.5, 1.6, 1.8, 2.2):
        n = int(round(side / 0.05))
        maps[f"square {side} m"] = np.pad(np.ones((n, n), bool), 2)
    maps["oblong 1.2 x 1.9 m"] = np.pad(np.ones((24, 38), bool), 2)
    maps["oblong 1.2 x 2.1 m"] = np.pad(np.ones((24, 42), bool), 2)
    ell = np.zeros((30, 30), bool)
    ell[:12, :], ell[:, :12] = True, True
    maps["L 1.5 m legs 0.6 m wide"] = np.pad(ell, 2)
    u = np.zeros((24, 24), bool)
    u[:, :11], u[:, 13:], u[:11, :] = True, True, True     # a U round a 0.1 m wall 0.65 m long
    maps["U 1.2 m"] = np.pad(u, 2)
    return maps


@pytest.mark.parametrize("name", _small_maps())
def test_a_scene_too_small_for_any_episode_is_refused_at_once_and_no_other(name):
    """A 1.4 m closet was found unable to hold an episode only after 2000 goals of 10 starts each. Exactness,
    against every pair of cells: refused exactly when no pair passes the sampler's own first test (grid distance
    plus a cell >= min_geodesic), the bound (twice the reach from the middle) tight enough on all of these."""
    from scipy.sparse import csgraph

    from mjsocial.episodes import check_room_for_episodes

    navmap = NavMap(free=_small_maps()[name], origin=(0.0, 0.0), resolution=0.05, robot_radius=0.25)
    params = EpisodeParams()
    cells = np.flatnonzero(navmap.labels.ravel() == navmap.largest_component())
    farthest = csgraph.dijkstra(navmap._graph, indices=cells)[:, cells].max() if cells.size else 0.0
    possible = farthest + navmap.resolution >= params.min_geodesic
    if possible:
        check_room_for_episodes(navmap, name)
        if name == "square 2.2 m":   # the others are served seldom: their only far pairs lie corner to corner
            [episode] = sample_episodes(navmap, name, "small", 1, seed=0, floor_height=0.0)
            assert episode.geodesic_distance >= params.min_geodesic
    else:
        area = navmap.component_areas()[navmap.largest_component()] if cells.size else 0.0
        for refuse in (lambda: check_room_for_episodes(navmap, name),
                       lambda: sample_episodes(navmap, name, "small", 1, seed=0, floor_height=0.0)):
            with pytest.raises(EpisodeSamplingError, match=rf"'{re.escape(name)}': too small for episodes: .*"
                                                           rf"\({area:.2f} m² where the robot's centre fits.*"
                                                           r"min_geodesic = 1\.5 m apart"):
                refuse()


@pytest.mark.parametrize("field, value", [("retries_per_goal", 0), ("max_tries", 0), ("waypoints_per_human", 2.5),
                                          ("goal_radius", -1.0), ("goal_radius", 0.0),
                                          ("min_geodesic_to_euclid_ratio", float("nan")),
                                          ("min_human_separation", -0.1), ("human_clearance", float("inf")),
                                          ("max_geodesic", "12"), ("strict_ratio", 1)])
def test_bad_episode_params_are_refused_naming_the_field(field, value):
    """retries_per_goal=0 gave 'rejections: none', waypoints_per_human=2.5 a bare TypeError, a negative
    goal_radius an error later in Episode, a NaN ratio or a negative separation was used as given."""
    with pytest.raises(ValueError, match=rf"EpisodeParams\.{field} must be"):
        EpisodeParams(**{field: value})
