"""Run a policy on the episodes of a socialnav split and collect one row of metrics per episode.

    spec = EvalSpec(policy="random", split="val", protocol="robosense", seed=0)
    episodes = select_episodes(spec, num_episodes=10)
    rows = evaluate(spec, episodes, workers=2)

Deterministic by construction: the task seeds each episode's generator from (seed, scene id, episode id),
the policy is created anew in every worker and reset for every episode with
`eval.policy.episode_seed` (seed, scene id, episode id). Which worker runs an episode, and in which order,
therefore changes nothing; the rows come back in the split's episode order.

Workers are processes started with ``spawn`` (forking after GL use hangs the child). Each builds its own
environment over its share of the episodes (``task_kwargs["episode_ids"]``) and reports every finished
episode through a queue, which drives the progress bar. With one worker everything runs in this process.

A policy is named by a spec (`load_policy`): a baseline name (`eval.baselines.BASELINES`), a checkpoint
file (a format registered in `CHECKPOINT_LOADERS` or declared as a ``mjsocial.checkpoint_loaders`` entry
point), or ``module:callable`` for a policy defined in user code (``callable(seed=...)`` returns a
`eval.policy.Policy`).
"""

from __future__ import annotations

import dataclasses
import hashlib
import importlib
import importlib.metadata
import inspect
import os
import queue as queue_lib
import sys
import threading
import time
import traceback
from pathlib import Path
from typing import Callable, Mapping, Sequence

from eval import results
from eval.policy import EpisodeContext, Policy, episode_seed
from mjsocial.robot.actions import continuous_twist, discrete_action

#: The splits shipped in ``assets/splits``; any other ``--split`` is a directory of `mjsocial scenes build`.
SHIPPED_SPLITS = ("train", "val", "test")

#: Checkpoint formats by file suffix: ``loader(path, seed) -> Policy``, registered at run time. Spawned
#: evaluation workers start from a fresh interpreter and do not see these: a package that ships a format
#: declares it as an entry point instead, which every process finds (`checkpoint_loader`).
CHECKPOINT_LOADERS: dict[str, Callable[[Path, int], Policy]] = {}

#: The entry-point group of checkpoint formats: name = the suffix (".pt"), value = "module:loader". In a
#: trainer's pyproject.toml: ``[project.entry-points."mjsocial.checkpoint_loaders"]`` ``".pt" = "pkg.mod:load"``.
CHECKPOINT_LOADER_GROUP = "mjsocial.checkpoint_loaders"

EpisodeKey = tuple[str, str]  # (scene_id, episode_id)


@dataclasses.dataclass(frozen=True)
class EvalSpec:
    """What to evaluate; everything a worker needs to rebuild the same environment and policy.

    policy:      a policy spec (`load_policy`).
    split:       "val", "test", or a split directory written by `mjsocial scenes build`.
    split_name:  the split folder inside a split directory, when it holds more than one with episodes.
    task:        a socialnav task variant (`mjsocial.suite.socialnav.VARIANTS`), e.g. "all".
    protocol:    an evaluation protocol (`mjsocial.metrics.PROTOCOLS`); None: the task variant's own
                 (robosense, falcon for the ``falcon`` task).
    seed:        seeds the episodes (people's speeds, pauses) and the policy, per episode.
    humans:      False removes every person.
    max_steps:   the episode step limit, None for the task's (500 control steps).
    """

    policy: str
    split: str = "val"
    split_name: str | None = None
    task: str = "all"
    protocol: str | None = None
    seed: int = 0
    humans: bool = True
    max_steps: int | None = None

    @property
    def protocol_name(self) -> str:
        """The protocol this spec evaluates under: ``protocol``, or the task variant's when None."""
        if self.protocol is not None:
            return self.protocol
        from mjsocial.suite.socialnav import VARIANTS

        if self.task not in VARIANTS:
            raise ValueError(f"unknown task {self.task!r}; valid tasks: {', '.join(VARIANTS)}")
        return VARIANTS[self.task][1].protocol

    def data_location(self) -> tuple[Path, str]:
        """(data_dir, split folder name) of this spec's split; see `resolve_split`."""
        return resolve_split(self.split, self.split_name)

    def task_kwargs(self, episode_ids: Sequence[EpisodeKey] | None = None) -> dict:
        """``task_kwargs`` for `mjsocial.suite.load`, restricted to ``episode_ids`` when given."""
        data_dir, split = self.data_location()
        kwargs = {"data_dir": str(data_dir), "split": split, "seed": self.seed, "protocol": self.protocol_name,
                  "humans": self.humans}
        if self.max_steps is not None:
            kwargs["max_steps"] = self.max_steps
        if episode_ids is not None:
            kwargs["episode_ids"] = [tuple(key) for key in episode_ids]
        return kwargs

    def make_env(self, episode_ids: Sequence[EpisodeKey] | None = None):
        """The dm_control environment of this spec (over ``episode_ids``, in that order, when given)."""
        from mjsocial import suite

        return suite.load("socialnav", self.task, task_kwargs=self.task_kwargs(episode_ids))


# ------------------------------------------------------------------------------------------------------
# Splits and policies

def resolve_split(split: str, split_name: str | None = None) -> tuple[Path, str]:
    """(data_dir, split folder) for ``--split``: a shipped split name; a directory whose one split folder
    (`mjsocial.episodes.split_names`) is taken (``split_name`` picks one when there are several); or a
    split folder itself (``DIR/val``, holding ``val.json.gz``), which is the split of its parent."""
    from mjsocial.episodes import split_names
    from mjsocial.suite.scenes import DEFAULT_DATA_DIR

    if split in SHIPPED_SPLITS:
        if split_name not in (None, split):
            raise ValueError(f"--split-name {split_name!r} applies to a split directory, not to --split {split!r}")
        return DEFAULT_DATA_DIR, split
    data_dir = Path(split)
    if split == "" or not data_dir.is_dir():   # "" is pathlib's ".": not a directory named on purpose
        raise ValueError(f"--split {split!r}: neither one of {', '.join(SHIPPED_SPLITS)} nor a directory")
    folder = Path(os.path.abspath(data_dir))   # "DIR/val/", "./val" or ".": its name; links kept (not resolved)
    if (folder / f"{folder.name}.json.gz").is_file():   # the split folder itself
        if split_name not in (None, folder.name):
            raise ValueError(f"--split {split!r} is the split folder {folder.name!r} (it holds {folder.name}.json.gz), "
                             f"not a directory of splits: --split-name {split_name!r} does not apply")
        return folder.parent, folder.name
    found = split_names(data_dir)
    if split_name is not None:
        if split_name not in found:
            raise ValueError(f"{data_dir}: no split folder {split_name!r} with episode files "
                             f"(found: {', '.join(found) or 'none'})")
        return data_dir, split_name
    if not found:
        raise ValueError(f"{data_dir}: no split folder with episodes (expected <split>/<split>.json.gz, with "
                         f"<split>/content/*.json.gz beside it, as written by `mjsocial scenes build`)")
    if len(found) > 1:
        raise ValueError(f"{data_dir} holds several splits with episodes ({', '.join(found)}); "
                         f"pick one with --split-name")
    return data_dir, found[0]


def sha256_file(path: str | Path) -> str:
    """Hex SHA-256 of a file's bytes."""
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def policy_kind(spec: str) -> str:
    """How ``spec`` names a policy: "checkpoint" (an existing file), "python" (``module:callable``) or
    "baseline" (anything else, checked against `eval.baselines.BASELINES` when loaded)."""
    if Path(spec).is_file():
        return "checkpoint"
    if ":" in spec and not Path(spec).exists():
        return "python"
    return "baseline"


def load_policy(spec: str, seed: int = 0) -> Policy:
    """The policy named by ``spec``: a checkpoint file, ``module:callable``, or a baseline name.

    Raises ValueError when ``spec`` is none of these, naming what was tried.
    """
    kind = policy_kind(spec)
    if kind == "checkpoint":
        path = Path(spec)
        loader = checkpoint_loader(path.suffix)
        if loader is None:
            known = ", ".join(sorted({*CHECKPOINT_LOADERS, *_checkpoint_entry_points()})) or "none registered yet"
            raise ValueError(f"--policy {spec}: a file, but {path.suffix or 'no suffix'!r} is not a known "
                             f"checkpoint format (known: {known})")
        try:
            policy = loader(path, seed)
        except Exception as err:   # a corrupt or truncated file (UnpicklingError, EOFError, ...): bad input
            raise ValueError(f"--policy {spec}: the {path.suffix} checkpoint loader could not read it "
                             f"({type(err).__name__}: {err})") from err
        if not isinstance(policy, Policy):
            raise ValueError(f"--policy {spec}: the {path.suffix} checkpoint loader returned "
                             f"{type(policy).__name__}, not a Policy")
        return policy
    if kind == "python":
        module_name, _, attr = spec.partition(":")
        try:
            factory = getattr(_import_user_module(module_name), attr)
        except (ImportError, AttributeError) as err:
            raise ValueError(f"--policy {spec}: cannot import {attr!r} from {module_name!r} ({err})") from None
        if not callable(factory):
            raise ValueError(f"--policy {spec}: {attr} is a {type(factory).__name__}, not a callable that makes a "
                             f"Policy (a class or a function taking seed=)")
        if not _takes_seed(factory):
            raise ValueError(f"--policy {spec}: {attr} must take a seed= keyword argument (every evaluated "
                             f"policy is seeded per evaluation); its signature is {attr}{inspect.signature(factory)}")
        policy = factory(seed=seed)
        if not isinstance(policy, Policy):
            raise ValueError(f"--policy {spec}: {attr}(seed=...) returned {type(policy).__name__}, not a Policy")
        return policy
    from eval.baselines import BASELINES, make_baseline

    if spec not in BASELINES:
        path = Path(spec)
        if path.is_dir():
            raise ValueError(f"--policy {spec}: a directory, not a checkpoint file")
        if path.suffix or os.sep in spec:   # a file's name, or a module's (baseline names have neither)
            raise ValueError(f"--policy {spec}: no such checkpoint file ({path.resolve()}); nor a baseline "
                             f"({', '.join(BASELINES)}); a policy in a module is named module:callable")
        raise ValueError(f"unknown policy {spec!r}: not a baseline ({', '.join(BASELINES)}), "
                         f"not a checkpoint file, not module:callable")
    return make_baseline(spec, seed=seed)


def _checkpoint_entry_points() -> dict:
    return {ep.name: ep for ep in importlib.metadata.entry_points(group=CHECKPOINT_LOADER_GROUP)}


def checkpoint_loader(suffix: str) -> Callable[[Path, int], Policy] | None:
    """The loader of checkpoint files ending in ``suffix``: one registered in `CHECKPOINT_LOADERS`, else one
    declared in the `CHECKPOINT_LOADER_GROUP` entry points of the installed packages; None if neither has it."""
    entry_point = _checkpoint_entry_points().get(suffix)
    if suffix in CHECKPOINT_LOADERS:
        if entry_point is not None:   # spawned workers would see only the entry point
            raise ValueError(f"checkpoint format {suffix!r} is both registered in CHECKPOINT_LOADERS and declared "
                             f"as the entry point {entry_point.value!r}: evaluation workers would load it with "
                             f"the entry point; keep one")
        return CHECKPOINT_LOADERS[suffix]
    if entry_point is None:
        return None
    try:
        return entry_point.load()
    except (ImportError, AttributeError) as err:
        raise ValueError(f"checkpoint format {suffix!r}: cannot load its entry point {entry_point.value!r} "
                         f"({type(err).__name__}: {err})") from None


def _import_user_module(name: str):
    """Import ``name`` from the installed packages or the current directory: the ``mjsocial`` console script
    does not put the directory on ``sys.path`` as ``python -m`` does. It is appended, so installed packages
    keep precedence, and it stays: the policy's factory, its ``act`` or a checkpoint unpickler may import
    the module's siblings later (spawned workers inherit the parent's ``sys.path``)."""
    cwd = os.getcwd()
    if cwd not in sys.path and "" not in sys.path:
        sys.path.append(cwd)
    return importlib.import_module(name)


def _takes_seed(factory) -> bool:
    try:
        parameters = inspect.signature(factory).parameters.values()
    except (TypeError, ValueError):   # no signature to read (some builtins): let the call decide
        return True
    return any((p.name == "seed" and p.kind != p.POSITIONAL_ONLY) or p.kind == p.VAR_KEYWORD for p in parameters)


def policy_info(spec: str, seed: int = 0) -> dict:
    """What results files record about a policy: spec, name, kind, privileged, checkpoint SHA-256
    (None unless the spec is a file), and for ``module:callable`` the module's file and its SHA-256
    (both None otherwise, or where the module has no file). Loads the policy once, so a bad spec fails
    here, early."""
    policy = load_policy(spec, seed)
    kind = policy_kind(spec)
    module_file = getattr(sys.modules.get(spec.partition(":")[0]), "__file__", None) if kind == "python" else None
    if module_file is not None and not Path(module_file).is_file():
        module_file = None
    return {"spec": spec, "name": policy.name, "kind": kind, "privileged": bool(policy.privileged),
            "checkpoint_sha256": sha256_file(spec) if kind == "checkpoint" else None,
            "module_file": None if module_file is None else str(Path(module_file).resolve()),
            "module_sha256": None if module_file is None else sha256_file(module_file)}


def select_episodes(spec: EvalSpec, num_episodes: int | None = None):
    """The first ``num_episodes`` (all if None) ``(scene_id, episode_id)`` of the spec's split and task,
    in file order, and the task's `TaskConfig`. Raises ValueError if the split has fewer."""
    env = spec.make_env()
    keys = [(ep.scene_id, ep.episode_id) for ep in env.task.source.episodes]
    config = env.task.config
    if num_episodes is not None:
        if num_episodes < 1:
            raise ValueError(f"--episodes must be >= 1, got {num_episodes}")
        if num_episodes > len(keys):
            data_dir, split = spec.data_location()
            raise ValueError(f"--episodes {num_episodes}: split {split!r} of {data_dir} has only {len(keys)} "
                             f"episodes for task {spec.task!r}")
        keys = keys[:num_episodes]
    return keys, config


# ------------------------------------------------------------------------------------------------------
# Episodes

def _split_output(output):
    """A policy's ``act`` output as (action, signals or None)."""
    if isinstance(output, tuple) and len(output) == 2 and isinstance(output[1], Mapping):
        return output
    return output, None


class EpisodeError(RuntimeError):
    """The policy failed while acting in an episode: its ``act`` raised, or chose an action the task refuses
    (the policy's bug, not bad input to the evaluation). Chained to the error. A policy's ``reset`` that
    refuses a task it cannot run is not wrapped: its ValueError is reported as bad input."""

    def __init__(self, scene_id: str, episode_id: str, step: int, error: BaseException):
        super().__init__(f"episode {episode_id!r} of scene {scene_id!r} failed at step {step}: "
                         f"{type(error).__name__}: {error}")


class _EpisodeDriver:
    """``timestep -> act output`` for one episode: resets the policy on the first timestep, sums rewards.

    Called on every timestep including the last (whose action is not taken), which is what
    `mjsocial.video.record_episode` does, so an episode runs the same with and without a video. The action
    is checked as the task would check it, so that an invalid one is reported as the policy's (`EpisodeError`).
    """

    def __init__(self, env, policy: Policy, seed: int, scene_id: str, episode_id: str):
        self.env, self.policy, self.seed = env, policy, seed
        self.scene_id, self.episode_id = scene_id, episode_id
        self.check_action = discrete_action if env.task.config.action == "discrete" else continuous_twist
        self.episode_return = 0.0
        self.step = 0

    def __call__(self, timestep):
        if timestep.first():
            self.policy.reset(EpisodeContext(self.env, self.seed))
        else:
            self.episode_return += float(timestep.reward)
            self.step += 1
        try:
            output = self.policy.act(timestep.observation)
            if not timestep.last():
                self.check_action(_split_output(output)[0])
        except Exception as error:
            raise EpisodeError(self.scene_id, self.episode_id, self.step, error) from error
        return output


def _run_episode(env, driver: _EpisodeDriver) -> None:
    timestep = env.reset()
    while True:
        action, _ = _split_output(driver(timestep))
        if timestep.last():
            return
        timestep = env.step(action)


def _record_episode(env, driver: _EpisodeDriver, path: Path) -> None:
    from mjsocial import video

    video.record_episode(env, driver, path=path)


def video_module_missing() -> str | None:
    """None if `mjsocial.video` (record_episode, write_video) can be imported, else why not."""
    try:
        from mjsocial.video import record_episode, write_video  # noqa: F401
    except ImportError as err:
        return f"the video module mjsocial.video is missing ({err})"
    return None


def run_episodes(spec: EvalSpec, episode_ids: Sequence[EpisodeKey], video_ids: Sequence[EpisodeKey] = (),
                 video_dir: str | Path | None = None, on_episode: Callable[[dict], None] | None = None) -> list[dict]:
    """Run ``episode_ids`` in this process, in order; one row per episode (see `episode_row`).

    ``video_ids``: episodes to record as ``video_dir/{scene_id}_{episode_id}.mp4`` (same metrics).
    ``on_episode``: called with every finished row.
    """
    env = spec.make_env(episode_ids)
    policy = load_policy(spec.policy, spec.seed)
    record = {tuple(key) for key in video_ids}
    rows = []
    for scene_id, episode_id in episode_ids:
        driver = _EpisodeDriver(env, policy, episode_seed(spec.seed, scene_id, episode_id), scene_id, episode_id)
        if (scene_id, episode_id) in record:
            _record_episode(env, driver, Path(video_dir) / results.video_name(scene_id, episode_id))
        else:
            _run_episode(env, driver)
        episode = env.task.episode
        if (episode.scene_id, episode.episode_id) != (scene_id, episode_id):
            raise RuntimeError(f"the task ran episode {episode.episode_id!r}, expected {episode_id!r}")
        rows.append(episode_row(scene_id, episode_id, driver, env.task))
        if on_episode is not None:
            on_episode(rows[-1])
    return rows


def episode_row(scene_id: str, episode_id: str, driver: _EpisodeDriver, task) -> dict:
    """``{scene_id, episode_id, policy_seed, humans, <metrics of mjsocial.metrics.episode_metrics>, return}``."""
    if task.episode_metrics is None:
        raise RuntimeError(f"episode {episode_id!r} ended without metrics")
    return {"scene_id": scene_id, "episode_id": episode_id, "policy_seed": driver.seed,
            "humans": int(len(task.crowd.positions)), **task.episode_metrics, "return": driver.episode_return}


# ------------------------------------------------------------------------------------------------------
# Workers

def _worker(spec: EvalSpec, episode_ids, video_ids, video_dir, messages, parent_pid: int) -> None:
    """A spawned worker: run its episodes, report each row, then "done" (or the error: bad input as its
    message, to be raised as it would be with one worker; anything else as its traceback). It exits when
    its parent is gone (killed, say, by the OOM killer), rather than computing for no one."""
    threading.Thread(target=_exit_when_orphaned, args=(parent_pid,), daemon=True).start()
    try:
        run_episodes(spec, episode_ids, video_ids, video_dir, on_episode=lambda row: messages.put(("row", row)))
        messages.put(("done", None))
    except (ValueError, FileNotFoundError) as error:
        messages.put(("bad input", (type(error).__name__, str(error))))
    except BaseException:  # reported to the parent, which raises it
        messages.put(("error", traceback.format_exc()))


def _exit_when_orphaned(parent_pid: int, every_s: float = 1.0) -> None:
    while os.getppid() == parent_pid:
        time.sleep(every_s)
    os._exit(1)


def _chunks(items: Sequence, count: int) -> list[list]:
    """``items`` cut into ``count`` contiguous runs whose lengths differ by at most one."""
    size, extra = divmod(len(items), count)
    bounds = [k * size + min(k, extra) for k in range(count + 1)]
    return [list(items[bounds[k]:bounds[k + 1]]) for k in range(count)]


def evaluate(spec: EvalSpec, episode_ids: Sequence[EpisodeKey], workers: int = 1, video: int = 0,
             video_dir: str | Path | None = None, progress: bool = True) -> list[dict]:
    """Run ``episode_ids`` with ``workers`` processes; rows in the order of ``episode_ids``.

    ``video``: record the first ``video`` episodes into ``video_dir``. ``progress``: a tqdm bar.
    """
    from tqdm import tqdm

    if workers < 1:
        raise ValueError(f"--workers must be >= 1, got {workers}")
    if video < 0:
        raise ValueError(f"--video must be >= 0 episodes, got {video}")
    episode_ids = [tuple(key) for key in episode_ids]
    video_ids = episode_ids[:video]
    bar = tqdm(total=len(episode_ids), desc="eval", unit="episode", disable=not progress)
    with bar:
        if workers == 1:
            rows = run_episodes(spec, episode_ids, video_ids, video_dir, on_episode=lambda _: bar.update())
        else:
            rows = _evaluate_in_workers(spec, episode_ids, min(workers, len(episode_ids)), video_ids, video_dir,
                                        on_episode=lambda _: bar.update())
    order = {key: i for i, key in enumerate(episode_ids)}
    return sorted(rows, key=lambda row: order[(row["scene_id"], row["episode_id"])])


def _evaluate_in_workers(spec, episode_ids, workers, video_ids, video_dir, on_episode) -> list[dict]:
    import multiprocessing

    context = multiprocessing.get_context("spawn")
    messages = context.Queue()
    processes = [context.Process(target=_worker, args=(spec, chunk, video_ids, video_dir, messages, os.getpid()),
                                 daemon=True)
                 for chunk in _chunks(episode_ids, workers)]
    for process in processes:
        process.start()
    rows, running = [], len(processes)
    try:
        while running:
            try:
                kind, payload = messages.get(timeout=1.0)
            except queue_lib.Empty:
                if any(p.exitcode not in (None, 0) for p in processes):
                    codes = [p.exitcode for p in processes]
                    raise RuntimeError(f"an evaluation worker died without reporting (exit codes {codes})") from None
                continue
            if kind == "row":
                rows.append(payload)
                on_episode(payload)
            elif kind == "done":
                running -= 1
            elif kind == "bad input":
                name, message = payload
                raise (FileNotFoundError if name == "FileNotFoundError" else ValueError)(message)
            else:
                raise RuntimeError(f"an evaluation worker failed:\n{payload}")
    finally:
        for process in processes:
            if process.is_alive() and running:
                process.terminate()
            process.join()
    return rows
