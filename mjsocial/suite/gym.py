"""Gymnasium adapter for the socialnav tasks, for SB3, CleanRL and other Gymnasium-based trainers.

    import gymnasium
    import mjsocial.suite.gym  # registers "mjsocial/SocialNav-<task>-v0" for every task in suite.ALL_TASKS

    env = gymnasium.make("mjsocial/SocialNav-medium-v0", task_kwargs={"split": "train", "shuffle": True})
    obs, info = env.reset(seed=0)
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())

`SocialNavEnv` wraps the dm_control environment of `mjsocial.suite.load` without changing it:

- spaces: ``observation_space`` is a `spaces.Dict` of `spaces.Box` from the task's observation specs (an
  unbounded spec gives infinite bounds); under ``environment_kwargs={"flat_observation": True}`` it holds
  one Box, ``"observations"`` (dm_control's flattening: the arrays raveled and concatenated in sorted key
  order). ``action_space`` is `spaces.Discrete(4)` (habitat's STOP, FORWARD, LEFT, RIGHT) or the twist
  `spaces.Box` ``(v m/s, omega rad/s)`` with the task's bounds.
- ``reset(seed=s)`` re-seeds the task exactly as ``task_kwargs={"seed": s}`` would and restarts its
  episode order, so the same seed (an integer in [0, 2**32), numpy's RandomState range) gives the same
  episodes and observations bit for bit; ``reset()`` goes on to the next episode.
  ``options={"episode_index": k}`` or ``{"episode_id": "..."}`` (or ``(scene_id, episode_id)``, for an
  id that several scenes use) picks the next episode of an in-order (``shuffle=False``) task.
- ``step``: ``terminated`` when the episode ends with discount 0 (success, touching a person, falcon's
  STOP), ``truncated`` when it ends at the step limit. ``info`` holds ``episode_id``, ``scene_id`` and
  ``privileged`` (the task's training targets, never part of the observation), after a step also
  ``reward_terms`` (each reward term, floats) and on the last step ``episode_metrics`` (numbers; a metric
  the episode leaves undefined, None in the task's metrics and results files, is left out, so that a
  vector env stacks each metric as numbers with its ``_name`` mask False there;
  `episode_metrics_from_info` gives the task's form back, for `mjsocial.metrics.aggregate`).
- ``render()`` (``render_mode="rgb_array"``): a uint8 ``(H, W, 3)`` frame from a free camera that
  follows the robot from behind and above.

- ``close()`` frees the GL contexts (the depth camera's and the renderer's); reset, step and render
  raise afterwards.

Seeding and episode choice go through the task's `SocialNav.reseed` and `SocialNav.set_next_episode`.

Vector environments: ``gymnasium.vector.AsyncVectorEnv(fns, context="spawn")`` (or ``"forkserver"``).
Gymnasium's default on Linux is ``fork``, and a process forked after its parent has rendered (a depth
task's reset, a ``render()``) hangs; ``SyncVectorEnv`` needs no worker processes.
"""

from __future__ import annotations

import copy

import gymnasium
import numpy as np
from dm_env import specs
from gymnasium import spaces

from mjsocial import checks, constants, suite
from mjsocial.metrics.episode import METRIC_NAMES
from mjsocial.suite.socialnav import check_seed

ENV_ID_FORMAT = "mjsocial/SocialNav-{task}-v0"


def spec_to_space(spec) -> spaces.Space:
    """The Gymnasium space of a dm_env spec: Discrete, Box (bounded or infinite bounds) or a Dict of them."""
    if isinstance(spec, dict):
        return spaces.Dict({name: spec_to_space(s) for name, s in spec.items()})
    if isinstance(spec, specs.DiscreteArray):
        return spaces.Discrete(spec.num_values)
    if isinstance(spec, specs.BoundedArray):
        low = np.broadcast_to(spec.minimum, spec.shape).astype(spec.dtype)
        high = np.broadcast_to(spec.maximum, spec.shape).astype(spec.dtype)
        return spaces.Box(low, high, spec.shape, spec.dtype)
    return spaces.Box(-np.inf, np.inf, spec.shape, spec.dtype)


class SocialNavEnv(gymnasium.Env):
    """A socialnav task as a `gymnasium.Env`; see the module docstring.

    Args:
      task_name: a socialnav task of `mjsocial.suite.ALL_TASKS` (``"medium"``, ``"small_continuous"``, ...).
      task_kwargs: passed to `mjsocial.suite.load` (``split``, ``seed``, ``shuffle``, ``episode_ids``, any
        `TaskConfig` field such as ``max_steps``).
      environment_kwargs: passed to `dm_control.rl.control.Environment`.
      render_mode: None or ``"rgb_array"``.
      render_size: (width, height) of rendered frames, pixels.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": round(1.0 / constants.CONTROL_DT)}

    def __init__(self, task_name: str = "medium", task_kwargs=None, environment_kwargs=None,
                 render_mode: str | None = None, render_size: tuple[int, int] = (320, 240)):
        dm_env = suite.load("socialnav", task_name, task_kwargs=task_kwargs, environment_kwargs=environment_kwargs)
        self._bind(dm_env, render_mode, render_size)

    @classmethod
    def from_dm_env(cls, dm_env, render_mode: str | None = None,
                    render_size: tuple[int, int] = (320, 240)) -> "SocialNavEnv":
        """Wrap an existing socialnav `control.Environment` (e.g. one built with `suite.load`). The wrapper
        owns it, as Gymnasium wrappers do: `close` closes it too."""
        env = cls.__new__(cls)
        env._bind(dm_env, render_mode, render_size)
        return env

    def _bind(self, dm_env, render_mode, render_size) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"unknown render_mode {render_mode!r}; expected None or one of "
                             f"{self.metadata['render_modes']}")
        self.dm_env = dm_env
        self.render_mode = render_mode
        if (not isinstance(render_size, (tuple, list, np.ndarray)) or np.asarray(render_size, object).ndim != 1
                or len(render_size) != 2 or not all(checks.is_integer(n) and n > 0 for n in render_size)):
            raise ValueError(f"render_size must be (width, height), two integers > 0 in pixels, got {render_size!r}")
        self.render_size = tuple(int(n) for n in render_size)
        self.observation_space = spec_to_space(dm_env.observation_spec())
        self.action_space = spec_to_space(dm_env.action_spec())
        self._discrete = isinstance(self.action_space, spaces.Discrete)
        self._renderer = None
        self._needs_reset = True
        self._closed = False

    @property
    def task(self):
        """The wrapped `SocialNav` task."""
        return self.dm_env.task

    @property
    def physics(self):
        """The wrapped socialnav `Physics`."""
        return self.dm_env.physics

    # -- Gymnasium API --------------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Start an episode; see the module docstring for ``seed`` and ``options``. Returns (obs, info)."""
        self._check_open()
        check_seed(seed)   # before Gymnasium reseeds np_random: a refused seed, or option, changes nothing
        if options:
            self._select_episode(options)
        super().reset(seed=seed)
        if seed is not None:
            self._reseed_task(seed)
            if options:
                self._select_episode(options)   # the reseed restarted the episode order
        timestep = self.dm_env.reset()
        self._needs_reset = False
        return self._observation(timestep.observation), self._info()

    def step(self, action):
        """Advance one control step (0.25 s). Returns (obs, reward, terminated, truncated, info).

        ``action``: a discrete id (python or numpy integer, 0-d or 1-element integer array) or a twist
        ``(v m/s, omega rad/s)`` array; an invalid action raises the task's ValueError, nothing is clamped.
        """
        self._check_open()
        if self._needs_reset:
            raise RuntimeError("call reset() before step(), and again after an episode terminated or truncated")
        timestep = self.dm_env.step(self._task_action(action))
        info = self._info()
        info["reward_terms"] = {name: float(value) for name, value in self.task.reward_terms.items()}
        terminated = truncated = False
        if timestep.last():
            self._needs_reset = True
            terminated = bool(timestep.discount == 0.0)
            truncated = not terminated
            # A metric the episode leaves undefined (None: no contact for a time to collision, no one for a
            # closest distance) is left out: a vector env stacks every metric as numbers whichever env ends
            # first (None made an object array), and an info holds no NaN (NaN != NaN failed gymnasium's
            # check_env on a falcon task, whose STOP ends an episode at once).
            info["episode_metrics"] = {name: copy.deepcopy(value)
                                       for name, value in self.task.episode_metrics.items() if value is not None}
        return self._observation(timestep.observation), float(timestep.reward), terminated, truncated, info

    def render(self):
        """An RGB frame, uint8 ``(height, width, 3)``, of the robot seen from behind and above (state tasks,
        whose models have no visual mesh, show the collision hulls in its place). With ``render_mode`` None,
        as Gymnasium's own environments do: a warning, and None."""
        self._check_open()
        if self.render_mode is None:
            gymnasium.logger.warn("render() was called on an env made without a render_mode: nothing is rendered; "
                                  "make it with render_mode='rgb_array'")
            return None
        from mjsocial.sensors import RgbCamera, free_camera  # GL only where an image is needed
        from mjsocial.video import FollowCamera

        model = self.physics.model.ptr
        if self._renderer is None or self._renderer.model is not model:  # first frame, or a new scene
            self._close_renderer()
            width, height = self.render_size
            # The follow camera's near plane too, as the video's RGB panel has it: it cuts the view above
            # the robot (a ceiling, a lamp) instead of drawing it.
            self._renderer = RgbCamera(model, free_camera(model), width, height,
                                       scene_option=self.physics.scene.view_option(), near=FollowCamera().near_plane())
        FollowCamera().place(self._renderer.camera, self.physics.robot_pose(), self.physics.scene.asset.floor_height)
        return self._renderer.render(self.physics.data.ptr)

    def close(self):
        """Free the renderers (this one's and the depth camera's) and the dm_control environment; calling it
        again does nothing. Afterwards reset, step and render raise RuntimeError."""
        self._close_renderer()
        self.dm_env.close()
        self.task.close()  # also when the wrapped environment is a plain dm_control one
        self._closed = True

    def _check_open(self) -> None:
        if self._closed:
            raise RuntimeError("this SocialNavEnv is closed; make a new one")

    # -- helpers --------------------------------------------------------------------------------------
    def _reseed_task(self, seed: int) -> None:
        self.task.reseed(seed)

    def _select_episode(self, options: dict) -> None:
        """Make the episode named by ``options`` (``episode_index`` or ``episode_id``) the next one."""
        unknown = set(options) - {"episode_index", "episode_id"}
        if unknown or len(options) > 1:
            raise ValueError(f"reset options: expected at most one of 'episode_index', 'episode_id'; "
                             f"got {sorted(options)}")
        if "episode_id" in options:
            self.task.set_next_episode(self.task.source.find(options["episode_id"]))
        else:
            self.task.set_next_episode(options["episode_index"])

    def _task_action(self, action):
        """What the task expects: a python int id or a float64 twist; anything else (bools, strings, ragged
        sequences) is passed on unchanged for the task to reject with its own message."""
        try:
            a = np.asarray(action)
        except (TypeError, ValueError):
            return action
        if self._discrete:
            if a.shape in ((), (1,)) and np.issubdtype(a.dtype, np.integer):
                return int(a.reshape(()))
            return action
        return a.astype(np.float64) if a.dtype.kind in "iuf" else action

    def _observation(self, observation) -> dict:
        """A fresh copy of each observation array, in the space's key order and dtypes."""
        return {name: np.array(observation[name], dtype=space.dtype) for name, space in self.observation_space.items()}

    def _info(self) -> dict:
        episode = self.task.episode
        return {"episode_id": episode.episode_id, "scene_id": episode.scene_id,
                "privileged": self.task.privileged_observation(self.physics)}

    def _close_renderer(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


def episode_metrics_from_info(metrics: dict) -> dict:
    """An ``info["episode_metrics"]`` dict in the task's form, which `mjsocial.metrics.aggregate` takes:
    every metric, None where the episode left it undefined (the info leaves it out)."""
    unknown = set(metrics) - set(METRIC_NAMES)
    if unknown:
        raise ValueError(f"not episode metrics: {sorted(unknown)} (they are {list(METRIC_NAMES)})")
    return {name: metrics.get(name) for name in METRIC_NAMES}


def register_envs() -> None:
    """Register ``mjsocial/SocialNav-<task>-v0`` for every socialnav task; ids already registered are kept."""
    for domain, task in suite.ALL_TASKS:
        env_id = ENV_ID_FORMAT.format(task=task)
        if domain == "socialnav" and env_id not in gymnasium.registry:
            gymnasium.register(env_id, entry_point="mjsocial.suite.gym:SocialNavEnv", kwargs={"task_name": task})


register_envs()
