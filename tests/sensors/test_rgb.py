"""RgbCamera: shape, dtype, flags, named and free cameras, image orientation."""

import mujoco
import numpy as np

import sensor_scenes as scenes
from mjsocial.constants import GROUP_ROBOT
from mjsocial.sensors.rgb import RgbCamera, free_camera


def test_named_and_free_camera(scene):
    model, data = scene
    with RgbCamera(model, scenes.CAMERA, width=64, height=48) as cam:
        assert cam.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] == 0
        img = cam.render(data)
        assert img.shape == (48, 64, 3) and img.dtype == np.uint8
        assert img.std() > 5   # not a blank frame
        out = np.empty_like(img)
        assert cam.render(data, out=out) is out
        np.testing.assert_array_equal(out, img)
    with RgbCamera(model, free_camera(model, lookat=[3, 0, 0.5], distance=8.0), width=40, height=30) as cam:
        img = cam.render(data)
    assert img.shape == (30, 40, 3) and img.std() > 5


def _human_coloured(pixels):
    """The human capsule's colour, rgba (0.8, 0.4, 0.3): clearly R > G > B (grey and black are not)."""
    r, g, b = (pixels[..., k].astype(int) for k in range(3))
    return (r > g + 25) & (g > b + 5)


def test_image_is_upright_where_ray_casting_sees_the_human(scene):
    """Row 0 is the top: the pixels whose rays hit the human capsule (ray_depth, row 0 = top) show its
    colour, and their vertical mirror images (the far wall and the sky above the horizon) do not."""
    model, data = scene
    width, height = 128, 96
    option = mujoco.MjvOption()
    option.geomgroup[GROUP_ROBOT] = 0      # the robot's visor would cover the view; rays skip it too
    hidden = tuple(g for g in range(6) if not option.geomgroup[g])
    _, geomid = scenes.ray_depth(model, data, scenes.CAMERA, width, height, hidden, 1e3)
    human = geomid == mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "human_capsule")
    inner = human.copy()                   # away from the anti-aliased outline
    inner[1:] &= human[:-1]
    inner[:-1] &= human[1:]
    inner[:, 1:] &= human[:, :-1]
    inner[:, :-1] &= human[:, 1:]
    inner &= ~human[::-1]                  # pixels whose mirror row is not on the human as well
    assert inner.sum() > 30
    with RgbCamera(model, scenes.CAMERA, width=width, height=height, scene_option=option) as cam:
        img = cam.render(data)
    on_human, mirrored = _human_coloured(img[inner]), _human_coloured(img[inner[::-1]])
    assert on_human.all(), f"only {on_human.mean():.0%} of the human's pixels have its colour"
    assert not mirrored.any(), f"{mirrored.mean():.0%} of the mirrored pixels have the human's colour"


def test_shadows_are_off_on_a_cpu_rasteriser_and_cast_where_asked():
    """The spec: shadows off on CPU. Where a GPU draws they are on; forced on here (llvmpipe draws them too,
    slowly), a box on the floor darkens the floor beside it, though the scene model has no shadow map and
    its light casts none (as the scene models are built)."""
    from mjsocial.sensors import gl

    xml = """<mujoco><visual><quality shadowsize="0"/><headlight ambient="0.3 0.3 0.3" diffuse="0.2 0.2 0.2"/>
      </visual><worldbody>
      <light name="sun" pos="-2 0 4" dir="1 0 -1" directional="true" castshadow="false" diffuse="0.8 0.8 0.8"/>
      <geom type="plane" size="3 3 0.1" rgba="0.8 0.8 0.8 1"/>
      <geom type="box" size="0.3 0.3 0.6" pos="0 0 0.6" rgba="0.2 0.5 0.8 1"/></worldbody></mujoco>"""
    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    view = free_camera(model, lookat=[0.6, 0, 0], distance=4.0, azimuth=90.0, elevation=-89.0)
    images = {}
    for shadows in (None, False, True):
        with RgbCamera(model, view, width=96, height=96, shadows=shadows) as cam:
            gpu = not gl.is_software(cam._ctx.renderer)   # llvmpipe on the CI machines
            assert cam.shadows == (gpu if shadows is None else shadows)
            assert cam.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] == cam.shadows
            images[shadows] = cam.render(data).astype(int)
    np.testing.assert_array_equal(images[None], images[gpu])
    darker = images[False].sum(axis=2) - images[True].sum(axis=2)
    assert (darker > 60).mean() > 0.05 and (darker < -10).mean() == 0   # a shadow, and nothing lit up
    assert model.vis.quality.shadowsize == 0 and model.light_castshadow[0] == 0   # the model is not changed
    # A model made with a shadow map keeps its lights' castshadow="false"
    own = mujoco.MjModel.from_xml_string(xml.replace('shadowsize="0"', 'shadowsize="1024"'))
    with RgbCamera(own, view, width=96, height=96, shadows=True) as cam:
        unshadowed = cam.render(data).astype(int)
    assert np.abs(unshadowed - images[False]).max() <= 6
    assert not gl.is_software("NVIDIA H100 80GB HBM3/PCIe/SSE2") and gl.is_software("softpipe")
