"""The PointNav-style episode sampler: determinism, the geodesic rules, people per area class."""

import numpy as np
import pytest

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
    params = EpisodeParams(min_geodesic=30.0, max_geodesic=40.0, max_tries=20)
    with pytest.raises(EpisodeSamplingError, match=r"'two_rooms'.*20 tries.*geodesic out of range: 200"):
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
