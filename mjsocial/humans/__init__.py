"""The people: ORCA avoidance, walls as ORCA obstacles, the per-episode crowd, and their MuJoCo bodies.

- :func:`~mjsocial.humans.orca.orca_velocities`, :class:`~mjsocial.humans.obstacles.ObstacleSet`: ORCA
  (RVO2 2.0.x) velocities for agents among static polygons.
- :func:`~mjsocial.humans.walls.wall_polygons`: a scene's blocked cells as CCW ORCA obstacles.
- :class:`~mjsocial.humans.crowd.Crowd`, :class:`~mjsocial.humans.crowd.CrowdParams`: the people of one
  episode walking their waypoint tours (pure numpy).
- :func:`~mjsocial.humans.model.add_humans`, :class:`~mjsocial.humans.model.Humans`: mocap capsules in the
  MuJoCo model and the accessor that places them.
"""

from mjsocial.humans.crowd import Crowd, CrowdParams
from mjsocial.humans.model import PARK_DEPTH, Humans, add_humans
from mjsocial.humans.obstacles import ObstacleSet
from mjsocial.humans.orca import orca_velocities
from mjsocial.humans.walls import wall_polygons

__all__ = ["PARK_DEPTH", "Crowd", "CrowdParams", "Humans", "ObstacleSet", "add_humans", "orca_velocities",
           "wall_polygons"]
