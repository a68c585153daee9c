"""Baseline policies (`eval.policy.Policy`), by name.

======== =========== ==========================================================================
name     privileged  behaviour
======== =========== ==========================================================================
random   no          a uniformly random action each step, seeded per episode
forward  no          straight ahead; turns toward the goal's side while depth/lidar sees ~0.5 m
oracle   yes         pure pursuit along the clearance shortest path; ignores people
orca     yes         ORCA among the true people and the walls toward the oracle's path point
======== =========== ==========================================================================

``make_baseline(name, seed)`` builds one; ``seed`` is mixed with each episode's ``context.seed`` by the
baselines that draw random numbers (`SEEDED`), the others are deterministic functions of the episode.
"""

from __future__ import annotations

from eval.baselines.forward import ForwardPolicy
from eval.baselines.oracle import OraclePolicy
from eval.baselines.orca_policy import OrcaPolicy
from eval.baselines.random_policy import RandomPolicy
from eval.policy import Policy

BASELINES: dict[str, type[Policy]] = {
    "random": RandomPolicy,
    "forward": ForwardPolicy,
    "oracle": OraclePolicy,
    "orca": OrcaPolicy,
}
#: the baselines whose constructor takes a ``seed``
SEEDED = frozenset({"random"})

__all__ = ["BASELINES", "SEEDED", "ForwardPolicy", "OraclePolicy", "OrcaPolicy", "RandomPolicy", "make_baseline"]


def make_baseline(name: str, seed: int = 0) -> Policy:
    """The baseline called ``name`` with its default settings; ValueError naming the valid ones."""
    if name not in BASELINES:
        raise ValueError(f"unknown baseline {name!r}; valid baselines: {', '.join(BASELINES)}")
    return BASELINES[name](seed=seed) if name in SEEDED else BASELINES[name]()
