"""The random baseline: a uniformly random action every step, seeded per episode."""

from __future__ import annotations

import numpy as np
from dm_env import specs

from eval.policy import EpisodeContext, Policy


class RandomPolicy(Policy):
    """Uniform over the environment's action spec: every discrete id alike, or a continuous (v, omega)
    uniform within the spec's bounds (``[-V_MAX, V_MAX]`` m/s x ``[-OMEGA_MAX, OMEGA_MAX]`` rad/s).

    Its generator is ``numpy.random.default_rng([seed, context.seed])``, made anew in every `reset`, so an
    episode's actions depend only on the two seeds. Under a protocol that ends episodes on STOP (falcon),
    a quarter of the discrete draws end the episode there: most episodes last a handful of steps.

    seed: mixed with each episode's ``context.seed``.
    """

    name = "random"
    privileged = False

    def __init__(self, seed: int = 0):
        self.seed = int(seed)
        self._rng = None
        self._spec = None

    def reset(self, context: EpisodeContext) -> None:
        self._rng = np.random.default_rng([self.seed, int(context.seed)])
        self._spec = context.env.action_spec()

    def act(self, observation: dict):
        if self._rng is None:
            raise RuntimeError("RandomPolicy.act called before reset")
        if isinstance(self._spec, specs.DiscreteArray):
            return int(self._rng.integers(self._spec.num_values))
        return self._rng.uniform(self._spec.minimum, self._spec.maximum).astype(self._spec.dtype)
