"""Falcon's social-navigation reward, one named function per term.

Every term is a pure function of plain numbers and arrays; `step_reward` checks its inputs and sums them
(the task, which builds the inputs itself, calls the unchecked `reward_terms` once per control step) and
reports each term by name. Coefficients live in `RewardConfig`, whose defaults are the values
Falcon actually trained with (the YAML, not the dataclass defaults next to the measure):

- coefficients: Falcon, ``habitat-lab/habitat/config/habitat/task/falcon_task_detail.yaml``
  (``success_reward: 10.0``, ``slack_reward: -0.002``, ``measurements.multi_agent_nav_reward``);
- terms: Falcon, ``falcon/additional_metric.py``, class ``MultiAgentNavReward.update_metric``;
- progress: habitat-lab ``habitat/tasks/nav/nav.py``, ``DistanceToGoalReward`` (previous minus current
  geodesic distance); slack and success: habitat-lab ``habitat/core/environments.py``,
  ``RLTaskEnv.get_reward`` (slack every step, success bonus on the step the success measure is 1).

Sign convention: every term is returned with its sign (penalties are negative), and ``total`` is their sum.
Units: metres for distances and positions (MuJoCo world frame, XY plane), reward units per control step.
"""

import dataclasses
from typing import Mapping

import numpy as np

from mjsocial import checks


@dataclasses.dataclass(frozen=True)
class RewardConfig:
    """Reward coefficients. Defaults are Falcon's (see the module docstring)."""

    progress_weight: float = 1.5          # reward per metre of geodesic progress towards the goal
    slack: float = -0.002                 # every step
    success: float = 10.0                 # on the step the episode succeeds
    static_collision: float = -0.005      # every step the robot touches scene geometry other than the floor
    human_collision: float = -0.015       # on a step with robot-human contact (the contact ends the episode)
    proximity: float = -0.003             # per human closer than proximity_distance, times exp(-d / proximity_distance)
    proximity_distance: float = 2.0       # m, centre-to-centre; the cutoff and the decay length (Falcon ties them)
    path_blocking: float = -0.0005        # per human whose position t steps ahead the robot is on, times 1 / (1 + t)
    path_blocking_radius: float = 0.05    # m, robot centre to a predicted human centre
    path_blocking_horizon: int = 4        # predicted positions per human, t = 1 .. 4 steps ahead (Falcon, seed paper)
    social_goal_distance: float = 2.0     # m; proximity and path blocking apply only while the goal is farther

    def __post_init__(self):
        # Kept as plain Python numbers (numpy ones too are accepted): the config is hashed, compared, and
        # written to results files.
        for field in dataclasses.fields(self):
            value = getattr(self, field.name)
            if field.name == "path_blocking_horizon":
                if not checks.is_integer(value) or value < 1:
                    raise ValueError(f"RewardConfig.path_blocking_horizon must be an integer >= 1, got {value!r}")
                object.__setattr__(self, field.name, int(value))
                continue
            if not checks.is_finite(value):
                raise ValueError(f"RewardConfig.{field.name} must be a finite number, got {value!r}")
            object.__setattr__(self, field.name, float(value))
        for name in ("proximity_distance", "path_blocking_radius"):
            if not getattr(self, name) > 0:
                raise ValueError(f"RewardConfig.{name} must be > 0 m, got {getattr(self, name)!r}")


_NO_SHAPING = dict(progress_weight=0.0, slack=0.0, static_collision=0.0, human_collision=0.0,
                   proximity=0.0, path_blocking=0.0)

PRESETS: Mapping[str, RewardConfig] = {
    "falcon": RewardConfig(),
    # Falcon's PointNav part only: progress, slack and success; no collision or social terms.
    "pointnav": RewardConfig(static_collision=0.0, human_collision=0.0, proximity=0.0, path_blocking=0.0),
    # The success bonus alone.
    "sparse": RewardConfig(**_NO_SHAPING),
}


def get_reward_config(spec: "str | RewardConfig | Mapping[str, float]") -> RewardConfig:
    """The coefficients ``spec`` names: a preset name (`PRESETS`), a `RewardConfig`, or a mapping of
    `RewardConfig` fields that replace Falcon's (``{"success": 5.0}``). Raises ValueError naming an unknown
    preset or field, or a coefficient that is not a finite number (an integer for the horizon)."""
    if isinstance(spec, RewardConfig):
        return spec
    if isinstance(spec, str):
        try:
            return PRESETS[spec]
        except KeyError:
            raise ValueError(f"unknown reward preset {spec!r}; valid presets: {sorted(PRESETS)}") from None
    if not isinstance(spec, Mapping):
        raise ValueError(f"a reward is a preset name {sorted(PRESETS)}, a RewardConfig or a mapping of its "
                         f"fields, got {spec!r}")
    fields = [f.name for f in dataclasses.fields(RewardConfig)]
    for name in spec:
        if name not in fields:
            raise ValueError(f"unknown reward coefficient {name!r}; RewardConfig has {', '.join(fields)}")
    return RewardConfig(**spec)


def progress_reward(cfg: RewardConfig, prev_geodesic: float, geodesic: float) -> float:
    """``progress_weight`` times the decrease of the geodesic distance to the goal over the step (m)."""
    return cfg.progress_weight * (prev_geodesic - geodesic)


def slack_reward(cfg: RewardConfig) -> float:
    """The constant per-step time penalty."""
    return cfg.slack


def success_reward(cfg: RewardConfig, success: bool) -> float:
    """The success bonus, on the step the protocol's success condition holds."""
    return cfg.success if success else 0.0


def static_collision_reward(cfg: RewardConfig, static_collision: bool) -> float:
    """Penalty for a step on which the robot touches scene geometry (the floor excluded)."""
    return cfg.static_collision if static_collision else 0.0


def human_collision_reward(cfg: RewardConfig, human_collision: bool) -> float:
    """Penalty for a step with robot-human contact."""
    return cfg.human_collision if human_collision else 0.0


def proximity_reward(cfg: RewardConfig, human_distances: np.ndarray) -> float:
    """Sum over humans closer than ``proximity_distance`` of ``proximity * exp(-d / proximity_distance)``.

    Falcon's code (``exp(-distance / facing_human_dis)``); the seed paper writes ``exp(-d)``, whose decay
    length is 1 m instead of 2 m.

    Args:
      human_distances: (N,) robot-centre to human-centre distances in metres; ``inf`` for an absent human.
        Falcon measures them between the two base positions, along the navmesh geodesic when a path exists
        and straight otherwise (``use_geo_distance: true``); the caller chooses which distance to pass.
    """
    d = human_distances[human_distances < cfg.proximity_distance]
    return float(np.sum(cfg.proximity * np.exp(-d / cfg.proximity_distance)))


def path_blocking_reward(cfg: RewardConfig, robot_position: np.ndarray, human_future_positions: np.ndarray) -> float:
    """Penalty for standing on the humans' predicted paths.

    For each human, take the first predicted position, ``t`` control steps ahead (t = 1 .. H), whose centre
    is within ``path_blocking_radius`` of the robot's centre, and add ``path_blocking / (1 + t)``: the next
    one weighs 1/2. Later positions of the same human are not counted. This is Falcon's loop
    (``1.0 / (1 + t)`` and ``break`` over each human's 5 points) with time samples for its path corners:
    Falcon's point t = 0 is the human's current position, which the robot's centre cannot come within
    0.05 m of without touching the person (0.55 m apart), an episode-ending collision, so it is left out;
    its other 4 are the horizon H = 4. The seed paper's formula gives the same weights, 1 / (k - t + 1) over
    k = t+1 .. t+H, but sums every matching position of a human, where Falcon counts only the first.

    Args:
      robot_position: (2,) robot centre, world XY, metres.
      human_future_positions: (N, H, 2) predicted human centres 1 .. H control steps ahead, world XY, metres;
        ``inf`` for an absent human.
    """
    offsets = human_future_positions - robot_position            # (N, H, 2)
    within = np.sum(offsets**2, axis=-1) < cfg.path_blocking_radius**2   # (N, H)
    blocked = within.any(axis=1)
    first_k = within.argmax(axis=1)[blocked]
    return float(np.sum(cfg.path_blocking / (first_k + 2.0)))   # first_k = t - 1


def _check_array(name: str, value, shape: tuple) -> np.ndarray:
    """``value`` as a float array of ``shape`` (None = any length) with no NaN and no -inf."""
    array = np.asarray(value, dtype=float)
    if array.ndim != len(shape) or any(want is not None and got != want for got, want in zip(array.shape, shape)):
        pretty = tuple("N" if s is None else s for s in shape)
        raise ValueError(f"{name} must have shape {pretty}, got {array.shape}")
    if np.isnan(array).any() or np.isneginf(array).any():
        raise ValueError(f"{name} must not contain NaN or -inf, got {array}")
    return array


def step_reward(
    cfg: RewardConfig,
    *,
    prev_geodesic: float,
    geodesic: float,
    success: bool,
    static_collision: bool,
    human_collision: bool,
    human_distances,
    human_future_positions,
    robot_position,
    goal_distance: float,
) -> dict[str, float]:
    """One control step's reward, term by term.

    Args:
      cfg: the coefficients.
      prev_geodesic, geodesic: geodesic distance from the robot to the goal before and after the step, m.
      success: whether the episode succeeds on this step (the protocol decides what that means).
      static_collision: whether the robot touched scene geometry other than the floor during the step.
      human_collision: whether the robot touched a human during the step.
      human_distances: (N,) robot-to-human centre distances after the step, m; ``inf`` for absent humans.
      human_future_positions: (N, H, 2) each human's centre at the next H = ``cfg.path_blocking_horizon``
        control steps, world XY, m; ``inf`` for absent humans.
      robot_position: (2,) robot centre after the step, world XY, m.
      goal_distance: distance to the goal that gates the social terms, m (Falcon: the geodesic
        ``DistanceToGoal``); proximity and path blocking count only while it exceeds
        ``cfg.social_goal_distance``.

    Returns:
      ``{"progress", "slack", "success", "static_collision", "human_collision", "proximity",
      "path_blocking", "total"}``, each in reward units.
    """
    for name, value in (("prev_geodesic", prev_geodesic), ("geodesic", geodesic), ("goal_distance", goal_distance)):
        if not checks.is_finite(value):
            raise ValueError(f"{name} must be a finite distance in metres, got {value!r}")
    for name, value in (("success", success), ("static_collision", static_collision),
                        ("human_collision", human_collision)):
        if not checks.is_bool(value):
            raise ValueError(f"{name} must be True or False, got {value!r}")
    distances = _check_array("human_distances", human_distances, (None,))
    if (distances < 0).any():
        raise ValueError(f"human_distances must be >= 0 m, got {distances}")
    futures = _check_array("human_future_positions", human_future_positions,
                           (len(distances), cfg.path_blocking_horizon, 2))
    robot = _check_array("robot_position", robot_position, (2,))
    if not np.isfinite(robot).all():
        raise ValueError(f"robot_position must be finite, got {robot}")

    return reward_terms(cfg, prev_geodesic=prev_geodesic, geodesic=geodesic, success=success,
                        static_collision=static_collision, human_collision=human_collision,
                        human_distances=distances, human_future_positions=futures, robot_position=robot,
                        goal_distance=goal_distance)


def reward_terms(cfg: RewardConfig, *, prev_geodesic: float, geodesic: float, success: bool,
                 static_collision: bool, human_collision: bool, human_distances: np.ndarray,
                 human_future_positions: np.ndarray | None, robot_position: np.ndarray,
                 goal_distance: float) -> dict[str, float]:
    """`step_reward` without its input checks, for a caller that builds the arrays itself (the task, every
    control step): float arrays of the documented shapes, no NaN. ``human_future_positions`` may also be
    None where the caller knows that no one's predicted points come within ``path_blocking_radius`` (the
    path-blocking term is then 0 without looking)."""
    social = goal_distance > cfg.social_goal_distance
    terms = {
        "progress": progress_reward(cfg, prev_geodesic, geodesic),
        "slack": slack_reward(cfg),
        "success": success_reward(cfg, success),
        "static_collision": static_collision_reward(cfg, static_collision),
        "human_collision": human_collision_reward(cfg, human_collision),
        "proximity": proximity_reward(cfg, human_distances) if social else 0.0,
        "path_blocking": (path_blocking_reward(cfg, robot_position, human_future_positions)
                          if social and human_future_positions is not None else 0.0),
    }
    terms["total"] = sum(terms.values())
    return terms
