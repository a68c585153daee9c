"""ORCA benchmark: µs per call of the crowd's ORCA step, and numba's compile time.

    python -m eval.benchmarks.orca [--scene val-001-medium] [--states 32] [--calls 200] [--blocks 7] [--out DIR]

Cases (target from the ORCA speed-up issue; a 2-core shared machine: medians):
- ``orca_step``: `mjsocial.humans.orca.orca_step` (unchecked) for 6 agents, 5 people and the robot, among
  the walls of a shipped scene (``ObstacleSet.from_polygons(wall_polygons(asset.navmap))``, as
  `mjsocial.suite.scenes` builds them), with `CrowdParams`' ORCA settings and ``dt = CONTROL_DT``: median
  µs per call over blocks, each block cycling through ``--states`` random states (<= 20 µs);
- ``orca_velocities``: the same calls through the checked entry;
- ``compile``: in fresh processes with an empty numba cache directory (``cold``: numba compiles) and again
  with that directory filled (``cached``: numba loads): the import of `mjsocial.humans.orca` and the first
  ``orca_step`` and ``orca_velocities`` calls, s.
Prints JSON on stdout (and writes it to DIR/orca.json with --out), a short table on stderr.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from eval.benchmarks import emit
from mjsocial.cli import integer, output_dir

# Run in a fresh process: import, then the first call of each entry (numba compiles or loads here).
_FIRST_CALLS = """
import json, time
t0 = time.perf_counter()
import numpy as np
from mjsocial.humans.orca import ObstacleSet, orca_step, orca_velocities
t1 = time.perf_counter()
walls = ObstacleSet.from_polygons([np.array([[1.0, -2.0], [1.2, -2.0], [1.2, 2.0], [1.0, 2.0]])])
positions, velocities = np.array([[0.0, 0.0], [0.5, 0.5]]), np.array([[1.0, 0.0], [0.0, -1.0]])
radii, speeds, share = np.full(2, 0.3), np.ones(2), np.full(2, 0.5)
t2 = time.perf_counter()
orca_step(positions, velocities, velocities, radii, speeds, share, walls, 2.0, 0.5, 5.0, 10, 0.25)
t3 = time.perf_counter()
orca_velocities(positions, velocities, velocities, radii, speeds, walls, time_horizon=2.0, time_horizon_obst=0.5,
                neighbor_dist=5.0, max_neighbors=10, dt=0.25)
t4 = time.perf_counter()
print(json.dumps({"import_s": t1 - t0, "first_orca_step_s": t3 - t2, "first_orca_velocities_s": t4 - t3}))
"""


def _first_calls(cache_dir: Path) -> dict:
    env = {**os.environ, "NUMBA_CACHE_DIR": str(cache_dir)}
    env.pop("NUMBA_DISABLE_JIT", None)
    done = subprocess.run([sys.executable, "-c", _FIRST_CALLS], env=env, capture_output=True, text=True, check=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


def bench_compile() -> dict:
    with tempfile.TemporaryDirectory(prefix="mjsocial-numba-") as tmp:
        cold = _first_calls(Path(tmp))
        cached = _first_calls(Path(tmp))
    return {"cold": cold, "cached": cached}


def _states(scene: str, count: int, seed: int = 0):
    """``count`` random ORCA inputs: 5 people and the robot on the scene's navigable floor, as
    `mjsocial.humans.crowd.Crowd.step` builds them (people reciprocate, the robot does not)."""
    import numpy as np

    from mjsocial.asset.scene_asset import SceneAsset
    from mjsocial.constants import CONTROL_DT, FORWARD_STEP, HUMAN_RADIUS
    from mjsocial.humans.crowd import CrowdParams
    from mjsocial.humans.orca import ObstacleSet
    from mjsocial.humans.walls import wall_polygons
    from mjsocial.suite.scenes import DEFAULT_DATA_DIR

    asset = SceneAsset.load(DEFAULT_DATA_DIR / "scenes" / scene)  # as EpisodeSource.asset loads it
    obstacles = ObstacleSet.from_polygons(wall_polygons(asset.navmap))
    params = CrowdParams()
    robot_speed = FORWARD_STEP / CONTROL_DT
    rng = np.random.default_rng(seed)
    states = []
    radii = np.append(np.full(5, HUMAN_RADIUS), params.robot_radius)
    reciprocates = np.arange(6) < 5
    for _ in range(count):
        positions = np.array([asset.navmap.sample_navigable(rng) for _ in range(6)])
        heading, goal = rng.uniform(0, 2 * np.pi, (2, 6))
        # People walk at up to their drawn speed; the robot drives at its nominal speed, its ORCA limit.
        max_speeds = np.append(robot_speed * rng.uniform(*params.speed_factor, 5), robot_speed)
        speeds = np.append(rng.uniform(0, 1, 5), 1.0) * max_speeds
        velocities = speeds[:, None] * np.stack([np.cos(heading), np.sin(heading)], axis=1)
        preferred = max_speeds[:, None] * np.stack([np.cos(goal), np.sin(goal)], axis=1)
        preferred[5] = velocities[5]
        states.append((positions, velocities, preferred, radii, max_speeds, reciprocates))
    return asset, obstacles, params, CONTROL_DT, states


def bench_calls(scene: str, states: int, calls: int, blocks: int) -> dict:
    import numpy as np

    from mjsocial.humans.orca import orca_step, orca_velocities

    asset, obstacles, p, dt, cases = _states(scene, states)
    step_args = [(pos, vel, pref, radii, speeds, np.where(rec, 0.5, 1.0), obstacles, p.time_horizon,
                  p.time_horizon_obst, p.neighbor_dist, p.max_neighbors, dt)
                 for pos, vel, pref, radii, speeds, rec in cases]
    keywords = dict(time_horizon=p.time_horizon, time_horizon_obst=p.time_horizon_obst,
                    neighbor_dist=p.neighbor_dist, max_neighbors=p.max_neighbors, dt=dt)

    def step():
        for args in step_args:
            orca_step(*args)

    def checked():
        for pos, vel, pref, radii, speeds, rec in cases:
            orca_velocities(pos, vel, pref, radii, speeds, obstacles, reciprocates=rec, **keywords)

    results = {}
    for name, run in (("orca_step", step), ("orca_velocities", checked)):
        run()  # compile or load, warm up
        per_call = []
        for _ in range(blocks):
            t = time.perf_counter()
            for _ in range(calls):
                run()
            per_call.append((time.perf_counter() - t) / (calls * len(cases)) * 1e6)
        results[name] = {"median_us": statistics.median(per_call), "blocks_us": per_call}
    results["orca_step"]["target_us"] = 20
    results["case"] = {"scene": scene, "area_class": asset.area_class, "agents": 6, "obstacle_edges": len(obstacles),
                       "states": len(cases), "calls_per_block": calls * len(cases)}
    return results


def run(scene: str, states: int, calls: int, blocks: int) -> dict:
    return {"machine": {"cpus": os.cpu_count()}, **bench_calls(scene, states, calls, blocks),
            "compile": bench_compile()}


def table(results: dict) -> str:
    case, cold, cached = results["case"], results["compile"]["cold"], results["compile"]["cached"]
    return "\n".join([
        f"{case['agents']} agents, {case['scene']} ({case['obstacle_edges']} wall edges): "
        f"orca_step {results['orca_step']['median_us']:.1f} µs/call (target 20), "
        f"orca_velocities {results['orca_velocities']['median_us']:.1f} µs/call",
        f"fresh process, first calls: cold cache orca_step {cold['first_orca_step_s']:.2f} s + orca_velocities "
        f"{cold['first_orca_velocities_s']:.2f} s; cached {cached['first_orca_step_s']:.3f} s + "
        f"{cached['first_orca_velocities_s']:.3f} s; import {cached['import_s']:.2f} s"])


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--scene", default="val-001-medium", help="a scene of the shipped splits (assets/splits/scenes)")
    p.add_argument("--states", type=integer(1), default=32, help="random states cycled through in each block")
    p.add_argument("--calls", type=integer(1), default=200, help="passes over the states per block")
    p.add_argument("--blocks", type=integer(1), default=7, help="timed blocks (medians are reported)")
    p.add_argument("--out", type=output_dir, default=None)
    args = p.parse_args(argv)
    results = run(args.scene, args.states, args.calls, args.blocks)
    emit(results, table(results), args.out, "orca.json")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
