"""Per-episode metrics from a recorded trajectory.

An episode of T control steps is recorded as arrays indexed by step: states (positions, distances to the
goal) have T + 1 entries, from the start (index 0) to the state after the last step (index T); per-step
events (actions, collisions, STOP, human distances after the step) have T entries, entry t describing
step t, i.e. the interval from state t to state t + 1. Positions are in the MuJoCo world frame (XY plane),
in metres; yaws in radians about +Z; times in seconds.

Metrics (`episode_metrics`):
- ``success`` (SR), ``spl``, ``psc``, ``human_collision`` (H-Coll) and ``total`` = 0.4 SR + 0.3 SPL + 0.3 PSC,
  as in the seed paper ("Evaluation Metrics"); success and the PSC threshold come from the `Protocol`.
- CrowdNav / SocNavGym extras: ``static_collisions`` (steps with scene contact), ``static_collision``
  (any), ``timeout`` (the episode ran out of steps: it reached the limit without a success, a person
  touched or, where the protocol ends episodes on it, a STOP; so success, H-Coll and timeout exclude each
  other, as CrowdNav's outcomes do), ``path_length``, ``min_human_distance`` (between the robot's and the
  person's centres, as PSC measures: contact is below 0.55 m; CrowdNav's separation is the gap between the
  bodies, this less 0.55 m), ``time_to_collision``, ``mean_jerk``, ``max_jerk``, ``episode_length``.
A metric that is undefined for the episode (no humans, no contact, too few steps for a jerk) is None.
"""

import dataclasses
from typing import NamedTuple

import numpy as np

from mjsocial.constants import CONTROL_DT, MAX_EPISODE_STEPS
from mjsocial.metrics.protocols import Protocol

# Seed paper, "Total Score": the weights of SR, SPL and PSC.
TOTAL_WEIGHTS = {"success": 0.4, "spl": 0.3, "psc": 0.3}

#: The keys of `episode_metrics`, in its order.
METRIC_NAMES = ("success", "spl", "psc", "human_collision", "total", "static_collisions", "static_collision",
                "timeout", "path_length", "min_human_distance", "time_to_collision", "mean_jerk", "max_jerk",
                "episode_length")


def total_score(success: float, spl: float, psc: float) -> float:
    """Total = 0.4 SR + 0.3 SPL + 0.3 PSC (per episode, or from averaged metrics as the paper does)."""
    return TOTAL_WEIGHTS["success"] * success + TOTAL_WEIGHTS["spl"] * spl + TOTAL_WEIGHTS["psc"] * psc


class _Spec(NamedTuple):
    dtype: type
    extra: int                   # first axis holds T + extra entries
    trailing: tuple | None       # shape after the first axis; None = any; a None entry = any length
    allow_inf: bool = False      # +inf allowed (absent human, unreachable goal)
    distance: bool = False       # must be >= 0


_ARRAY_FIELDS = {
    "robot_positions": _Spec(float, 1, (2,)),
    "robot_yaws": _Spec(float, 1, ()),
    "actions": _Spec(float, 0, None),
    "human_distances": _Spec(float, 0, (None,), allow_inf=True, distance=True),
    "human_collisions": _Spec(bool, 0, ()),
    "static_collisions": _Spec(bool, 0, ()),
    "geodesic_to_goal": _Spec(float, 1, (), allow_inf=True, distance=True),
    "euclidean_to_goal": _Spec(float, 1, (), distance=True),
    "stop_called": _Spec(bool, 0, ()),
}


def _check_shape(name: str, array: np.ndarray, length: int, trailing: tuple | None, steps: int):
    rest = array.shape[1:]
    trailing_ok = trailing is None or (
        len(rest) == len(trailing) and all(want is None or got == want for got, want in zip(rest, trailing)))
    if array.ndim == 0 or len(array) != length or not trailing_ok:
        rest_dims = ["..."] if trailing is None else ["N" if t is None else str(t) for t in trailing]
        dims = ["T" if length == steps else f"T+{length - steps}"] + rest_dims
        want = f"({', '.join(dims)}{',' * (len(dims) == 1)})"
        raise ValueError(f"{name} must have shape {want} with T={steps}, got {array.shape}")


def _check_values(name: str, array: np.ndarray, allow_inf: bool, distance: bool):
    bad = np.isnan(array) | np.isneginf(array) | (np.isposinf(array) & (not allow_inf))
    if distance:
        bad |= array < 0
    if bad.any():
        allowed = "non-negative " * distance + ("numbers or +inf" if allow_inf else "finite numbers")
        raise ValueError(f"{name} must hold {allowed}; bad entries at {np.argwhere(bad).tolist()[:5]}: "
                         f"{array[bad][:5].tolist()}")


def _as_array(name: str, value, dtype: type) -> np.ndarray:
    """``value`` as an array of ``dtype``; flags must already be bool or 0/1 integers (never NaN)."""
    try:
        array = np.asarray(value)
        if dtype is bool and array.dtype != bool:
            if array.dtype.kind not in "iu" or not np.isin(array, (0, 1)).all():
                raise ValueError(f"expected bool or 0/1 flags, got dtype {array.dtype} "
                                 f"with values {np.unique(array)[:5]}")
        return array.astype(dtype)
    except (TypeError, ValueError) as error:
        raise ValueError(f"{name} cannot be read as an array of {dtype.__name__}: {error}") from None


@dataclasses.dataclass(frozen=True)
class EpisodeRecord:
    """One episode's trajectory, T control steps (T >= 1). Arrays are converted and checked on creation.

    Attributes:
      robot_positions: (T+1, 2) robot centre, world XY, m.
      robot_yaws: (T+1,) robot heading about +Z, rad.
      actions: (T,) discrete action ids or (T, k) continuous commands, as sent to the robot.
      human_distances: (T, N) robot-centre to human-centre distance after each step, m; ``inf`` where a
        human is absent. N may be 0.
      human_collisions: (T,) robot-human contact during the step.
      static_collisions: (T,) robot contact with scene geometry other than the floor during the step.
      geodesic_to_goal: (T+1,) geodesic distance from the robot centre to the goal, m; ``inf`` where the
        goal is unreachable from the robot's position.
      euclidean_to_goal: (T+1,) straight-line distance from the robot centre to the goal, m.
      stop_called: (T,) whether the step's action was STOP.
      shortest_path_length: geodesic length of the shortest path from the start to the goal, m (SPL's l).
      control_dt: duration of one control step, s.
      max_steps: the episode's step limit.
    """

    robot_positions: np.ndarray
    robot_yaws: np.ndarray
    actions: np.ndarray
    human_distances: np.ndarray
    human_collisions: np.ndarray
    static_collisions: np.ndarray
    geodesic_to_goal: np.ndarray
    euclidean_to_goal: np.ndarray
    stop_called: np.ndarray
    shortest_path_length: float
    control_dt: float = CONTROL_DT
    max_steps: int = MAX_EPISODE_STEPS

    def __post_init__(self):
        positions = _as_array("robot_positions", self.robot_positions, float)
        if positions.ndim != 2 or len(positions) < 2:
            raise ValueError(f"robot_positions must have shape (T+1, 2) with T >= 1, got {positions.shape}")
        steps = len(positions) - 1
        if steps > self.max_steps:
            raise ValueError(f"robot_positions holds {steps} steps, more than max_steps={self.max_steps}")
        for name, spec in _ARRAY_FIELDS.items():
            array = _as_array(name, getattr(self, name), spec.dtype)
            _check_shape(name, array, steps + spec.extra, spec.trailing, steps)
            if spec.dtype is float:
                _check_values(name, array, spec.allow_inf, spec.distance)
            object.__setattr__(self, name, array)
        if not (np.isfinite(self.shortest_path_length) and self.shortest_path_length > 0):
            raise ValueError(f"shortest_path_length must be a positive finite length in m, "
                             f"got {self.shortest_path_length!r}")
        if not (np.isfinite(self.control_dt) and self.control_dt > 0):
            raise ValueError(f"control_dt must be a positive duration in s, got {self.control_dt!r}")

    @property
    def num_steps(self) -> int:
        """T, the number of control steps taken."""
        return len(self.robot_positions) - 1


def is_success(record: EpisodeRecord, protocol: Protocol) -> bool:
    """Whether the episode succeeds under ``protocol``: no human contact, the final distance to the goal
    (of the protocol's kind) below ``success_distance``, and, if required, STOP as the last action."""
    distances = record.geodesic_to_goal if protocol.success_distance_kind == "geodesic" else record.euclidean_to_goal
    return bool(
        not record.human_collisions.any()
        and distances[-1] < protocol.success_distance
        and (record.stop_called[-1] or not protocol.requires_stop)
    )


def path_length(robot_positions: np.ndarray) -> float:
    """Length of the polyline through (T+1, 2) positions, m."""
    return float(np.sum(np.linalg.norm(np.diff(robot_positions, axis=0), axis=1)))


def spl(success: bool, shortest_path_length: float, travelled: float) -> float:
    """Success weighted by path length: S * l / max(p, l) (Anderson et al. 2018)."""
    return float(success) * shortest_path_length / max(travelled, shortest_path_length)


def personal_space_compliance(human_distances: np.ndarray, threshold: float) -> float:
    """Share of steps on which every human is at least ``threshold`` m away (centre to centre).

    A step with no humans present is compliant, so an episode without humans scores 1.0, as Falcon's
    ``PersonalSpaceCompliance`` does when ``human_num == 0``.
    """
    compliant = (human_distances >= threshold).all(axis=1)
    return float(np.mean(compliant))


def jerk_magnitudes(robot_positions: np.ndarray, dt: float) -> np.ndarray:
    """(T-2,) norms of the third finite difference of the positions, m/s^3.

    Entry t is |p[t+3] - 3 p[t+2] + 3 p[t+1] - p[t]| / dt^3, the jerk over steps t..t+2; exact for a
    cubic trajectory sampled at the control steps.
    """
    third = np.diff(robot_positions, n=3, axis=0) / dt**3
    return np.linalg.norm(third, axis=1)


def episode_metrics(record: EpisodeRecord, protocol: Protocol) -> dict[str, float | int | None]:
    """All per-episode metrics of ``record`` under ``protocol`` (see the module docstring for the keys)."""
    success = is_success(record, protocol)
    travelled = path_length(record.robot_positions)
    episode_spl = spl(success, record.shortest_path_length, travelled)
    psc = personal_space_compliance(record.human_distances, protocol.psc_threshold)
    contact_steps = np.flatnonzero(record.human_collisions)
    present = np.isfinite(record.human_distances)
    jerks = jerk_magnitudes(record.robot_positions, record.control_dt)
    ended_otherwise = success or len(contact_steps) > 0 or (protocol.requires_stop and bool(record.stop_called[-1]))
    return {
        "success": float(success),
        "spl": episode_spl,
        "psc": psc,
        "human_collision": float(len(contact_steps) > 0),
        "total": total_score(float(success), episode_spl, psc),
        "static_collisions": int(record.static_collisions.sum()),
        "static_collision": float(record.static_collisions.any()),
        "timeout": float(record.num_steps >= record.max_steps and not ended_otherwise),
        "path_length": travelled,
        "min_human_distance": float(record.human_distances[present].min()) if present.any() else None,
        # Contact is detected at the end of the step it happens in: step t ends at (t + 1) * dt.
        "time_to_collision": float((contact_steps[0] + 1) * record.control_dt) if len(contact_steps) else None,
        "mean_jerk": float(jerks.mean()) if len(jerks) else None,
        "max_jerk": float(jerks.max()) if len(jerks) else None,
        "episode_length": record.num_steps,
    }
