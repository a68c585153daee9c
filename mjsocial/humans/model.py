"""The people in the MuJoCo model: mocap capsules, and a named accessor to place them.

`add_humans(spec, count)` adds ``count`` mocap bodies ``human_0 ... human_{count-1}``, each with one
capsule geom of the same name: radius ``HUMAN_RADIUS``, total height ``HUMAN_HEIGHT``, standing on its
body origin (the body frame sits on the floor, z up; the capsule spans z in [0, HUMAN_HEIGHT]), geom group
``GROUP_HUMANS``. Add the largest number of people any episode of the task has, once: one compiled model
then serves every episode, and the bodies an episode does not use are parked ``PARK_DEPTH`` below the
world origin, far under the floor, where nothing sees or touches them.

Collisions (see the table in `mjsocial.robot.model`): contype `constants.COLLISION_BIT_HUMAN` (2), conaffinity 0.
MuJoCo then reports contacts between a capsule and the robot's body (conaffinity 1|2), and none with the
floor, the scene hulls (contype = conaffinity = 1) or other people: ORCA keeps people apart and off the
walls, nearly (measured over 783 k person-steps: 0.37 % of them overlap another person by more than 1 cm,
at most by 15-18 cm, where ORCA's program is infeasible beside a wall and its fallback keeps the wall's
lines; 0.2 % touch a hull, at most 3.6 cm deep); the physics only has to tell the task when the robot
touches someone.

Mocap bodies are kinematic: `Humans.set_poses` writes ``data.mocap_pos`` / ``data.mocap_quat``, which
take effect at the next ``mj_step`` / ``mj_forward``.
"""

from __future__ import annotations

import mujoco
import numpy as np

from mjsocial.checks import is_integer
from mjsocial.constants import COLLISION_BIT_HUMAN, GROUP_HUMANS, HUMAN_HEIGHT, HUMAN_RADIUS

__all__ = ["PARK_DEPTH", "Humans", "add_humans"]

PARK_DEPTH = 10.0  # m below the world origin where unused people wait

# Muted clothing colours (RGBA), cycled over the people.
_COLOURS = (
    (0.80, 0.33, 0.26, 1.0),
    (0.24, 0.47, 0.72, 1.0),
    (0.36, 0.62, 0.33, 1.0),
    (0.85, 0.65, 0.20, 1.0),
    (0.55, 0.36, 0.66, 1.0),
    (0.30, 0.66, 0.68, 1.0),
)


def add_humans(spec: mujoco.MjSpec, count: int, prefix: str = "human") -> None:
    """Add ``count`` parked mocap people named ``{prefix}_{i}`` (body and capsule geom) to ``spec``.

    Args:
      spec: the scene spec; its world body receives the people.
      count: number of people, >= 0 (the most any episode of the task needs).
      prefix: name prefix; must not clash with existing bodies.
    """
    if not is_integer(count) or count < 0:
        raise ValueError(f"count must be a whole number >= 0 of people, got {count!r}")
    if not isinstance(prefix, str) or not prefix:
        raise ValueError(f"prefix must be a non-empty string, got {prefix!r}")
    half_cylinder = 0.5 * HUMAN_HEIGHT - HUMAN_RADIUS
    for i in range(count):
        name = f"{prefix}_{i}"
        if spec.body(name) is not None:
            raise ValueError(f"the spec already has a body named {name!r}")
        body = spec.worldbody.add_body(name=name, mocap=True, pos=[0.0, 0.0, -PARK_DEPTH])
        body.add_geom(
            name=name,
            type=mujoco.mjtGeom.mjGEOM_CAPSULE,
            size=[HUMAN_RADIUS, half_cylinder, 0.0],
            pos=[0.0, 0.0, 0.5 * HUMAN_HEIGHT],
            rgba=list(_COLOURS[i % len(_COLOURS)]),
            group=GROUP_HUMANS,
            contype=COLLISION_BIT_HUMAN,
            conaffinity=0,
        )


class Humans:
    """Named access to the people `add_humans` put in a compiled model.

    Attributes:
      count: number of people bodies in the model.
      body_ids, geom_ids: (count,) MuJoCo ids of the bodies and capsule geoms, person ``i`` at index ``i``
        (use ``geom_ids`` to tell which person a contact involves).
      mocap_ids: (count,) rows of ``data.mocap_pos`` / ``data.mocap_quat``.
    """

    def __init__(self, model: mujoco.MjModel, prefix: str = "human"):
        body_ids, geom_ids = [], []
        while (body := mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, f"{prefix}_{len(body_ids)}")) >= 0:
            body_ids.append(body)
            geom_ids.append(mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, f"{prefix}_{len(geom_ids)}"))
        self.count = len(body_ids)
        self.body_ids = np.array(body_ids, dtype=int)
        self.geom_ids = np.array(geom_ids, dtype=int)
        self.mocap_ids = model.body_mocapid[self.body_ids].astype(int)
        if np.any(self.mocap_ids < 0) or np.any(self.geom_ids < 0):
            raise ValueError(f"bodies {prefix}_* of the model are not the mocap people add_humans() makes")
        self._alpha = model.geom_rgba[self.geom_ids, 3].copy()

    def show(self, model: mujoco.MjModel, n: int) -> None:
        """Draw the first ``n`` people and hide the others (``geom_rgba`` alpha 0, which MuJoCo's renderer
        and ray casts skip). Parked far under the floor, a person still cost a 128² depth frame about 0.15 ms
        on llvmpipe (its capsule's triangles drawn, then hidden by the floor)."""
        if not is_integer(n) or not 0 <= n <= self.count:
            raise ValueError(f"n must be a whole number of people in [0, {self.count}], got {n!r}")
        model.geom_rgba[self.geom_ids[:n], 3] = self._alpha[:n]
        model.geom_rgba[self.geom_ids[n:], 3] = 0.0

    def set_poses(self, data: mujoco.MjData, positions, yaws, floor_height: float = 0.0) -> None:
        """Place the first ``n`` people and park the others.

        Args:
          data: the model's data.
          positions: (n, 2) world x, y of the people's centres on the floor, m; n <= ``count``.
          yaws: (n,) headings, rad counter-clockwise about +z from world +x.
          floor_height: m, world z of the floor they stand on.
        """
        positions = np.asarray(positions, dtype=float).reshape(-1, 2)
        yaws = np.asarray(yaws, dtype=float).reshape(-1)
        n = len(positions)
        if n > self.count or len(yaws) != n:
            raise ValueError(f"need at most {self.count} positions (n, 2) and n yaws, "
                             f"got {positions.shape} and {yaws.shape}")
        active, parked = self.mocap_ids[:n], self.mocap_ids[n:]
        data.mocap_pos[active, :2] = positions
        data.mocap_pos[active, 2] = floor_height
        data.mocap_quat[active] = np.stack(
            [np.cos(0.5 * yaws), np.zeros(n), np.zeros(n), np.sin(0.5 * yaws)], axis=1)
        data.mocap_pos[parked] = (0.0, 0.0, -PARK_DEPTH)
        data.mocap_quat[parked] = (1.0, 0.0, 0.0, 0.0)

    def park(self, data: mujoco.MjData) -> None:
        """Park every person (an episode without people)."""
        self.set_poses(data, np.zeros((0, 2)), np.zeros(0))

    def active(self, data: mujoco.MjData) -> np.ndarray:
        """(count,) bool: which people are placed in the scene (not parked)."""
        return data.mocap_pos[self.mocap_ids, 2] > -0.5 * PARK_DEPTH

    def positions(self, data: mujoco.MjData) -> np.ndarray:
        """(count, 2) world x, y of every person's mocap target, m (parked ones at the origin)."""
        return data.mocap_pos[self.mocap_ids, :2].copy()

    def yaws(self, data: mujoco.MjData) -> np.ndarray:
        """(count,) headings of the mocap targets, rad in [-pi, pi] (``arctan2``'s range)."""
        w, z = data.mocap_quat[self.mocap_ids][:, [0, 3]].T
        return np.arctan2(2.0 * w * z, 1.0 - 2.0 * z * z)
