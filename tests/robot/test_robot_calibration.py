"""Physical calibration: discrete steps land on target, arcs follow the unicycle, walls and people stop it.

Tolerances from the issue: FORWARD 0.25 m +- 10 %, TURN 10 deg +- 10 %, a 10 s arc within 10 cm of the ideal
unicycle. A step's displacement is measured from rest to rest (the step, then STOP until the robot is still):
at the end of one FORWARD step from rest the robot is still moving and has covered ~0.14 m here, where the
wheel speeds are set at once (the task ramps them, `twist_ramp`: 0.10 m; see `mjsocial.robot.actions`).
"""

import math

import mujoco
import numpy as np
import pytest

from mjsocial.constants import CONTROL_DT, FORWARD_STEP, ROBOT_RADIUS, TURN_ANGLE_DEG
from mjsocial.robot import BASES, OMEGA_MAX, V_MAX, DiscreteAction, twist_ramp
from robot_world import act, act_ramped, flat_world, reset, step, yaw_diff

A = DiscreteAction


@pytest.mark.parametrize("base", BASES)
def test_forward_step(base):
    model, data, robot = flat_world(base)
    p0 = robot.pose(data)
    act(model, data, robot, A.MOVE_FORWARD)
    act(model, data, robot, A.STOP, 3)
    dx, dy, dyaw = robot.pose(data) - p0
    assert dx == pytest.approx(FORWARD_STEP, rel=0.10)
    assert abs(dy) < 1e-3 and abs(dyaw) < 1e-3
    assert robot.velocity(data) == pytest.approx([0, 0, 0], abs=1e-3)
    # a run of FORWARD steps: 0.25 m per step once moving, 4 steps + STOP = 1 m
    reset(model, data, robot)
    xs = []
    for _ in range(4):
        act(model, data, robot, A.MOVE_FORWARD)
        xs.append(robot.pose(data)[0])
    act(model, data, robot, A.STOP, 3)
    assert np.diff(xs) == pytest.approx(FORWARD_STEP, rel=0.02)
    assert robot.pose(data)[0] - p0[0] == pytest.approx(4 * FORWARD_STEP, rel=0.05)


@pytest.mark.parametrize("base", BASES)
@pytest.mark.parametrize("action, sign", [(A.TURN_LEFT, 1), (A.TURN_RIGHT, -1)])
def test_turn_step(base, action, sign):
    model, data, robot = flat_world(base)
    p0 = robot.pose(data)
    act(model, data, robot, action)
    act(model, data, robot, A.STOP, 3)
    p1 = robot.pose(data)
    assert math.degrees(yaw_diff(p1[2], p0[2])) == pytest.approx(sign * TURN_ANGLE_DEG, rel=0.10)
    assert np.linalg.norm(p1[:2] - p0[:2]) < 5e-3                 # turns in place
    for _ in range(9):                                            # 9 more turns: 100 deg in all
        act(model, data, robot, action)
    act(model, data, robot, A.STOP, 3)
    assert math.degrees(yaw_diff(robot.pose(data)[2], p0[2])) == pytest.approx(sign * 10 * TURN_ANGLE_DEG, rel=0.03)


def _ideal(pose0, v, omega, t):
    x, y, yaw = pose0
    if abs(omega) < 1e-12:
        return np.array([x + v * t * math.cos(yaw), y + v * t * math.sin(yaw), yaw])
    yaw_t = yaw + omega * t
    return np.array([x + v / omega * (math.sin(yaw_t) - math.sin(yaw)),
                     y - v / omega * (math.cos(yaw_t) - math.cos(yaw)), yaw_t])


@pytest.mark.parametrize("base", BASES)
@pytest.mark.parametrize("v, omega", [(V_MAX, 0.0), (0.5, 0.3), (V_MAX, -OMEGA_MAX), (-0.5, 0.8)])
def test_arc_tracks_unicycle(base, v, omega):
    """After one control step to reach the commanded twist, 10 s of a constant (v, omega) stays within
    10 cm (and 3 deg) of the ideal unicycle started from the same pose."""
    model, data, robot = flat_world(base)
    robot.set_twist(data, v, omega)
    step(model, data, CONTROL_DT)
    pose0 = robot.pose(data)
    worst = 0.0
    for k in range(1, 41):
        step(model, data, CONTROL_DT)
        ideal = _ideal(pose0, v, omega, k * CONTROL_DT)
        worst = max(worst, float(np.linalg.norm(robot.pose(data)[:2] - ideal[:2])))
    assert worst < 0.10
    assert abs(math.degrees(yaw_diff(robot.pose(data)[2], ideal[2]))) < 3.0


@pytest.mark.parametrize("base", BASES)
@pytest.mark.parametrize("v, omega", [(V_MAX, -OMEGA_MAX), (0.5, 0.3), (-0.5, 0.8)])
def test_arc_through_the_tasks_ramped_commands_tracks_unicycle(base, v, omega):
    """As the continuous tasks command a twist: the first control step ramps the wheels from rest
    (`twist_ramp`, per physics step), then 10 s hold it; the robot stays within 10 cm of the unicycle."""
    model, data, robot = flat_world(base)
    dt = model.opt.timestep
    substeps = round(CONTROL_DT / dt)

    def drive(previous):
        for row in robot.controls(twist_ramp(previous, (v, omega), substeps, dt, robot.wheel_track)):
            data.ctrl[list(robot.actuator_ids)] = row
            mujoco.mj_step(model, data)

    drive((0.0, 0.0))
    pose0, worst = robot.pose(data), 0.0
    for k in range(1, 41):
        drive((v, omega))
        ideal = _ideal(pose0, v, omega, k * CONTROL_DT)
        worst = max(worst, float(np.linalg.norm(robot.pose(data)[:2] - ideal[:2])))
    assert worst < 0.10
    assert abs(math.degrees(yaw_diff(robot.pose(data)[2], ideal[2]))) < 3.0


@pytest.mark.parametrize("base", BASES)
def test_full_speed_under_a_table_top_stops_at_its_edge(base):
    """The navigation map keeps a 0.25 m column clear up to ROBOT_HEIGHT, so a table top at 0.71-0.75 m is
    blocked; the robot's collision column stops it there. Before, only its 0.5 m chassis and a 4 cm mast
    collided: the chassis went under the top and the mast, hitting the edge, spun the robot round."""
    table_x = 2.0
    model, data, robot = flat_world(base, table_x=table_x)
    table, column = model.geom("table").id, model.geom("robot/column").id
    robot.set_twist(data, V_MAX, 0.0)
    depths, front = [], []
    for _ in range(round(6.0 / model.opt.timestep)):
        mujoco.mj_step(model, data)
        depths += [-c.dist for c in data.contact[:data.ncon] if {int(c.geom1), int(c.geom2)} == {table, column}]
        front.append(robot.pose(data)[0] + ROBOT_RADIUS)
    # It hit the edge, < 2.5 cm deep: at full speed the robot covers 1.7 cm per MuJoCo step, so where in a step
    # it meets the edge sets how deep the first contact is found (1.0-1.2 cm with a column of the bumper's
    # radius, 1.9-2.0 cm with today's, 5 mm narrower), and the contact gives a little more in the next step.
    assert depths and max(depths) < 0.025
    # Held there, the base a few cm on at most (the column tilts back over the wheels as it hits; the wheels
    # pushing on rock it by a few mm), and not turned.
    held = np.array(front[-round(2.0 / model.opt.timestep):])
    assert table_x - 0.05 < held.min() and held.max() < table_x + 0.05 and np.ptp(held) < 0.02
    assert abs(robot.pose(data)[1]) < 0.05 and abs(robot.pose(data)[2]) < 0.05


@pytest.mark.parametrize("base", BASES)
def test_full_speed_into_wall_stops(base):
    wall_x = 2.0
    model, data, robot = flat_world(base, wall_x=wall_x)
    robot.set_twist(data, V_MAX, 0.0)
    front = []
    for _ in range(round(6.0 / model.opt.timestep)):              # 6 s, pushing on the wall for ~4 s
        mujoco.mj_step(model, data)
        front.append(robot.pose(data)[0] + ROBOT_RADIUS)
    assert max(front) < wall_x + 0.02                             # never through: < 2 cm penetration
    assert front[-1] > wall_x - 0.05                              # it did reach the wall
    assert abs(robot.velocity(data)[0]) < 0.05
    assert abs(robot.pose(data)[1]) < 0.05 and abs(robot.pose(data)[2]) < 0.05


@pytest.mark.parametrize("height", [0.75, 0.9])
def test_an_oblique_hit_on_a_table_edge_does_not_tip_the_robot(height):
    """At full speed into the edge of a table top (0.75 m) or a kitchen worktop (0.9 m) 17 deg off square, the
    robot stops at the edge, its body stays within 8 deg of upright and, once it has hit, it holds its heading.
    Before the outriggers it rolled over the edge from its rear caster to a wheel (24 deg at 0.75 m) and swung
    from -61 to +65 deg in yaw; with frictionless outriggers it still swung by 67 deg at 0.9 m: pushing an
    edge that high tips it back onto its rear supports, and the skids' friction (0.3) damps the yawing. At
    some other heights it still swings, by up to 38 deg (`python -m eval.benchmarks.edges`)."""
    table_x = 2.0
    model, data, robot = flat_world("diffdrive", table_x=table_x, table_height=height)
    reset(model, data, robot, yaw=0.3)
    robot.set_twist(data, V_MAX, 0.0)
    tilt, front, yaws = 0.0, [], []
    for _ in range(round(8.0 / model.opt.timestep)):
        mujoco.mj_step(model, data)
        tilt = max(tilt, math.degrees(robot.tilt(data)))
        front.append(robot.pose(data)[0] + ROBOT_RADIUS)
        yaws.append(robot.pose(data)[2])
    assert table_x - 0.05 < front[-1] < table_x + 0.05   # at the edge, not under the top
    assert tilt < 8.0   # 5.5 deg as it hits
    assert math.degrees(np.ptp(yaws[-round(4.0 / model.opt.timestep):])) < 5.0   # held, the wheels pushing on


@pytest.mark.parametrize("heading_deg", [50, 60])
def test_pressed_against_a_wall_at_an_angle_it_turns_either_way(heading_deg):
    """8 FORWARDs into a wall 50-60 deg off square leave the robot pressed against it; 10 TURNs then turn it by
    at least 45 deg either way (100 deg asked for). Its bumper's friction (0.3) lets it slide along the wall;
    with the wall's friction (1) the wheel pushing on wedged the robot against the wall, and a TURN_RIGHT
    turned it by less than 1 deg (`python -m eval.benchmarks.walls` counts such jams in the val scenes)."""
    wall_x = 1.0
    model, data, robot = flat_world("diffdrive", wall_x=wall_x)
    wall = model.geom("wall").id
    for turn in (A.TURN_LEFT, A.TURN_RIGHT):
        reset(model, data, robot, yaw=math.radians(heading_deg))
        twist = act_ramped(model, data, robot, (0.0, 0.0), A.MOVE_FORWARD, 8)
        assert any(wall in (c.geom1, c.geom2) for c in data.contact[:data.ncon])   # pressed against it
        yaw = robot.pose(data)[2]
        act_ramped(model, data, robot, twist, turn, 10)
        assert abs(math.degrees(yaw_diff(robot.pose(data)[2], yaw))) >= 45.0, turn


def test_person_stops_robot_with_contact():
    """A (mocap) person in the way stops the robot; MuJoCo reports the contact of its column with the person."""
    model, data, robot = flat_world("diffdrive", human_xy=(1.5, 0.0))
    human = model.geom("human").id
    robot.set_twist(data, V_MAX, 0.0)
    touched = False
    for _ in range(round(4.0 / model.opt.timestep)):              # 4 s
        mujoco.mj_step(model, data)
        touched |= any(human in (c.geom1, c.geom2) for c in data.contact[:data.ncon])
    assert touched
    assert robot.pose(data)[0] < 1.5 - 0.3 - ROBOT_RADIUS + 0.05   # not through the person
