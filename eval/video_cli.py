"""``mjsocial video``: record episodes of a socialnav task as videos, with a random or a scripted policy.

    mjsocial video --task medium --episodes 2 --policy scripted --out videos/

Writes ``OUT/{task}_{episode_id}.mp4`` (``.webm`` or ``.gif`` with ``--format``) per episode, in the split's
episode order, and prints each path with the episode's metrics (JSON, the task's protocol); an episode id that
several of the recorded episodes use (in different scenes) gets its scene's too: ``{task}_{scene_id}_{episode_id}``.
Videos already there are refused before anything is recorded, unless ``--overwrite`` replaces them. Frames: see
`mjsocial.video`. The scripted policy reports its goal distance and heading error, drawn in the signals
strip.
"""

from __future__ import annotations

import argparse
import collections
import json
import math
from pathlib import Path

import numpy as np

from mjsocial.cli import check_output_dir, integer, positive_number, seed


class RandomPolicy:
    """Random actions from a seeded generator.

    Discrete: STOP, FORWARD, TURN_LEFT, TURN_RIGHT with probabilities ``probabilities`` (mostly forward,
    rarely STOP). Continuous: (v, omega) uniform within the action spec's bounds (m/s, rad/s).
    """

    def __init__(self, action_spec, seed: int = 0, probabilities=(0.02, 0.58, 0.2, 0.2)):
        self.spec = action_spec
        self.rng = np.random.default_rng(seed)
        self.probabilities = np.asarray(probabilities, float)
        if hasattr(action_spec, "num_values") and len(self.probabilities) != action_spec.num_values:
            raise ValueError(f"probabilities has {len(self.probabilities)} entries, the action spec "
                             f"{action_spec.num_values} actions")

    def __call__(self, timestep):
        if hasattr(self.spec, "num_values"):
            return int(self.rng.choice(len(self.probabilities), p=self.probabilities))
        return self.rng.uniform(self.spec.minimum, self.spec.maximum)


class ScriptedPolicy:
    """Turn toward the goal, then drive at it, from the ``pointgoal_with_gps_compass`` (rho m, phi rad).

    Discrete: STOP when rho < ``stop_distance``; else turn (left for phi > 0) while |phi| > ``turn_above``,
    else FORWARD. Continuous: v = V_MAX·cos(phi) when |phi| <= ``turn_above`` (else 0), omega
    proportional to phi, within the spec's bounds. It ignores people and walls (a baseline for videos,
    not for scores). Returns ``(action, {"goal_m": rho, "heading": phi})``.
    """

    #: Display ranges of the signals, for `mjsocial.video.record_episode`.
    SIGNALS = {"goal_m": (0.0, 10.0), "heading": (-math.pi, math.pi)}

    def __init__(self, action_spec, turn_above: float = math.radians(15.0), stop_distance: float = 0.2,
                 turn_gain: float = 2.0):
        from mjsocial.robot.actions import DiscreteAction  # imports the robot package: not at CLI start

        self.actions = DiscreteAction
        self.spec = action_spec
        self.turn_above, self.stop_distance, self.turn_gain = turn_above, stop_distance, turn_gain

    def __call__(self, timestep):
        DiscreteAction = self.actions
        rho, phi = (float(v) for v in timestep.observation["pointgoal_with_gps_compass"])
        signals = {"goal_m": rho, "heading": phi}
        if hasattr(self.spec, "num_values"):
            if rho < self.stop_distance:
                action = DiscreteAction.STOP
            elif abs(phi) > self.turn_above:
                action = DiscreteAction.TURN_LEFT if phi > 0 else DiscreteAction.TURN_RIGHT
            else:
                action = DiscreteAction.MOVE_FORWARD
            return int(action), signals
        v_max, omega_max = self.spec.maximum
        v = v_max * math.cos(phi) if abs(phi) <= self.turn_above and rho >= self.stop_distance else 0.0
        omega = min(max(self.turn_gain * phi, -omega_max), omega_max)
        return np.array([v, omega]), signals


POLICIES = {"random": RandomPolicy, "scripted": ScriptedPolicy}


def add_parser(subparsers) -> None:
    """Register the ``video`` subcommand (its ``func`` returns an exit code)."""
    p = subparsers.add_parser("video", help="record episodes as videos (RGB, depth, top-down map)")
    _arguments(p)
    p.set_defaults(func=run)


def _arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--task", default="medium", help="socialnav task (mjsocial.suite.ALL_TASKS)")
    p.add_argument("--episodes", type=integer(1), default=2, help="episodes to record, in the split's order")
    p.add_argument("--out", required=True, help="output directory")
    p.add_argument("--policy", default="random", choices=sorted(POLICIES))
    p.add_argument("--seed", type=seed, default=0, help="task and random-policy seed")
    p.add_argument("--split", default="val",
                   help="val, test, train, or a directory written by `mjsocial scenes build` (as `mjsocial eval` "
                        "takes it); with --data-dir, a split folder's name in it")
    p.add_argument("--split-name", default=None, help="which split of a --split directory holding several")
    p.add_argument("--data-dir", type=Path, default=None, help="split directory (default: the shipped one)")
    p.add_argument("--width", type=integer(1), default=320, help="RGB panel width, pixels")
    p.add_argument("--height", type=integer(1), default=240, help="panel height, pixels")
    p.add_argument("--fps", type=positive_number, default=8.0, help="frames per second (one frame per 0.25 s step)")
    p.add_argument("--max-steps", type=integer(1), default=None,
                   help="end episodes after this many control steps (the task's limit; default 500)")
    p.add_argument("--camera", default="follow",
                   help="'follow' (behind and above the robot) or a model camera, e.g. robot/depth")
    p.add_argument("--format", default="mp4", choices=("mp4", "webm", "gif"))
    p.add_argument("--overwrite", action="store_true", help="replace videos of the same names already in --out")


def run(args) -> int:
    """Record ``args.episodes`` episodes; print one line per video: path, then metrics as JSON."""
    from eval import results
    from eval.runner import resolve_split
    from mjsocial import suite, video

    check_output_dir(args.out)  # before the recording, not after it
    out = Path(args.out)
    if args.data_dir is not None:
        if args.split_name is not None:
            raise ValueError("--split-name applies to a --split directory, not with --data-dir (name the split "
                             "with --split)")
        data_dir, split = args.data_dir, args.split
    else:
        data_dir, split = resolve_split(args.split, args.split_name)
    task_kwargs = {"split": split, "seed": args.seed, "data_dir": data_dir}
    if args.max_steps is not None:
        task_kwargs["max_steps"] = args.max_steps
    env = suite.load("socialnav", args.task, task_kwargs=task_kwargs)
    episodes = env.task.source.episodes
    if args.episodes > len(episodes):
        raise ValueError(f"--episodes {args.episodes}: task {args.task!r} has {len(episodes)} episode(s) in "
                         f"split {split!r}")
    # The task plays the split in file order: these are the files it will write.
    chosen = episodes[:args.episodes]
    shared = {episode_id for episode_id, n in collections.Counter(e.episode_id for e in chosen).items() if n > 1}
    targets = [out / results.video_name(e.scene_id, e.episode_id, prefix=args.task, with_scene=e.episode_id in shared,
                                        suffix=args.format) for e in chosen]
    # The frame at most: the RGB panel, the depth and map panels (height x height each), the signals strip.
    frame = (args.width + 2 * args.height + 1, args.height + video.strip_height(args.height) + 1)
    for target in targets:
        video.check_video_target(target, args.fps, frame)
    present = [str(target) for target in targets if target.exists()]
    if present and not args.overwrite:
        raise ValueError(f"--out {out}: {len(present)} of the videos to write are there already "
                         f"({', '.join(present[:3])}{', ...' if len(present) > 3 else ''}); pass --overwrite to "
                         f"replace them, or choose another --out")
    policy_class = POLICIES[args.policy]
    policy = (RandomPolicy(env.action_spec(), seed=args.seed) if policy_class is RandomPolicy
              else ScriptedPolicy(env.action_spec()))
    signals = getattr(policy, "SIGNALS", None)
    for target in targets:
        clip = video.record_episode(env, policy, width=args.width, height=args.height, signals=signals,
                                    camera=args.camera, path=target, fps=args.fps)
        assert clip.episode_id in target.name, (target, clip.episode_id)
        print(target, json.dumps(clip.metrics), flush=True)
    return 0

