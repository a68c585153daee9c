"""Hand-made episode records for the metric tests."""

import numpy as np

from mjsocial.metrics import EpisodeRecord

GOAL = np.array([5.0, 0.0])


def record_from_path(positions, *, stop_at_end=True, **fields):
    """An EpisodeRecord along ``positions`` (T+1, 2) towards GOAL with a shortest path of 5 m, in open space
    (geodesic = Euclidean), no humans, no contact, STOP as the last action; ``fields`` override any field."""
    positions = np.asarray(positions, dtype=float)
    steps = len(positions) - 1
    euclidean = np.linalg.norm(positions - GOAL, axis=1)
    stop = np.zeros(steps, dtype=bool)
    stop[-1:] = stop_at_end
    record = dict(
        robot_positions=positions,
        robot_yaws=np.zeros(steps + 1),
        actions=np.ones(steps, dtype=int),
        human_distances=np.zeros((steps, 0)),
        human_collisions=np.zeros(steps, bool),
        static_collisions=np.zeros(steps, bool),
        geodesic_to_goal=euclidean,
        euclidean_to_goal=euclidean,
        stop_called=stop,
        shortest_path_length=5.0,
    )
    record.update(fields)
    return EpisodeRecord(**record)


def straight_line(end_x=5.0, steps=20):
    """Positions from the origin along +x to (end_x, 0) in ``steps`` equal steps."""
    return np.stack([np.linspace(0.0, end_x, steps + 1), np.zeros(steps + 1)], axis=1)
