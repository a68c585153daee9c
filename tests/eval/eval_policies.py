"""Small policies for the evaluation tests, named on the command line as ``eval_policies:<name>``."""

import time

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


class _TurnsLeft(Policy):
    """Turns left at every step, counting its actions since the episode began."""

    name = "turns_left"

    def __init__(self, seed: int = 0):
        self.calls = 0

    def reset(self, context: EpisodeContext) -> None:
        self.calls = 0

    def act(self, observation):
        self.calls += 1
        return int(DiscreteAction.TURN_LEFT)


class FailsAtStep3(_TurnsLeft):
    """Raises a ValueError of its own at its fourth timestep (step 3): a bug in the policy, not bad input."""

    name = "fails_at_step_3"

    def act(self, observation):
        action = super().act(observation)
        if self.calls == 4:
            np.ones(3) + np.ones(4)   # ValueError: operands could not be broadcast together
        return action


class InvalidAction(_TurnsLeft):
    """Chooses action 7, which the task refuses."""

    name = "invalid_action"

    def act(self, observation):
        return 7


class Slow(_TurnsLeft):
    """Turns left, 0.2 s per action: an evaluation that runs for minutes (to be killed by a test)."""

    name = "slow"

    def act(self, observation):
        time.sleep(0.2)
        return super().act(observation)
