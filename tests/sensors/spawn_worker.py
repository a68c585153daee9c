"""Helper for test_gl.py: render in the parent, then in a `spawn` worker; prints True if they agree.

    MUJOCO_GL=egl python tests/sensors/spawn_worker.py
"""

import multiprocessing as mp
import os
import sys

sys.path.insert(0, os.path.dirname(__file__))


def work(_):
    import mujoco
    import sensor_scenes

    from mjsocial.sensors import DepthCamera

    model = sensor_scenes.sensor_scene(with_mesh=False)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    with DepthCamera(model, sensor_scenes.CAMERA, 16, 16) as cam:
        return cam.render(data).tobytes()


if __name__ == "__main__":
    parent = work(0)
    with mp.get_context("spawn").Pool(1) as pool:
        child = pool.map(work, [0])[0]
    print(parent == child)
