"""Small policies for the evaluation tests, named on the command line as ``eval_policies:<name>``."""

import numpy as np

from eval.policy import EpisodeContext, Policy
from mjsocial.robot import DiscreteAction


class GoalSeeker(Policy):
    """Turn toward the goal and drive at it, with a random action on 30 % of the steps (seeded per
    episode), so results depend on the per-episode policy seeds. Reports the goal distance as a signal."""

    name = "goal_seeker"

    def __init__(self, seed: int = 0):
        self.rng = np.random.default_rng(seed)

    def reset(self, context: EpisodeContext) -> None:
        self.rng = np.random.default_rng(context.seed)

    def act(self, observation):
        rho, phi = observation["pointgoal_with_gps_compass"]
        if self.rng.random() < 0.3:
            action = int(self.rng.integers(1, 4))
        elif abs(phi) > np.radians(15):
            action = int(DiscreteAction.TURN_LEFT if phi > 0 else DiscreteAction.TURN_RIGHT)
        else:
            action = int(DiscreteAction.MOVE_FORWARD)
        return action, {"goal_m": float(rho)}


def not_a_policy(seed: int = 0):
    """A factory that returns something other than a Policy (for the error test)."""
    return object()
