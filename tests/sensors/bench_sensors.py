"""Sensor timing benchmark (not a test): median render times, printed as JSON plus a short table.

    MUJOCO_GL=egl python tests/sensors/bench_sensors.py [--repeats 200]

Scenes: the sensor test scene (11 geoms, one small non-convex mesh) and a heavy scene (200 random boxes
plus an 80k-face mesh in view). Times in milliseconds, medians over ``repeats`` renders of one state.
"""

import argparse
import json
import os
import sys
import time

os.environ.setdefault("MUJOCO_GL", "egl")
sys.path.insert(0, os.path.dirname(__file__))

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

import sensor_scenes as scenes  # noqa: E402
from mjsocial.sensors import DepthCamera, PlanarLidar, RgbCamera, gl  # noqa: E402


def median_ms(fn, repeats):
    fn()
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return 1e3 * float(np.median(times))


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=200)
    args = parser.parse_args()
    results = {"backend": gl.backend(), "repeats": args.repeats, "mujoco": mujoco.__version__}
    for scene_name, build in (("test_scene", scenes.sensor_scene), ("heavy_200box_80kface", scenes.heavy_scene)):
        model = build()
        data = mujoco.MjData(model)
        mujoco.mj_forward(model, data)
        row = {"ngeom": int(model.ngeom), "nmeshface": int(model.nmeshface)}
        with DepthCamera(model, scenes.CAMERA) as cam:
            out = np.empty((128, 128, 1), np.float32)
            row["depth128_ms"] = median_ms(lambda: cam.render(data, out=out), args.repeats)
        with DepthCamera(model, scenes.CAMERA, pool=2) as cam:
            row["depth256_pool128_ms"] = median_ms(lambda: cam.render(data, out=out), args.repeats)
        with RgbCamera(model, scenes.CAMERA, width=320, height=240) as cam:
            row["rgb320x240_ms"] = median_ms(lambda: cam.render(data), args.repeats // 4)
        body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, scenes.ROBOT_BODY)
        lidar = PlanarLidar(model, body=mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, body),
                            offset=(0, 0, 0.3), n_beams=360)
        row["lidar360_ms"] = median_ms(lambda: lidar.scan(data), args.repeats)
        results[scene_name] = row
    print(json.dumps(results))
    keys = ["depth128_ms", "depth256_pool128_ms", "rgb320x240_ms", "lidar360_ms"]
    print(f"{'scene':24s}" + "".join(f"{k:>22s}" for k in keys))
    for name in ("test_scene", "heavy_200box_80kface"):
        print(f"{name:24s}" + "".join(f"{results[name][k]:22.2f}" for k in keys))


if __name__ == "__main__":
    main()
