"""DepthCamera against mj_multiRay, clipping, near plane, hidden groups, pooling, field of view."""

import math

import mujoco
import numpy as np
import pytest

import sensor_scenes as scenes
from mjsocial.constants import DEPTH_MAX, GROUP_COLLISION, GROUP_ROBOT
from mjsocial.sensors.depth import DepthCamera, falcon_depth_camera, fovy_for_hfov, hfov_from_fovy


def _agreement(img, ref):
    rel = np.abs(img - ref) / np.maximum(ref, 1e-6)
    return float(np.mean(rel < 0.01))


@pytest.fixture(scope="module")
def camera(scene):
    model, _ = scene
    with DepthCamera(model, scenes.CAMERA) as cam:
        yield cam


def test_depth_matches_multiray_per_pixel(scene, camera):
    model, data = scene
    img = camera.render(data)
    assert img.shape == (128, 128, 1) and img.dtype == np.float32
    ref, geomid = scenes.ray_depth(model, data, scenes.CAMERA, 128, 128, camera.hidden_groups, DEPTH_MAX)
    assert _agreement(img[..., 0], ref) >= 0.99
    # The comparison covers every kind of geom, the non-convex mesh and the human capsule included.
    names = {mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g) for g in np.unique(geomid) if g >= 0}
    assert {"floor", "box_a", "box_b", "box_low", "sphere", "u_geom", "human_capsule"} <= names


def test_multiray_hits_mesh_triangles_not_convex_hull(scene):
    """A ray into the U's gap hits its base (x = U + 0.3), not the hull face at the arms' tips (U - 0.5)."""
    model, data = scene
    origin = np.array(scenes.CAMERA_POS, float)
    target = np.array(scenes.U_POS) + [0.0, 0.0, 1.0]
    vec = (target - origin) / np.linalg.norm(target - origin)
    geomid = np.zeros(1, np.int32)
    robot = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, scenes.ROBOT_BODY)
    dist = mujoco.mj_ray(model, data, origin, vec, None, 1, robot, geomid)
    assert mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, geomid[0]) == "u_geom"
    assert (origin + dist * vec)[0] == pytest.approx(scenes.U_POS[0] + 0.3, abs=1e-6)


def test_clipping_and_normalisation(scene, camera):
    model, data = scene
    img = camera.render(data)[..., 0]
    assert img.min() >= 0.0 and img.max() <= 1.0
    ref, geomid = scenes.ray_depth(model, data, scenes.CAMERA, 128, 128, camera.hidden_groups, 1e9)
    beyond = ref * 1e9 > DEPTH_MAX + 0.05   # far wall at 12 m, far floor, and the sky
    far_wall = geomid == mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "far_wall")
    assert far_wall.sum() > 100 and beyond[far_wall].all()
    assert np.all(img[beyond] == 1.0)
    inside = ref * 1e9 < DEPTH_MAX - 0.05
    assert np.mean(img[inside] < 1.0) > 0.99


def test_near_plane_is_absolute_and_model_untouched():
    model = scenes.sensor_scene(with_mesh=False, near_box=0.2)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    before = (model.vis.map.znear, model.vis.map.zfar, model.vis.quality.offsamples,
              model.vis.global_.offwidth)
    assert model.vis.map.znear * model.stat.extent > 0.3   # MuJoCo's default would clip the plate away
    with DepthCamera(model, scenes.CAMERA, near=0.05) as cam:
        centre = cam.render(data)[60:68, 60:68, 0]
    assert np.allclose(centre * DEPTH_MAX, 0.2, rtol=1e-3)
    with DepthCamera(model, scenes.CAMERA, near=0.3) as cam:
        centre = cam.render(data)[60:68, 60:68, 0]
    assert np.all(centre * DEPTH_MAX > 0.3)   # plate nearer than the near plane is clipped
    after = (model.vis.map.znear, model.vis.map.zfar, model.vis.quality.offsamples,
             model.vis.global_.offwidth)
    assert before == after


def test_robot_and_hulls_hidden(scene, camera):
    """The robot's visor (group 2, 0.28 m ahead) and a hull box (group 3, 1.15 m ahead) are not seen."""
    model, data = scene
    centre = camera.render(data)[60:68, 60:68, 0] * DEPTH_MAX
    assert np.all(centre > 1.3)
    with DepthCamera(model, scenes.CAMERA, width=32, height=32, hidden_groups=()) as everything:
        centre = everything.render(data)[14:18, 14:18, 0] * DEPTH_MAX
    assert np.allclose(centre, 0.4 - 0.02 - scenes.CAMERA_POS[0], rtol=1e-3)


@pytest.mark.parametrize("mode", ["mean", "min"])
def test_pooling(scene, mode):
    model, data = scene
    with DepthCamera(model, scenes.CAMERA, width=256, height=256) as full:
        big = full.render(data)[..., 0].reshape(128, 2, 128, 2)
    with DepthCamera(model, scenes.CAMERA, pool=2, pool_mode=mode) as pooled:
        img = pooled.render(data)
    assert img.shape == (128, 128, 1)
    expected = big.mean(axis=(1, 3)) if mode == "mean" else big.min(axis=(1, 3))
    np.testing.assert_allclose(img[..., 0], expected, atol=1e-6)


def test_fov_helpers_and_non_square_image():
    assert fovy_for_hfov(90.0, 1.0) == pytest.approx(90.0)
    fovy = fovy_for_hfov(90.0, 2.0)
    assert fovy == pytest.approx(math.degrees(2 * math.atan(0.5)))
    assert hfov_from_fovy(fovy, 2.0) == pytest.approx(90.0)
    model = scenes.sensor_scene(with_mesh=False, fovy=fovy)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    with DepthCamera(model, scenes.CAMERA, width=96, height=48) as cam:
        assert cam.hfov_deg == pytest.approx(90.0)
        img = cam.render(data)
    assert img.shape == (48, 96, 1)
    ref, _ = scenes.ray_depth(model, data, scenes.CAMERA, 96, 48, cam.hidden_groups, DEPTH_MAX)
    assert _agreement(img[..., 0], ref) >= 0.99


def test_out_buffer_and_bad_arguments(scene, camera):
    model, data = scene
    out = np.zeros((128, 128, 1), np.float32)
    assert camera.render(data, out=out) is out
    np.testing.assert_array_equal(out, camera.render(data))
    with pytest.raises(ValueError, match="shape"):
        camera.render(data, out=np.zeros((128, 128), np.float32))
    with pytest.raises(ValueError, match="robot_cam"):
        DepthCamera(model, "no_such_camera")
    with pytest.raises(ValueError, match="near"):
        DepthCamera(model, scenes.CAMERA, near=0.0)


@pytest.mark.parametrize("kwargs, message", [
    ({"far": float("inf")}, "near < far, both finite"),       # every pixel came out NaN
    ({"near": 1e-5}, r"need 0.0001 <= near"),                  # a wall 3 m away read 1.7 % off
    ({"width": 64.7}, "whole numbers of pixels"), ({"height": True}, "whole numbers of pixels"),
    ({"camera": 0.5}, "camera must be a camera name or an integer id")])
def test_bad_arguments_are_refused_not_truncated(scene, kwargs, message):
    model, _ = scene
    with pytest.raises(ValueError, match=message):
        DepthCamera(model, **{"camera": scenes.CAMERA, **kwargs})


def test_an_orthographic_camera_is_refused_when_made():
    """It was refused only at the first render."""
    model = mujoco.MjModel.from_xml_string('<mujoco><worldbody><camera name="c" projection="orthographic"/>'
                                           '</worldbody></mujoco>')
    with pytest.raises(ValueError, match="camera 'c' is orthographic"):
        DepthCamera(model, "c", 8, 8)


def test_falcon_preset_is_256_area_pooled_to_128(scene):
    """Falcon's observation: 256² rendered, each 2 x 2 block averaged (area interpolation), 10 m clip."""
    model, data = scene
    with DepthCamera(model, scenes.CAMERA, width=256, height=256, far=10.0) as full:
        big = full.render(data)[..., 0].astype(np.float64)
    expected = (big[0::2, 0::2] + big[0::2, 1::2] + big[1::2, 0::2] + big[1::2, 1::2]) / 4.0
    with falcon_depth_camera(model, scenes.CAMERA) as cam:
        img = cam.render(data)
    assert img.shape == (128, 128, 1) and cam.far == 10.0
    np.testing.assert_allclose(img[..., 0], expected, atol=1e-6)


# Views where the CoACD hulls, if shown, would change over 1 % of the pixels (they hug most walls closely).
@pytest.mark.parametrize("task, actions", [("medium", (1, 1, 2, 1)), ("falcon", (3,) * 9)])
def test_task_depth_matches_multiray_in_a_shipped_scene(task, actions):
    """The observation itself, in a shipped scene with its people (the synthetic scene above aside): the
    CoACD hulls and the robot are hidden, the visual mesh and the capsules are seen. Falcon's 256² render is
    area-pooled to 128², so its reference is the 256² ray depth pooled the same way."""
    from mjsocial import suite

    env = suite.load("socialnav", task, task_kwargs={"seed": 0})
    env.reset()
    for action in actions:
        observation = env.step(action).observation
    physics, camera = env.physics, env.task._sensors(env.physics.scene)[0]
    size = camera.width * camera.pool

    def reference(hidden):
        ref, geomid = scenes.ray_depth(physics.model.ptr, physics.data.ptr, physics.scene.robot.camera_name, size,
                                       size, hidden, DEPTH_MAX)
        return ref.reshape(camera.height, camera.pool, camera.width, camera.pool).mean(axis=(1, 3)), geomid

    ref, geomid = reference((GROUP_ROBOT, GROUP_COLLISION, 4, 5))   # what the camera must not see
    assert _agreement(observation["depth"][..., 0], ref) >= 0.99
    with_hulls, _ = reference((GROUP_ROBOT, 4, 5))   # the comparison can tell: hulls in view would not agree
    assert _agreement(observation["depth"][..., 0], with_hulls) < 0.99
    assert (geomid >= 0).mean() > 0.5 and np.ptp(ref) > 0.05   # the scene is in view, over 0.5 m of depth


@pytest.mark.parametrize("task, distance, turn", [("medium", 0.8, 0.3), ("falcon", 0.8, 0.3), ("medium", 0.6, 0.0),
                                                 ("medium", 0.65, 0.15)])
def test_a_person_close_to_the_robot_is_seen_at_the_ray_cast_depth(task, distance, turn):
    """A capsule is drawn as a polygon inside its circle: with MuJoCo's default 28 sides a person 0.6-0.9 m
    away put a band of pixels along their outline off by far more than 1 % (the wall behind shows
    through), and views fell to 92 % of pixels within 1 %. Its caps are drawn in rings: with MuJoCo's 16,
    grazing pixels on them missed the bound with a person 0.55-0.7 m away (people stand 0.65 m from a
    robot at rest)."""
    from mjsocial import suite

    env = suite.load("socialnav", task, task_kwargs={"seed": 0})
    env.reset()
    physics, task_ = env.physics, env.task
    model, data = physics.model.ptr, physics.data.ptr
    camera = task_._sensors(physics.scene)[0]
    size = camera.width * camera.pool
    navmap, people = physics.scene.asset.navmap, task_.crowd.positions
    person = people[0]
    for angle in np.linspace(0.0, 2 * math.pi, 72, endpoint=False):
        xy = person + distance * np.array([math.cos(angle), math.sin(angle)])
        if navmap.is_navigable(xy) and np.linalg.norm(people - xy, axis=1).min() > distance - 0.05:
            break
    else:
        pytest.fail(f"no free spot {distance} m from the person")
    to_person = person - xy
    physics.scene.robot.set_pose(data, xy[0], xy[1], math.atan2(to_person[1], to_person[0]) + turn,
                                 physics.scene.asset.floor_height)
    mujoco.mj_forward(model, data)
    depth = task_.get_observation(physics)["depth"][..., 0]
    ref, geomid = scenes.ray_depth(model, data, physics.scene.robot.camera_name, size, size,
                                   (GROUP_ROBOT, GROUP_COLLISION, 4, 5), DEPTH_MAX)
    ref = ref.reshape(camera.height, camera.pool, camera.width, camera.pool).mean(axis=(1, 3))
    seen = np.isin(geomid, physics.scene.humans.geom_ids).mean()
    assert seen > 0.1, seen   # the person fills a good part of the view
    assert _agreement(depth, ref) >= 0.99
