"""The policy interface every baseline and every trained checkpoint implements.

A policy maps observations to actions, one control step at a time, and keeps whatever recurrent state it
needs between steps; `reset` starts a new episode and must clear that state::

    policy = eval.runner.load_policy("oracle", seed=0)
    timestep = env.reset()
    policy.reset(EpisodeContext(env, episode_seed))
    while not timestep.last():
        action = policy.act(timestep.observation)      # or (action, signals)
        timestep = env.step(action)

`act` returns an action for the task's action spec (an int for discrete tasks, a (v, omega) array for
continuous ones), or ``(action, signals)`` where ``signals`` is a dict of named per-step numbers the policy
wants shown in videos (e.g. per-person risk scores).

Privileged baselines (``privileged = True``: the oracle, ORCA) read the simulator through the context;
policies that run on a robot must not.
"""

from __future__ import annotations

import abc
import dataclasses

import numpy as np


@dataclasses.dataclass
class EpisodeContext:
    """What a policy is told at the start of an episode.

    env:  the dm_control environment (privileged policies may read ``env.task`` and ``env.physics``).
    seed: a seed for the policy's own randomness in this episode, derived from the evaluation seed and
          the episode's ids, so results do not depend on how episodes are spread over workers.
    """

    env: object
    seed: int


class Policy(abc.ABC):
    """observation -> action, with per-episode state."""

    #: the name printed in results tables
    name: str = "policy"
    #: whether the policy reads simulator state beyond the observations
    privileged: bool = False

    @abc.abstractmethod
    def reset(self, context: EpisodeContext) -> None:
        """Start an episode: clear recurrent state, seed randomness from ``context.seed``."""

    @abc.abstractmethod
    def act(self, observation: dict):
        """The action for this step, or ``(action, signals)``."""


def episode_seed(seed: int, scene_id: str, episode_id: str) -> int:
    """A policy seed for one episode that does not depend on worker count or episode order."""
    from mjsocial.episodes import stable_hash

    return int(np.random.SeedSequence([seed, stable_hash(scene_id), stable_hash(episode_id)]).generate_state(1)[0])
