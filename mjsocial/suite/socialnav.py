"""Social navigation domain: a wheeled robot reaches a point goal among walking people.

The robot sees only its egocentric depth camera and a GPS+compass goal vector (or, in state mode, the
people around it in line of sight of that camera, `TaskConfig.human_occlusion`); it acts with habitat's
discrete actions or a continuous (v, omega) twist, one control step every `CONTROL_DT` = 0.25 s, for at
most 500 steps. People walk their episode waypoints along geodesic paths and avoid each other, the walls
and (if visible) the robot with ORCA; touching one ends the episode. Reward: Falcon's terms
(`mjsocial.rewards`); metrics: the seed paper's, per protocol.

One difference from Falcon's reward: the proximity term's distances to people are straight lines between
centres, as the metrics' (PSC, minimum distance) are, where Falcon measures them along its navmesh. So a
person within 2 m behind a wall counts here (about 5 % more proximity penalty with the oracle policy).
"""

from __future__ import annotations

import dataclasses
import math
from collections import OrderedDict
from collections.abc import Mapping

import mujoco
import numpy as np
from dm_control.mujoco import Physics as _MjPhysics
from dm_control.mujoco import wrapper
from dm_control.rl import control
from dm_control.suite import base
from dm_control.utils import containers
from dm_env import specs

from mjsocial import checks, constants, rewards
from mjsocial.episodes import stable_hash
from mjsocial.humans.crowd import Crowd, CrowdParams
from mjsocial.metrics import get_protocol
from mjsocial.robot import (DISCRETE_TWISTS, NUM_DISCRETE_ACTIONS, OMEGA_MAX, V_MAX, DiscreteAction, Odometry,
                            OdometryNoise, continuous_twist, discrete_action, twist_ramp)
from mjsocial.suite import observations
from mjsocial.suite.recorder import EpisodeRecorder
from mjsocial.suite.scenes import EpisodeSource, SceneModel

SUITE = containers.TaggedTasks()


def _is_sequence(value) -> bool:
    """A tuple, list or 1-D numpy array: what task_kwargs give for a TaskConfig tuple."""
    return isinstance(value, (tuple, list)) or (isinstance(value, np.ndarray) and value.ndim == 1)


MAX_HUMANS = 100   # TaskConfig.max_humans at most: 10,000 ran MuJoCo out of memory, with no field named


@dataclasses.dataclass(frozen=True)
class TaskConfig:
    """Everything that defines a socialnav task variant. Printed into every results file."""

    area_classes: tuple[str, ...] = constants.AREA_CLASSES
    action: str = "discrete"              # "discrete" (STOP/FORWARD/LEFT/RIGHT) or "continuous" (v, omega)
    observation: str = "depth"            # "depth" (egocentric camera) or "state" (people in the robot frame)
    depth_size: int = 128                 # pixels, square depth image given to the policy
    depth_pool: int = 1                   # render depth_size * depth_pool and average-pool (Falcon: 2)
    lidar_beams: int = 0                  # > 0 adds a planar 360° lidar scan in state mode (LIDAR_HEIGHT up)
    human_sensor_range: float = 10.0      # m, people farther away are not in the state observation
    human_occlusion: bool = True          # state mode lists only people in line of sight of the robot's depth
                                          # camera (walls and furniture hide them, `observations.LineOfSight`);
                                          # False lists everyone within human_sensor_range, CrowdNav's full
                                          # observability. Depth tasks: True only (they list no people)
    protocol: str = "robosense"           # success and PSC definitions (mjsocial.metrics.PROTOCOLS)
    reward: str | rewards.RewardConfig = "falcon"  # a preset of mjsocial.rewards.PRESETS, a RewardConfig, or
                                          # a dict of its coefficients over Falcon's ({"success": 5.0})
    humans: bool = True                   # False removes every person (for oracle / ablations)
    robot_visible: bool = True            # whether people see the robot as an ORCA agent
    base: str = "diffdrive"               # "diffdrive" (physical) or "planar" (idealised)
    odometry: str = "ground_truth"        # GPS+compass source: "ground_truth" or "wheels"
    odometry_noise: tuple[float, float] = (0.0, 0.0)  # (multiplicative, additive m) on wheel travel
    max_steps: int = constants.MAX_EPISODE_STEPS
    future_horizon: int = 4               # control steps of planned human motion in the privileged targets
    max_humans: int = 6                   # people simulated: the first max_humans of an episode's; state and
                                          # privileged arrays have this many slots
    scene_cache_size: int = 4             # scene models (and their depth cameras' GL contexts) kept for reuse:
                                          # the most recently used; it changes no observation or reward

    def __post_init__(self):
        for name, value, valid in (("action", self.action, ("discrete", "continuous")),
                                   ("observation", self.observation, ("depth", "state")),
                                   ("base", self.base, ("diffdrive", "planar")),
                                   ("odometry", self.odometry, ("ground_truth", "wheels"))):
            if value not in valid:
                raise ValueError(f"TaskConfig.{name}: unknown value {value!r}; expected one of {valid}")
        # Sequences and numpy scalars from task_kwargs are kept as plain tuples, floats and bools (frozen,
        # hashable, and written to results files as they read).
        if isinstance(self.area_classes, str) or not _is_sequence(self.area_classes) or not len(self.area_classes):
            raise ValueError(f"TaskConfig.area_classes must be a non-empty tuple of area classes "
                             f"{constants.AREA_CLASSES}, got {self.area_classes!r}")
        for c in self.area_classes:
            if c not in constants.AREA_CLASSES:
                raise ValueError(f"TaskConfig.area_classes: unknown class {c!r}; expected {constants.AREA_CLASSES}")
        object.__setattr__(self, "area_classes", tuple(str(c) for c in self.area_classes))
        for name in ("humans", "robot_visible", "human_occlusion"):
            if not checks.is_bool(getattr(self, name)):
                raise ValueError(f"TaskConfig.{name} must be True or False, got {getattr(self, name)!r}")
            object.__setattr__(self, name, bool(getattr(self, name)))
        protocol = get_protocol(self.protocol)
        if protocol.requires_stop and self.action == "continuous":
            raise ValueError(f"protocol {self.protocol!r} needs a STOP action; continuous tasks have none "
                             f"(use protocol='robosense')")
        for name, least in (("depth_size", 1), ("depth_pool", 1), ("lidar_beams", 0), ("max_steps", 1),
                            ("future_horizon", 1), ("max_humans", 0), ("scene_cache_size", 1)):
            value = getattr(self, name)
            if not checks.is_integer(value) or value < least:
                raise ValueError(f"TaskConfig.{name} must be an integer >= {least}, got {value!r}")
            object.__setattr__(self, name, int(value))
        if self.max_humans > MAX_HUMANS:
            raise ValueError(f"TaskConfig.max_humans must be at most {MAX_HUMANS} (a mocap body and an ORCA agent "
                             f"each, and a row of every state observation), got {self.max_humans}")
        if not checks.is_finite(self.human_sensor_range) or not self.human_sensor_range > 0:
            raise ValueError(f"TaskConfig.human_sensor_range must be a finite number > 0 m, got "
                             f"{self.human_sensor_range!r}")
        object.__setattr__(self, "human_sensor_range", float(self.human_sensor_range))
        if self.lidar_beams and self.observation != "state":
            raise ValueError(f"TaskConfig.lidar_beams={self.lidar_beams} needs observation='state' (the depth "
                             f"tasks have no lidar)")
        if not self.human_occlusion and self.observation != "state":
            raise ValueError("TaskConfig.human_occlusion=False needs observation='state' (the depth tasks list "
                             "no people: their camera shows only what is in its sight)")
        noise = self.odometry_noise
        if isinstance(noise, str) or not _is_sequence(noise) or len(noise) != 2:
            raise ValueError(f"TaskConfig.odometry_noise must be (multiplicative, additive m), two numbers >= 0, "
                             f"got {noise!r}")
        try:
            noise = OdometryNoise(*noise)
        except ValueError as err:
            raise ValueError(f"TaskConfig.odometry_noise={self.odometry_noise!r}: {err}") from None
        object.__setattr__(self, "odometry_noise", (noise.multiplicative, noise.additive))
        if not noise.is_zero and self.odometry != "wheels":
            raise ValueError(f"TaskConfig.odometry_noise={self.odometry_noise!r} is noise on wheel travel: it "
                             f"needs odometry='wheels' (the GPS+compass is {self.odometry!r})")
        try:
            coefficients = rewards.get_reward_config(self.reward)
        except ValueError as err:
            raise ValueError(f"TaskConfig.reward: {err}") from None
        if not isinstance(self.reward, str):  # kept as its coefficients: hashable, and in full in results files
            object.__setattr__(self, "reward", coefficients)


# Task variants, one row each (name, tags, config); `load` builds any of them.
VARIANTS = {
    "small": (("benchmarking",), TaskConfig(area_classes=("small",))),
    "medium": (("benchmarking",), TaskConfig(area_classes=("medium",))),
    "large": (("benchmarking",), TaskConfig(area_classes=("large",))),
    "all": (("benchmarking",), TaskConfig()),
    "falcon": (("benchmarking", "falcon"), TaskConfig(depth_pool=2, protocol="falcon")),
    "small_continuous": (("continuous",), TaskConfig(area_classes=("small",), action="continuous")),
    "medium_continuous": (("continuous",), TaskConfig(area_classes=("medium",), action="continuous")),
    "large_continuous": (("continuous",), TaskConfig(area_classes=("large",), action="continuous")),
    "medium_state": (("state",), TaskConfig(area_classes=("medium",), observation="state", lidar_beams=180)),
    "all_state": (("state",), TaskConfig(observation="state")),
}


class _Environment(control.Environment):
    """dm_control's Environment, with the observation spec flattened too under ``flat_observation=True``:
    dm_control flattens the observations, but returns a task's own `observation_spec` unflattened; and a
    `close` that frees the task's renderers (dm_env's is a no-op), after which reset and step raise."""

    _closed = False

    def close(self):
        """Free the depth cameras' GL contexts and the task's scene models; calling it again does nothing."""
        self._closed = True
        self.task.close()

    def reset(self):
        self._check_open()
        return super().reset()

    def step(self, action):
        self._check_open()
        return super().step(action)

    def _check_open(self):
        if self._closed:
            raise RuntimeError("this socialnav environment is closed; load a new one with mjsocial.suite.load")

    def observation_spec(self):
        spec = super().observation_spec()
        if not self._flat_observation:
            return spec
        keys = sorted(spec)  # `control.flatten_observation`'s order for a plain dict, as get_observation returns
        parts = [spec[key] for key in keys]

        def bound(part, attr, unbounded):  # an unbounded Array has no minimum/maximum
            return np.broadcast_to(getattr(part, attr, unbounded), part.shape).ravel()

        return {control.FLAT_OBSERVATION_KEY: specs.BoundedArray(
            (sum(int(np.prod(part.shape)) for part in parts),), np.result_type(*(part.dtype for part in parts)),
            np.concatenate([bound(part, "minimum", -np.inf) for part in parts]),
            np.concatenate([bound(part, "maximum", np.inf) for part in parts]), name=control.FLAT_OBSERVATION_KEY)}


def _make_factory(task_name: str):
    def factory(data_dir=None, split="val", seed=None, episode_ids=None, shuffle=False,
                environment_kwargs=None, **config_overrides):
        fields = [f.name for f in dataclasses.fields(TaskConfig)]
        for theirs, ours in (("time_limit", "max_steps (control steps of 0.25 s)"), ("random", "seed")):
            if theirs in config_overrides:   # dm_control's names for them
                raise ValueError(f"task_kwargs {theirs}={config_overrides[theirs]!r}: socialnav tasks take {ours}")
        unknown = sorted(set(config_overrides) - set(fields))
        if unknown:
            raise ValueError(f"task_kwargs: unknown {', '.join(map(repr, unknown))}; valid: data_dir, split, seed, "
                             f"episode_ids, shuffle and the TaskConfig fields {', '.join(fields)}")
        config = dataclasses.replace(VARIANTS[task_name][1], **config_overrides)
        if environment_kwargs is not None and not isinstance(environment_kwargs, Mapping):
            raise ValueError(f"environment_kwargs must be a dict of dm_control Environment arguments, "
                             f"got {environment_kwargs!r}")
        environment_kwargs = dict(environment_kwargs or {})
        if "time_limit" in environment_kwargs:
            raise ValueError(f"environment_kwargs time_limit={environment_kwargs['time_limit']!r}: socialnav tasks "
                             f"end episodes themselves, at max_steps control steps (now {config.max_steps}, "
                             f"{config.max_steps * constants.CONTROL_DT:g} s), with their metrics; set "
                             f"task_kwargs={{'max_steps': N}} instead")
        if "n_sub_steps" in environment_kwargs and not (checks.is_integer(environment_kwargs["n_sub_steps"])
                                                        and environment_kwargs["n_sub_steps"] >= 1):
            substeps = round(constants.CONTROL_DT / constants.PHYSICS_DT)
            raise ValueError(f"environment_kwargs n_sub_steps={environment_kwargs['n_sub_steps']!r}: a whole number "
                             f"of physics steps per control step ({substeps})")
        if environment_kwargs.get("legacy_step", True) is not True:
            raise ValueError(f"environment_kwargs legacy_step={environment_kwargs['legacy_step']!r}: socialnav's "
                             f"Physics.step always leaves the positions of the final state computed, as dm_control's "
                             f"legacy_step=True does; there is no other stepping mode")
        source = EpisodeSource(data_dir, split, config.area_classes, episode_ids)
        task = SocialNav(config, source, seed=seed, shuffle=shuffle)
        physics = Physics.for_scene(task.first_scene_model())
        # The task ends episodes at config.max_steps itself (discount 1: truncation), so that a success on
        # the last step still counts as termination; dm_control's own time limit is off.
        env_kwargs = dict(time_limit=float("inf"))
        if "n_sub_steps" not in environment_kwargs:   # dm_control takes one of the two; the check below holds both
            env_kwargs["control_timestep"] = constants.CONTROL_DT
        env_kwargs.update(environment_kwargs)
        env = _Environment(physics, task, **env_kwargs)
        # The people, the wheel-command ramps and the reward all advance by CONTROL_DT per step.
        if not math.isclose(env.control_timestep(), constants.CONTROL_DT, rel_tol=1e-9):
            raise ValueError(f"environment_kwargs {environment_kwargs!r} give a control step of "
                             f"{env.control_timestep()!r} s; socialnav tasks run at {constants.CONTROL_DT} s "
                             f"({round(constants.CONTROL_DT / constants.PHYSICS_DT)} physics steps)")
        return env

    factory.__name__ = task_name
    factory.__doc__ = f"socialnav/{task_name}: {VARIANTS[task_name][1]}"
    return factory


for _name, (_tags, _config) in VARIANTS.items():
    SUITE.add(*_tags)(_make_factory(_name))


_STATE = mujoco.mjtState
# What `Physics.step` sets at every physics step: the robot's actuator controls and the people's mocap poses.
_CONTROL_SPEC = int(_STATE.mjSTATE_CTRL | _STATE.mjSTATE_MOCAP_POS | _STATE.mjSTATE_MOCAP_QUAT)
_FULL_STATE = int(_STATE.mjSTATE_FULLPHYSICS)
# What the state mode's lidar passes through: the robot's own geoms and the groups nothing is put in.
LIDAR_HIDDEN_GROUPS = (constants.GROUP_ROBOT, 4, 5)
SETTLE_STEPS = 6  # MuJoCo steps (0.1 s) the robot rests on its wheels before an episode starts (`Physics.settle`)
_ODOMETRY_STREAM = 1  # appended to an episode's seed for its odometry noise (the people draw from the seed itself)
_DRAW_STREAM = 2      # then the draw count, in an episode's seed when episodes are drawn at random


class Physics(_MjPhysics):
    """dm_control Physics of one scene with the robot and people, stepped with mocap interpolation.

    `step(n)` runs ``n`` MuJoCo steps in one `mujoco.rollout` call (a C loop): before each it sets the
    robot controls queued with `queue_robot_controls` and moves every person to the next of the poses
    queued with `queue_human_motion` (so people move smoothly at the physics rate), and MuJoCo's contact
    sensors (`SceneModel`) record whether the robot touched a person or a static obstacle at any step.
    Afterwards the positions (``xpos``, ``geom_xpos``, ``cam_xpos``, ...) are those of the final state;
    the contact list and ``sensordata`` are those of the last physics step.
    """

    _rollout = None  # one mujoco.rollout.Rollout for the process (it runs on the calling thread)

    @classmethod
    def for_scene(cls, scene: SceneModel) -> "Physics":
        physics = cls.from_model(wrapper.MjModel(scene.model))
        physics.bind(scene)
        return physics

    def bind(self, scene: SceneModel) -> None:
        """Point the named accessors at ``scene``; reload the model if it is another scene's."""
        if self.model.ptr is not scene.model:
            self._reload_from_model(wrapper.MjModel(scene.model))  # dm_control's own reload path
        self._bind_scene(scene)

    def copy(self, share_model: bool = False) -> "Physics":
        """dm_control's copy (own data; own model unless ``share_model``) on the same scene: it steps,
        renders and answers the named accessors without touching this one (for planning and MPC)."""
        new = super().copy(share_model=share_model)
        new._bind_scene(self.scene)
        new._set_step_record(self._step_record())
        return new

    def __getstate__(self):
        # dm_control pickles the data alone; the accessors need the scene, the next step the last one's record
        return self.data, self.scene, self._step_record()

    def __setstate__(self, state):
        data, scene, record = state
        super().__setstate__(data)
        self._bind_scene(scene)
        self._set_step_record(record)

    def _step_record(self) -> tuple:
        """What the last step leaves for the next one and for its readers: the contact flags it reported
        and the robot pose whose contacts it already counted."""
        return self.human_contact, self.static_contact, self._final_qpos.copy()

    def _set_step_record(self, record: tuple) -> None:
        self.human_contact, self.static_contact, self._final_qpos[:] = record

    def _physics_state_items(self):
        """`get_state`/`set_state`: dm_control's (qpos, qvel, act), the people's mocap poses (so that a
        restored state, once `forward()` has recomputed the positions as dm_control's convention is,
        renders and collides with the people where they were), and what the next step starts from
        besides: MuJoCo's solver warm start and a flag, 1 where the last step already counted this robot
        pose's hull contacts. With the same controls queued, a restored state steps on exactly as the
        original did (the clock, ``data.time``, is not restored: dm_control's convention). The task's own
        state (the people's plans, the odometry, the episode record) is not part of it."""
        self._counted[0] = np.array_equal(self._final_qpos, self.data.qpos)
        # Flat views (set_state copies into them): the arrays are C-contiguous, so reshape does not copy.
        return super()._physics_state_items() + [self.data.mocap_pos.reshape(-1), self.data.mocap_quat.reshape(-1),
                                                 self.data.qacc_warmstart, self._counted]

    def set_state(self, physics_state, sig=None):
        super().set_state(physics_state, sig)
        if sig is None:   # the flag came back with the state: whether the restored pose's contacts were counted
            self._final_qpos[:] = self.data.qpos if self._counted[0] else np.nan

    def _bind_scene(self, scene: SceneModel) -> None:
        """The scene's accessors, ids and rollout buffers, for a model of that scene (``scene.model`` or a copy)."""
        self.scene = scene
        self._robot_controls = self._human_poses = None
        self._buffers = {}  # nstep -> rollout arrays and views into them
        # Slices where the ids run consecutively (they do: add_robot, add_humans): cheaper than fancy indexing.
        self._actuators = _as_index(scene.robot.actuator_ids)
        self._people = [_as_index(scene.humans.mocap_ids[:n]) for n in range(scene.humans.count + 1)]
        self.human_contact = False
        self.static_contact = False
        self._probe = mujoco.MjData(scene.model)  # the final state's contacts, without touching `data`'s
        self._final_qpos = np.full(scene.model.nq, np.nan)  # the robot where the last step's final check saw it
        self._counted = np.zeros(1)   # get_state's flag: 1.0 while qpos is still that pose
        #: (n, nsensordata) sensor values after each physics step of the last `step`, and (n, nstate) the
        #: full physics state (mjSTATE_FULLPHYSICS) after each: for diagnostics and tests (overwritten by
        #: the next `step`).
        self.substep_sensordata = np.zeros((0, scene.model.nsensordata))
        self.substep_states = np.zeros((0, mujoco.mj_stateSize(scene.model, _FULL_STATE)))
        if Physics._rollout is None:
            from mujoco import rollout

            Physics._rollout = rollout.Rollout(nthread=0)

    def _rollout_buffers(self, nstep: int) -> dict:
        """Arrays for a rollout of ``nstep`` steps; control rows are (ctrl, mocap_pos, mocap_quat), the
        order of mj_getState, with views ``ctrl`` (n, nu), ``mocap_pos`` (n, nmocap, 3), ``mocap_quat``."""
        if nstep not in self._buffers:
            model = self.scene.model
            nu, nmocap, nstate = model.nu, model.nmocap, mujoco.mj_stateSize(model, _FULL_STATE)
            controls = np.zeros((1, nstep, mujoco.mj_stateSize(model, _CONTROL_SPEC)))
            rows = controls[0]
            buffers = dict(controls=controls, state0=np.zeros((1, nstate)), states=np.zeros((1, nstep, nstate)),
                           sensordata=np.zeros((1, nstep, model.nsensordata)), ctrl=rows[:, :nu],
                           mocap_pos=rows[:, nu:nu + 3 * nmocap].reshape(nstep, nmocap, 3),
                           mocap_quat=rows[:, nu + 3 * nmocap:].reshape(nstep, nmocap, 4))
            assert nmocap == 0 or np.shares_memory(buffers["mocap_quat"], controls), \
                "the views must write into the controls"
            self._buffers[nstep] = buffers
        return self._buffers[nstep]

    def render(self, *args, scene_option=None, **kwargs):
        """dm_control's `Physics.render`; without a ``scene_option``, the scene's own (`SceneModel.view_option`:
        a state task's model, which has no visual mesh, shows its collision hulls, hidden in MuJoCo's default
        geom groups, so that the walls are drawn)."""
        if scene_option is None:
            scene_option = wrapper.MjvOption()   # dm_control's wrapper of mujoco.MjvOption, which it renders with
            scene_option.geomgroup[:] = self.scene.view_option().geomgroup
        return super().render(*args, scene_option=scene_option, **kwargs)

    # -- named accessors -------------------------------------------------------------------------------
    def robot_pose(self) -> np.ndarray:
        """(x, y, yaw): robot position in the world (m) and heading (rad)."""
        return self.scene.robot.pose(self.data.ptr)

    def robot_velocity(self) -> np.ndarray:
        """(forward m/s, leftward m/s, yaw rate rad/s) in the robot frame."""
        return self.scene.robot.velocity(self.data.ptr)

    def robot_world_velocity(self) -> np.ndarray:
        """(vx, vy) of the robot in the world frame, m/s."""
        return self.scene.robot.world_velocity(self.data.ptr)

    # -- stepping --------------------------------------------------------------------------------------
    def settle(self, nstep: int) -> None:
        """Let the robot, just put down at rest, sink onto its wheels: ``nstep`` MuJoCo steps with the
        controls and people where they are, then the clock back at 0 and derived quantities recomputed.

        A robot placed with its wheels exactly touching the floor has no contact force yet; acting at once,
        a TURN on the first step turns 10.6° (rest to rest, 1/60 s timestep) instead of 9.85°.
        """
        model, data = self.model.ptr, self.data.ptr
        for _ in range(nstep):
            mujoco.mj_step(model, data)
        data.time = 0.0
        mujoco.mj_forward(model, data)

    def queue_robot_controls(self, controls: np.ndarray) -> None:
        """(n, n_actuators) robot actuator controls for the next ``n`` physics steps."""
        self._robot_controls = controls

    def queue_human_motion(self, positions: np.ndarray, yaws: np.ndarray) -> None:
        """(n, N, 2) positions (m) and (n, N) yaws (rad) of the people for the next ``n`` physics steps."""
        self._human_poses = (positions, yaws)

    def step(self, nstep: int = 1) -> None:
        data, model, scene = self.data.ptr, self.model.ptr, self.scene
        b = self._rollout_buffers(nstep)
        # One control row per physics step; what nothing was queued for keeps its current value. A queue
        # shorter than nstep holds its last row.
        b["ctrl"][:] = data.ctrl
        b["mocap_pos"][:] = data.mocap_pos
        b["mocap_quat"][:] = data.mocap_quat
        if self._robot_controls is not None:
            queued = self._robot_controls
            rows = queued if len(queued) == nstep else queued[np.minimum(np.arange(nstep), len(queued) - 1)]
            b["ctrl"][:, self._actuators] = rows
        if self._human_poses is not None:
            positions, yaws = self._human_poses
            if len(yaws) != nstep:
                k = np.minimum(np.arange(nstep), len(yaws) - 1)
                positions, yaws = positions[k], yaws[k]
            people = self._people[yaws.shape[1]]
            b["mocap_pos"][:, people, :2] = positions
            b["mocap_pos"][:, people, 2] = scene.asset.floor_height
            half = 0.5 * yaws  # a turn about +z
            quat = np.zeros(yaws.shape + (4,))
            quat[..., 0], quat[..., 3] = np.cos(half), np.sin(half)
            b["mocap_quat"][:, people] = quat
        mujoco.mj_getState(model, data, b["state0"][0], _FULL_STATE)
        repeated = np.array_equal(self._final_qpos, data.qpos)   # never while it is NaN: no step yet
        with self.check_invalid_state():
            self._rollout.rollout([model], [data], b["state0"], b["controls"], control_spec=_CONTROL_SPEC,
                                  skip_checks=True, nstep=nstep, initial_warmstart=data.qacc_warmstart[None],
                                  state=b["states"], sensordata=b["sensordata"])
        # mj_step leaves the positions it computed before its last integration: recompute them (bodies,
        # geoms, sites, cameras) for the final state, as dm_control's own step does, so that a depth render,
        # a lidar ray or a named accessor sees the pose that qpos (and `robot_pose`) holds.
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        mujoco.mj_camlight(model, data)
        self.substep_states, self.substep_sensordata = b["states"][0], b["sensordata"][0]
        # Each substep's sensors saw the contacts of the state before its integration; the final state's
        # are found here (on a scratch MjData: `data` keeps its contact forces), so that a contact made by
        # the last substep counts in this step, not the next. The first substep's sensors then saw the
        # robot where the last step's final check did: its hull contacts are not counted twice (its
        # people contacts are new, the people having moved on).
        human_now, static_now = self._final_contacts()
        sensors = self.substep_sensordata
        self.human_contact = human_now or bool(sensors[:, scene.human_contact_sensors].any())
        self.static_contact = static_now or bool(sensors[1 if repeated else 0:, scene.static_contact_sensor].any())
        self._final_qpos[:] = data.qpos   # in place: a view of it is part of the physics state
        self._human_poses = self._robot_controls = None

    def _final_contacts(self) -> tuple[bool, bool]:
        """(person, hull) contacts of the robot in the final state: the scene's contact sensors (a position-
        stage computation) evaluated on the scratch MjData."""
        probe, data, model, scene = self._probe, self.data.ptr, self.model.ptr, self.scene
        probe.qpos[:], probe.mocap_pos[:], probe.mocap_quat[:] = data.qpos, data.mocap_pos, data.mocap_quat
        mujoco.mj_kinematics(model, probe)
        mujoco.mj_collision(model, probe)
        mujoco.mj_sensorPos(model, probe)
        found = probe.sensordata
        return bool(found[scene.human_contact_sensors].any()), bool(found[scene.static_contact_sensor])


def _fresh_seed() -> int:
    """A seed in [0, 2**32) from the operating system's entropy (`numpy.random.SeedSequence`)."""
    return int(np.random.SeedSequence().entropy % 2**32)


def check_seed(seed) -> None:
    """Raise ValueError unless ``seed`` is None or an integer in [0, 2**32) (numpy's RandomState range)."""
    if seed is not None and (not checks.is_integer(seed) or not 0 <= seed < 2**32):
        raise ValueError(f"seed must be None or an integer in [0, 2**32), got {seed!r}")


def _as_index(ids) -> slice | np.ndarray:
    """A slice for consecutive ids (cheaper to assign through than a fancy index), else the array."""
    ids = np.asarray(ids, dtype=int)
    if len(ids) and np.array_equal(ids, np.arange(ids[0], ids[0] + len(ids))):
        return slice(int(ids[0]), int(ids[0]) + len(ids))
    return ids


class _KeptScene:
    """A scene the task keeps for reuse: its compiled model, its sensors (made at its first observation),
    its line-of-sight test and its wheel-control ramps; `close` frees the depth camera's GL context."""

    __slots__ = ("scene_id", "scene", "sensors", "sight", "controls")

    def __init__(self, scene_id: str, scene: SceneModel):
        self.scene_id = scene_id
        self.scene = scene
        self.sensors = None   # (DepthCamera or None, PlanarLidar or None), see SocialNav._sensors
        self.sight = None     # observations.LineOfSight, state tasks with human_occlusion (visible_humans)
        self.controls = {}    # (previous twist, target twist, substeps) -> controls, see SocialNav._ramp_controls

    def close(self) -> None:
        if self.sensors is not None and self.sensors[0] is not None:
            self.sensors[0].close()
        self.sensors = self.sight = None
        self.controls.clear()


class SocialNav(base.Task):
    """Point-goal navigation among people; see the module docstring.

    Args:
      config: the task variant (`TaskConfig`).
      source: the episodes and their scenes (`EpisodeSource`).
      seed: seeds the per-episode generators (people's speeds and pauses, odometry noise) and the episode
        order when ``shuffle`` (an episode drawn again then draws anew; in file order it plays alike each
        time round); the same seed gives the same observations bit for bit. None (the default) draws one
        from the operating system's entropy, as dm_control's ``random=None`` does; ``task.seed`` holds it,
        so such a run can be replayed.
      shuffle: draw episodes at random (training) instead of in file order (evaluation, the default): every
        episode once a pass, each pass in a new random order, as habitat-lab's shuffled EpisodeIterator
        (without its grouping by scene).

    The task keeps the compiled models of the ``config.scene_cache_size`` scenes it used last, each with its
    depth camera (a GL context) or lidar, its line-of-sight test and its wheel-control ramps; a scene that
    falls out is freed (and rebuilt, identical, if it comes up again). The scene the physics is bound to is
    never the one let go.
    """

    def __init__(self, config: TaskConfig, source: EpisodeSource, seed=None, shuffle: bool = False):
        check_seed(seed)
        if not checks.is_bool(shuffle):
            raise ValueError(f"shuffle must be True or False, got {shuffle!r}")
        seed = _fresh_seed() if seed is None else int(seed)
        super().__init__(random=np.random.RandomState(seed))
        self.config = config
        self.source = source
        self.seed = seed
        self.shuffle = bool(shuffle)
        self.protocol = get_protocol(config.protocol)
        self.reward_config = rewards.get_reward_config(config.reward)
        self._scene_models: OrderedDict[str, _KeptScene] = OrderedDict()   # least recently used first
        self._bound: SceneModel | None = None   # the scene initialize_episode bound the physics to
        self._next_index = 0
        self._draws = 0       # episodes drawn so far (shuffle): part of each one's seed
        self._order = None    # this pass's order of the episodes (shuffle)
        self.episode = None
        self.reward_terms: dict[str, float] = {}
        self.episode_metrics: dict | None = None

    def reseed(self, seed: int | None) -> None:
        """Seed the task as the constructor does (None: a fresh seed) and restart the episode order."""
        check_seed(seed)
        self.seed = _fresh_seed() if seed is None else int(seed)
        self.random.seed(self.seed)  # dm_control's `random` is read-only: re-seed the RandomState in place
        self._next_index = 0
        self._draws = 0

    def set_next_episode(self, index: int) -> None:
        """Make ``source.episodes[index]`` the next episode (in-order tasks only)."""
        if self.shuffle:
            raise ValueError("this task draws episodes at random (shuffle=True); it has no episode order to set")
        if not checks.is_integer(index):
            raise ValueError(f"episode index must be an integer, got {index!r}")
        if not 0 <= index < len(self.source.episodes):
            raise ValueError(f"episode index {index} out of range; this task has {len(self.source.episodes)} episodes")
        self._next_index = int(index)

    # -- scenes ---------------------------------------------------------------------------------------
    def scene_model(self, scene_id: str) -> SceneModel:
        """The compiled model of ``scene_id``: the kept one, else built (and kept, letting the least recently
        used scene go beyond ``config.scene_cache_size``)."""
        kept = self._scene_models.get(scene_id)
        if kept is None:
            kept = _KeptScene(scene_id, SceneModel.build(self.source.asset(scene_id), self.config.base,
                                                         self.config.max_humans,
                                                         visual=self.config.observation == "depth"))
        self._keep(kept)
        return kept.scene

    def _keep(self, kept: _KeptScene) -> None:
        """Make ``kept`` the most recently used scene, then free the least recently used ones beyond the
        cache size, but never ``kept`` nor the scene the physics is bound to."""
        previous = self._scene_models.get(kept.scene_id)
        if previous is not None and previous is not kept:   # another build of the scene, no longer used
            previous.close()
        self._scene_models[kept.scene_id] = kept
        self._scene_models.move_to_end(kept.scene_id)
        self._evict()

    def _evict(self) -> None:
        """Free the least recently used scenes beyond ``config.scene_cache_size``: never the most recent, nor
        the one the physics is bound to (asked for another scene mid-episode, the cache holds one more)."""
        latest = next(reversed(self._scene_models), None)
        for scene_id, kept in list(self._scene_models.items()):
            if len(self._scene_models) <= self.config.scene_cache_size:
                break
            if scene_id != latest and kept.scene is not self._bound:
                del self._scene_models[scene_id]
                kept.close()

    def _kept(self, scene: SceneModel) -> _KeptScene:
        """The cache entry of ``scene`` (a physics' scene). A scene the cache let go (a physics copied or
        unpickled before) is kept again as the most recently used, with sensors and ramps of its own."""
        for kept in reversed(self._scene_models.values()):   # the scene in use is the last, or next to it
            if kept.scene is scene:
                return kept
        scene_id = self.source.scene_id_of(scene.asset) or scene.asset.name
        kept = _KeptScene(scene_id, scene)
        self._keep(kept)
        return kept

    def first_scene_model(self) -> SceneModel:
        return self.scene_model(self.source.episodes[0].scene_id)

    def close(self) -> None:
        """Free the depth cameras (their GL contexts) and drop the scene models kept for reuse."""
        for kept in self._scene_models.values():
            kept.close()
        self._scene_models.clear()
        self._bound = None

    def _sensors(self, scene: SceneModel):
        """(DepthCamera or None, PlanarLidar or None) of ``scene``, made at its first use and kept with it."""
        kept = self._kept(scene)
        if kept.sensors is None:
            from mjsocial.sensors import DepthCamera, PlanarLidar  # GL only where an image is needed

            cfg = self.config
            camera = (DepthCamera(scene.model, scene.robot.camera_name, cfg.depth_size, cfg.depth_size,
                                  pool=cfg.depth_pool) if cfg.observation == "depth" else None)
            # The robot body's origin is on the floor: the beams start LIDAR_HEIGHT above it. They see the
            # collision hulls (a state-mode model has no visual mesh: the hulls are its walls and furniture),
            # the floor and the people; not the robot itself.
            lidar = (PlanarLidar(scene.model, body=scene.robot.body_name, offset=(0.0, 0.0, constants.LIDAR_HEIGHT),
                                 n_beams=cfg.lidar_beams, hidden_groups=LIDAR_HIDDEN_GROUPS)
                     if cfg.lidar_beams > 0 else None)
            kept.sensors = (camera, lidar)
        return kept.sensors

    # -- dm_control Task API ---------------------------------------------------------------------------
    def action_spec(self, physics):
        if self.config.action == "discrete":
            return specs.DiscreteArray(NUM_DISCRETE_ACTIONS, name="action")
        return specs.BoundedArray((2,), np.float64, [-V_MAX, -OMEGA_MAX], [V_MAX, OMEGA_MAX], name="twist")

    def observation_spec(self, physics):
        cfg = self.config
        spec = {"pointgoal_with_gps_compass": specs.BoundedArray(
            (2,), np.float32, [0.0, -np.pi], [np.inf, np.pi], name="pointgoal_with_gps_compass")}
        if cfg.observation == "depth":
            spec["depth"] = specs.BoundedArray((cfg.depth_size, cfg.depth_size, 1), np.float32, 0.0, 1.0, name="depth")
        else:
            spec["robot_velocity"] = specs.Array((2,), np.float32, name="robot_velocity")
            spec["humans"] = specs.Array((cfg.max_humans, 5), np.float32, name="humans")
            spec["humans_mask"] = specs.BoundedArray((cfg.max_humans,), np.float32, 0.0, 1.0, name="humans_mask")
            if cfg.lidar_beams > 0:
                spec["lidar"] = specs.BoundedArray((cfg.lidar_beams,), np.float32, 0.0, constants.DEPTH_MAX,
                                                   name="lidar")
        return spec

    def _pick_episode(self):
        episodes = self.source.episodes
        if self.shuffle:
            # As habitat-lab's EpisodeIterator shuffles: every episode once a pass, each pass in a new order.
            if self._draws % len(episodes) == 0:
                self._order = self.random.permutation(len(episodes))
            self._draws += 1
            return episodes[self._order[(self._draws - 1) % len(episodes)]]
        episode = episodes[self._next_index % len(episodes)]
        self._next_index += 1
        return episode

    def _episode_seed(self, ep) -> list[int]:
        """The entropy of an episode's generators: the task's seed and the episode; drawing at random, also
        the draw count, so that an episode drawn again meets people with new speeds, pauses and nudges (and
        new odometry noise) instead of replaying the first draw for a policy to learn by heart. In file
        order an episode plays alike whenever it comes round, so an evaluation's results do not depend on
        how its episodes are shared among workers."""
        seed = [self.seed, stable_hash(ep.scene_id), stable_hash(ep.episode_id)]
        return seed + [_DRAW_STREAM, self._draws] if self.shuffle else seed

    def initialize_episode(self, physics):
        ep = self.episode = self._pick_episode()
        scene = self.scene_model(ep.scene_id)
        physics.bind(scene)
        self._bound = scene
        self._evict()   # the scene bound until now, if the cache is full
        episode_seed = self._episode_seed(ep)
        rng = np.random.default_rng(episode_seed)
        scene.robot.set_pose(physics.data.ptr, ep.start_position[0], ep.start_position[1], ep.start_yaw,
                             scene.asset.floor_height)
        navmap = scene.asset.navmap
        humans = ep.humans[: self.config.max_humans] if self.config.humans else []
        self.crowd = Crowd(navmap, humans, rng, robot_speed=constants.FORWARD_STEP / constants.CONTROL_DT,
                           params=CrowdParams(robot_visible=self.config.robot_visible),
                           obstacles=scene.obstacles)
        scene.humans.set_poses(physics.data.ptr, self.crowd.positions, self.crowd.yaws, scene.asset.floor_height)
        scene.humans.show(physics.model.ptr, len(self.crowd.positions))
        physics.settle(SETTLE_STEPS)
        noise = OdometryNoise(*self.config.odometry_noise)
        # The odometry noise draws from a stream of its own: turning it on must not move the people.
        noise_rng = None if noise.is_zero else np.random.default_rng(episode_seed + [_ODOMETRY_STREAM])
        self.odometry = Odometry(scene.robot, mode=self.config.odometry, noise=None if noise.is_zero else noise,
                                 rng=noise_rng)
        self.odometry.reset(physics.data.ptr)
        self.goal = np.asarray(ep.goal_position[:2], float)
        self.distance_field = navmap.distance_field(self.goal)
        self.geodesic = self._geodesic(physics)
        self.stop_called = False
        self._twist = (0.0, 0.0)  # the last commanded (v, omega); the robot starts at rest
        self.success = False
        self.terminal = False
        self.reward_terms = {}
        self.episode_metrics = None
        pose = physics.robot_pose()
        self.recorder = EpisodeRecorder(pose, self.geodesic, float(np.linalg.norm(self.goal - pose[:2])),
                                        ep.geodesic_distance, self.config.max_steps)

    def _geodesic(self, physics, position=None) -> float:
        """Geodesic distance (m) from the robot's centre (or world ``position``) to the goal; finite even where
        the robot has been squeezed onto a sliver of the map cut off from the goal (`snap_to_reachable`)."""
        navmap = physics.scene.asset.navmap
        return navmap.distance_to_goal(self.distance_field, physics.robot_pose()[:2] if position is None else position,
                                       self.goal, snap_to_reachable=True)

    def before_step(self, action, physics):
        if self.config.action == "discrete":
            chosen = discrete_action(action)  # validates: one integer id in [0, 4), also as a (1,) array
            v, omega = DISCRETE_TWISTS[chosen]
            self.stop_called = chosen == DiscreteAction.STOP
            self._action = int(chosen)
        else:
            v, omega = continuous_twist(action)  # validates: finite, shape (2,), within bounds
            self._action = (v, omega)   # the validated values: any accepted form records alike
        substeps = self.substeps(physics)
        physics.queue_robot_controls(self._ramp_controls(physics, (v, omega), substeps))
        self._twist = (v, omega)
        self.crowd.step(physics.robot_pose()[:2], physics.robot_world_velocity())
        physics.queue_human_motion(*self.crowd.poses_at_substeps(substeps))

    def _ramp_controls(self, physics, target: tuple, substeps: int) -> np.ndarray:
        """(substeps, n_actuators) controls ramping the robot from the last twist to ``target``
        (`twist_ramp`). Kept per scene: discrete actions give 16 (previous, target) pairs."""
        kept = self._kept(physics.scene).controls
        key = (self._twist, target, substeps)
        controls = kept.get(key)
        if controls is None:
            robot = physics.scene.robot
            controls = robot.controls(twist_ramp(self._twist, target, substeps, physics.model.opt.timestep,
                                                 robot.wheel_track))
            controls.flags.writeable = False
            if len(kept) >= 1024:  # continuous actions: rarely the same twice
                kept.clear()
            kept[key] = controls
        return controls

    @staticmethod
    def substeps(physics) -> int:
        return int(round(constants.CONTROL_DT / physics.model.opt.timestep))

    def _success(self, geodesic: float, euclidean: float, human_contact: bool) -> bool:
        p = self.protocol
        d = geodesic if p.success_distance_kind == "geodesic" else euclidean
        return not human_contact and d < p.success_distance and (self.stop_called or not p.requires_stop)

    def after_step(self, physics):
        self.odometry.update(physics.data.ptr)
        pose = physics.robot_pose()
        previous, self.geodesic = self.geodesic, self._geodesic(physics, pose[:2])
        euclid = math.hypot(self.goal[0] - pose[0], self.goal[1] - pose[1])
        offsets = self.crowd.positions - pose[:2]
        distances = np.sqrt(offsets[:, 0] ** 2 + offsets[:, 1] ** 2)
        self.success = self._success(self.geodesic, euclid, physics.human_contact)
        cfg = self.reward_config
        # The look-ahead only where the path-blocking term can be nonzero: it is on, and someone walking
        # straight at the robot could reach it within the horizon (a planned point lies at most the walked
        # distance away); elsewhere no one's points count (inf = no one there).
        reach = (cfg.path_blocking_horizon * constants.CONTROL_DT * self.crowd.speeds
                 + cfg.path_blocking_radius + 1e-6)
        if cfg.path_blocking and self.geodesic > cfg.social_goal_distance and np.any(distances <= reach):
            futures = self.crowd.planned_positions(cfg.path_blocking_horizon)
        else:
            futures = None  # `reward_terms`: no one's planned points can be within reach, the term is 0
        self.reward_terms = rewards.reward_terms(
            cfg, prev_geodesic=previous, geodesic=self.geodesic, success=self.success,
            static_collision=physics.static_contact, human_collision=physics.human_contact,
            human_distances=distances, human_future_positions=futures, robot_position=pose[:2],
            goal_distance=self.geodesic)
        self.recorder.add_step(pose=pose, action=self._action, human_distances=distances,
                               human_collision=physics.human_contact, static_collision=physics.static_contact,
                               geodesic=self.geodesic, euclidean=euclid, stop_called=self.stop_called)
        # Success, a person touched, or STOP where the protocol ends episodes on it; or the step limit.
        self.terminal = (self.success or physics.human_contact
                         or (self.protocol.requires_stop and self.stop_called))
        if self.terminal or self.recorder.num_steps >= self.config.max_steps:
            self.episode_metrics = self.metrics()

    def get_reward(self, physics):
        return self.reward_terms["total"]

    def get_termination(self, physics):
        if self.terminal:
            return 0.0
        return 1.0 if self.recorder.num_steps >= self.config.max_steps else None

    def metrics(self) -> dict:
        """This episode's metrics so far under the task's protocol (`mjsocial.metrics.episode_metrics`)."""
        if self.recorder.num_steps == 0:
            raise ValueError("episode metrics need at least one step; none has been taken since the reset")
        return self.recorder.metrics(self.protocol)

    def visible_humans(self, physics) -> np.ndarray | None:
        """(N,) bool, in the crowd's order: the people the state observation may list, those within
        ``human_sensor_range`` in line of sight of the robot's depth camera (`observations.LineOfSight`:
        only the collision hulls occlude). None where it lists everyone within range: ``human_occlusion``
        off, or a depth task (no state observation)."""
        if self.config.observation != "state" or not self.config.human_occlusion:
            return None
        scene, kept = physics.scene, self._kept(physics.scene)
        if kept.sight is None:
            kept.sight = observations.LineOfSight(scene.model, scene.robot.body_id, scene.robot.camera_id)
        return kept.sight.visible(physics.data.ptr, physics.robot_pose()[:2], self.crowd.positions,
                                  self.crowd.radii, scene.asset.floor_height, self.config.human_sensor_range)

    def get_observation(self, physics):
        pose_estimate = self.odometry.pose
        obs = {"pointgoal_with_gps_compass": observations.pointgoal(pose_estimate, self.goal)}
        camera, lidar = self._sensors(physics.scene)
        if camera is not None:
            obs["depth"] = camera.render(physics.data.ptr)
        else:
            obs["robot_velocity"] = physics.robot_velocity()[[0, 2]].astype(np.float32)
            obs["humans"], obs["humans_mask"] = observations.humans_in_robot_frame(
                physics.robot_pose(), self.crowd.positions, self.crowd.velocities, self.crowd.radii,
                self.config.max_humans, self.config.human_sensor_range, self.visible_humans(physics))
            if lidar is not None:
                obs["lidar"] = lidar.scan(physics.data.ptr).astype(np.float32)
        return obs

    def privileged_observation(self, physics) -> dict:
        """Training targets a policy must never see: people count, positions, planned motion, pose. They
        count every person, hidden or not (`observations.privileged`); only ``human_rows``, which pairs the
        state observation's rows with them, follows its sensor range and line of sight."""
        return observations.privileged(physics.robot_pose(), self.crowd, self.config.max_humans,
                                       self.config.future_horizon, self.config.human_sensor_range,
                                       self.visible_humans(physics))

