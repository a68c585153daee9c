"""Simulation benchmark: control steps per second of the socialnav env, and where a step's time goes.

    mjsocial bench [--steps 600] [--out DIR]        (or: python -m eval.benchmarks.sim)

Cases (targets on a 2-core machine, from the simulation issue):
- ``depth``: one env, a medium scene with 4 people, 128² depth, a fixed random policy: steps/s (>= 300),
  the split of each step into physics, crowd (the people's step: ORCA, walking, planning their legs; ORCA
  alone, which runs compiled inside it, is timed apart as ``orca_alone_ms``), render and the rest, and
  the step's cost relative to the depth render alone (<= 1.5). The render alone is timed on the views
  the block's steps rendered (every 10th, re-rendered from its saved state right after the block), since
  what is in view sets the cost (one view of the medium scene costs 0.37 to 1.34 ms): the ratio is the
  median over blocks of each block's own ratio (its mean step time over the mean render time of its own
  views, both measured within seconds of each other on this shared machine);
- ``depth_2_workers``: the same in 2 spawned worker processes, total steps/s: each warms up, then all start
  at a barrier and time ``--blocks`` blocks; the total is all their steps over the window from the first
  one's start to the last one's end (`bench_workers`);
- ``state``: state observations (no rendering), a large scene with 5 people: steps/s (>= 3,000), the
  same split, and the cost of an episode reset (the first, with nothing planned yet, and later ones). It is
  `STATE_TASK`: ``all_state`` on the large val scene (val-002-large, whose episodes hold 6 people, 5 kept),
  without the 180-beam lidar of ``medium_state``, because the medium val episodes hold only 4 people;
- ``state_2_workers``: the state case in 2 spawned worker processes, total steps/s.
Both one-env cases also time MuJoCo alone (``mujoco_alone_ms``): the 15 MuJoCo steps of a control step.
Every 10th control step of a block is saved (its initial state, controls and warm start) and replayed after
the block on a scratch MjData, one `mujoco.rollout` call each (15 steps, no Python around them); the figure
is the median over blocks of a block's mean time per replayed control step. It is the part of the physics
figure that no change outside the simulation itself (timestep, solver, contacts, robot) can remove.
Episode resets happen inside the timed blocks (a random policy bumps into people), after one warm-up block
(the first episodes plan the people's paths and the goal's distance field; `NavMap` keeps them).
Medians over repeated blocks of steps (of an even count, the mean of the two middle blocks'; a step's split
is the mean of the blocks its median step time is taken over, and adds up to it); prints JSON on stdout, a
short table on stderr.
"""

from __future__ import annotations

import gc
import json
import multiprocessing
import queue
import statistics
import sys
import time
from pathlib import Path

from eval.benchmarks import emit
from mjsocial.cli import check_output_dir, integer

#: The depth case re-renders every VIEWS_EVERY-th step's view alone, so a block has at least this many steps.
VIEWS_EVERY = 10


class _Timer:
    """Accumulates the wall time of calls to one bound method (benchmark instrumentation only), until
    `remove`."""

    def __init__(self, obj, name: str):
        self.total = 0.0
        self._obj, self._name = obj, name
        self._own = vars(obj).get(name, _Timer)   # what `remove` puts back (_Timer: nothing of its own)
        original = getattr(obj, name)

        def timed(*args, **kwargs):
            t = time.perf_counter()
            try:
                return original(*args, **kwargs)
            finally:
                self.total += time.perf_counter() - t

        setattr(obj, name, timed)

    def remove(self) -> None:
        """Put the method back as it was (a class's, such as the crowd's, would go on timing every later env)."""
        if self._own is _Timer:
            delattr(self._obj, self._name)
        else:
            setattr(self._obj, self._name, self._own)


def _make_env(task: str, **task_kwargs):
    from mjsocial import suite

    return suite.load("socialnav", task, task_kwargs={"seed": 0, **task_kwargs})


def _clock() -> float:
    """Seconds on CLOCK_MONOTONIC: one clock for every process of the machine, so that the worker processes'
    timed spans can be laid side by side."""
    return time.clock_gettime(time.CLOCK_MONOTONIC)


def _steps_span(env, steps: int, seed: int = 0) -> tuple[float, float]:
    """Resets ``env`` (untimed), then takes ``steps`` control steps of a fixed random policy (resetting where an
    episode ends): the `_clock` times (s) just before the first step and just after the last."""
    import numpy as np

    rng = np.random.default_rng(seed)
    spec = env.action_spec()
    timestep = env.reset()
    t = _clock()
    for _ in range(steps):
        if hasattr(spec, "num_values"):
            action = int(rng.integers(1, spec.num_values))  # no STOP: keep episodes going
        else:
            action = rng.uniform(spec.minimum, spec.maximum)
        timestep = env.step(action)
        if timestep.last():
            env.reset()
    return t, _clock()


def _run_steps(env, steps: int, seed: int = 0) -> float:
    """Seconds of `_steps_span`'s ``steps`` control steps."""
    start, end = _steps_span(env, steps, seed)
    return end - start


def _middle(values: list[float]) -> list[int]:
    """The indices of the values the median of ``values`` is taken over: the middle one of an odd count, the
    two middle ones of an even count (whose mean is the median)."""
    order = sorted(range(len(values)), key=values.__getitem__)
    n = len(order)
    return order[n // 2:n // 2 + 1] if n % 2 else order[n // 2 - 1:n // 2 + 1]


def _median_split(rates: list[float], splits: list[dict]) -> tuple[float, dict]:
    """The median step time (ms) over blocks of ``rates`` (steps/s), and the mean split (ms) of the blocks it is
    taken over (the median block's, or the two middle ones'): its parts add up to that step time."""
    mid = _middle(rates)
    split = {k: statistics.fmean(splits[i][k] for i in mid) for k in splits[0]}
    return statistics.median(1e3 / rate for rate in rates), split


def _timed_blocks(env, steps: int, blocks: int, render=None, after_block=None) -> tuple[list[float], list[dict]]:
    """Steps/s of each block, and each block's split of a step's time (ms) into physics, crowd (the people's
    step: ORCA, walking, planning their legs), render (if ``render`` is the camera) and the rest; a block's
    parts add up to its step time. ``after_block(b)``, if given, runs after block ``b``, untimed."""
    task, physics = env.task, env.physics
    timers = {"physics": _Timer(physics, "step"), "crowd": _Timer(task.crowd.__class__, "step")}
    if render is not None:
        timers["render"] = _Timer(render, "render")
    try:
        _run_steps(env, steps, seed=blocks)  # warm up
        rates, splits = [], []
        for b in range(blocks):
            for tm in timers.values():
                tm.total = 0.0
            seconds = _run_steps(env, steps, seed=b)
            rates.append(steps / seconds)
            split = {k: tm.total / steps * 1e3 for k, tm in timers.items()}
            split["rest"] = seconds / steps * 1e3 - sum(split.values())
            splits.append(split)
            if after_block is not None:
                after_block(b)
    finally:
        for tm in reversed(timers.values()):
            tm.remove()
    return rates, splits


def _closed(env) -> None:
    """Close ``env`` (its GL contexts, its scene models) as its case ends, and collect: the instrumentation's
    closures hold it in reference cycles, which would keep it (and its memory) until some later collection."""
    env.close()
    gc.collect()


def peak_rss_mib() -> float:
    """Peak resident set size of this process so far, MiB: ``VmHWM`` of /proc/self/status (Linux), else
    ``ru_maxrss`` (KiB on Linux)."""
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    import resource

    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def bench_depth(steps: int, blocks: int, views_every: int = VIEWS_EVERY) -> dict:
    env = _make_env("medium")
    try:
        return _bench_depth(env, steps, blocks, views_every)
    finally:
        _closed(env)


def _bench_depth(env, steps: int, blocks: int, views_every: int) -> dict:
    env.reset()
    task, physics = env.task, env.physics
    camera, _ = task._sensors(physics.scene)
    views = _record_views(camera, views_every)  # before _timed_blocks times the render
    render_blocks = []  # per block: render-alone time (ms) of each of its saved views
    mujoco_alone = _MujocoAlone(physics, views_every, steps)

    def after_block(b):
        render_blocks.append(_render_alone_ms(camera, views[-(steps // views_every):]))
        views.clear()
        mujoco_alone.after_block(b)

    rates, splits = _timed_blocks(env, steps, blocks, render=camera, after_block=after_block)
    render_ms = [statistics.mean(times) for times in render_blocks]
    ratios = [1e3 / rate / render for rate, render in zip(rates, render_ms)]
    # steps/s, the step time and the ratio are each the median over blocks (of an even count: the mean of the
    # two middle ones); the split is the mean of the median step time's blocks (its parts add up to it). The
    # ratio is the median of the blocks' own ratios (each block's step time over its own views' render), and
    # the two times shown with it are the means of that median's blocks (an odd count: the very block's).
    step_ms, split = _median_split(rates, splits)
    at_ratio = _middle(ratios)
    return {"steps_per_s": statistics.median(rates), "blocks_steps_per_s": rates, "split_ms": split,
            "step_ms": step_ms, "views_per_block": len(render_blocks[0]),
            "step_over_render": statistics.median(ratios), "blocks_step_over_render": ratios,
            "blocks_render_alone_ms": render_ms,
            "ratio_step_ms": statistics.fmean(1e3 / rates[i] for i in at_ratio),
            "ratio_render_alone_ms": statistics.fmean(render_ms[i] for i in at_ratio),
            "humans": len(task.crowd.positions), "depth_size": task.config.depth_size,
            "gl_renderer": camera._ctx.renderer,
            "scene": task.episode.scene_id, "orca_alone_ms": _orca_alone_ms(task.episode.scene_id),
            "mujoco_alone_ms": mujoco_alone.median_ms(), "targets": {"steps_per_s": 300, "step_over_render": 1.5}}


def _orca_alone_ms(scene_id: str) -> float:
    """ORCA's share of the crowd figure: ms per call of `orca_step` for 5 people and the robot among this
    scene's walls (`eval.benchmarks.orca`, on random states). It runs inside the compiled crowd step, which
    the in-step timers cannot split."""
    from eval.benchmarks import orca
    from mjsocial.episodes import scene_name

    return orca.bench_calls(scene_name(scene_id), states=16, calls=10, blocks=3)["orca_step"]["median_us"] / 1e3


def _record_views(camera, every: int) -> list:
    """Wraps ``camera.render`` so that every ``every``-th call also saves the state it renders
    (``mjSTATE_INTEGRATION``: the people's mocap poses included; benchmark instrumentation only); returns
    the list the states are appended to."""
    import mujoco
    import numpy as np

    model, states, original, calls = camera.model, [], camera.render, [0]
    size = mujoco.mj_stateSize(model, mujoco.mjtState.mjSTATE_INTEGRATION)

    def render(data):
        if calls[0] % every == 0:
            state = np.empty(size)
            mujoco.mj_getState(model, data, state, mujoco.mjtState.mjSTATE_INTEGRATION)
            states.append(state)
        calls[0] += 1
        return original(data)

    camera.render = render
    return states


class _MujocoAlone:
    """Saves the MuJoCo rollout of every ``every``-th control step of ``physics`` (its initial state, controls
    and warm start) and, after each block, times replaying the block's saved ones alone (benchmark
    instrumentation only: it wraps the rollout object that `Physics.step` calls)."""

    def __init__(self, physics, every: int, steps: int):
        import mujoco

        self.model, self.data = physics.model.ptr, mujoco.MjData(physics.model.ptr)
        self.keep = steps // every   # the saved steps of one block
        self.saved, self.block_ms = [], []
        rollout, calls = physics._rollout, [0]

        class Recording:
            def rollout(_, models, datas, state0, controls, *, nstep, initial_warmstart, **kwargs):
                if calls[0] % every == 0:
                    self.saved.append((state0.copy(), controls.copy(), initial_warmstart.copy(), nstep, kwargs))
                calls[0] += 1
                return rollout.rollout(models, datas, state0, controls, nstep=nstep,
                                       initial_warmstart=initial_warmstart, **kwargs)

        physics._rollout = Recording()   # this instance only; `Physics._rollout` stays the real one
        self._rollout = rollout

    def after_block(self, _):
        self.block_ms.append(statistics.mean(self.replay(saved)[0] for saved in self.saved[-self.keep:]) * 1e3)
        self.saved.clear()

    def replay(self, saved) -> tuple[float, "np.ndarray"]:
        """Seconds of replaying one saved rollout on the scratch MjData, and the (nstep, nstate) states it
        passed through."""
        import numpy as np

        state0, controls, warmstart, nstep, kwargs = saved
        kwargs = {**kwargs, "state": np.empty_like(kwargs["state"]), "sensordata": np.empty_like(kwargs["sensordata"])}
        t = time.perf_counter()
        self._rollout.rollout([self.model], [self.data], state0, controls, nstep=nstep,
                              initial_warmstart=warmstart, **kwargs)
        return time.perf_counter() - t, kwargs["state"][0]

    def median_ms(self) -> float:
        """The median over blocks of a block's mean time (ms) of one control step's MuJoCo steps alone."""
        return statistics.median(self.block_ms)


def _render_alone_ms(camera, states, repeats: int = 4) -> list[float]:
    """Per saved state, the mean time (ms) of ``repeats`` depth renders of it alone (no stepping between)."""
    import mujoco

    model = camera.model
    data = mujoco.MjData(model)
    times = []
    for state in states:
        mujoco.mj_setState(model, data, state, mujoco.mjtState.mjSTATE_INTEGRATION)
        mujoco.mj_forward(model, data)
        t = time.perf_counter()
        for _ in range(repeats):
            camera.render(data)
        times.append((time.perf_counter() - t) / repeats * 1e3)
    return times


def _worker(index: int, task, steps: int, blocks: int, barrier, results) -> None:
    """One worker process of `bench_workers`: builds its env, warms it up (``steps`` steps: scene model, GL
    context, the first episodes' plans), waits at ``barrier`` for the others, then times ``blocks`` blocks of
    ``steps`` steps; puts (index, ready, spans) on ``results``: ``ready`` the `_clock` time its warm-up ended,
    ``spans`` each block's (start, end) `_clock` times (s); or (index, None, the error) where it failed."""
    import traceback

    env = None
    try:
        name, kwargs = (task, {}) if isinstance(task, str) else task
        env = _make_env(name, **kwargs)
        _run_steps(env, steps, seed=blocks)  # warm up
        ready = _clock()
        barrier.wait()
        spans = [_steps_span(env, steps, seed=b) for b in range(blocks)]
        results.put((index, ready, spans, peak_rss_mib()))
    except BaseException:
        barrier.abort()   # the others stop waiting for this one
        results.put((index, None, traceback.format_exc(), None))
    finally:
        if env is not None:
            env.close()


#: Seconds a worker waits at the barrier for the others to warm up, and the parent for a worker's result.
WORKER_TIMEOUT_S = 600.0


def bench_workers(task, steps: int, workers: int, blocks: int = 1) -> dict:
    """Total steps/s of ``workers`` spawned processes each stepping its own env of ``task`` (a task name, or
    (name, task kwargs)) in a common window.

    Each worker builds and warms up its env, then all wait at a barrier and each times ``blocks`` blocks of
    ``steps`` steps from there. ``total_steps_per_s`` is all the workers' timed steps over the window from
    the first worker's first timed step to the last one's last step (s, ``window_s``): what the set of
    processes delivered together, a worker that finishes early counting as idle for the rest of the window.
    ``all_timing_s`` is the part of the window during which every worker was stepping; ``per_worker_steps_per_s``
    each worker's own steps over its own timed span; ``per_worker_peak_rss_mib`` each worker process's peak
    resident memory (`peak_rss_mib`), MiB."""
    ctx = multiprocessing.get_context("spawn")  # never fork after GL use
    barrier, results = ctx.Barrier(workers, timeout=WORKER_TIMEOUT_S), ctx.Queue()
    t = time.perf_counter()
    procs = [ctx.Process(target=_worker, args=(i, task, steps, blocks, barrier, results), daemon=True)
             for i in range(workers)]
    for proc in procs:
        proc.start()
    try:
        done, deadline = {}, time.perf_counter() + 2 * WORKER_TIMEOUT_S
        while len(done) < workers:
            try:
                index, ready, spans, peak = results.get(timeout=1.0)
            except queue.Empty:
                dead = [i for i, proc in enumerate(procs) if i not in done and proc.exitcode is not None]
                if dead or time.perf_counter() > deadline:
                    # a worker killed (a signal, out of memory) puts nothing
                    raise RuntimeError(f"benchmark worker {(dead or ['?'])[0]} of {workers} ({task!r}) "
                                       f"{'exited with code ' + str(procs[dead[0]].exitcode) if dead else 'timed out'}"
                                       f" without a result") from None
                continue
            if ready is None:
                raise RuntimeError(f"benchmark worker {index} of {workers} ({task!r}) failed:\n{spans}")
            done[index] = (ready, spans, peak)
    finally:
        barrier.abort()
        for proc in procs:
            proc.join(timeout=30)
            if proc.is_alive():
                proc.terminate()
    wall = time.perf_counter() - t
    ready = [done[i][0] for i in range(workers)]
    spans = [done[i][1] for i in range(workers)]
    first, last = min(s[0][0] for s in spans), max(s[-1][1] for s in spans)
    both = min(s[-1][1] for s in spans) - max(s[0][0] for s in spans)
    return {"workers": workers, "steps": steps, "blocks": blocks,
            "total_steps_per_s": workers * blocks * steps / (last - first), "window_s": last - first,
            "all_timing_s": max(0.0, both),
            "per_worker_steps_per_s": [blocks * steps / (s[-1][1] - s[0][0]) for s in spans],
            "workers_ready_s": [r - first for r in ready],   # before the window's start: <= 0
            "per_worker_peak_rss_mib": [done[i][2] for i in range(workers)],
            "wall_s_incl_startup": wall}


STATE_TASK = ("all_state", {"max_humans": 5, "area_classes": ("large",)})


def bench_state(steps: int, blocks: int) -> dict:
    name, kwargs = STATE_TASK
    t = time.perf_counter()
    env = _make_env(name, **kwargs)
    env_build_s = time.perf_counter() - t   # the split, the scene asset, the model, the Environment
    try:
        return _bench_state(env, steps, blocks, env_build_s)
    finally:
        _closed(env)


def _bench_state(env, steps: int, blocks: int, env_build_s: float) -> dict:
    t = time.perf_counter()
    env.reset()
    first_reset_s = time.perf_counter() - t
    mujoco_alone = _MujocoAlone(env.physics, VIEWS_EVERY, steps)
    rates, splits = _timed_blocks(env, steps, blocks, after_block=mujoco_alone.after_block)
    step_ms, split = _median_split(rates, splits)
    reset_ms = []
    for _ in range(20):
        t = time.perf_counter()
        env.reset()
        reset_ms.append((time.perf_counter() - t) * 1e3)
    return {"steps_per_s": statistics.median(rates), "blocks_steps_per_s": rates, "split_ms": split,
            "step_ms": step_ms, "env_build_s": env_build_s, "first_reset_s": first_reset_s,
            "reset_ms": statistics.median(reset_ms),
            "humans": len(env.task.crowd.positions), "scene": env.task.episode.scene_id,
            "orca_alone_ms": _orca_alone_ms(env.task.episode.scene_id), "mujoco_alone_ms": mujoco_alone.median_ms(),
            "targets": {"steps_per_s": 3000}}


def run(steps: int, blocks: int, workers: int) -> dict:
    return {"depth": bench_depth(steps, blocks),
            f"depth_{workers}_workers": bench_workers("medium", steps, workers, blocks),
            "state": bench_state(steps, blocks),
            f"state_{workers}_workers": bench_workers(STATE_TASK, steps, workers, blocks)}


def cpu_model() -> str | None:
    """The CPU's name (the first "model name" of /proc/cpuinfo), or None where there is none (not Linux, or
    an architecture that names it otherwise)."""
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return None


def setup(parameters: dict, cases: list[str], gl_renderer: str | None) -> dict:
    """The ``setup`` block of the benchmark JSON, what ran where: the command's ``parameters`` and the
    ``cases`` run, `eval.results.stack_versions` (versions, git commit and uncommitted changes), the GL
    backend (``MUJOCO_GL`` as set, the backend `mjsocial.sensors.gl` resolved, and ``GL_RENDERER`` of the depth
    case's context: None where no depth case ran), the CPU's model and count (``os.cpu_count``) and the CPUs
    this process may run on."""
    import os

    from eval.results import stack_versions
    from mjsocial.sensors import gl

    affinity = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else None
    return {"parameters": parameters, "cases": cases, "versions": stack_versions(),
            "gl": {"MUJOCO_GL": os.environ.get("MUJOCO_GL"), "backend": gl.backend(), "renderer": gl_renderer},
            "cpu": {"model": cpu_model(), "count": os.cpu_count(), "usable": affinity}}


def _split(case: dict) -> str:
    parts = {k: f"{k} {v:.3f}" for k, v in case["split_ms"].items()}
    parts["physics"] += f" (of it MuJoCo's steps, alone: {case['mujoco_alone_ms']:.3f})"
    parts["crowd"] += f" (of it ORCA, alone: {case['orca_alone_ms']:.3f})"
    return ", ".join(parts.values())


def table(results: dict) -> str:
    d, s = results["depth"], results["state"]
    dw, sw = (next(v for k, v in results.items() if k.startswith(f"{case}_") and k.endswith("_workers"))
              for case in ("depth", "state"))
    lines = [f"depth 128², {d['humans']} people: {d['steps_per_s']:.0f} steps/s (target 300); "
             f"step {d['step_ms']:.2f} ms; {d['step_over_render']:.2f} x the render alone (target 1.5; "
             f"step {d['ratio_step_ms']:.2f} ms over render alone {d['ratio_render_alone_ms']:.2f} ms)",
             "  split ms: " + _split(d),
             f"  {dw['workers']} workers: {dw['total_steps_per_s']:.0f} steps/s in total",
             f"state, {s['humans']} people: {s['steps_per_s']:.0f} steps/s (target 3000); "
             f"reset {s['reset_ms']:.1f} ms (first {s['first_reset_s']:.2f} s, env build {s['env_build_s']:.2f} s)",
             "  split ms: " + _split(s),
             f"  {sw['workers']} workers: {sw['total_steps_per_s']:.0f} steps/s in total"]
    return "\n".join(lines)


def add_parser(subparsers) -> None:
    p = subparsers.add_parser("bench", help="simulation benchmark (JSON)")
    _arguments(p)
    p.set_defaults(func=_cli)


#: The long run's steps of --report where --long-steps is not given.
LONG_STEPS = 18000


def _arguments(p) -> None:
    from eval.benchmarks.report import SEGMENTS

    p.add_argument("--steps", type=integer(VIEWS_EVERY), default=600,
                   help=f"control steps per block (>= {VIEWS_EVERY}: every {VIEWS_EVERY}th step's view is timed)")
    p.add_argument("--blocks", type=integer(1), default=5, help="blocks per case (medians are reported)")
    p.add_argument("--workers", type=integer(1), default=2)
    p.add_argument("--out", default=None, help="also write DIR/sim.json (with --report, where it is required: "
                                               "DIR/report.json and DIR/report.md)")
    p.add_argument("--overwrite", action="store_true",
                   help="replace the sim.json, or with --report the report.json and report.md, already in --out")
    p.add_argument("--report", action="store_true",
                   help="also run the scene build and memory benchmarks; write report.json and report.md to --out")
    p.add_argument("--long-steps", type=integer(SEGMENTS), default=None,
                   help=f"steps of the memory-growth run, in {SEGMENTS} segments (--report only; default {LONG_STEPS})")
    p.add_argument("--skip-scan", action="store_true", help="--report without the scan-like large scene")


def _check_arguments(args) -> None:
    """Refuse, before anything runs, what would be ignored or lost: --report's options without it, --report
    without --out, files of the names this run writes already in --out without --overwrite."""
    if not args.report:
        given = [flag for flag, value in (("--long-steps", args.long_steps is not None),
                                          ("--skip-scan", args.skip_scan)) if value]
        if given:
            raise ValueError(f"{', '.join(given)}: options of --report's benchmarks, which run only with --report")
    elif args.out is None:
        raise ValueError("--report writes report.json and report.md: name their directory with --out")
    names = ["report.json", "report.md"] if args.report else ["sim.json"]
    if args.out is not None:
        check_output_dir(args.out)  # before the benchmarks run, not after
        present = [str(Path(args.out) / name) for name in names if (Path(args.out) / name).exists()]
        if present and not args.overwrite:
            raise ValueError(f"--out {args.out}: {', '.join(present)} already there (--overwrite replaces it)")


def _cli(args) -> int:
    _check_arguments(args)
    out = Path(args.out) if args.out is not None else None
    if args.report:
        from eval.benchmarks import report

        long_steps = LONG_STEPS if args.long_steps is None else args.long_steps
        results = report.run(args.steps, args.blocks, args.workers, long_steps, args.skip_scan)
        print(json.dumps(results, indent=1))   # stdout is the JSON alone: `mjsocial bench --report > x.json`
        print(report.markdown(results), file=sys.stderr)
        for path in report.write(results, out):
            print(f"wrote {path}", file=sys.stderr)
        return 0
    cases = run(args.steps, args.blocks, args.workers)
    parameters = {"steps": args.steps, "blocks": args.blocks, "workers": args.workers, "report": False}
    results = {"setup": setup(parameters, list(cases), cases["depth"].get("gl_renderer")), **cases}
    emit(results, table(results), out, "sim.json")
    return 0


if __name__ == "__main__":  # `mjsocial bench`, with its error handling
    from mjsocial.cli import main

    raise SystemExit(main(["bench", *sys.argv[1:]]))
