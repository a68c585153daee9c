"""Golden trajectories of the socialnav physics, and the code that records them.

Regenerate every golden file (after an intended change of the robot, the people or the physics):

    MUJOCO_GL=egl python tests/suite/regenerate_golden.py

Print the sha256 of one case's trajectory bytes (used by the cross-process determinism test):

    MUJOCO_GL=egl python tests/suite/regenerate_golden.py --digest small_discrete

A case is (task, task_kwargs, open-loop action sequence). The actions were produced once by a simple
path follower and are stored here literally, so that replaying them never depends on a planner. Each case
was chosen so that the robot touches no wall and no person over its steps (the people pass as close as
0.60 m, centre to centre, at a physics step of ``medium_continuous``; contact is at 0.55 m), since contact
events are where small numerical differences grow; and where a case ends on a threshold, no step comes
within the position tolerance of it (2 cm), or a few millimetres of drift would move its end.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import sys
from pathlib import Path

import numpy as np

GOLDEN_DIR = Path(__file__).resolve().parent / "golden"
REGENERATE = "MUJOCO_GL=egl python tests/suite/regenerate_golden.py"

CASES = {
    # Small scene, discrete actions, one person walking its waypoints. The falcon protocol ends an episode
    # only on STOP, so all 60 steps run (the robot passes its goal on the way).
    "small_discrete": {
        "task": "small",
        "task_kwargs": {"seed": 0, "episode_ids": ["val-000-small_0000"], "protocol": "falcon"},
        "actions": [int(a) for a in "222222222222222111222222221111111122222211112211111122222222"],
    },
    # Medium scene, continuous (v m/s, omega rad/s), four people who see the robot; ends in success
    # (robosense: within 1 m of the goal) after 19 steps, 0.924 m away; the step before ends 1.022 m away.
    "medium_continuous": {
        "task": "medium_continuous",
        "task_kwargs": {"seed": 0, "episode_ids": ["val-001-medium_0007"]},
        "actions": [[0.03, -1.0], [0.13, -1.0], [0.39, -1.0], [0.7, -0.55], [0.84, -0.25], [0.87, -0.13],
                    [0.88, -0.06], [0.88, -0.05], [0.88, -0.03], [0.88, -0.02], [0.88, -0.02], [0.88, -0.01],
                    [0.88, -0.01], [0.88, -0.01], [0.86, -0.18], [0.75, -0.46], [0.51, -0.84], [0.2, -1.0],
                    [0.7, -0.8]],
    },
    # Large scene, discrete, six people, the idealised planar base; stops two steps before person 3
    # would reach the robot.
    "large_planar_people": {
        "task": "large",
        "task_kwargs": {"seed": 0, "episode_ids": ["val-002-large_0009"], "protocol": "falcon",
                        "base": "planar"},
        "actions": [int(a) for a in "3333333111"],
    },
}


def make_env(case: dict):
    from mjsocial import suite

    return suite.load("socialnav", case["task"], task_kwargs=dict(case["task_kwargs"]))


def run_case(case: dict, env=None, with_depth: bool = False) -> dict[str, np.ndarray]:
    """Reset a fresh env (or ``env``) and replay ``case["actions"]``; stops early if the episode ends.

    Returns per control step (T = steps run): ``robot_pose`` (T, 3) x m, y m, yaw rad; ``humans``
    (T, N, 2) people's x, y in m; ``qpos`` (T, nq); ``static_contact`` / ``human_contact`` (T,) bool;
    ``last`` (T,) whether the episode ended at that step; with ``with_depth``, ``depth`` (T, H, W, 1).
    """
    env = make_env(case) if env is None else env
    env.reset()
    out = {k: [] for k in ("robot_pose", "humans", "qpos", "static_contact", "human_contact", "last", "depth")}
    for action in case["actions"]:
        ts = env.step(np.asarray(action, float) if isinstance(action, list) else action)
        physics = env.physics
        out["robot_pose"].append(physics.robot_pose().copy())
        out["humans"].append(np.array(env.task.crowd.positions, float).reshape(-1, 2))
        out["qpos"].append(physics.data.ptr.qpos.copy())
        out["static_contact"].append(physics.static_contact)
        out["human_contact"].append(physics.human_contact)
        out["last"].append(ts.last())
        if with_depth:
            out["depth"].append(ts.observation["depth"].copy())
        if ts.last():
            break
    if not with_depth:
        del out["depth"]
    return {k: np.array(v) for k, v in out.items()}


def trajectory_digest(trajectory: dict[str, np.ndarray]) -> str:
    """sha256 over every array of ``trajectory`` (names, dtypes, shapes and raw bytes), in name order."""
    h = hashlib.sha256()
    for name in sorted(trajectory):
        a = np.ascontiguousarray(trajectory[name])
        h.update(f"{name}:{a.dtype.str}:{a.shape};".encode())
        h.update(a.tobytes())
    return h.hexdigest()


def golden_record(name: str, case: dict, trajectory: dict[str, np.ndarray]) -> dict:
    import mujoco

    import mjsocial

    return {
        "case": name,
        "regenerate": REGENERATE,
        "definition": case,
        "versions": {"mujoco": mujoco.__version__, "mjsocial": mjsocial.__version__,
                     "numpy": np.__version__},
        "steps": int(len(trajectory["robot_pose"])),
        "robot_pose": np.round(trajectory["robot_pose"], 6).tolist(),
        "humans": np.round(trajectory["humans"], 6).tolist(),
        "static_contact": trajectory["static_contact"].tolist(),
        "human_contact": trajectory["human_contact"].tolist(),
        "last": trajectory["last"].tolist(),
    }


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--digest", metavar="CASE", help="print the sha256 of CASE's trajectory and exit")
    parser.add_argument("cases", nargs="*", help="cases to regenerate (default: all)")
    args = parser.parse_args(argv)
    if args.digest:
        print(trajectory_digest(run_case(CASES[args.digest], with_depth=True)))
        return 0
    GOLDEN_DIR.mkdir(exist_ok=True)
    for name in args.cases or CASES:
        traj = run_case(CASES[name])
        if traj["static_contact"].any() or traj["human_contact"].any():
            raise SystemExit(f"case {name!r} touches a wall or a person; golden cases must be contact-free")
        path = GOLDEN_DIR / f"{name}.json"
        path.write_text(json.dumps(golden_record(name, CASES[name], traj), indent=1) + "\n")
        print(f"wrote {path} ({len(traj['robot_pose'])} steps)")
    return 0


if __name__ == "__main__":
    os.environ.setdefault("MUJOCO_GL", "egl")
    sys.exit(main())
