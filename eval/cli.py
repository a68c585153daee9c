"""``mjsocial eval``: evaluate a policy on a split; ``mjsocial eval compare``: a leaderboard of results.

    mjsocial eval --policy random --split val --protocol robosense --episodes 30 --seed 0 --out runs/random
    mjsocial eval --policy orca --split DIR --workers 2 --video 3 --out runs/orca
    mjsocial eval compare runs/random runs/orca --reference --out runs/board

An evaluation prints SR, SPL, PSC, H-Coll and Total (fractions, as in the seed paper) with 95 % intervals
(Wilson score for the rates, percentile bootstrap otherwise), then the extra metrics, and writes
``OUT/results.json``, ``episodes.csv``, ``episodes.json``, ``table.txt`` and, with ``--video K``,
``OUT/videos/`` (see `eval.results`). The same command gives the same numbers with any ``--workers``.
``compare`` writes ``leaderboard.md`` and ``leaderboard.png`` (see `eval.leaderboard`). Bad input is an
error naming the problem (exit code 2).
"""

from __future__ import annotations

import argparse
import secrets
import shlex
import shutil
import sys
import time
from pathlib import Path

from mjsocial.cli import check_output_dir, integer, seed
from mjsocial.constants import MAX_EPISODE_STEPS


def add_parser(subparsers) -> None:
    """Register ``eval`` (and its ``compare`` action) on the ``mjsocial`` subparsers."""
    p = subparsers.add_parser("eval", help="evaluate a policy on a split; `eval compare` for a leaderboard",
                              description=__doc__.split("\n")[0])
    p.add_argument("--policy", help="a baseline (random, forward, oracle, orca), a checkpoint file, "
                                    "or module:callable returning a Policy")
    p.add_argument("--split", default="val", help="val, test, or a directory written by `mjsocial scenes build`")
    p.add_argument("--split-name", help="the split folder to use when the directory holds several")
    p.add_argument("--protocol",
                   help="robosense (seed paper: within 1.0 m, PSC a 0.5 m gap between bodies, 1.05 m between centres) "
                        "or falcon (Falcon's code: STOP within 0.2 m geodesic, PSC 1.0 m between centres); "
                        "default the task's: falcon for --task falcon, else robosense")
    p.add_argument("--episodes", type=integer(1), help="evaluate the first N episodes of the split (default all)")
    p.add_argument("--seed", type=seed, default=0, help="episode and policy seed (default 0)")
    p.add_argument("--out", help="output directory (required to evaluate); an evaluation already there is "
                                 "replaced, its videos included, once this one is complete (a run that fails "
                                 "or is interrupted leaves it as it was); other files stay, and a table.txt or "
                                 "episodes.* without a results.json is refused, as are videos of this run's "
                                 "episodes that are not a previous evaluation's (see --overwrite)")
    p.add_argument("--overwrite", action="store_true",
                   help="replace videos of this run's episodes found in --out/videos that are not a previous "
                        "evaluation's (those of a run cut short, say)")
    p.add_argument("--video", type=integer(0), default=0, metavar="K", help="record videos of the first K episodes")
    p.add_argument("--workers", type=integer(1), default=1, help="worker processes (default 1)")
    p.add_argument("--task", default="all", help="socialnav task variant (default all: every area class)")
    p.add_argument("--no-humans", action="store_true", help="remove every person from the scenes")
    # Short episodes for tests and smoke runs; never longer than the benchmark's episodes.
    p.add_argument("--max-steps", type=integer(1, MAX_EPISODE_STEPS), help=argparse.SUPPRESS)
    # Given before `compare`, these were dropped without a word (its own --out even replaced the one given).
    evaluation_only = {action.dest: (action.option_strings[0], action.default) for action in p._actions
                       if action.option_strings and action.dest != "help"}
    p.set_defaults(func=run, evaluation_only=evaluation_only)
    actions = p.add_subparsers(dest="eval_command", metavar="{compare}")
    c = actions.add_parser("compare", help="leaderboard of several evaluation directories",
                           description="Rank evaluation directories by Total; Markdown table and PNG chart.")
    c.add_argument("dirs", nargs="+", help="evaluation directories (each with a results.json)")
    c.add_argument("--out", dest="compare_out", help="write leaderboard.md and leaderboard.png here")
    c.add_argument("--reference", action="store_true",
                   help="add the seed paper's published rows (measured on Social-HM3D in Habitat, not here)")
    c.set_defaults(func=compare)


def command_line(args, protocol: str) -> str:
    """The canonical command that reproduces ``args``'s evaluation under ``protocol`` (every option
    spelled out)."""
    words = ["mjsocial", "eval", "--policy", args.policy, "--split", args.split]
    if args.split_name is not None:
        words += ["--split-name", args.split_name]
    words += ["--protocol", protocol, "--task", args.task, "--seed", str(args.seed)]
    if args.episodes is not None:
        words += ["--episodes", str(args.episodes)]
    if args.no_humans:
        words.append("--no-humans")
    if args.max_steps is not None:
        words += ["--max-steps", str(args.max_steps)]
    words += ["--workers", str(args.workers), "--out", args.out]
    if args.video:
        words += ["--video", str(args.video)]
    return shlex.join(words)


def _check_arguments(args) -> None:
    from eval import results

    for option, value in (("--policy", args.policy), ("--out", args.out)):
        if value is None:
            raise ValueError(f"{option} is required to evaluate (or use `mjsocial eval compare DIR ...`)")
    # Before the episodes run, not when their results are written (the counts are checked as they are parsed).
    check_output_dir(args.out)   # the text: an empty one would be pathlib's "."
    out = Path(args.out)
    if args.video:
        check_output_dir(out / "videos")
    for name in (results.RESULTS_FILE, results.EPISODES_JSON, results.EPISODES_CSV, results.TABLE_FILE):
        if (out / name).is_dir():
            raise ValueError(f"--out {out}: {out / name} is a directory, where the evaluation writes a file")


def run(args) -> int:
    """``mjsocial eval``: evaluate, write the evaluation directory, print the table."""
    from eval import results, runner
    from mjsocial.metrics import get_protocol

    _check_arguments(args)
    spec = runner.EvalSpec(policy=args.policy, split=args.split, split_name=args.split_name, task=args.task,
                           protocol=args.protocol, seed=args.seed, humans=not args.no_humans,
                           max_steps=args.max_steps)
    get_protocol(spec.protocol_name)
    spec.data_location()
    policy = runner.policy_info(spec.policy, spec.seed)
    episodes, config = runner.select_episodes(spec, args.episodes)
    out = Path(args.out)
    video = args.video
    if video:
        missing = runner.video_module_missing()
        if missing:
            print(f"mjsocial eval: skipping --video {video}: {missing}", file=sys.stderr)
            video = 0
    # An earlier evaluation's files would pass for this one's, and anyone else's videos are not replaced:
    # checked now, but the earlier evaluation is replaced only once this one is complete. Until then this
    # run's videos are recorded in a hidden folder beside it, so that a run that fails or is interrupted
    # leaves the earlier one whole.
    videos = [results.video_path(out, *key) for key in episodes[:video]]
    results.previous_evaluation(out, videos, overwrite=args.overwrite)
    staging = out / f".mjsocial-videos-{secrets.token_hex(4)}" if video else None
    made_out = not out.exists()
    try:
        start = time.perf_counter()
        rows = runner.evaluate(spec, episodes, workers=args.workers, video=video, video_dir=staging)
        wall_s = time.perf_counter() - start
        summary = results.make_results(spec, config, policy, rows, command=command_line(args, spec.protocol_name),
                                       workers=min(args.workers, len(episodes)), wall_s=wall_s)
        results.replace_evaluation(out, summary, rows, [staging / path.name for path in videos],
                                   overwrite=args.overwrite)
    finally:
        if staging is not None:
            shutil.rmtree(staging, ignore_errors=True)
            if made_out and out.is_dir() and not any(out.iterdir()):
                out.rmdir()   # a failed first run into a new --out leaves no empty folder
    print(results.format_table(summary))
    print(f"\nwrote {out / results.RESULTS_FILE}, {results.EPISODES_CSV}, {results.EPISODES_JSON}, "
          f"{results.TABLE_FILE}" + (f" and {min(video, len(rows))} video(s) in {out / 'videos'}" if video else ""))
    return 0


def compare(args) -> int:
    """``mjsocial eval compare``: print the leaderboard; write it (Markdown + PNG) with ``--out``."""
    from eval import leaderboard

    given = [flag for dest, (flag, default) in args.evaluation_only.items() if getattr(args, dest) != default]
    if given:
        raise ValueError(f"{', '.join(given)}: option{'s' if len(given) > 1 else ''} of `mjsocial eval`, given "
                         f"before `compare`; compare's own options go after it: mjsocial eval compare DIR ... "
                         f"[--out DIR] [--reference]")
    out = args.compare_out
    if out is not None:
        check_output_dir(out)   # "" too: pathlib would write into the current directory
    board = leaderboard.compare(args.dirs, out=out, reference=args.reference)
    print(board)
    if out is not None:
        print(f"\nwrote {Path(out) / leaderboard.MARKDOWN_FILE} and {Path(out) / leaderboard.PNG_FILE}")
    return 0

