"""The physical robot: MJCF model, actions, odometry.

- `add_robot(spec, base, name)` attaches the differential-drive (or idealised planar) robot to a scene
  `mujoco.MjSpec`; `Robot.from_model(model, name)` reads and writes its pose, twist and wheel angles.
- `discrete_twist` / `continuous_twist` turn actions into a robot-frame twist (v [m/s], omega [rad/s]);
  the task ramps the wheel commands from the last twist to it over the control step (`twist_ramp`, one
  row of `Robot.controls` per physics step). `Robot.set_twist` holds a twist instead (for driving the
  robot directly, as `tests/robot` does).
- `Odometry` is the pose estimate behind the GPS+compass sensor (ground truth, or wheel dead reckoning
  with optional `OdometryNoise`).
"""

from mjsocial.robot.actions import (
    DISCRETE_TWISTS,
    FORWARD_SPEED,
    NUM_DISCRETE_ACTIONS,
    OMEGA_MAX,
    TURN_RATE,
    V_MAX,
    DiscreteAction,
    check_twist,
    continuous_twist,
    discrete_action,
    discrete_twist,
)
from mjsocial.robot.model import (
    ASSET_DIR,
    BASES,
    COLLISION_BIT_HUMAN,
    COLLISION_BIT_SCENE,
    Robot,
    add_robot,
    camera_fovy_deg,
    configure_physics,
    TURN_ACCELERATION,
    WHEEL_ACCELERATION,
    robot_xml_path,
    twist_ramp,
    wheel_speeds,
)
from mjsocial.robot.odometry import MODES as ODOMETRY_MODES
from mjsocial.robot.odometry import Odometry, OdometryNoise, integrate_unicycle

__all__ = [
    "ASSET_DIR", "BASES", "COLLISION_BIT_HUMAN", "COLLISION_BIT_SCENE", "DISCRETE_TWISTS", "DiscreteAction",
    "FORWARD_SPEED", "NUM_DISCRETE_ACTIONS", "ODOMETRY_MODES", "OMEGA_MAX", "Odometry", "OdometryNoise", "Robot",
    "TURN_RATE",
    "V_MAX", "add_robot", "camera_fovy_deg", "check_twist", "configure_physics", "continuous_twist",
    "discrete_action", "discrete_twist", "integrate_unicycle", "robot_xml_path", "twist_ramp", "wheel_speeds",
    "TURN_ACCELERATION", "WHEEL_ACCELERATION",
]
