"""Evaluation protocols: what counts as success and as personal-space compliance.

Every results table names its protocol. Both protocols share the metric definitions in `episode.py`
(SR, SPL, PSC, H-Coll, Total); they differ only in the numbers below.

``robosense`` follows the seed paper's words (``reference/seed-paper.tex.txt``, "Evaluation Metrics"):
"the agent reaches within 1.0 meter of the goal position" and "at least 0.5 meters separation from all
humans". The paper does not mention STOP, so none is required and STOP does not end the episode: the
episode succeeds, and ends, at the first step whose end finds the robot's centre within 1.0 m (Euclidean)
of the goal with no person touched. An episode that ends otherwise (a person touched, the step limit) fails.
The 0.5 m is read as the gap between the robot's body and a person's, i.e. a centre-to-centre threshold
of 0.5 + 0.25 (robot radius) + 0.3 (person radius) = 1.05 m: read as a centre distance it would lie
inside the contact distance (0.55 m), so PSC could never fall below 1 without a collision, which already
ends the episode. The challenge's own README (github.com/robosense2025/track2, "Evaluation Metrics")
agrees within 5 cm: it gives 1.0 m centre to centre, "considering a 0.3m human radius and 0.25m robot
radius".

``falcon`` follows Falcon's code as evaluated (``falcon_hm3d.yaml`` -> ``socialnav_task_detail.yaml``):
habitat-lab's ``Success`` (``habitat/tasks/nav/nav.py``) is 1 only if STOP was called and the geodesic
``DistanceToGoal`` is below ``success_distance`` (default 0.2 m in ``default_structured_configs.py``, not
overridden); Falcon's ``PersonalSpaceCompliance`` (``falcon/additional_metric.py``) marks a step
non-compliant when any human's distance from the robot's base position is ``< 1.0`` m. Falcon measures that
distance between centres along the navmesh (``use_geo_distance: true``, straight when no path exists);
here it is whatever centre-to-centre distance the episode record holds.

Where a physical robot differs from habitat's kinematic agent:
- habitat's STOP moves nothing, so a STOP called within 0.2 m always succeeds. Here STOP is a wheel command
  braking over its step (`mjsocial.robot.actions`): from 1 m/s the robot rolls on about 0.15 m, and
  success is judged where that step ends, the robot nearly at rest. A STOP called 0.062 m from the goal at
  full speed ended 0.204 m from it, a failure; the oracle baseline calls STOP on the predicted rest point
  (`eval.baselines.oracle.GoalStop`).
- robosense's 1.0 m is a straight line, as the paper words it, also through a wall: an episode can succeed
  with the robot 0.95 m from the goal on the far side of one (1.1-2.8 m away along the floor in 3 of 30
  oracle val episodes), and its SPL is then 1 for a path shorter than the shortest path. The challenge's
  own code (habitat's ``DistanceToGoal``) measured along the geodesic.

In both protocols a robot-human contact fails the episode (seed paper: "Collisions result in episode
failure"; in Falcon the contact ends the episode).
"""

import dataclasses
from typing import Literal, Mapping

from mjsocial.constants import HUMAN_RADIUS, ROBOT_RADIUS

DistanceKind = Literal["euclidean", "geodesic"]


@dataclasses.dataclass(frozen=True)
class Protocol:
    """Success and compliance rules of one evaluation protocol.

    Attributes:
      name: the protocol's name, printed in every results table.
      requires_stop: success needs the episode's last action to be STOP, and STOP ends the episode;
        without it the episode ends, a success, as soon as the robot is within ``success_distance``.
      success_distance: m; success needs the robot's distance to the goal to be below this.
      success_distance_kind: which distance to the goal: straight line ("euclidean") or along the
        navigability map ("geodesic"), both from the robot's centre to the goal point.
      psc_threshold: m, centre-to-centre; a step is compliant if every human is at least this far away.
    """

    name: str
    requires_stop: bool
    success_distance: float
    success_distance_kind: DistanceKind
    psc_threshold: float

    def __post_init__(self):
        if self.success_distance_kind not in ("euclidean", "geodesic"):
            raise ValueError(f"Protocol {self.name!r}: success_distance_kind must be 'euclidean' or 'geodesic', "
                             f"got {self.success_distance_kind!r}")
        for field in ("success_distance", "psc_threshold"):
            if not getattr(self, field) > 0:
                raise ValueError(f"Protocol {self.name!r}: {field} must be > 0 m, got {getattr(self, field)!r}")


PROTOCOLS: Mapping[str, Protocol] = {
    "robosense": Protocol(name="robosense", requires_stop=False, success_distance=1.0,
                          success_distance_kind="euclidean",
                          psc_threshold=0.5 + ROBOT_RADIUS + HUMAN_RADIUS),  # a 0.5 m gap between bodies
    "falcon": Protocol(name="falcon", requires_stop=True, success_distance=0.2,
                       success_distance_kind="geodesic", psc_threshold=1.0),
}


def get_protocol(name: str) -> Protocol:
    """The protocol called ``name``; raises ValueError listing the valid names."""
    try:
        return PROTOCOLS[name]
    except (KeyError, TypeError):   # TypeError: an unhashable name
        raise ValueError(f"unknown protocol {name!r}; valid protocols: {sorted(PROTOCOLS)}") from None
