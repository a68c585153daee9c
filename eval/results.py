"""Evaluation results: the summary table, per-episode CSV/JSON, and ``results.json`` for reproduction.

An evaluation directory holds::

    results.json    what ran (command, package version, policy and checkpoint hash, protocol, task preset,
                    seed, split and the hashes of its episode files and of the scenes that ran), with what
                    stack (`stack_versions`: Python and package versions, the git commit of the mjsocial
                    checkout, the robot MJCF's hashes) and the summary (means, 95 % CIs: Wilson score for
                    rates, percentile bootstrap otherwise)
    episodes.json   one row per episode: scene_id, episode_id, policy_seed, humans, return, metrics
    episodes.csv    the same rows as CSV (empty cell = undefined metric)
    table.txt       the printed table

The same command writes the same results.json, byte for byte, but for its ``run`` timings (``wall_s``,
``episodes_per_s``), and ``run.workers`` and ``command`` where ``--workers`` differs: nothing else in it
depends on the time or the machine's load (no timestamps).

Numbers are fractions in [0, 1] with four decimals, as in the seed paper's Table I (SR 0.6560). The
summary comes from `mjsocial.metrics.aggregate`: episode means; Wilson score intervals for the rates of 0/1
outcomes (SR, H-Coll, static collision, timeout), percentile-bootstrap intervals over episodes seeded with the
evaluation seed for the other metrics; Total = 0.4 SR + 0.3 SPL + 0.3 PSC from the means, its interval
bootstrapped. Each metric's ``interval`` names its kind.
"""

from __future__ import annotations

import csv
import dataclasses
import importlib.metadata
import io
import json
import os
import platform
import subprocess
from pathlib import Path
from typing import Sequence

from mjsocial import checks
from mjsocial.asset.cache import atomic_write_bytes

#: The seed paper's columns: (metric key, column title).
MAIN_METRICS = (("success", "SR"), ("spl", "SPL"), ("psc", "PSC"), ("human_collision", "H-Coll"),
                ("total", "Total"))
#: Further metrics printed under the table: (metric key, label, number format).
EXTRA_METRICS = (
    ("static_collisions", "static collisions (steps/episode)", "{:.2f}"),
    ("static_collision", "static collision rate", "{:.4f}"),
    ("timeout", "timeout rate", "{:.4f}"),
    ("min_human_distance", "min human distance, centre to centre (m)", "{:.3f}"),
    ("time_to_collision", "time to human collision (s)", "{:.2f}"),
    ("mean_jerk", "mean jerk (m/s^3)", "{:.2f}"),
    ("max_jerk", "max jerk (m/s^3)", "{:.2f}"),
    ("path_length", "path length (m)", "{:.2f}"),
    ("episode_length", "episode length (steps)", "{:.1f}"),
    ("return", "return", "{:.3f}"),
)
#: Per-episode columns before the metrics.
ID_COLUMNS = ("scene_id", "episode_id", "policy_seed", "humans")

RESULTS_FILE, EPISODES_JSON, EPISODES_CSV, TABLE_FILE = "results.json", "episodes.json", "episodes.csv", "table.txt"
# Format 1 files written before the "versions" block still read: the leaderboard takes their stack as unknown.
RESULTS_FORMAT = 1

#: The distributions whose installed versions results.json records (`stack_versions`); None if not installed.
VERSIONED_PACKAGES = ("mujoco", "dm_control", "numpy", "scipy", "numba", "torch")


def episode_metric_dicts(rows: Sequence[dict]) -> list[dict]:
    """The metric part of each row (everything but `ID_COLUMNS`), as `aggregate` takes it."""
    return [{k: v for k, v in row.items() if k not in ID_COLUMNS} for row in rows]


def summarize(rows: Sequence[dict], seed: int = 0, num_resamples: int = 2000) -> dict:
    """`mjsocial.metrics.aggregate` of the rows' metrics, bootstrap seeded with ``seed``."""
    from mjsocial.metrics import aggregate

    return aggregate(episode_metric_dicts(rows), num_resamples=num_resamples, seed=seed)


def _scene_hashes(data_dir: Path, rows: Sequence[dict]) -> dict:
    """{scene: sha256 of its scene.json} for the scenes the rows ran in; scene.json holds the sha256 of
    the asset's other files, so a rebuilt scene changes its hash."""
    from eval.runner import sha256_file
    from mjsocial.episodes import scene_name

    names = sorted({scene_name(row["scene_id"]) for row in rows})
    return {name: sha256_file(data_dir / "scenes" / name / "scene.json") for name in names}


def package_version(name: str) -> str | None:
    """The installed version of distribution ``name`` (importlib.metadata, as pip reports it), None if absent."""
    try:
        return importlib.metadata.version(name)
    except importlib.metadata.PackageNotFoundError:
        return None


def _git(directory: Path, *args: str) -> str | None:
    """The stripped stdout of ``git -C directory args``; None if git is missing, fails or takes over 10 s."""
    env = {k: v for k, v in os.environ.items() if not k.startswith("GIT_")}   # a GIT_DIR would name another repo
    try:
        done = subprocess.run(["git", "-C", str(directory), *args], capture_output=True, text=True, timeout=10,
                              env=env, check=False)
    except (OSError, subprocess.SubprocessError):
        return None
    return done.stdout.strip() if done.returncode == 0 else None


def git_state(package_dir: str | Path) -> dict:
    """``{"git_commit": HEAD's hash, "git_uncommitted_changes": bool}`` of the git checkout that tracks
    ``package_dir/__init__.py``; both None where it is not in one (an installed wheel, or a package
    directory inside some other repository that does not track it) or git is missing. Uncommitted changes
    are those to tracked files (untracked files, e.g. evaluation output, do not count). Never raises."""
    package_dir = Path(package_dir)
    unknown = {"git_commit": None, "git_uncommitted_changes": None}
    if _git(package_dir, "ls-files", "--error-unmatch", "__init__.py") is None:
        return unknown
    commit = _git(package_dir, "rev-parse", "HEAD")
    status = _git(package_dir, "status", "--porcelain", "--untracked-files=no")
    if commit is None or status is None:
        return unknown
    return {"git_commit": commit, "git_uncommitted_changes": status != ""}


def stack_versions() -> dict:
    """The ``versions`` block of results.json: the Python version, `VERSIONED_PACKAGES`' versions (None
    where not installed), `git_state` of the mjsocial package, and ``robot_mjcf_sha256``: {file: sha256} of
    the robot MJCF files (``assets/robot/*.xml``, `mjsocial.paths.assets_dir`)."""
    import mjsocial
    from eval.runner import sha256_file
    from mjsocial.paths import assets_dir

    robot_dir = assets_dir() / "robot"
    return {"python": platform.python_version(), **{name: package_version(name) for name in VERSIONED_PACKAGES},
            **git_state(Path(mjsocial.__file__).resolve().parent),
            "robot_mjcf_sha256": {p.name: sha256_file(p) for p in sorted(robot_dir.glob("*.xml"))}}


def make_results(spec, task_config, policy: dict, rows: Sequence[dict], *, command: str, workers: int,
                 wall_s: float, num_resamples: int = 2000) -> dict:
    """The ``results.json`` dict of one evaluation.

    Args:
      spec: the `eval.runner.EvalSpec` that ran.
      task_config: the task's `TaskConfig` (``env.task.config``), stored field by field.
      policy: `eval.runner.policy_info` of the policy.
      rows: the per-episode rows, in episode order.
      command: the command line, as typed.
      workers: worker processes used; wall_s: seconds the episodes took.
      num_resamples: bootstrap resamples of the summary.
    """
    import mjsocial
    from eval.runner import sha256_file
    from mjsocial.episodes import split_files
    from mjsocial.metrics import get_protocol

    data_dir, split = spec.data_location()
    split_dir = data_dir / split
    return {
        "format": RESULTS_FORMAT,
        "mjsocial_version": mjsocial.__version__,
        "versions": stack_versions(),
        "command": command,
        "policy": policy,
        "protocol": dataclasses.asdict(get_protocol(spec.protocol_name)),
        "task": {"name": spec.task, "config": dataclasses.asdict(task_config)},
        "seed": spec.seed,
        "split": {"name": split, "data_dir": str(data_dir.resolve()),
                  "episode_files": {str(p.relative_to(split_dir)): sha256_file(p)
                                    for p in split_files(data_dir, split)},   # the files the task reads
                  "scenes": _scene_hashes(data_dir, rows)},
        "run": {"workers": workers, "wall_s": round(wall_s, 3), "episodes_per_s": round(len(rows) / wall_s, 3)},
        "summary": summarize(rows, spec.seed, num_resamples),
    }


def _cell(stat: dict, fmt: str = "{:.4f}") -> str:
    if stat["mean"] is None:
        return "n/a"
    if stat["ci_low"] is None:   # defined in too few episodes for any bootstrap resample to draw one
        return f"{fmt.format(stat['mean'])} [n/a]"
    return f"{fmt.format(stat['mean'])} [{fmt.format(stat['ci_low'])}, {fmt.format(stat['ci_high'])}]"


def departures(config: dict) -> list[str]:
    """What sets a run apart from the benchmark's episodes, from its task config (``--no-humans``,
    ``--max-steps``), for the table's header and the leaderboard's task column: such a run's PSC of 1 and
    H-Coll of 0, or its short episodes, must not pass for a standard run's."""
    from mjsocial.constants import MAX_EPISODE_STEPS

    words = [] if config.get("humans", True) else ["no humans"]
    if config.get("max_steps", MAX_EPISODE_STEPS) != MAX_EPISODE_STEPS:
        words.append(f"episodes cut at {config['max_steps']} steps (not {MAX_EPISODE_STEPS})")
    return words


def _interval_heading(metrics: dict, confidence: int) -> str:
    """"mean [95 % CI: ...]": which metrics have Wilson intervals, from their ``interval`` (a summary
    written before Wilson intervals has none: all bootstrap)."""
    labels = [title for key, title in MAIN_METRICS if metrics[key].get("interval") == "wilson"]
    labels += [label for key, label, _ in EXTRA_METRICS if metrics[key].get("interval") == "wilson"]
    if not labels:
        return f"mean [{confidence} % bootstrap CI]"
    return f"mean [{confidence} % CI: Wilson score for {', '.join(labels)}; percentile bootstrap for the rest]"


def format_table(results: dict) -> str:
    """The printed summary of a ``results.json`` dict: a header naming the run, the seed paper's
    columns with 95 % CIs (`_interval_heading` says of which kind), then the extras (each with the number
    of episodes where it is defined)."""
    summary, task = results["summary"], results["task"]
    confidence = round(100 * summary["confidence"])
    header = (f"policy {results['policy']['name']} | task {task['name']} | split {results['split']['name']} | "
              f"protocol {results['protocol']['name']} | seed {results['seed']} | "
              f"{summary['num_episodes']} episodes{''.join(f' | {w}' for w in departures(task['config']))} | "
              f"mjsocial {results['mjsocial_version']}")
    metrics = summary["metrics"]
    width = max(len(_cell(metrics[key])) for key, _ in MAIN_METRICS)
    lines = [header, f"{_interval_heading(metrics, confidence)}, fractions as in the seed paper", "",
             "  ".join(f"{title:<{width}}" for _, title in MAIN_METRICS),
             "  ".join(f"{_cell(metrics[key]):<{width}}" for key, _ in MAIN_METRICS), ""]
    label_width = max(len(label) for _, label, _ in EXTRA_METRICS)
    for key, label, fmt in EXTRA_METRICS:
        stat = metrics[key]
        lines.append(f"{label:<{label_width}}  {_cell(stat, fmt):<28} n={stat['n']}")
    return "\n".join(line.rstrip() for line in lines)


def _csv_value(value) -> str:
    return "" if value is None else repr(value) if isinstance(value, float) else str(value)


def write_episodes(out_dir: Path, rows: Sequence[dict]) -> None:
    """``episodes.json`` and ``episodes.csv`` in ``out_dir``, each written whole or not at all."""
    atomic_write_bytes(out_dir / EPISODES_JSON, (json.dumps(list(rows), indent=1) + "\n").encode())
    columns = list(rows[0])
    text = io.StringIO(newline="")
    writer = csv.writer(text)
    writer.writerow(columns)
    for row in rows:
        writer.writerow([_csv_value(row[c]) for c in columns])
    atomic_write_bytes(out_dir / EPISODES_CSV, text.getvalue().encode())


def write_results(out_dir: str | Path, results: dict, rows: Sequence[dict]) -> Path:
    """Write the evaluation directory (see the module docstring), each file atomically and results.json
    last (`replace_evaluation` has removed an earlier run's first), so an interrupted write never leaves a
    results.json beside other runs' episodes; returns ``out_dir``."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    write_episodes(out_dir, rows)
    atomic_write_bytes(out_dir / TABLE_FILE, (format_table(results) + "\n").encode())
    atomic_write_bytes(out_dir / RESULTS_FILE, (json.dumps(results, indent=1) + "\n").encode())
    return out_dir


def video_name(scene_id: str, episode_id: str, *, prefix: str = "", with_scene: bool = True,
               suffix: str = "mp4") -> str:
    """The file name of an episode's video, as an evaluation's ``videos/`` holds it: the scene's short name
    (a Social-HM3D scene id is a path) and the episode id, path separators replaced; after ``prefix`` (and
    without the scene if not ``with_scene``: `mjsocial video`'s names)."""
    from mjsocial.episodes import scene_name

    parts = ([prefix] if prefix else []) + ([scene_name(scene_id)] if with_scene else []) + [episode_id]
    return f"{'_'.join(parts)}.{suffix}".replace("/", "_").replace("\\", "_")


def video_path(out_dir: str | Path, scene_id: str, episode_id: str) -> Path:
    """Where an evaluation in ``out_dir`` writes the video of an episode."""
    return Path(out_dir) / "videos" / video_name(scene_id, episode_id)


def previous_evaluation(out_dir: str | Path, videos_to_write: Sequence[Path] = (),
                        overwrite: bool = False) -> list[Path]:
    """What a previous evaluation wrote into ``out_dir``, results.json first: its results.json, table.txt,
    episodes.json/.csv and the videos of the episodes it lists (`video_path`); with ``overwrite``, also those
    of ``videos_to_write`` (this run's) that are in the way. Removes nothing (`clear_previous` does).

    Raises ValueError where ``out_dir`` holds files with those names but no results.json (a directory that
    is not an evaluation's, or one whose last write was cut short, is not cleared blind), or where one of
    ``videos_to_write`` is there and is not the previous evaluation's (someone else's, or that of a run cut
    short before its results) and not ``overwrite``.
    """
    out_dir = Path(out_dir)
    results_file = out_dir / RESULTS_FILE
    own = [out_dir / name for name in (TABLE_FILE, EPISODES_JSON, EPISODES_CSV)]
    previous = []
    if results_file.is_file():
        videos = []
        try:
            rows = json.loads((out_dir / EPISODES_JSON).read_text())
            videos = [video_path(out_dir, row["scene_id"], row["episode_id"]) for row in rows]
        except (OSError, ValueError, TypeError, KeyError):
            pass   # no readable episode list: its videos cannot be told from anyone else's and stay
        previous = [results_file] + [path for path in own + videos if path.is_file()]
    else:
        found = [path.name for path in own if path.exists()]
        if found:
            raise ValueError(f"--out {out_dir}: holds {', '.join(found)} but no {RESULTS_FILE}, so not an "
                             f"evaluation this command wrote (or one whose writing was cut short); remove them "
                             f"or choose another --out")
    for path in videos_to_write:
        if Path(path).is_dir():
            raise ValueError(f"--out {out_dir}: {path} is a directory, where the evaluation writes a video")
    in_the_way = [Path(path) for path in videos_to_write if os.path.lexists(path) and Path(path) not in previous]
    if in_the_way and not overwrite:
        shown = ", ".join(map(str, in_the_way[:3])) + (", ..." if len(in_the_way) > 3 else "")
        raise ValueError(f"--out {out_dir}: {len(in_the_way)} of the videos to write are there already and are "
                         f"not a previous evaluation's ({shown}: someone else's, or those of a run cut short); "
                         f"pass --overwrite to replace them, or choose another --out")
    return previous + in_the_way


def clear_previous(out_dir: str | Path, videos_to_write: Sequence[Path] = (), overwrite: bool = False) -> list[Path]:
    """Remove the files `previous_evaluation` names (its results.json first, so that an interruption leaves
    no results.json describing files partly gone), after its checks; returns them."""
    removed = previous_evaluation(out_dir, videos_to_write, overwrite)
    for path in removed:
        path.unlink()
    return removed


def replace_evaluation(out_dir: str | Path, results: dict, rows: Sequence[dict], staged_videos: Sequence[Path] = (),
                       overwrite: bool = False) -> Path:
    """Put a finished evaluation in ``out_dir`` in place of a previous one: `clear_previous` (its checks
    again, and this run's videos as ``videos_to_write``), move ``staged_videos`` (recorded elsewhere on the
    same file system) into ``out_dir/videos``, then `write_results`. Until this is called, a previous
    evaluation there stays whole, however this run ends."""
    out_dir = Path(out_dir)
    videos = [out_dir / "videos" / Path(path).name for path in staged_videos]
    clear_previous(out_dir, videos, overwrite=overwrite)
    if videos:
        (out_dir / "videos").mkdir(parents=True, exist_ok=True)
    for staged, video in zip(staged_videos, videos):
        os.replace(staged, video)
    return write_results(out_dir, results, rows)


def _field(file: Path, document, *keys: str, kind: type | tuple, required: bool = True):
    """The value at ``keys`` ("summary", "metrics", "sr", "mean") in ``document``, checked to be a ``kind``;
    errors name the file and the dotted field."""
    value = document
    for depth, key in enumerate(keys):
        if not isinstance(value, dict):
            raise ValueError(f"{file}: field {'.'.join(keys[:depth])!r}: expected an object, got {value!r:.80}")
        if key not in value:
            if required:
                raise ValueError(f"{file}: missing field {'.'.join(keys)!r}")
            return None
        value = value[key]
    numeric = kind == (int, float)
    if not (checks.is_finite(value) if numeric else isinstance(value, kind) and not checks.is_bool(value)):
        expected = "a finite number" if numeric else kind.__name__
        raise ValueError(f"{file}: field {'.'.join(keys)!r}: expected {expected}, got {value!r:.80}")
    return value


def _check_fields(file: Path, results) -> None:
    """What the leaderboard reads from a results.json, with the types and ranges it needs: the format this
    code writes, and each main metric's mean and 95 % bounds fractions in [0, 1] with ci_low <= mean <= ci_high
    (a hand-edited percentage or swapped bounds would otherwise rank, and chart, as if measured)."""
    if not isinstance(results, dict):
        raise ValueError(f"{file}: expected a JSON object, got {results!r:.80}")
    version = _field(file, results, "format", kind=int)
    if version != RESULTS_FORMAT:
        raise ValueError(f"{file}: field 'format': expected {RESULTS_FORMAT} (the results format this mjsocial "
                         f"reads), got {version!r}")
    for section in ("policy", "protocol", "task", "split"):
        _field(file, results, section, "name", kind=str)
    _field(file, results, "task", "config", kind=dict, required=False)
    _field(file, results, "versions", kind=dict, required=False)   # absent in results written before it
    for section in ("episode_files", "scenes"):
        for key in _field(file, results, "split", section, kind=dict, required=False) or {}:
            _field(file, results, "split", section, key, kind=str)
    episodes = _field(file, results, "summary", "num_episodes", kind=int)
    if episodes < 1:
        raise ValueError(f"{file}: field 'summary.num_episodes': expected an integer >= 1, got {episodes!r}")
    for key, _ in MAIN_METRICS:
        stats = {stat: _field(file, results, "summary", "metrics", key, stat, kind=(int, float))
                 for stat in ("mean", "ci_low", "ci_high")}
        _field(file, results, "summary", "metrics", key, "interval", kind=str, required=False)   # none before Wilson
        for stat, value in stats.items():
            if not 0.0 <= value <= 1.0:
                raise ValueError(f"{file}: field 'summary.metrics.{key}.{stat}': expected a fraction in [0, 1], "
                                 f"got {value!r}")
        if not stats["ci_low"] <= stats["mean"] <= stats["ci_high"]:
            raise ValueError(f"{file}: fields 'summary.metrics.{key}': expected ci_low <= mean <= ci_high, got "
                             f"ci_low {stats['ci_low']!r}, mean {stats['mean']!r}, ci_high {stats['ci_high']!r}")


def read_results(path: str | Path) -> dict:
    """The ``results.json`` of an evaluation directory (or the file itself), checked for the fields the
    leaderboard reads, their types and ranges; raises ValueError/FileNotFoundError naming the file and the field."""
    path = Path(path)
    file = path / RESULTS_FILE if path.is_dir() else path
    if not path.exists():
        raise FileNotFoundError(f"{path}: no such file or directory (an evaluation's --out, holding {RESULTS_FILE})")
    if not file.is_file():
        raise FileNotFoundError(f"{path}: no {RESULTS_FILE} (write one with `mjsocial eval --out DIR`)")
    try:
        results = checks.loads_json(file.read_text())
    except ValueError as err:  # a JSONDecodeError, a key given twice, or UnicodeDecodeError from read_text
        raise ValueError(f"{file}: not valid JSON ({err})") from None
    _check_fields(file, results)
    return results
