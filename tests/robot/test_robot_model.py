"""The robot MJCF, add_robot and the Robot accessor: names, masses, camera, collision bits, pose I/O."""

import math

import mujoco
import numpy as np
import pytest

from mjsocial.constants import CAMERA_HEIGHT, GROUP_ROBOT, PHYSICS_DT, ROBOT_HEIGHT, ROBOT_RADIUS
from mjsocial.robot import BASES, Robot, add_robot, camera_fovy_deg, twist_ramp
from robot_world import flat_world, step

GEOM = mujoco.mjtObj.mjOBJ_GEOM


def _robot_geoms(model):
    return [i for i in range(model.ngeom) if model.geom(i).name.startswith("robot/")]


@pytest.mark.parametrize("base", BASES)
def test_names_masses_and_options(base):
    model, data, robot = flat_world(base)
    assert robot.base == base
    assert robot.camera_name == "robot/depth" and robot.site_name == "robot/centre"
    for name in robot.joint_names:
        assert model.joint(name).id >= 0
    for name in robot.actuator_names:
        assert model.actuator(name).id >= 0
    assert 20.0 <= model.body_subtreemass[robot.body_id] <= 40.0
    assert model.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    assert model.opt.timestep == PHYSICS_DT
    # What collides: the column the navigation map keeps clear, a bumper below 0.4 m and the column above it
    # (5 mm narrower: a wall is pressed by the bumper alone)
    bumper, column = model.geom("robot/bumper"), model.geom("robot/column")
    for part, (bottom, top), radius in ((bumper, (0.1, 0.4), ROBOT_RADIUS),
                                        (column, (0.4, ROBOT_HEIGHT), ROBOT_RADIUS - 0.005)):
        assert part.type[0] == mujoco.mjtGeom.mjGEOM_CYLINDER and part.size[0] == pytest.approx(radius)
        assert part.pos[2] - part.size[1] == pytest.approx(bottom) and part.pos[2] + part.size[1] == pytest.approx(top)
        assert part.rgba[3] == 0   # drawn: the chassis, mast and head, which collide with nothing
    # the bumper's friction wins against the scene's (MuJoCo takes the higher priority's, else the larger)
    assert bumper.friction[0] == pytest.approx(0.3) and bumper.priority[0] > model.geom("floor").priority[0]
    for name in ("chassis", "mast", "head"):
        assert model.geom(f"robot/{name}").contype[0] == model.geom(f"robot/{name}").conaffinity[0] == 0
    assert all(model.geom_group[i] == GROUP_ROBOT for i in _robot_geoms(model))
    assert robot.wheel_radius == pytest.approx(0.1) and robot.wheel_track == pytest.approx(0.3)


def test_diffdrive_wheels_are_spheres_on_hinges_with_velocity_actuators():
    model, data, robot = flat_world("diffdrive")
    for side in ("left", "right"):
        assert model.geom(f"robot/{side}_wheel").type[0] == mujoco.mjtGeom.mjGEOM_SPHERE
        assert model.joint(f"robot/{side}_wheel").type[0] == mujoco.mjtJoint.mjJNT_HINGE
        act = model.actuator(f"robot/{side}_wheel")
        assert act.biastype[0] == mujoco.mjtBias.mjBIAS_AFFINE and act.biasprm[2] < 0   # velocity servo
    assert model.joint("robot/free").type[0] == mujoco.mjtJoint.mjJNT_FREE
    # Supports under the chassis: two frictionless casters that the robot tips onto as it brakes or speeds
    # up, and four outrigger skids (friction 0.3) a little higher, which it reaches when it pushes something
    # or rolls. Heights above the floor at rest:
    for names, clearance, condim, friction in (
            (("caster_front", "caster_rear"), 0.002, 1, 0.0),
            (("outrigger_front_left", "outrigger_front_right", "outrigger_rear_left", "outrigger_rear_right"),
             0.005, 3, 0.3)):
        for name in names:
            geom = model.geom(f"robot/{name}")   # priority: its friction wins against the floor's
            assert geom.condim[0] == condim and geom.friction[0] == pytest.approx(friction), name
            assert geom.priority[0] > model.geom("floor").priority[0], name
            assert np.hypot(*geom.pos[:2]) + geom.size[0] <= ROBOT_RADIUS + 1e-3, name   # to 1 mm
            assert data.geom_xpos[geom.id][2] - geom.size[0] == pytest.approx(clearance, abs=1e-3), name


def test_bases_share_chassis_and_camera():
    a, _, _ = flat_world("diffdrive")
    b, _, _ = flat_world("planar")
    for geom in ("robot/bumper", "robot/column", "robot/chassis", "robot/mast", "robot/head"):
        for field in ("type", "size", "pos", "contype", "conaffinity", "group", "friction", "priority"):
            assert np.array_equal(getattr(a.geom(geom), field), getattr(b.geom(geom), field)), (geom, field)
    for field in ("pos", "quat", "fovy"):
        assert np.allclose(getattr(a.camera("robot/depth"), field), getattr(b.camera("robot/depth"), field))
    assert np.allclose(a.site("robot/centre").pos, b.site("robot/centre").pos)


@pytest.mark.parametrize("base", BASES)
@pytest.mark.parametrize("yaw", [0.0, math.pi / 2, -2.5])
def test_camera_height_and_direction(base, yaw):
    model, data, robot = flat_world(base)
    robot.set_pose(data, 1.0, -2.0, yaw)
    mujoco.mj_forward(model, data)
    step(model, data, 0.5)
    cam = robot.camera_id
    assert data.cam_xpos[cam][2] == pytest.approx(CAMERA_HEIGHT, abs=2e-3)
    assert data.cam_xpos[cam][:2] == pytest.approx(robot.pose(data)[:2], abs=1e-3)
    look = -data.cam_xmat[cam].reshape(3, 3)[:, 2]          # MuJoCo cameras look along their -z
    up = data.cam_xmat[cam].reshape(3, 3)[:, 1]
    assert look == pytest.approx([math.cos(yaw), math.sin(yaw), 0.0], abs=2e-3)
    assert up == pytest.approx([0.0, 0.0, 1.0], abs=2e-3)
    assert model.cam_fovy[cam] == pytest.approx(90.0)


def test_camera_fovy_for_non_square_images():
    assert camera_fovy_deg(256, 256) == pytest.approx(90.0)
    fovy = camera_fovy_deg(320, 240)
    assert math.degrees(2 * math.atan(math.tan(math.radians(fovy) / 2) * 320 / 240)) == pytest.approx(90.0)
    with pytest.raises(ValueError, match="width=0"):
        camera_fovy_deg(0, 10)


def test_unknown_base_and_bad_names():
    spec = mujoco.MjSpec()
    with pytest.raises(ValueError, match="'tracked'.*diffdrive, planar"):
        add_robot(spec, "tracked")
    with pytest.raises(ValueError, match="'a/b'"):
        add_robot(spec, name="a/b")
    add_robot(spec)
    with pytest.raises(ValueError, match="already has a robot named 'robot'"):
        add_robot(spec)
    add_robot(spec, "planar", name="twin")             # two robots side by side compile
    model = spec.compile()
    assert Robot.from_model(model, "twin").base == "planar"
    with pytest.raises(ValueError, match="'ghost/base'"):
        Robot.from_model(model, "ghost")


def test_collision_bits_human_touches_robot_not_scene():
    """A human capsule (contype 2, conaffinity 0) overlapping the robot makes contacts with its bumper and
    column; the same capsule standing on the floor and in the wall makes none."""
    model, data, robot = flat_world("diffdrive", wall_x=0.45, human_xy=(0.5, 0.0))
    mujoco.mj_resetData(model, data)                   # the settling steps pushed the robot away
    robot.set_pose(data, 0.0, 0.0, 0.0)
    mujoco.mj_forward(model, data)
    human = model.geom("human").id
    pairs = {frozenset((int(c.geom1), int(c.geom2))) for c in data.contact[:data.ncon]}
    touching = {model.geom(g).name for p in pairs if human in p for g in p if g != human}
    assert touching == {"robot/bumper", "robot/column"}


@pytest.mark.parametrize("base", BASES)
def test_pose_roundtrip_and_rest(base):
    model, data, robot = flat_world(base)
    robot.set_pose(data, 2.0, -1.0, 3.0)
    mujoco.mj_forward(model, data)
    assert robot.pose(data) == pytest.approx([2.0, -1.0, 3.0])
    step(model, data, 2.0)                              # at rest: stays put, upright
    assert robot.pose(data) == pytest.approx([2.0, -1.0, 3.0], abs=1e-3)
    assert robot.tilt(data) < math.radians(0.5)
    assert robot.velocity(data) == pytest.approx([0, 0, 0], abs=1e-3)
    if base == "diffdrive":                             # resting on both wheels
        touching = {model.geom(int(g)).name for c in data.contact[:data.ncon] for g in (c.geom1, c.geom2)}
        assert {"robot/left_wheel", "robot/right_wheel", "floor"} <= touching
    robot.set_pose(data, 0.0, 0.0, 4.0)                 # yaw read back wrapped to (-pi, pi]
    assert robot.pose(data)[2] == pytest.approx(4.0 - 2 * math.pi)
    with pytest.raises(ValueError, match="yaw must be finite, got nan"):
        robot.set_pose(data, 0.0, 0.0, float("nan"))


@pytest.mark.parametrize("base", BASES)
def test_velocity_is_in_robot_frame(base):
    model, data, robot = flat_world(base)
    robot.set_pose(data, 0.0, 0.0, math.pi / 2)         # facing world +y
    mujoco.mj_forward(model, data)
    robot.set_twist(data, 0.5, 0.0)
    step(model, data, 1.0)
    v, lateral, yaw_rate = robot.velocity(data)
    assert v == pytest.approx(0.5, abs=0.01) and lateral == pytest.approx(0.0, abs=0.01)
    assert yaw_rate == pytest.approx(0.0, abs=0.01)
    assert robot.pose(data)[1] > 0.3
    assert robot.world_velocity(data) == pytest.approx([0.0, 0.5], abs=0.01)   # facing +y: world +y


@pytest.mark.parametrize("base, v, omega, actuator", [("diffdrive", 3.0, 0.0, "left_wheel"),
                                                      ("diffdrive", 1.0, 4.0, "right_wheel"),
                                                      ("planar", 3.0, 0.0, "forward"), ("planar", 0.0, -3.5, "yaw")])
def test_set_twist_refuses_controls_outside_the_actuators_ctrlrange(base, v, omega, actuator):
    """MuJoCo clamps ctrl to ctrlrange: set_twist(3.0, 0) drove the diffdrive at 1.5 m/s, the planar base at 2."""
    model, data, robot = flat_world(base)
    before = data.ctrl.copy()
    with pytest.raises(ValueError, match=f"{actuator} = .* outside its ctrlrange"):
        robot.set_twist(data, v, omega)
    assert np.array_equal(data.ctrl, before)
    robot.set_twist(data, 1.0, 0.5)   # within range: accepted


# --- Mutation-audit additions: the wheel-command ramp, the actuator controls, the robot-frame velocity ------


def test_twist_ramp_changes_each_rim_speed_at_its_acceleration_then_holds():
    """15 substeps of 1/60 s, track 0.3 m. v moves 3 m/s^2 x 1/60 s = 0.05 m/s per substep; omega's rim share
    (omega x 0.15 m) moves 2 m/s^2 x 1/60 s, i.e. omega moves (2 / 60) / 0.15 = 0.2222 rad/s per substep.
    Substep k (1-based) has had k increments; each part stops at its target."""
    dt, track, k = 1.0 / 60.0, 0.3, np.arange(1, 16)
    # FORWARD after a left turn: v up from 0 (not reached in one step), omega down from 0.7 to 0 by substep 4.
    ramp = twist_ramp((0.0, 0.7), (1.0, 0.0), 15, dt, track)
    assert ramp.shape == (15, 2)
    assert ramp[:, 0] == pytest.approx(0.05 * k)
    assert ramp[:, 1] == pytest.approx(np.maximum(0.7 - (2.0 / 60.0 / 0.15) * k, 0.0))
    assert ramp[3:, 1].tolist() == [0.0] * 12                     # held exactly at the target
    # Braking from full speed while turning right: v down by 0.05 per substep; omega from +0.2 to -0.5.
    ramp = twist_ramp((1.0, 0.2), (0.0, -0.5), 15, dt, track)
    assert ramp[:, 0] == pytest.approx(1.0 - 0.05 * k)
    assert ramp[:, 1] == pytest.approx(np.maximum(0.2 - (2.0 / 60.0 / 0.15) * k, -0.5))
    # Other accelerations as given, and no change where the twist part does not change.
    ramp = twist_ramp((0.5, -0.3), (0.5, 0.3), 4, 0.1, 0.4, acceleration=1.0, turn_acceleration=0.5)
    assert ramp[:, 0].tolist() == [0.5] * 4
    assert ramp[:, 1] == pytest.approx([-0.3 + 0.25, -0.3 + 0.5, 0.3, 0.3])   # 0.5 / 0.2 = 2.5 rad/s^2
    assert twist_ramp((0.2, 0.1), (0.2, 0.1), 3, dt, track).tolist() == [[0.2, 0.1]] * 3


@pytest.mark.parametrize("base", BASES)
def test_controls_map_twists_to_each_actuator(base):
    """diffdrive: wheel radius 0.1 m, track 0.3 m, so (v, omega) -> ((v - 0.15 omega) / 0.1, (v + 0.15 omega) /
    0.1) on (left, right); planar: (forward, lateral, yaw) = (v, 0, omega)."""
    _, _, robot = flat_world(base)
    twists = np.array([[0.5, 1.0], [1.0, 0.0], [0.0, -0.7], [-0.4, 0.2]])
    controls = robot.controls(twists)
    if base == "diffdrive":
        assert robot.actuator_names == ("robot/left_wheel", "robot/right_wheel")
        assert controls == pytest.approx(np.array([[3.5, 6.5], [10.0, 10.0], [1.05, -1.05], [-4.3, -3.7]]))
    else:
        assert robot.actuator_names == ("robot/forward", "robot/lateral", "robot/yaw")
        assert controls == pytest.approx(np.array([[0.5, 0, 1.0], [1.0, 0, 0.0], [0.0, 0, -0.7], [-0.4, 0, 0.2]]))


@pytest.mark.parametrize("base", BASES)
@pytest.mark.parametrize("yaw, world, expected", [
    (math.pi / 2, (-0.2, 0.5), (0.5, 0.2)),      # facing +y: forward is +y, left is -x
    (math.pi, (0.3, 0.4), (-0.3, -0.4)),         # facing -x: forward is -x, left is -y
    (-math.pi / 2, (0.3, 0.0), (0.0, 0.3)),      # facing -y: left is +x
])
def test_velocity_rotates_the_world_velocity_into_the_robot_frame(base, yaw, world, expected):
    model, data, robot = flat_world(base)
    robot.set_pose(data, 0.0, 0.0, yaw)
    if base == "diffdrive":
        data.qvel[robot.dof_adr[0]:robot.dof_adr[0] + 2] = world
    else:
        data.qvel[robot.dof_adr[0]], data.qvel[robot.dof_adr[1]] = world
    assert robot.velocity(data) == pytest.approx([*expected, 0.0], abs=1e-12)
    assert robot.world_velocity(data) == pytest.approx(world)
