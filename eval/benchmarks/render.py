"""Depth render benchmark: what one 128² depth frame costs against the size of the scene's mesh.

    python -m eval.benchmarks.render [--seed 1234] [--area-class medium] [--views 40] [--out DIR]

The simulation benchmark's step/render ratio depends on how heavy the scene's visual mesh is: the
procedural apartments are a few thousand triangles, an HM3D scan hundreds of thousands. This renders the
robot's depth camera (`DepthCamera`, 128², as the task does) in the procedural apartment of one seed and
in the scan-like version of the same apartment (`generate_apartment(..., scan_like=True)`: HM3D-like
triangle counts), from ``views`` random robot poses inside the apartment, 3 renders each after one
untimed render. Only the visual mesh and the robot are in the model (no collision hulls, no people, no
CoACD), so this costs the apartment generation and nothing else. Prints JSON on stdout, a short table on stderr.
"""

from __future__ import annotations

import argparse
import statistics
import time

from eval.benchmarks import emit
from mjsocial.cli import integer, output_dir


def _render_times_ms(mesh, views: int, seed: int) -> list[float]:
    import mujoco
    import numpy as np

    from mjsocial.robot import add_robot
    from mjsocial.sensors import DepthCamera

    spec = mujoco.MjSpec()
    spec.visual.quality.shadowsize = 0
    visual = spec.add_mesh(name="scene_visual", uservert=np.asarray(mesh.vertices, np.float32).ravel().tolist(),
                           userface=np.asarray(mesh.faces, np.int32).ravel().tolist())
    visual.inertia = mujoco.mjtMeshInertia.mjMESH_INERTIA_SHELL  # scans are open surfaces
    spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_MESH, meshname="scene_visual", contype=0, conaffinity=0)
    add_robot(spec, base="diffdrive", name="robot", floor_height=0.0)
    model = spec.compile()
    data = mujoco.MjData(model)
    camera = DepthCamera(model, "robot/depth", 128, 128)
    rng = np.random.default_rng(seed)
    lo, hi = mesh.bounds[0][:2] + 1.0, mesh.bounds[1][:2] - 1.0  # 1 m inside the outer walls
    times = []
    try:
        for _ in range(views):
            x, y = rng.uniform(lo, hi)
            yaw = rng.uniform(-np.pi, np.pi)
            data.qpos[:7] = (x, y, 0.0, np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2))  # the robot's free joint
            mujoco.mj_forward(model, data)
            camera.render(data)
            for _ in range(3):
                t = time.perf_counter()
                camera.render(data)
                times.append((time.perf_counter() - t) * 1e3)
    finally:
        camera.close()
    return times


def run(seed: int, area_class: str, views: int) -> dict:
    from mjsocial.scenes import generate_apartment

    cases = {}
    for name, scan_like in (("procedural", False), ("scan_like", True)):
        mesh = generate_apartment(seed, area_class, scan_like=scan_like).mesh
        times = _render_times_ms(mesh, views, seed)
        cases[name] = {"triangles": int(len(mesh.faces)), "render_ms_median": statistics.median(times),
                       "render_ms_p10_p90": [float(v) for v in statistics.quantiles(times, n=10, method="inclusive")[::8]],
                       "renders": len(times)}
    return {"seed": seed, "area_class": area_class, "views": views, "depth_size": 128, "cases": cases}


def table(results: dict) -> str:
    lines = [f"depth 128², {results['area_class']} apartment seed {results['seed']}, {results['views']} views:"]
    for name, case in results["cases"].items():
        lo, hi = case["render_ms_p10_p90"]
        lines.append(f"  {name}: {case['triangles']} triangles, render {case['render_ms_median']:.2f} ms "
                     f"(p10-p90 {lo:.2f}-{hi:.2f})")
    return "\n".join(lines)


def main(argv=None) -> int:
    from mjsocial.constants import AREA_CLASSES

    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--seed", type=integer(0), default=1234)
    p.add_argument("--area-class", default="medium", choices=AREA_CLASSES)
    p.add_argument("--views", type=integer(1), default=40)
    p.add_argument("--out", type=output_dir, default=None, help="also write DIR/render.json")
    args = p.parse_args(argv)
    results = run(args.seed, args.area_class, args.views)
    emit(results, table(results), args.out, "render.json")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
