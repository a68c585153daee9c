"""The physical robot: MJCF assets, attaching them to a scene spec, and a named accessor.

Two bases share one collision column (radius ``ROBOT_RADIUS`` from 0.1 m up to ``ROBOT_HEIGHT``: the
column the navigation map keeps clear; its lowest 0.3 m, the ``bumper``, has friction 0.3 against
everything, the rest, the ``column``, 5 mm narrower, 1 against the scene), chassis, mast and head (drawn), centre site
and depth camera (``assets/robot/*.xml``):

- ``"diffdrive"`` (default): a free-floating body that moves only through two driven sphere wheels
  (hinges with velocity actuators, ctrl = wheel angular velocity in rad/s), two frictionless sphere
  casters and four outrigger skids (friction 0.3), under full contact physics. Walls block it; people
  stop it. Total mass 29 kg.
- ``"planar"``: an idealised base with slide ``x``, slide ``y`` and hinge ``yaw`` joints (world axes) whose
  velocity actuators servo the robot-frame twist directly. Same geometry and camera; for ablating physics.

Frames and units. MuJoCo world: Z up, metres, seconds, radians. Robot frame: x forward, y left, origin on
the floor below the chassis centre. A planar pose is ``(x, y, yaw)``: position of that origin in world
metres and the heading of the robot's x axis, radians counter-clockwise from world +x, in [-pi, pi]
(``math.atan2``'s range: both ends are the heading straight along -x).

Names. ``add_robot(spec, name="robot")`` attaches every element under the prefix ``"robot/"``:
body ``robot/base``, site ``robot/centre`` (chassis centre, 0.3 m up), camera ``robot/depth`` (1.25 m up
on the robot's vertical axis, looking along +x, image-up = +z), joints ``robot/free``,
``robot/left_wheel``, ``robot/right_wheel`` (diffdrive) or ``robot/x``, ``robot/y``, ``robot/yaw``
(planar), actuators ``robot/left_wheel``, ``robot/right_wheel`` or ``robot/forward``, ``robot/lateral``,
``robot/yaw``. `Robot` holds these names and the array addresses behind them.

Collision scheme (contype / conaffinity bits; MuJoCo makes a contact between geoms a and b when
``contype[a] & conaffinity[b] or contype[b] & conaffinity[a]``):

====================================  =======  ===========  =======================================
geoms                                 contype  conaffinity  collides with
====================================  =======  ===========  =======================================
floor, scene collision hulls          1        1            each other (harmless: all static), robot
human capsules (mocap)                2        0            robot bumper and column only (not scene,
                                                           not humans)
robot bumper, column (invisible)      1        1|2 = 3      scene and humans
robot wheels, casters, outriggers     1        1            floor and scene only
robot chassis, mast, head, visuals    0        0            nothing (drawn only)
====================================  =======  ===========  =======================================

Humans (bit 2) therefore produce MuJoCo contacts with the robot's body, which the task reads to detect a
robot-human collision, while humans never touch the floor, the walls or each other (ORCA handles that).
Every robot geom is in geom group 2 (``GROUP_ROBOT``), which the robot's own depth camera hides; the
camera sits inside the head, so a renderer that shows group 2 sees only the head from inside.

Camera field of view. MJCF ``fovy`` is the vertical field of view; the camera is compiled with
fovy = 90 deg, i.e. hfov = 90 deg for a square image. For a W x H image set
``model.cam_fovy[cam] = camera_fovy_deg(W, H)`` (hfov stays ``CAMERA_HFOV_DEG``).

Physics. The robot is calibrated with the ``implicitfast`` integrator at ``PHYSICS_DT`` = 1/60 s, 15 steps
per control step (explicit Euler with velocity actuators diverges), elliptic friction cones and
``impratio`` 10; `add_robot` sets these on the scene spec (`configure_physics`) unless told not to. The
wheel servo gain and contact stiffness in ``diffdrive.xml`` are tuned for that timestep: with another one,
rerun ``tests/robot``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from mjsocial.constants import CAMERA_HFOV_DEG, COLLISION_BIT_HUMAN, COLLISION_BIT_SCENE, PHYSICS_DT
from mjsocial.frames import wrap_angle
from mjsocial.paths import assets_dir

BASES = ("diffdrive", "planar")

#: Folder of the robot MJCF files (``assets/robot``; see `mjsocial.paths.assets_dir`).
ASSET_DIR = assets_dir() / "robot"

IMPRATIO = 10.0              # friction-to-normal impedance ratio set by configure_physics

ROBOT_BODY_CONTYPE = COLLISION_BIT_SCENE
ROBOT_BODY_CONAFFINITY = COLLISION_BIT_SCENE | COLLISION_BIT_HUMAN
ROBOT_WHEEL_CONTYPE = COLLISION_BIT_SCENE
ROBOT_WHEEL_CONAFFINITY = COLLISION_BIT_SCENE


def robot_xml_path(base: str = "diffdrive") -> Path:
    """Path of the MJCF file of ``base`` (one of `BASES`)."""
    _check_base(base)
    path = ASSET_DIR / f"{base}.xml"
    if not path.is_file():
        raise FileNotFoundError(f"robot MJCF for base={base!r} not found at {path} "
                                "(the assets/ folder ships with the source tree)")
    return path


def camera_fovy_deg(width: int, height: int, hfov_deg: float = CAMERA_HFOV_DEG) -> float:
    """The MJCF ``fovy`` (vertical field of view, degrees) giving ``hfov_deg`` on a W x H image."""
    if int(width) != width or int(height) != height or width <= 0 or height <= 0:
        raise ValueError(f"image size must be positive integers, got width={width!r}, height={height!r}")
    if not 0.0 < hfov_deg < 180.0:
        raise ValueError(f"hfov_deg must be in (0, 180) degrees, got {hfov_deg!r}")
    return math.degrees(2.0 * math.atan(math.tan(math.radians(hfov_deg) / 2.0) * height / width))


def add_robot(spec: mujoco.MjSpec, base: str = "diffdrive", name: str = "robot", *,
              configure_option: bool = True, floor_height: float = 0.0) -> None:
    """Attach the robot to ``spec``'s world body under the name prefix ``name + "/"``.

    Args:
      spec: the scene, built with `mujoco.MjSpec`. Its floor must be contype = conaffinity = 1.
      base: ``"diffdrive"`` (wheels and contact physics) or ``"planar"`` (idealised slides and hinge).
      name: element prefix; several robots need distinct names. Must not contain ``"/"``.
      floor_height: z of the floor the robot drives on, metres (scanned scenes rarely have it at 0).
      configure_option: set ``spec.option`` to what the robot is calibrated for (`configure_physics`).
        Pass False only if the caller sets the same options itself (MuJoCo warns on a mismatch and
        keeps the scene's values).

    The robot starts at the world origin facing +x; place it with `Robot.set_pose` on the MjData.
    """
    _check_base(base)
    if not isinstance(name, str) or not name or "/" in name:
        raise ValueError(f"robot name must be a non-empty string without '/', got {name!r}")
    if spec.body(f"{name}/base") is not None:
        raise ValueError(f"the spec already has a robot named {name!r} (body {name}/base)")
    child = mujoco.MjSpec.from_file(str(robot_xml_path(base)))
    if configure_option:   # before attaching, so that the parent and child options agree
        configure_physics(spec)
    spec.attach(child, prefix=f"{name}/", frame=spec.worldbody.add_frame(pos=[0.0, 0.0, float(floor_height)]))


def configure_physics(spec: mujoco.MjSpec) -> None:
    """Set the simulation options the robot is calibrated for on ``spec``.

    ``implicitfast`` integrator, timestep ``PHYSICS_DT``, elliptic friction cones with ``impratio`` 10
    (stiff tangential contacts: sphere wheels neither creep nor wind up in turns).
    """
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.timestep = PHYSICS_DT
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    spec.option.impratio = IMPRATIO


def _check_base(base: str) -> None:
    if base not in BASES:
        raise ValueError(f"unknown robot base {base!r}; valid bases: {', '.join(BASES)}")


def _id(model: mujoco.MjModel, obj: mujoco.mjtObj, full: str) -> int:
    i = mujoco.mj_name2id(model, obj, full)
    if i < 0:
        raise ValueError(f"model has no {obj.name[6:].lower()} named {full!r}: was the robot added "
                         "with add_robot() under this name?")
    return i


def yaw_from_quat(quat: np.ndarray) -> float:
    """Heading (rad, CCW from world +x) of a body's x axis projected on the floor, from a (w,x,y,z) quat."""
    w, x, y, z = quat
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


@dataclass(frozen=True)
class Robot:
    """Names and array addresses of one robot in a compiled model; reads and writes its state.

    Build it with `Robot.from_model`. Attributes ending in ``_name`` are full element names (for
    dm_control's ``physics.named``); the ``*_adr`` / ``*_id`` fields index ``MjData`` arrays directly.
    """

    name: str
    base: str
    body_name: str
    site_name: str
    camera_name: str
    joint_names: tuple[str, ...]
    actuator_names: tuple[str, ...]
    body_id: int
    camera_id: int
    qpos_adr: tuple[int, ...]        # first qpos address of each joint in joint_names
    dof_adr: tuple[int, ...]         # first qvel address of each joint in joint_names
    actuator_ids: tuple[int, ...]
    wheel_radius: float              # m, sphere wheel radius (read from the model)
    wheel_track: float               # m, distance between the two wheel centres (read from the model)
    ctrl_limits: tuple[tuple[float, float], ...] = ()  # each actuator's ctrlrange (-inf, inf: none)

    @classmethod
    def from_model(cls, model: mujoco.MjModel, name: str = "robot") -> "Robot":
        """Find the robot ``name`` in ``model`` and detect its base from its joints."""
        p = f"{name}/"
        body_id = _id(model, mujoco.mjtObj.mjOBJ_BODY, p + "base")
        if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, p + "free") >= 0:
            base, joints, acts = "diffdrive", ("free", "left_wheel", "right_wheel"), ("left_wheel", "right_wheel")
        elif mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, p + "x") >= 0:
            base, joints, acts = "planar", ("x", "y", "yaw"), ("forward", "lateral", "yaw")
        else:
            raise ValueError(f"robot {name!r} has neither a 'free' nor an 'x' joint; valid bases: {', '.join(BASES)}")
        jids = [_id(model, mujoco.mjtObj.mjOBJ_JOINT, p + j) for j in joints]
        aids = [_id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, p + a) for a in acts]
        if base == "diffdrive":
            gl = _id(model, mujoco.mjtObj.mjOBJ_GEOM, p + "left_wheel")
            bl = _id(model, mujoco.mjtObj.mjOBJ_BODY, p + "left_wheel")
            br = _id(model, mujoco.mjtObj.mjOBJ_BODY, p + "right_wheel")
        else:
            gl = _id(model, mujoco.mjtObj.mjOBJ_GEOM, p + "left_wheel_visual")
            bl = br = None
        radius = float(model.geom_size[gl, 0])
        if bl is not None:
            track = float(np.linalg.norm(model.body_pos[bl] - model.body_pos[br]))
        else:
            gr = _id(model, mujoco.mjtObj.mjOBJ_GEOM, p + "right_wheel_visual")
            track = float(np.linalg.norm(model.geom_pos[gl] - model.geom_pos[gr]))
        return cls(
            name=name, base=base, body_name=p + "base", site_name=p + "centre", camera_name=p + "depth",
            joint_names=tuple(p + j for j in joints), actuator_names=tuple(p + a for a in acts),
            body_id=body_id, camera_id=_id(model, mujoco.mjtObj.mjOBJ_CAMERA, p + "depth"),
            qpos_adr=tuple(int(model.jnt_qposadr[j]) for j in jids),
            dof_adr=tuple(int(model.jnt_dofadr[j]) for j in jids),
            actuator_ids=tuple(aids), wheel_radius=radius, wheel_track=track,
            ctrl_limits=tuple((float(lo), float(hi)) if model.actuator_ctrllimited[a] else (-math.inf, math.inf)
                              for a, (lo, hi) in zip(aids, model.actuator_ctrlrange[aids])))

    # -- state ------------------------------------------------------------------------------------

    def set_pose(self, data: mujoco.MjData, x: float, y: float, yaw: float, floor_height: float = 0.0) -> None:
        """Place the robot at world ``(x, y)`` [m] facing ``yaw`` [rad], at rest, commands zeroed.

        Writes qpos/qvel/ctrl only; call ``mujoco.mj_forward`` (dm_control: ``physics.forward()``)
        before reading derived quantities. The diffdrive base is put with its wheels touching the floor
        at z = ``floor_height`` (the planar base's slides already sit on the floor it was added at); it
        settles by a fraction of a millimetre in the first steps.
        """
        for label, value in (("x", x), ("y", y), ("yaw", yaw)):
            if not math.isfinite(value):
                raise ValueError(f"robot pose {label} must be finite, got {value!r}")
        if self.base == "diffdrive":
            a = self.qpos_adr[0]
            data.qpos[a:a + 7] = (x, y, floor_height, math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2))
            data.qvel[self.dof_adr[0]:self.dof_adr[0] + 6] = 0.0
            for j in (1, 2):
                data.qpos[self.qpos_adr[j]] = 0.0
                data.qvel[self.dof_adr[j]] = 0.0
        else:
            for j, value in enumerate((x, y, yaw)):
                data.qpos[self.qpos_adr[j]] = value
                data.qvel[self.dof_adr[j]] = 0.0
        data.ctrl[list(self.actuator_ids)] = 0.0

    def pose(self, data: mujoco.MjData) -> np.ndarray:
        """Planar pose ``(x [m], y [m], yaw [rad, in [-pi, pi]])`` from qpos (no mj_forward needed)."""
        if self.base == "diffdrive":
            a = self.qpos_adr[0]
            q = data.qpos[a:a + 7]
            return np.array([q[0], q[1], yaw_from_quat(q[3:7])])
        x, y, yaw = (data.qpos[a] for a in self.qpos_adr)
        return np.array([x, y, wrap_angle(yaw)])

    def tilt(self, data: mujoco.MjData) -> float:
        """Angle of the body's z axis from the vertical [rad], from ``data.xmat`` (valid after a step or
        `mj_kinematics`); 0 for the planar base, which has no tilting joint."""
        return math.acos(min(1.0, float(data.xmat[self.body_id][8])))

    def velocity(self, data: mujoco.MjData) -> np.ndarray:
        """Robot-frame twist ``(v_forward [m/s], v_left [m/s], yaw_rate [rad/s])`` from qvel."""
        if self.base == "diffdrive":
            d = self.dof_adr[0]
            v_world = data.qvel[d:d + 3]                 # free joint: world-frame linear velocity
            a = self.qpos_adr[0]
            quat = data.qpos[a + 3:a + 7]
            w_world = np.empty(3)
            mujoco.mju_rotVecQuat(w_world, data.qvel[d + 3:d + 6], quat)   # body-frame angular -> world
            yaw, yaw_rate = yaw_from_quat(quat), w_world[2]
        else:
            v_world = np.array([data.qvel[self.dof_adr[0]], data.qvel[self.dof_adr[1]]])
            yaw, yaw_rate = data.qpos[self.qpos_adr[2]], data.qvel[self.dof_adr[2]]
        c, s = math.cos(yaw), math.sin(yaw)
        return np.array([c * v_world[0] + s * v_world[1], -s * v_world[0] + c * v_world[1], yaw_rate])

    def world_velocity(self, data: mujoco.MjData) -> np.ndarray:
        """``(vx, vy)`` [m/s] of the robot's origin in the world frame, from qvel."""
        if self.base == "diffdrive":
            d = self.dof_adr[0]
            return data.qvel[d:d + 2].copy()             # free joint: world-frame linear velocity
        return np.array([data.qvel[self.dof_adr[0]], data.qvel[self.dof_adr[1]]])

    def wheel_angles(self, data: mujoco.MjData) -> np.ndarray:
        """Wheel joint angles ``(left, right)`` [rad] (diffdrive only; positive rolls forward)."""
        if self.base != "diffdrive":
            raise ValueError(f"robot {self.name!r} has base {self.base!r}, which has no wheel joints")
        return np.array([data.qpos[self.qpos_adr[1]], data.qpos[self.qpos_adr[2]]])

    def controls(self, twists: np.ndarray) -> np.ndarray:
        """(n, 2) twists (v m/s, omega rad/s) -> (n, len(actuator_ids)) actuator controls."""
        twists = np.asarray(twists, float).reshape(-1, 2)
        if self.base == "diffdrive":
            half = twists[:, 1] * self.wheel_track / 2.0
            return np.stack([twists[:, 0] - half, twists[:, 0] + half], axis=1) / self.wheel_radius
        return np.stack([twists[:, 0], np.zeros(len(twists)), twists[:, 1]], axis=1)

    def set_twist(self, data: mujoco.MjData, v: float, omega: float) -> None:
        """Command the robot-frame twist ``v`` [m/s] forward, ``omega`` [rad/s] CCW; hold until changed.

        diffdrive: wheel angular velocities by unicycle inverse kinematics (`wheel_speeds`); planar:
        forward speed ``v``, lateral speed 0, yaw rate ``omega``. Validation of action bounds is the
        caller's job (`mjsocial.robot.actions`); here the twist must be finite and its controls within the
        actuators' ctrlrange (which MuJoCo would clamp them to: 3 m/s drove the diffdrive at 1.5 m/s).
        """
        if not (math.isfinite(v) and math.isfinite(omega)):
            raise ValueError(f"twist must be finite, got v={v!r}, omega={omega!r}")
        if self.base == "diffdrive":
            ctrl = wheel_speeds(v, omega, self.wheel_radius, self.wheel_track)
        else:
            ctrl = (v, 0.0, omega)
        for name, value, (lo, hi) in zip(self.actuator_names, ctrl, self.ctrl_limits):
            if not lo <= value <= hi:
                raise ValueError(f"twist v={v!r} m/s, omega={omega!r} rad/s needs {name} = {value:g}, outside its "
                                 f"ctrlrange [{lo:g}, {hi:g}]")
        data.ctrl[list(self.actuator_ids)] = ctrl


#: m/s², how fast `twist_ramp` changes the forward speed ``v`` (each wheel rim's share of it): below the
#: ~4 m/s² the servos' 7 N m torque limit allows on average. The servo still reaches that limit in about half
#: the physics steps of a ramp from rest (7 of 15: at this timestep it alternates between the limit and about
#: 3.7 N m), and at the jump where a step's ramp starts from the last step's target (`mjsocial.robot.actions`).
WHEEL_ACCELERATION = 3.0
#: m/s², how fast `twist_ramp` changes the turning share of the rim speeds (``omega * track / 2``). Gentler
#: than `WHEEL_ACCELERATION`: stopping a turn abruptly lets the chassis swing on. Measured at the 1/60 s
#: timestep, rest to rest: TURN 9.85°, TURN then FORWARD 10.86°, FORWARD then TURN 10.17°, FORWARD 0.248 m;
#: with 3 m/s² here too, TURN then FORWARD turns 11.56°, and unramped 23.8°.
TURN_ACCELERATION = 2.0


def twist_ramp(previous, target, substeps: int, dt: float, wheel_track: float,
               acceleration: float = WHEEL_ACCELERATION,
               turn_acceleration: float = TURN_ACCELERATION) -> np.ndarray:
    """(substeps, 2) twists (v m/s, omega rad/s) for the physics steps of one control step.

    ``v`` and ``omega`` each ramp straight from ``previous`` to ``target`` (both (v, omega)), then hold:
    ``v`` at ``acceleration`` and omega's share of a rim's speed (omega * track / 2) at
    ``turn_acceleration`` (both m/s²). Commanding new wheel speeds at once saturates the servos' torque
    unevenly: a TURN followed by a FORWARD would keep turning by as much again during the FORWARD.
    """
    previous, target = np.asarray(previous, float), np.asarray(target, float)
    rim_change = np.abs(target - previous) * (1.0, wheel_track / 2.0)
    rate = np.array([acceleration, turn_acceleration])
    t = np.arange(1, substeps + 1)[:, None] * dt
    with np.errstate(divide="ignore", invalid="ignore"):
        fraction = np.where(rim_change > 0, np.minimum(t * rate / rim_change, 1.0), 1.0)
    return previous + fraction * (target - previous)


def wheel_speeds(v: float, omega: float, wheel_radius: float, wheel_track: float) -> tuple[float, float]:
    """Unicycle inverse kinematics: wheel angular velocities ``(left, right)`` [rad/s].

    ``omega_l = (v - omega * b / 2) / r`` and ``omega_r = (v + omega * b / 2) / r`` for forward speed
    ``v`` [m/s], yaw rate ``omega`` [rad/s, CCW], wheel radius ``r`` [m] and track ``b`` [m].
    """
    half = omega * wheel_track / 2.0
    return (v - half) / wheel_radius, (v + half) / wheel_radius
