"""The ``mjsocial`` command.

    mjsocial scenes build --split val --num-scenes N --episodes-per-scene K --out DIR
    mjsocial scenes build --split val --mesh FILE... --no-episodes --out DIR    (then your episodes in DIR/val)
    mjsocial scenes info DIR

    mjsocial eval --policy oracle --split val --protocol robosense --episodes 30 --out DIR [--video K]
    mjsocial eval compare DIR1 DIR2 ... [--reference]
    mjsocial video --task medium --episodes 2 --policy scripted --out DIR
    mjsocial bench [--steps N] [--out DIR]

Subcommand modules register their own parser (``add_parser(subparsers)``) and import the simulator only
when they run, so ``mjsocial --help`` stays fast.
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import os
import signal
import sys
import tempfile
from pathlib import Path

from mjsocial import __version__


def integer(minimum: int, maximum: int | None = None):
    """An argparse ``type``: an integer >= ``minimum`` (and <= ``maximum``). Anything else is refused as the
    command line is parsed, before any work, as ``argument --FLAG: must be an integer >= MINIMUM, got VALUE``
    (exit code 2)."""
    bounds = f">= {minimum}" if maximum is None else f"in [{minimum}, {maximum}]"

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be an integer {bounds}, got {text!r:.80}") from None
        if value < minimum or (maximum is not None and value > maximum):
            raise argparse.ArgumentTypeError(f"must be an integer {bounds}, got {value}")
        return value

    return parse


#: The seed flags' type: numpy's seeds, as the task and the episode sampler take them.
seed = integer(0, 2**32 - 1)


def positive_number(text: str) -> float:
    """An argparse ``type``: a finite number > 0 (a frame rate, say)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number > 0, got {text!r:.80}") from None
    if not (value > 0 and math.isfinite(value)):
        raise argparse.ArgumentTypeError(f"must be a finite number > 0, got {text}")
    return value


def _output_dir_problem(path: str | Path) -> str | None:
    """Why ``path`` cannot be an output directory, or None: it must be a writable directory, or one that can
    be created (its nearest existing ancestor a writable directory); not an empty string, which pathlib
    reads as the current directory."""
    if isinstance(path, str) and path == "":
        return "an empty path (it would write into the current directory); name a directory, '.' for that one"
    path = Path(path)
    for existing in (path, *path.parents):   # to the nearest that exists: "." or "/" at the latest
        if existing.exists():
            break
        if existing.is_symlink():   # mkdir would fail on it: "File exists"
            where = "is" if existing == path else f"{existing} is"
            return f"{where} a symbolic link to {os.readlink(existing)}, which does not exist"
    if not existing.is_dir():
        return f"{'' if existing == path else f'{existing} '}exists and is not a directory"
    where = "" if existing == path else f" {existing}"
    if not os.access(existing, os.W_OK | os.X_OK):
        return f"directory{where} is not writable"
    try:   # os.access says yes to root everywhere, also in /proc or on a read-only file system: try it
        os.rmdir(tempfile.mkdtemp(prefix=".mjsocial-probe-", dir=existing))
    except OSError as err:
        return f"directory{where} is not writable ({err.strerror})"
    return None


def check_output_dir(path, flag: str = "--out") -> None:
    """Refuse an output directory before the work whose results go there, not when they are written: a
    ValueError naming ``flag``, ``path`` and what is in the way. Leaves nothing behind (it tries a folder there)."""
    problem = _output_dir_problem(path)
    if problem:
        raise ValueError(f"{flag} {path if str(path) else repr(path)}: {problem}")


def output_dir(text: str) -> Path:
    """An argparse ``type`` for an output directory, checked as `check_output_dir` checks it while the command
    line is parsed (``argument --out: PATH: PROBLEM``, exit code 2)."""
    problem = _output_dir_problem(text)
    if problem:
        raise argparse.ArgumentTypeError(f"{text or repr(text)}: {problem}")
    return Path(text)


def _scenes_build(args) -> int:
    from mjsocial import dataset
    from mjsocial.asset.scene_asset import AssetParams

    procedural = [flag for flag, given in (("--num-scenes", args.num_scenes is not None),
                                           ("--area-classes", args.area_classes is not None),
                                           ("--scan-like", args.scan_like)) if given]
    if args.mesh and procedural:   # they were ignored
        raise ValueError(f"{', '.join(procedural)}: for procedural scenes, not with --mesh (a mesh file is one scene, "
                         f"its area class measured)")
    if args.no_episodes and args.episodes_per_scene is not None:
        raise ValueError(f"--episodes-per-scene {args.episodes_per_scene} and --no-episodes: give one of them")
    check_output_dir(args.out)  # before the first scene is built, not when it is saved

    per_scene = 0 if args.no_episodes else 10 if args.episodes_per_scene is None else args.episodes_per_scene
    spec = dataset.SplitSpec(split=args.split, num_scenes=3 if args.num_scenes is None else args.num_scenes,
                             episodes_per_scene=per_scene,
                             area_classes=tuple(args.area_classes or ("small", "medium", "large")),
                             scan_like=args.scan_like, episode_seed=args.seed)
    rows = dataset.build_split(args.out, spec, AssetParams(), cache_dir=args.cache_dir, workers=args.workers,
                               mesh_files=args.mesh or (), up_axis=args.up_axis, overwrite=args.overwrite)
    print(dataset.format_table(rows))
    if args.no_episodes:
        split_dir = Path(args.out) / args.split
        print(f"\nwrote {len(rows)} scene(s) to {Path(args.out) / 'scenes'} and no episodes (--no-episodes)", end="")
        if not (split_dir / f"{args.split}.json.gz").is_file():
            print(f": put the split's episode files in {split_dir} ({args.split}.json.gz, content/<scene>.json.gz) "
                  f"and evaluate with `mjsocial eval --split {split_dir}`")
            return 0
        print(f"; {split_dir} holds episodes", flush=True)
        try:
            checked = dataset.check_split_episodes(args.out, args.split, [row["scene"] for row in rows])
        except ValueError as err:   # the scenes are saved: say so with what is wrong
            raise ValueError(f"the scenes are built and saved, but the episodes of {split_dir} do not fit them: "
                             f"{err}") from None
        print(f"checked its {checked} episode(s) in these scenes against their maps: they fit; evaluate with "
              f"`mjsocial eval --split {split_dir}`")
    else:
        print(f"\nwrote {len(rows)} scene(s) and {per_scene * len(rows)} episode(s) to {args.out}")
    return 0


def _scenes_info(args) -> int:
    from mjsocial import dataset

    rows = dataset.read_summaries(args.dir)
    print(json.dumps(rows, indent=1) if args.json else dataset.format_table(rows))
    return 0


def _add_scenes(sub) -> None:
    p = sub.add_parser("scenes", help="build and describe scene splits")
    s = p.add_subparsers(dest="scenes_command", required=True)
    b = s.add_parser("build", help="generate scenes, decompose them with CoACD, sample episodes")
    b.add_argument("--split", required=True, choices=("train", "val", "test"))
    b.add_argument("--num-scenes", type=integer(1), default=None, help="procedural scenes to build (default 3)")
    b.add_argument("--episodes-per-scene", type=integer(1), default=None, help="episodes sampled (default 10)")
    b.add_argument("--no-episodes", action="store_true",
                   help="build the scenes only (DIR/scenes), sample and write no episodes: for episode files of "
                        "your own (habitat's, Social-HM3D's) in DIR/<split>, checked as the split loads")
    b.add_argument("--out", required=True, help="output directory (DIR/scenes, DIR/<split>)")
    b.add_argument("--area-classes", nargs="+", default=None, choices=("small", "medium", "large"),
                   help="cycled through scene by scene (default: small medium large)")
    b.add_argument("--scan-like", action="store_true", help="subdivide, add noise and holes, like a scan")
    b.add_argument("--mesh", nargs="+", help="build these mesh files (.glb/.gltf/.obj/.ply) instead")
    b.add_argument("--up-axis", default="auto", choices=("auto", "y", "z"),
                   help="up axis of --mesh files (auto: y for glTF, z otherwise; refused where the "
                        "geometry clearly says the other)")
    b.add_argument("--seed", type=seed, default=0, help="episode sampling seed")
    b.add_argument("--overwrite", action="store_true",
                   help="replace episode files of the split in --out that this build would write otherwise; "
                        "without it they are refused (before any scene is built for files mjsocial did not "
                        "write, such as habitat's; once the scenes are built and cached, before anything is "
                        "written, for others); a rebuild with the same arguments writes the same bytes")
    b.add_argument("--workers", type=integer(1), default=2, help="parallel CoACD processes")
    b.add_argument("--cache-dir", default=None, help="decomposition cache (default $MJSOCIAL_CACHE "
                                                      "or ~/.cache/mjsocial)")
    b.set_defaults(func=_scenes_build)
    i = s.add_parser("info", help="print a table of the scenes in a split directory")
    i.add_argument("dir")
    i.add_argument("--json", action="store_true", help="print JSON instead of a table")
    i.set_defaults(func=_scenes_info)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="mjsocial", description=__doc__.split("\n")[0])
    parser.add_argument("--version", action="version", version=f"mjsocial {__version__}")
    parser.add_argument("-v", "--verbose", action="store_true", help="log progress")
    sub = parser.add_subparsers(dest="command", required=True)
    _add_scenes(sub)
    from eval import cli as eval_cli  # these import the simulator only when they run
    from eval import video_cli
    from eval.benchmarks import sim

    eval_cli.add_parser(sub)
    video_cli.add_parser(sub)
    sim.add_parser(sub)
    return parser


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING,
                        format="%(levelname)s %(name)s: %(message)s")
    # -v is for mjsocial's progress; PyOpenGL logs at INFO that its optional C speed-ups are not installed.
    logging.getLogger("OpenGL").setLevel(logging.WARNING)
    try:
        try:
            # Validates MUJOCO_GL (its value, its library) before anything imports mujoco, which reads it and
            # otherwise fails deep inside PyOpenGL; a RuntimeError here is the environment's, not a bug.
            import mjsocial.sensors  # noqa: F401
        except RuntimeError as err:
            raise ValueError(str(err)) from None
        code = args.func(args)
        sys.stdout.flush()   # inside the try: a reader gone away is found here, not at exit
        return code
    except BrokenPipeError:
        # The reader went away (`mjsocial scenes info --json DIR | head`): not an error, and nothing more to
        # write. Python's own recipe: point stdout at devnull, or its flush at exit fails again.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 128 + signal.SIGPIPE   # 141, as a shell reports a command that SIGPIPE ended
    except (ValueError, OSError) as err:  # OSError: a file or directory that cannot be read or written
        print(f"mjsocial: error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
