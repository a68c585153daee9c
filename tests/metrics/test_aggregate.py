"""Aggregation: means, bootstrap intervals, Total from the means."""

import math

import numpy as np
import pytest
from metric_records import record_from_path, straight_line

from mjsocial.metrics import aggregate, episode_metrics, get_protocol, total_score
from mjsocial.metrics.aggregate import BINARY_METRICS


def _episodes(count=40, seed=1):
    """``count`` random metric dicts shaped like episode_metrics' output."""
    rng = np.random.default_rng(seed)
    episodes = []
    for _ in range(count):
        success = float(rng.random() < 0.6)
        collided = rng.random() < 0.3
        episodes.append({
            "success": success, "spl": success * rng.uniform(0.5, 1.0), "psc": rng.uniform(0.6, 1.0),
            "human_collision": float(collided), "path_length": rng.uniform(3, 12),
            "time_to_collision": rng.uniform(1, 100) if collided else None,
        })
        episodes[-1]["total"] = total_score(episodes[-1]["success"], episodes[-1]["spl"], episodes[-1]["psc"])
    return episodes


def test_means_and_intervals():
    episodes = _episodes()
    result = aggregate(episodes)
    assert result["num_episodes"] == 40 and result["num_resamples"] == 2000 and result["confidence"] == 0.95
    for name in ("success", "spl", "psc", "human_collision", "path_length"):
        summary = result["metrics"][name]
        assert summary["mean"] == pytest.approx(np.mean([e[name] for e in episodes]))
        assert summary["ci_low"] < summary["mean"] < summary["ci_high"]
        assert summary["n"] == 40


def test_total_is_computed_from_the_means():
    episodes = _episodes()
    metrics = aggregate(episodes)["metrics"]
    expected = 0.4 * metrics["success"]["mean"] + 0.3 * metrics["spl"]["mean"] + 0.3 * metrics["psc"]["mean"]
    assert metrics["total"]["mean"] == pytest.approx(expected)
    assert metrics["total"]["mean"] == pytest.approx(np.mean([e["total"] for e in episodes]))  # linear
    assert metrics["total"]["ci_low"] < metrics["total"]["mean"] < metrics["total"]["ci_high"]


def test_partially_defined_metric_averages_where_defined():
    episodes = _episodes()
    defined = [e["time_to_collision"] for e in episodes if e["time_to_collision"] is not None]
    summary = aggregate(episodes)["metrics"]["time_to_collision"]
    assert summary["n"] == len(defined)
    assert summary["mean"] == pytest.approx(np.mean(defined))
    assert summary["ci_low"] <= summary["mean"] <= summary["ci_high"]
    never = [dict(e, time_to_collision=None) for e in episodes]
    assert aggregate(never)["metrics"]["time_to_collision"] == {"mean": None, "ci_low": None, "ci_high": None,
                                                                "n": 0, "interval": "bootstrap"}


def test_a_metric_no_resample_draws_has_a_mean_and_no_interval():
    """Defined in 1 episode of 200, drawn by none of 1 resample: np.percentile of nothing used to raise."""
    episodes = [dict(e, time_to_collision=None) for e in _episodes(count=200)]
    episodes[0]["time_to_collision"] = 1.0
    summary = aggregate(episodes, num_resamples=1, seed=1)["metrics"]["time_to_collision"]
    assert summary == {"mean": 1.0, "ci_low": None, "ci_high": None, "n": 1, "interval": "bootstrap"}


def test_deterministic_for_a_seed():
    episodes = _episodes()
    assert aggregate(episodes, seed=3) == aggregate(episodes, seed=3)
    assert aggregate(episodes, seed=3)["metrics"]["spl"] != aggregate(episodes, seed=4)["metrics"]["spl"]


def test_single_episode_interval():
    """One episode: a bootstrap interval is degenerate (every resample is that episode); a rate's Wilson
    interval is not (1 success of 1: [0.2065, 1])."""
    metrics = episode_metrics(record_from_path(straight_line()), get_protocol("robosense"))
    result = aggregate([metrics])
    for name, summary in result["metrics"].items():
        if summary["mean"] is not None and name not in BINARY_METRICS:
            assert summary["interval"] == "bootstrap"
            assert summary["ci_low"] == summary["mean"] == summary["ci_high"], name
    assert result["metrics"]["success"]["mean"] == 1.0 and result["metrics"]["human_collision"]["mean"] == 0.0
    assert result["metrics"]["success"]["ci_low"] == pytest.approx(0.206549, abs=1e-6)
    assert result["metrics"]["human_collision"]["ci_high"] == pytest.approx(1 - 0.206549, abs=1e-6)
    assert result["metrics"]["total"]["mean"] == pytest.approx(1.0)


@pytest.mark.parametrize("successes, n", [(6, 6), (0, 6), (3, 6), (1, 40), (39, 40), (0, 1), (17, 300)])
@pytest.mark.parametrize("confidence", [0.95, 0.8])
def test_rates_have_wilson_intervals(successes, n, confidence):
    """The 0/1 metrics' intervals are Wilson score intervals, as scipy computes them: 6 oracle episodes,
    all successes, printed SR 1.0000 [1.0000, 1.0000] with the bootstrap; Wilson gives [0.6097, 1]."""
    from scipy.stats import binomtest

    outcomes = [1.0] * successes + [0.0] * (n - successes)
    episodes = [{"success": s, "spl": s, "psc": 1.0, "human_collision": 1.0 - s, "static_collision": s,
                 "timeout": 0.0} for s in outcomes]
    metrics = aggregate(episodes, confidence=confidence)["metrics"]
    expected = binomtest(successes, n).proportion_ci(confidence_level=confidence, method="wilson")
    for name in BINARY_METRICS:
        assert metrics[name]["interval"] == "wilson" and metrics[name]["n"] == n
    for name, k in (("success", successes), ("static_collision", successes), ("human_collision", n - successes)):
        assert metrics[name]["mean"] == k / n
        low, high = (expected.low, expected.high) if name != "human_collision" else (1 - expected.high,
                                                                                    1 - expected.low)
        assert (metrics[name]["ci_low"], metrics[name]["ci_high"]) == pytest.approx((low, high), abs=1e-12)
        assert 0.0 <= metrics[name]["ci_low"] <= metrics[name]["mean"] <= metrics[name]["ci_high"] <= 1.0
    assert metrics["timeout"]["ci_low"] == 0.0 < metrics["timeout"]["ci_high"]
    assert metrics["spl"]["interval"] == metrics["total"]["interval"] == "bootstrap"
    if successes == n == 6 and confidence == 0.95:
        assert (round(metrics["success"]["ci_low"], 4), metrics["success"]["ci_high"]) == (0.6097, 1.0)
        assert metrics["spl"]["ci_low"] == metrics["spl"]["ci_high"] == 1.0   # the bootstrap's collapse, kept for SPL


def test_a_rate_must_be_0_or_1():
    episodes = _episodes(count=3)
    with pytest.raises(ValueError, match="metric 'human_collision' of episode 1 must be 0 or 1 .* got 0.5"):
        aggregate([episodes[0], dict(episodes[1], human_collision=0.5), episodes[2]])


def test_bad_input():
    episodes = _episodes(count=3)
    with pytest.raises(ValueError, match="at least one episode"):
        aggregate([])
    with pytest.raises(ValueError, match="'spl' of episode 1"):
        aggregate([episodes[0], dict(episodes[1], spl=float("nan")), episodes[2]])
    with pytest.raises(ValueError, match="episode 2 has metrics"):
        aggregate([episodes[0], episodes[1], {"success": 1.0}])
    with pytest.raises(ValueError, match="'psc'"):
        aggregate([{k: v for k, v in e.items() if k != "psc"} for e in episodes])
    with pytest.raises(ValueError, match="confidence"):
        aggregate(episodes, confidence=95)


def _half_successes(count=40):
    """``count`` episodes, the first half failures, the second successes (SPL = success, PSC = 1)."""
    successes = [0.0] * (count // 2) + [1.0] * (count - count // 2)
    return [{"success": s, "spl": s, "psc": 1.0} for s in successes]


@pytest.mark.parametrize("confidence, z", [(0.95, 1.959964), (0.9, 1.644854)])
def test_interval_width_matches_the_normal_approximation(confidence, z):
    """40 episodes with SR = SPL = 0.5: SR's Wilson interval and SPL's bootstrap interval of the mean each
    span about 2 z sqrt(p (1 - p) / n) (0.31 at 95 %, 0.26 at 90 %); a 95 % interval computed with the 90 %
    tails would be ~16 % too narrow."""
    metrics = aggregate(_half_successes(40), confidence=confidence)["metrics"]
    expected = 2.0 * z * math.sqrt(0.5 * 0.5 / 40)
    for name, interval in (("success", "wilson"), ("spl", "bootstrap")):
        summary = metrics[name]
        assert summary["mean"] == 0.5 and summary["interval"] == interval
        assert summary["ci_high"] - summary["ci_low"] == pytest.approx(expected, rel=0.1)
        assert summary["ci_low"] + summary["ci_high"] == pytest.approx(1.0, abs=0.03)   # about symmetric


def test_interval_is_the_documented_percentile_bootstrap():
    """Recomputed independently: ``num_resamples`` resamples of whole episodes drawn with
    ``numpy.random.default_rng(seed)``, the interval between the (1 - confidence) / 2 and
    (1 + confidence) / 2 quantiles of the resample means."""
    episodes = _episodes()
    num_resamples, confidence, seed = 500, 0.8, 5
    metrics = aggregate(episodes, num_resamples=num_resamples, confidence=confidence, seed=seed)["metrics"]
    draws = np.random.default_rng(seed).integers(0, len(episodes), size=(num_resamples, len(episodes)))
    for name in ("spl", "path_length"):
        values = np.array([e[name] for e in episodes])
        means = values[draws].mean(axis=1)
        low, high = np.quantile(means, [(1 - confidence) / 2, (1 + confidence) / 2])
        assert (metrics[name]["ci_low"], metrics[name]["ci_high"]) == pytest.approx((low, high), rel=1e-12)
