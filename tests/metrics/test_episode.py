"""Per-episode metrics on hand-made trajectories."""

import math

import numpy as np
import pytest
from metric_records import GOAL, record_from_path, straight_line

from mjsocial.metrics import episode_metrics, get_protocol
from mjsocial.metrics.episode import METRIC_NAMES, jerk_magnitudes

ROBOSENSE, FALCON = get_protocol("robosense"), get_protocol("falcon")


@pytest.mark.parametrize("protocol", [ROBOSENSE, FALCON])
def test_straight_line_success_has_spl_one(protocol):
    metrics = episode_metrics(record_from_path(straight_line()), protocol)
    assert metrics["success"] == 1.0
    assert metrics["spl"] == pytest.approx(1.0)
    assert metrics["path_length"] == pytest.approx(5.0)
    assert metrics["psc"] == 1.0                         # no humans
    assert metrics["total"] == pytest.approx(1.0)
    assert metrics["human_collision"] == 0.0 and metrics["time_to_collision"] is None
    assert metrics["min_human_distance"] is None
    assert metrics["timeout"] == 0.0 and metrics["episode_length"] == 20
    assert tuple(metrics) == METRIC_NAMES


def test_detour_spl_is_shortest_over_travelled():
    # Up 2 m, across 5 m, down 2 m: p = 9 m against l = 5 m.
    corners = np.array([[0, 0], [0, 2], [5, 2], [5, 0]], dtype=float)
    path = np.concatenate([np.linspace(a, b, 9)[:-1] for a, b in zip(corners[:-1], corners[1:])] + [corners[-1:]])
    metrics = episode_metrics(record_from_path(path), FALCON)
    assert metrics["path_length"] == pytest.approx(9.0)
    assert metrics["spl"] == pytest.approx(5.0 / 9.0)
    assert metrics["total"] == pytest.approx(0.4 + 0.3 * 5.0 / 9.0 + 0.3)


def test_shorter_than_shortest_path_is_capped_at_one():
    record = record_from_path(straight_line(), shortest_path_length=6.0)
    assert episode_metrics(record, FALCON)["spl"] == 1.0


def test_failure_has_spl_zero():
    metrics = episode_metrics(record_from_path(straight_line(end_x=3.0)), ROBOSENSE)   # 2 m short
    assert metrics["success"] == 0.0 and metrics["spl"] == 0.0
    assert metrics["total"] == pytest.approx(0.3)


def test_no_stop_succeeds_under_robosense_not_falcon():
    record = record_from_path(straight_line(), stop_at_end=False)
    assert episode_metrics(record, ROBOSENSE)["success"] == 1.0
    assert episode_metrics(record, FALCON)["success"] == 0.0


def test_stop_between_0p2_and_1m_succeeds_only_under_robosense():
    record = record_from_path(straight_line(end_x=4.5))      # stops 0.5 m short
    assert episode_metrics(record, ROBOSENSE)["success"] == 1.0
    assert episode_metrics(record, FALCON)["success"] == 0.0


def test_falcon_uses_geodesic_robosense_euclidean():
    # 0.1 m from the goal through a wall, 3 m around it.
    path = straight_line(end_x=4.9)
    geodesic = np.linalg.norm(path - GOAL, axis=1)
    geodesic[-1] = 3.0
    record = record_from_path(path, geodesic_to_goal=geodesic)
    assert episode_metrics(record, ROBOSENSE)["success"] == 1.0
    assert episode_metrics(record, FALCON)["success"] == 0.0


def test_success_uses_the_final_distance_not_the_closest():
    """Passing close to the goal does not count: the robot must still be close at the end."""
    out = np.stack([np.linspace(0.0, 4.5, 10), np.zeros(10)], axis=1)          # to 0.5 m from the goal
    back = np.stack([np.linspace(4.5, 2.0, 6)[1:], np.zeros(5)], axis=1)       # and back to 3 m away
    path = np.concatenate([out, back])
    record = record_from_path(path, stop_at_end=False)
    assert record.euclidean_to_goal.min() == pytest.approx(0.5)
    assert record.euclidean_to_goal[-1] == pytest.approx(3.0)
    assert episode_metrics(record, ROBOSENSE)["success"] == 0.0
    # Falcon: within 0.2 m on the way, STOP at the end 3 m away.
    via_goal = np.concatenate([straight_line(end_x=4.9, steps=10), back])
    assert episode_metrics(record_from_path(via_goal), FALCON)["success"] == 0.0
    assert episode_metrics(record_from_path(via_goal[:11]), FALCON)["success"] == 1.0   # stopping there does


def test_stop_earlier_in_the_episode_does_not_count():
    record = record_from_path(straight_line(), stop_at_end=False)
    record.stop_called[3] = True
    assert episode_metrics(record, FALCON)["success"] == 0.0


def test_psc_counts_steps_with_every_human_beyond_the_threshold():
    steps = 10
    distances = np.full((steps, 2), 5.0)
    distances[0, 0] = 0.4       # inside both thresholds
    distances[1, 1] = 1.02      # inside robosense's 1.05 m only
    distances[2, :] = 0.9       # both humans, inside both: one step
    distances[3, 0] = 1.05      # exactly at robosense's threshold: compliant there
    distances[4, 1] = np.inf    # absent human
    record = record_from_path(straight_line(steps=steps), human_distances=distances)
    assert episode_metrics(record, ROBOSENSE)["psc"] == pytest.approx(7 / 10)
    assert episode_metrics(record, FALCON)["psc"] == pytest.approx(8 / 10)
    assert episode_metrics(record, FALCON)["min_human_distance"] == 0.4


def test_absent_humans_count_as_no_humans():
    record = record_from_path(straight_line(steps=4), human_distances=np.full((4, 3), np.inf))
    metrics = episode_metrics(record, FALCON)
    assert metrics["psc"] == 1.0 and metrics["min_human_distance"] is None


def test_human_collision_fails_and_times_the_contact():
    collisions = np.zeros(20, bool)
    collisions[[7, 19]] = True
    record = record_from_path(straight_line(), human_collisions=collisions, control_dt=0.25)
    for protocol in (ROBOSENSE, FALCON):
        metrics = episode_metrics(record, protocol)
        assert metrics["human_collision"] == 1.0 and metrics["success"] == 0.0
        assert metrics["time_to_collision"] == pytest.approx(8 * 0.25)


def test_static_collisions_and_timeout():
    static = np.zeros(20, bool)
    static[[2, 3, 11]] = True
    metrics = episode_metrics(record_from_path(straight_line(end_x=2.0), static_collisions=static,
                                               stop_at_end=False, max_steps=20), FALCON)
    assert metrics["static_collisions"] == 3 and metrics["static_collision"] == 1.0
    assert metrics["timeout"] == 1.0
    under_limit = record_from_path(straight_line(end_x=2.0), stop_at_end=False, max_steps=21)
    assert episode_metrics(under_limit, FALCON)["timeout"] == 0.0
    success_at_limit = record_from_path(straight_line(), max_steps=20)
    assert episode_metrics(success_at_limit, FALCON)["timeout"] == 0.0
    # Ended on the last allowed step by something else: not a timeout (the outcomes exclude each other).
    touched = np.zeros(20, bool)
    touched[-1] = True
    contact_at_limit = record_from_path(straight_line(end_x=2.0), stop_at_end=False, human_collisions=touched,
                                        max_steps=20)
    for protocol in (ROBOSENSE, FALCON):
        assert episode_metrics(contact_at_limit, protocol)["timeout"] == 0.0
    failed_stop_at_limit = record_from_path(straight_line(end_x=2.0), stop_at_end=True, max_steps=20)
    assert episode_metrics(failed_stop_at_limit, FALCON)["success"] == 0.0
    assert episode_metrics(failed_stop_at_limit, FALCON)["timeout"] == 0.0
    assert episode_metrics(failed_stop_at_limit, ROBOSENSE)["timeout"] == 1.0   # robosense goes on after STOP


def test_jerk_of_constant_velocity_is_zero():
    metrics = episode_metrics(record_from_path(straight_line()), FALCON)
    assert metrics["mean_jerk"] == pytest.approx(0.0, abs=1e-6)
    assert metrics["max_jerk"] == pytest.approx(0.0, abs=1e-6)


def test_jerk_of_a_cubic_is_its_third_derivative():
    # x(t) = a t^3, y(t) = b t^3 + t  =>  jerk = (6a, 6b), |jerk| = 6 sqrt(a^2 + b^2) m/s^3.
    a, b, dt = 0.02, -0.01, 0.25
    t = np.arange(13) * dt
    path = np.stack([a * t**3, b * t**3 + t], axis=1)
    np.testing.assert_allclose(jerk_magnitudes(path, dt), 6 * math.hypot(a, b), rtol=1e-9)
    metrics = episode_metrics(record_from_path(path, shortest_path_length=1.0, control_dt=dt), FALCON)
    assert metrics["mean_jerk"] == pytest.approx(6 * math.hypot(a, b))
    assert metrics["max_jerk"] == pytest.approx(6 * math.hypot(a, b))


def test_jerk_undefined_below_three_steps():
    metrics = episode_metrics(record_from_path(straight_line(steps=2)), FALCON)
    assert metrics["mean_jerk"] is None and metrics["max_jerk"] is None


@pytest.mark.parametrize("field, value, match", [
    ("human_distances", np.full((20, 1), np.nan), "human_distances"),
    ("human_distances", np.full((19, 1), 3.0), r"human_distances must have shape \(T, N\) with T=20"),
    ("human_distances", np.full((20, 1), -1.0), "human_distances"),
    ("euclidean_to_goal", np.full(21, np.inf), "euclidean_to_goal"),
    ("geodesic_to_goal", np.full(20, 1.0), r"geodesic_to_goal must have shape \(T\+1,\) with T=20"),
    ("geodesic_to_goal", np.full(21, np.nan), "geodesic_to_goal"),
    ("robot_yaws", np.zeros(20), "robot_yaws"),
    ("actions", np.zeros(21), "actions"),
    ("stop_called", np.zeros(19, bool), "stop_called"),
    ("static_collisions", np.full(20, np.nan), "static_collisions"),
    ("human_collisions", np.zeros((20, 2), bool), "human_collisions"),
    ("shortest_path_length", 0.0, "shortest_path_length"),
    ("control_dt", float("nan"), "control_dt"),
])
def test_bad_record_names_the_field(field, value, match):
    kwargs = {"human_distances": np.full((20, 1), 3.0), field: value}
    with pytest.raises(ValueError, match=match):
        record_from_path(straight_line(), **kwargs)


def test_bad_positions():
    with pytest.raises(ValueError, match="robot_positions"):
        record_from_path(np.zeros((1, 2)))
    path = straight_line()
    path[4, 1] = np.nan
    with pytest.raises(ValueError, match="robot_positions"):
        record_from_path(path)
    with pytest.raises(ValueError, match="max_steps"):
        record_from_path(straight_line(), max_steps=10)
