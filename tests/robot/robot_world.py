"""Flat test worlds for the robot tests, built with MjSpec (box floor: planes render slowly).

Frame: MuJoCo world, Z up, metres. Floor top at z = 0. Optional wall: a box whose -x face is at
``wall_x``; optional table top (see `flat_world`); optional human: a mocap capsule (r = HUMAN_RADIUS,
HUMAN_HEIGHT tall) standing at ``human_xy``.
"""

from __future__ import annotations

import mujoco
import numpy as np

from mjsocial.constants import CONTROL_DT, GROUP_HUMANS, GROUP_SCENE_VISUAL, HUMAN_HEIGHT, HUMAN_RADIUS
from mjsocial.robot import COLLISION_BIT_HUMAN, COLLISION_BIT_SCENE, Robot, add_robot, discrete_twist, twist_ramp

BOX = mujoco.mjtGeom.mjGEOM_BOX


def flat_world(base: str = "diffdrive", wall_x: float | None = None, human_xy=None, table_x: float | None = None,
               table_height: float = 0.75):
    """Compile a flat world with one robot ``"robot"``; returns (model, data, Robot) at rest at the origin.
    ``table_x``: a table top (4 cm thick, its top ``table_height`` m up, no legs: the robot's chassis would
    pass under it) whose near edge is at x = table_x."""
    spec = mujoco.MjSpec()
    w = spec.worldbody
    scene = dict(contype=COLLISION_BIT_SCENE, conaffinity=COLLISION_BIT_SCENE, group=GROUP_SCENE_VISUAL)
    w.add_geom(name="floor", type=BOX, size=[30, 30, 0.05], pos=[0, 0, -0.05], **scene)
    if wall_x is not None:
        w.add_geom(name="wall", type=BOX, size=[0.05, 3, 1], pos=[wall_x + 0.05, 0, 1], **scene)
    if table_x is not None:
        w.add_geom(name="table", type=BOX, size=[0.5, 3, 0.02], pos=[table_x + 0.5, 0, table_height - 0.02], **scene)
    if human_xy is not None:
        body = w.add_body(name="human", mocap=True, pos=[human_xy[0], human_xy[1], HUMAN_HEIGHT / 2])
        body.add_geom(name="human", type=mujoco.mjtGeom.mjGEOM_CAPSULE, group=GROUP_HUMANS,
                      size=[HUMAN_RADIUS, HUMAN_HEIGHT / 2 - HUMAN_RADIUS, 0],
                      contype=COLLISION_BIT_HUMAN, conaffinity=0)
    w.add_light(pos=[0, 0, 6], dir=[0, 0, -1], type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL)
    add_robot(spec, base)
    model = spec.compile()
    data = mujoco.MjData(model)
    robot = Robot.from_model(model)
    reset(model, data, robot)
    return model, data, robot


def reset(model, data, robot, x=0.0, y=0.0, yaw=0.0):
    """Put the robot at (x, y, yaw) and let it settle for 0.2 s."""
    mujoco.mj_resetData(model, data)
    robot.set_pose(data, x, y, yaw)
    mujoco.mj_forward(model, data)
    step(model, data, 0.2)


def step(model, data, seconds: float) -> None:
    for _ in range(int(round(seconds / model.opt.timestep))):
        mujoco.mj_step(model, data)


def act(model, data, robot, action: int, n: int = 1) -> None:
    """Hold discrete ``action`` for ``n`` control steps."""
    robot.set_twist(data, *discrete_twist(action))
    step(model, data, n * CONTROL_DT)


def act_ramped(model, data, robot, previous: tuple, action: int, n: int = 1) -> tuple:
    """Hold discrete ``action`` for ``n`` control steps as the task drives it: the wheel commands ramp from the
    ``previous`` twist (v m/s, omega rad/s) over each step (`twist_ramp`). Returns the twist held last."""
    substeps = round(CONTROL_DT / model.opt.timestep)
    target = tuple(discrete_twist(action))
    for _ in range(n):
        for row in robot.controls(twist_ramp(previous, target, substeps, model.opt.timestep, robot.wheel_track)):
            data.ctrl[list(robot.actuator_ids)] = row
            mujoco.mj_step(model, data)
        previous = target
    return previous


def yaw_diff(a: float, b: float) -> float:
    """a - b wrapped to (-pi, pi] (rad)."""
    return float((a - b + np.pi) % (2 * np.pi) - np.pi)
