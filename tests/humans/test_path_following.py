"""The compiled path-following geometry people walk with (mjsocial.humans.path_following)."""

import math

import numpy as np
import pytest

from mjsocial.humans import path_following as pf

L_PATH = np.array([[1.0, 0.0], [1.0, 2.0], [3.0, 2.0]])  # 1 m, 2 m and 2 m legs from the origin


def test_walk_rounds_corners_and_stops_at_the_end():
    start = np.zeros(2)
    point, corner = pf.walk(start, L_PATH, 0, 0.5)
    assert np.allclose(point, [0.5, 0.0]) and corner == 0
    point, corner = pf.walk(start, L_PATH, 0, 2.0)          # past the first corner
    assert np.allclose(point, [1.0, 1.0]) and corner == 1
    point, corner = pf.walk(start, L_PATH, 0, 10.0)         # beyond the end
    assert np.allclose(point, L_PATH[-1]) and corner == len(L_PATH)


def test_advance_and_remaining_length():
    assert pf.advance(np.array([0.95, 0.0]), L_PATH, 0, 0.1) == 1     # the corner is within tolerance
    assert pf.advance(np.array([0.5, 0.0]), L_PATH, 0, 0.1) == 0
    assert pf.advance(np.array([2.95, 2.0]), L_PATH, 2, 0.1) == len(L_PATH)  # arrived
    assert pf.remaining_length(np.zeros(2), L_PATH, 0) == pytest.approx(5.0)
    assert pf.remaining_length(np.array([1.0, 1.0]), L_PATH, 1) == pytest.approx(3.0)


def test_walk_ahead_pauses_then_walks_and_stops_at_the_end():
    out = np.full((6, 2), np.nan)
    filled, position, pause_left = pf.walk_ahead(np.zeros(2), L_PATH, 0, 0.5, 1.0, 0.1, 0.25, out, 0)
    # 0.5 s of pause = 2 steps standing, then 1 m per step: (1, 0), (1, 1), (1, 2), (2, 2), (3, 2) = end.
    assert filled == 6 and pause_left <= 0
    assert np.allclose(out, [[0, 0], [0, 0], [1, 0], [1, 1], [1, 2], [2, 2]])
    out = np.full((9, 2), np.nan)
    filled, position, _ = pf.walk_ahead(np.zeros(2), L_PATH, 0, 0.0, 1.0, 0.1, 0.25, out, 0)
    assert filled == 5 and np.allclose(position, L_PATH[-1]) and np.isnan(out[5:]).all()


def test_packed_kernels_equal_one_person_at_a_time():
    rng = np.random.default_rng(0)
    paths = [np.cumsum(rng.normal(0, 1, size=(int(rng.integers(1, 6)), 2)), axis=0) for _ in range(5)]
    corners, offsets = pf.pack(paths)
    positions = rng.normal(0, 1, size=(5, 2))
    corner = np.array([0, 0, 1, 0, 0]) % np.array([len(p) for p in paths])
    steps = rng.uniform(0.2, 0.3, 5)
    walking = np.array([True, True, False, True, True])
    targets, after = pf.walk_all(positions, corners, offsets, corner, steps, walking)
    for i, path in enumerate(paths):
        if walking[i]:
            target, c = pf.walk(positions[i], path, corner[i], steps[i])
            assert np.array_equal(targets[i], target) and after[i] == c
        else:
            assert np.array_equal(targets[i], positions[i]) and after[i] == corner[i]
    plan = np.empty((5, 4, 2))
    filled = pf.walk_ahead_all(positions, corners, offsets, corner, np.zeros(5), steps, 0.1, 0.25, plan)
    for i, path in enumerate(paths):
        alone = np.empty((4, 2))
        k, _, _ = pf.walk_ahead(positions[i], path, corner[i], 0.0, steps[i], 0.1, 0.25, alone, 0)
        assert filled[i] == k and np.array_equal(plan[i, :k], alone[:k])


def test_follow_all_reports_arrival_and_stuck():
    positions = np.array([[2.95, 2.0], [0.5, 0.0]])
    corners, offsets = pf.pack([L_PATH, L_PATH])
    corner = np.array([2, 0])
    best = np.array([math.inf, 4.5])                      # person 1 was already 4.5 m from its end
    stalled = np.array([0.0, 7.9])
    events = pf.follow_all(positions, positions.copy(), corner.copy(), corners, offsets, corner, best, stalled,
                           np.array([True, True]), 0.1, 0.25, 8.0)
    assert events.tolist() == [pf.ARRIVED, pf.STUCK]
    assert stalled[1] == pytest.approx(8.15)


def test_stall_clock_runs_until_the_path_shrinks_by_the_tolerance():
    """Only progress of at least ``tolerance`` (0.1 m) restarts the stall clock; after exactly
    ``stuck_time`` (8 s) without it the person is STUCK."""
    # All at (0.45, 0) heading for corner 0: remaining 0.55 + 2 + 2 = 4.55 m.
    positions = np.full((3, 2), [0.45, 0.0])
    corners, offsets = pf.pack([L_PATH] * 3)
    corner = np.zeros(3, dtype=np.int64)
    best = np.array([4.6, 4.7, 4.6])           # shrunk by 0.05 m (< 0.1), by 0.15 m (>= 0.1), by 0.05 m
    stalled = np.array([1.0, 1.0, 7.75])
    events = pf.follow_all(positions, positions.copy(), corner.copy(), corners, offsets, corner, best, stalled,
                           np.ones(3, dtype=bool), 0.1, 0.25, 8.0)
    assert stalled.tolist() == [1.25, 0.0, 8.0]
    assert best == pytest.approx([4.6, 4.55, 4.6])
    assert events.tolist() == [0, 0, pf.STUCK]
