"""Scanned scenes rarely have their floor at z = 0: the robot must stand and drive on it wherever it is."""

import mujoco
import numpy as np
import pytest

from mjsocial.robot import Robot, add_robot


@pytest.mark.parametrize("base", ["diffdrive", "planar"])
def test_robot_rests_and_drives_on_a_raised_floor(base):
    floor = 0.4
    spec = mujoco.MjSpec()
    spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[5, 5, 0.05], pos=[0, 0, floor - 0.05],
                            contype=1, conaffinity=1)
    add_robot(spec, base=base, floor_height=floor)
    model = spec.compile()
    data = mujoco.MjData(model)
    robot = Robot.from_model(model)
    robot.set_pose(data, 1.0, -0.5, 0.3, floor_height=floor)
    mujoco.mj_forward(model, data)
    start_z = data.xpos[robot.body_id][2]
    robot.set_twist(data, 0.5, 0.0)
    for _ in range(round(1.0 / model.opt.timestep)):             # 1 s
        mujoco.mj_step(model, data)
    x, y, yaw = robot.pose(data)
    assert data.xpos[robot.body_id][2] == pytest.approx(start_z, abs=0.01)
    assert start_z == pytest.approx(floor, abs=0.02)
    assert np.hypot(x - 1.0, y + 0.5) == pytest.approx(0.5, rel=0.2)   # 1 s at 0.5 m/s, less the spin-up
    assert yaw == pytest.approx(0.3, abs=0.05)
