"""The mjsocial task suite, in the style of `dm_control.suite`.

    from mjsocial import suite
    env = suite.load("socialnav", "medium", task_kwargs={"split": "val", "seed": 0})
    timestep = env.reset()

Tasks (``ALL_TASKS``) come from `mjsocial.suite.socialnav.VARIANTS`: one per area class (``small``,
``medium``, ``large``, ``all``), ``falcon`` (Falcon's settings: 256² depth pooled to 128², falcon protocol),
continuous-action variants (``*_continuous``) and state-observation variants (``*_state``).
``task_kwargs``: ``data_dir`` (a split directory; default the shipped ``assets/splits``), ``split``,
``seed``, ``episode_ids``, ``shuffle``, and any `TaskConfig` field (e.g. ``humans=False``).
``environment_kwargs`` go to `dm_control.rl.control.Environment`, except a ``control_timestep`` other than
0.25 s and a ``time_limit`` (the task ends its episodes at ``max_steps``).
"""

from __future__ import annotations

import os
from collections.abc import Mapping

# dm_control picks its renderer when `dm_control.mujoco` is first imported; with MUJOCO_GL unset it tries
# GLFW first, which on a headless machine warns and leaves `physics.render` without a display. There, the
# backend is resolved first (EGL, else OSMesa; `gl.backend`, a subprocess probe) so that dm_control renders
# through the one mjsocial's sensors use. With a display, or MUJOCO_GL set, nothing changes (GLFW stays
# dm_control's choice on a desktop, for its viewer). A machine with no backend still runs the state tasks.
if not os.environ.get("MUJOCO_GL") and not os.environ.get("DISPLAY"):
    from mjsocial.sensors import gl

    try:
        gl.setup()
    except gl.GLBackendError:
        pass  # the depth camera raises this error, with its install hints, when one is made
elif os.environ.get("MUJOCO_GL", "").strip().lower() in ("egl", "osmesa"):
    # `import mujoco` (by socialnav) dies deep inside PyOpenGL when the named library is missing: importing
    # the sensors first checks MUJOCO_GL and raises GLBackendError with install hints. Other values (glfw,
    # a desktop's choice for dm_control's viewer) are dm_control's business.
    import mjsocial.sensors  # noqa: F401

try:
    from mjsocial.suite import socialnav  # noqa: E402
except ImportError as err:
    # MUJOCO_GL=egl with libEGL present but no working driver (libegl1 without libegl-mesa0): dm_control
    # initialises the display at import and says only "Cannot initialize a headless EGL display".
    from mjsocial.sensors import gl

    name = gl.requested_backend()
    if name not in gl.INSTALL_HINT or name.upper() not in str(err).upper():
        raise
    raise gl.GLBackendError(f"MUJOCO_GL={name}: dm_control could not initialise it ({err}). {gl.INSTALL_HINT[name]}; "
                            f"or set MUJOCO_GL to another of {', '.join(gl.VALID_BACKENDS)}, or leave it unset to "
                            f"run the state tasks, which render nothing") from err

_DOMAINS = {"socialnav": socialnav}

ALL_TASKS = tuple((domain, task) for domain, module in _DOMAINS.items() for task in module.SUITE)
BENCHMARKING = tuple((d, t) for d, m in _DOMAINS.items() for t in m.SUITE.tagged("benchmarking"))
#: The other tasks (continuous actions, state observations), as `dm_control.suite.EXTRA`.
EXTRA = tuple(sorted(set(ALL_TASKS) - set(BENCHMARKING), key=ALL_TASKS.index))
#: {domain: (task, ...)}, as in `dm_control.suite`.
TASKS_BY_DOMAIN = {domain: tuple(module.SUITE) for domain, module in _DOMAINS.items()}


def load(domain_name: str, task_name: str, task_kwargs=None, environment_kwargs=None, visualize_reward=False):
    """Build a task's `dm_control.rl.control.Environment`; unknown names are a ValueError listing the valid ones.

    ``visualize_reward`` is set on the task, as `dm_control.suite.load` does (a bool, or a ValueError), but
    draws nothing: the scene keeps its own colours."""
    for name, value in (("domain_name", domain_name), ("task_name", task_name)):
        if not isinstance(value, str):
            raise ValueError(f"{name} must be a string, got {value!r}")
    if domain_name not in _DOMAINS:
        raise ValueError(f"unknown domain {domain_name!r}; mjsocial has {', '.join(_DOMAINS)}")
    module = _DOMAINS[domain_name]
    if task_name not in module.SUITE:
        raise ValueError(f"unknown task {task_name!r} in domain {domain_name!r}; valid tasks: "
                         f"{', '.join(module.SUITE)}")
    if task_kwargs is not None and not isinstance(task_kwargs, Mapping):
        raise ValueError(f"task_kwargs must be a dict (e.g. {{'split': 'val', 'seed': 0}}), got {task_kwargs!r}")
    kwargs = dict(task_kwargs or {})
    if environment_kwargs is not None:
        kwargs["environment_kwargs"] = environment_kwargs
    if not isinstance(visualize_reward, bool):
        raise ValueError(f"visualize_reward must be True or False, got {visualize_reward!r}")
    env = module.SUITE[task_name](**kwargs)
    env.task.visualize_reward = visualize_reward
    return env
