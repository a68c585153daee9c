"""The static scene as a `mujoco.MjSpec`: box floor, CoACD hulls for collision, the mesh for the eye.

Geoms (groups from `mjsocial.constants`):
- ``floor``: a box whose top is the floor height, covering the navigability map (a box, not a plane:
  planes render as a fine grid of quads and cost milliseconds per depth frame in software), in the static
  body ``floor`` (`FLOOR_BODY`), so that the world body holds only the collision hulls;
- ``hull_{i}``: convex mesh geoms, group 3 (never rendered), contype = conaffinity = `COLLISION_BIT_SCENE`;
- ``scene_visual``: the full mesh, group 0, contype = conaffinity = 0 (rendered, never collided with).
The robot and the humans are attached afterwards by `mjsocial.robot` and `mjsocial.humans`, to the
spec this module returns (its ``worldbody``); nothing here knows about them.
"""

from __future__ import annotations

import mujoco
import numpy as np

from mjsocial import constants

SCENE_BITS = constants.COLLISION_BIT_SCENE
FLOOR_BODY = "floor"  # the static body holding the floor box


def scene_spec(asset, *, timestep: float = constants.PHYSICS_DT, visual: bool = True,
               floor_friction=(1.0, 0.005, 0.0001)) -> mujoco.MjSpec:
    """An MjSpec of ``asset`` (a `SceneAsset`) with physics options set; compile it after attaching
    the robot and humans. ``visual=False`` leaves out the visual mesh (state-only simulation)."""
    spec = mujoco.MjSpec()
    spec.modelname = asset.name
    spec.option.timestep = timestep
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    # MuJoCo's sleep feature also computes the poses of static geoms (the hulls, the floor, the visual mesh)
    # once instead of at every step. Nothing here can fall asleep: the robot is actuated (MuJoCo's default
    # policy keeps actuated trees awake) and the people are mocap bodies, which count as awake.
    spec.option.enableflags |= int(mujoco.mjtEnableBit.mjENBL_SLEEP)
    # The headlight and the sun together light a face turned up to both with at most 1.05 (ambient 0.35,
    # diffuse 0.4 + 0.3), and their specular is weak: with 0.4 + 0.5 + 0.6 and MuJoCo's default specular,
    # 89 % of the robot's orange top had a saturated channel in the follow camera (mean RGB 246, 217, 92 for
    # its 217, 115, 26: yellow-white) and the floor looked white; now none, mean 238, 138, 50.
    spec.visual.headlight.ambient = [0.35, 0.35, 0.35]
    spec.visual.headlight.diffuse = [0.4, 0.4, 0.4]
    spec.visual.headlight.specular = [0.15, 0.15, 0.15]
    spec.visual.quality.shadowsize = 0
    # A person's capsule is drawn as a polygon of numslices sides inscribed in its circle, its caps in
    # numstacks rings. At MuJoCo's 28 slices a person 0.6-0.9 m from the robot misses the depth sensor's
    # bound (within 1 % of the ray-cast depth on 99 % of pixels: 10 of 30 such views had 92-99 %). With 64
    # slices and MuJoCo's 16 stacks, the caps' grazing pixels still missed it with a person 0.55-0.7 m away
    # (10 of 30 views, 96.6-98.9 %; people stand 0.65 m from a robot at rest); with 32 stacks one view in
    # 30 falls short (98.6 %, at the contact distance 0.55 m). 32 stacks cost about 0.07 ms per person in
    # view per 128² frame; `Humans.show` hides the parked ones, which cost as much.
    spec.visual.quality.numslices = 64
    spec.visual.quality.numstacks = 32
    world = spec.worldbody

    nm = asset.navmap
    lo = nm.origin
    hi = nm.origin + np.array([nm.shape[1], nm.shape[0]]) * nm.resolution
    thickness = 0.1
    # The floor in a body of its own (static, welded to the world), so that contacts with the world body
    # are contacts with the hulls, e.g. for a MuJoCo contact sensor (mjsocial.suite.scenes). (Hulls in a
    # body of their own instead would double the collision pass's time.)
    floor = world.add_body(name=FLOOR_BODY)
    floor.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_BOX,
                   pos=[*(0.5 * (lo + hi)), asset.floor_height - thickness / 2],
                   size=[*(0.5 * (hi - lo)), thickness / 2], rgba=[0.55, 0.5, 0.45, 1],
                   friction=list(floor_friction), group=constants.GROUP_SCENE_VISUAL,
                   contype=SCENE_BITS, conaffinity=SCENE_BITS)

    for i, (v, f) in enumerate(asset.hulls):
        spec.add_mesh(name=f"hull_{i}", uservert=np.asarray(v, np.float32).ravel().tolist(),
                      userface=np.asarray(f, np.int32).ravel().tolist())
        world.add_geom(name=f"hull_{i}", type=mujoco.mjtGeom.mjGEOM_MESH, meshname=f"hull_{i}",
                       group=constants.GROUP_COLLISION, rgba=[0.3, 0.6, 0.9, 0.5],
                       contype=SCENE_BITS, conaffinity=SCENE_BITS)

    faces = _off_the_floor(asset) if visual else []
    if len(faces):
        mesh = spec.add_mesh(name="scene_visual",
                             uservert=np.asarray(asset.visual_vertices, np.float32).ravel().tolist(),
                             userface=np.asarray(faces, np.int32).ravel().tolist())
        mesh.inertia = mujoco.mjtMeshInertia.mjMESH_INERTIA_SHELL  # open scan surfaces have no volume
        world.add_geom(name="scene_visual", type=mujoco.mjtGeom.mjGEOM_MESH, meshname="scene_visual",
                       group=constants.GROUP_SCENE_VISUAL, rgba=[0.8, 0.78, 0.74, 1],
                       contype=0, conaffinity=0)

    centre = 0.5 * (lo + hi)
    world.add_light(name="sun", pos=[*map(float, centre), asset.floor_height + 6.0], dir=[0, 0, -1],
                    type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL, castshadow=False, diffuse=[0.3, 0.3, 0.3],
                    specular=[0.15, 0.15, 0.15])
    return spec


def _off_the_floor(asset) -> np.ndarray:
    """The visual mesh's faces but those lying in the floor box's top face (all three vertices within 0.1 mm
    of ``floor_height``): drawn in one plane with it, they z-fought with it, striping every RGB frame's
    floor. The box draws the floor there, at the same depth."""
    faces = np.asarray(asset.visual_faces, np.int64).reshape(-1, 3)
    heights = np.asarray(asset.visual_vertices, float).reshape(-1, 3)[:, 2][faces]
    return faces[~np.all(np.abs(heights - asset.floor_height) < 1e-4, axis=1)]
