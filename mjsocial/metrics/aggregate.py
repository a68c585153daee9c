"""Aggregate per-episode metrics: means, confidence intervals, Total from the means.

The rates of per-episode outcomes that are 0 or 1 (`BINARY_METRICS`: success, human collision, static
collision, timeout) get Wilson score intervals (`wilson_interval`): a percentile bootstrap of a few
episodes that all succeeded resamples only successes and gave SR 1.0000 [1.0000, 1.0000] for 6 episodes,
where Wilson gives [0.6097, 1.0000]. Every other metric, and Total, gets a percentile-bootstrap interval;
each metric's ``interval`` names which ("wilson" or "bootstrap"), both at the same ``confidence``.

The bootstrap resamples whole episodes with a seeded ``numpy.random.Generator``, so the same episodes and
seed give the same intervals. A metric that is undefined for some episodes (None, e.g. time to collision
in an episode without contact) is averaged over the episodes where it is defined, in the data and in each
resample; its ``n`` says how many those are.

Total follows the seed paper: 0.4 SR + 0.3 SPL + 0.3 PSC computed from the averaged metrics, and its
interval from the same formula applied to each resample's averages.
"""

import math
from statistics import NormalDist
from typing import Mapping, Sequence

import numpy as np

from mjsocial.metrics.episode import TOTAL_WEIGHTS, total_score

NUM_RESAMPLES = 2000
CONFIDENCE = 0.95

#: The metrics of `episode_metrics` that are 0 or 1 in every episode: their means are rates, with
#: Wilson score intervals; the values of each must be 0 or 1 (or None where undefined).
BINARY_METRICS = ("success", "human_collision", "static_collision", "timeout")


def _metric_table(episodes: Sequence[Mapping[str, float | int | None]]) -> dict[str, np.ndarray]:
    """{metric: (num_episodes,) float array, NaN where the episode's value is None}, validated."""
    if not episodes:
        raise ValueError("aggregate needs at least one episode, got none")
    names = [name for name in episodes[0] if name != "total"]
    table = {}
    for name in names:
        column = np.empty(len(episodes))
        for i, episode in enumerate(episodes):
            if set(episode) != set(episodes[0]):
                raise ValueError(f"episode {i} has metrics {sorted(episode)}, episode 0 has {sorted(episodes[0])}"
                                 " (the Gymnasium adapter's info['episode_metrics'] leaves undefined ones out:"
                                 " mjsocial.suite.gym.episode_metrics_from_info puts them back as None)")
            value = episode[name]
            if value is not None and not np.isfinite(value):
                raise ValueError(f"metric {name!r} of episode {i} must be finite or None, got {value!r}")
            if value is not None and name in BINARY_METRICS and value not in (0, 1):
                raise ValueError(f"metric {name!r} of episode {i} must be 0 or 1 (an outcome of the episode, "
                                 f"whose mean is a rate), got {value!r}")
            column[i] = np.nan if value is None else value
        table[name] = column
    for name in TOTAL_WEIGHTS:
        if name not in table or np.isnan(table[name]).any():
            raise ValueError(f"Total needs metric {name!r} defined for every episode")
    return table


def _resample_means(values: np.ndarray, indices: np.ndarray) -> np.ndarray:
    """(num_resamples,) means of ``values`` over each row of ``indices``, skipping undefined (NaN)
    entries; resamples holding no defined entry are dropped."""
    defined = ~np.isnan(values)
    counts = defined[indices].sum(axis=1)
    sums = np.where(defined, values, 0.0)[indices].sum(axis=1)
    keep = counts > 0
    return sums[keep] / counts[keep]


def wilson_interval(successes: int, n: int, confidence: float = CONFIDENCE) -> tuple[float, float]:
    """The Wilson score interval of a rate: ``successes`` of ``n`` trials (n >= 1), at ``confidence``.

    (centre -+ half) with centre = (p + z^2 / 2n) / (1 + z^2 / n), half = z / (1 + z^2 / n) *
    sqrt(p (1 - p) / n + z^2 / 4n^2), p = successes / n and z the normal quantile of (1 + confidence) / 2.
    Unlike a bootstrap or the normal approximation it does not collapse to zero width at p = 0 or 1.
    """
    if not 0 <= successes <= n or n < 1:
        raise ValueError(f"wilson_interval needs 0 <= successes <= n and n >= 1, got {successes} of {n}")
    z = NormalDist().inv_cdf(0.5 + confidence / 2.0)
    p = successes / n
    scale = 1.0 + z * z / n
    centre = (p + z * z / (2.0 * n)) / scale
    half = z / scale * math.sqrt(p * (1.0 - p) / n + z * z / (4.0 * n * n))
    # The exact bounds hold p and lie in [0, 1] (at p = 0 or 1 one of them is p): keep rounding from crossing.
    return max(0.0, min(centre - half, p)), min(1.0, max(centre + half, p))


def _summary(mean: float | None, resampled: np.ndarray, n: int, confidence: float) -> dict:
    if mean is None:
        return {"mean": None, "ci_low": None, "ci_high": None, "n": n, "interval": "bootstrap"}
    if len(resampled) == 0:  # defined in a few episodes that no resample drew: no interval to give
        return {"mean": float(mean), "ci_low": None, "ci_high": None, "n": n, "interval": "bootstrap"}
    tail = 50.0 * (1.0 - confidence)
    low, high = np.percentile(resampled, [tail, 100.0 - tail])
    return {"mean": float(mean), "ci_low": float(low), "ci_high": float(high), "n": n, "interval": "bootstrap"}


def _rate_summary(values: np.ndarray, confidence: float) -> dict:
    """Mean and Wilson interval of a 0/1 metric (NaN where undefined)."""
    defined = values[~np.isnan(values)]
    if len(defined) == 0:
        return {"mean": None, "ci_low": None, "ci_high": None, "n": 0, "interval": "wilson"}
    low, high = wilson_interval(int(defined.sum()), len(defined), confidence)
    return {"mean": float(defined.mean()), "ci_low": low, "ci_high": high, "n": len(defined), "interval": "wilson"}


def aggregate(
    episodes: Sequence[Mapping[str, float | int | None]],
    *,
    num_resamples: int = NUM_RESAMPLES,
    confidence: float = CONFIDENCE,
    seed: int = 0,
) -> dict:
    """Summarise the per-episode metric dicts of `episode_metrics`.

    Args:
      episodes: one metric dict per episode, all with the same keys (including success, spl and psc).
      num_resamples: bootstrap resamples.
      confidence: coverage of every interval (Wilson and bootstrap), e.g. 0.95.
      seed: seed of the bootstrap's ``numpy.random.Generator``.

    Returns:
      ``{"num_episodes", "num_resamples", "confidence", "seed", "metrics": {name: {"mean", "ci_low",
      "ci_high", "n", "interval"}}}``, JSON-serialisable; ``interval`` is "wilson" for `BINARY_METRICS`,
      "bootstrap" for the others and for ``metrics["total"]``, which is computed from the means.
    """
    if num_resamples < 1:
        raise ValueError(f"num_resamples must be >= 1, got {num_resamples!r}")
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence must lie in (0, 1), got {confidence!r}")
    table = _metric_table(episodes)
    rng = np.random.default_rng(seed)
    indices = rng.integers(0, len(episodes), size=(num_resamples, len(episodes)))

    metrics, resampled = {}, {}
    for name, values in table.items():
        defined = ~np.isnan(values)
        resampled[name] = _resample_means(values, indices)
        mean = float(values[defined].mean()) if defined.any() else None
        if name in BINARY_METRICS:
            metrics[name] = _rate_summary(values, confidence)
        else:
            metrics[name] = _summary(mean, resampled[name], int(defined.sum()), confidence)

    total = total_score(**{name: metrics[name]["mean"] for name in TOTAL_WEIGHTS})
    total_resampled = total_score(**{name: resampled[name] for name in TOTAL_WEIGHTS})
    metrics["total"] = _summary(total, total_resampled, len(episodes), confidence)
    return {"num_episodes": len(episodes), "num_resamples": num_resamples, "confidence": confidence,
            "seed": seed, "metrics": metrics}
