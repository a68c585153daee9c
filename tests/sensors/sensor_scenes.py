"""Small MjSpec scenes for the sensor tests (box floor: planes render slowly), and a ray-cast depth oracle.

Frame: MuJoCo world, Z up, metres. The robot stands at the origin, its camera 1.25 m up looking along +x.
"""

from __future__ import annotations

import mujoco
import numpy as np

from mjsocial.constants import CAMERA_HEIGHT, GROUP_COLLISION, GROUP_HUMANS, GROUP_ROBOT, GROUP_SCENE_VISUAL
from mjsocial.sensors.depth import camera_intrinsics

CAMERA = "robot_cam"
ROBOT_BODY = "robot"
# Camera axes: x right = world -y, y up = world +z, so it looks along world +x.
_FORWARD_XYAXES = [0, -1, 0, 0, 0, 1]
U_POS = [2.0, 1.0, 0.0]    # the U mesh's origin, world frame


def _cuboid(lo, hi) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (8, 3) and outward-wound triangles (12, 3) of the axis-aligned box [lo, hi]."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    v = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    f = np.array([[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
                  [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]])
    return v, f


def u_shape_mesh() -> tuple[np.ndarray, np.ndarray]:
    """A non-convex 'U' (opening towards -x): three cuboids in one mesh, 1 m wide, 1.6 m tall.

    Local frame: the U's base spans x in [0.3, 0.5]; its arms span x in [-0.5, 0.5] at |y| in [0.3, 0.5].
    The gap |y| < 0.3, x < 0.3 is empty: a ray into it hits the base, never the arms' convex hull face.
    """
    parts = [_cuboid([0.3, -0.5, 0.0], [0.5, 0.5, 1.6]),
             _cuboid([-0.5, 0.3, 0.0], [0.3, 0.5, 1.6]),
             _cuboid([-0.5, -0.5, 0.0], [0.3, -0.3, 1.6])]
    verts = np.concatenate([p[0] for p in parts])
    faces = np.concatenate([p[1] + 8 * i for i, p in enumerate(parts)])
    return verts, faces


CAMERA_POS = [0.1, 0.0, CAMERA_HEIGHT]   # world frame (the robot body sits at the origin)


def add_robot(spec: mujoco.MjSpec, fovy: float = 90.0) -> None:
    """A robot-like body at the origin: a group-2 column and a group-2 'visor' in front of the camera."""
    robot = spec.worldbody.add_body(name=ROBOT_BODY, pos=[0, 0, 0])
    robot.add_geom(name="robot_column", type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[0.25, 0.65, 0],
                   pos=[0, 0, 0.65], group=GROUP_ROBOT, rgba=[0.2, 0.2, 0.8, 1])
    robot.add_geom(name="robot_visor", type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.02, 0.3, 0.3],
                   pos=[0.4, 0, CAMERA_HEIGHT], group=GROUP_ROBOT, rgba=[0.2, 0.2, 0.8, 1])
    robot.add_camera(name=CAMERA, pos=CAMERA_POS, fovy=fovy, xyaxes=_FORWARD_XYAXES)


def sensor_scene(with_mesh: bool = True, far_wall_x: float = 12.0, near_box: float | None = None,
                 fovy: float = 90.0) -> mujoco.MjModel:
    """The test scene: box floor, boxes, a sphere, a group-1 capsule, a non-convex group-0 mesh, a robot.

    A wall at x = ``far_wall_x`` (beyond the 10 m depth clip by default) closes the view. ``near_box``:
    add a group-0 plate whose front face is that many metres in front of the camera, covering the view
    centre. ``fovy``: the camera's vertical field of view, degrees.
    """
    spec = mujoco.MjSpec()
    spec.visual.global_.offwidth = spec.visual.global_.offheight = 256
    wb = spec.worldbody
    wb.add_light(pos=[0, 0, 5], dir=[0, 0, -1])
    g = GROUP_SCENE_VISUAL
    wb.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_BOX, size=[15, 15, 0.05], pos=[0, 0, -0.05], group=g)
    wb.add_geom(name="far_wall", type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.1, 15, 2],
                pos=[far_wall_x + 0.1, 0, 2], group=g)
    wb.add_geom(name="box_a", type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.3, 0.4, 0.5], pos=[7, -4.5, 0.5], group=g)
    wb.add_geom(name="box_b", type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.5, 0.2, 1.2], pos=[6, -2.5, 1.2],
                euler=[0, 0, 0.5], group=g)
    wb.add_geom(name="box_low", type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.6, 0.6, 0.2], pos=[4.5, 0.0, 0.2],
                group=g)
    wb.add_geom(name="sphere", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.4, 0, 0], pos=[2.5, -1.2, 1.6],
                group=g)
    wb.add_geom(name="hull_only", type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.3, 0.3, 0.3], pos=[1.5, 0, 1.25],
                group=GROUP_COLLISION)
    human = wb.add_body(name="human", pos=[3.5, -0.2, 0.85], mocap=True)
    human.add_geom(name="human_capsule", type=mujoco.mjtGeom.mjGEOM_CAPSULE, size=[0.3, 0.55, 0],
                   group=GROUP_HUMANS, rgba=[0.8, 0.4, 0.3, 1])
    if with_mesh:
        verts, faces = u_shape_mesh()
        mesh = spec.add_mesh(name="u_mesh", uservert=verts.ravel().tolist(), userface=faces.ravel().tolist())
        mesh.inertia = mujoco.mjtMeshInertia.mjMESH_INERTIA_SHELL
        wb.add_geom(name="u_geom", type=mujoco.mjtGeom.mjGEOM_MESH, meshname="u_mesh", pos=U_POS,
                    euler=[0, 0, 0.0], group=g, contype=0, conaffinity=0)
    if near_box is not None:
        wb.add_geom(name="near_box", type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.01, 0.1, 0.1],
                    pos=[CAMERA_POS[0] + near_box + 0.01, 0, CAMERA_HEIGHT], group=g)
    add_robot(spec, fovy=fovy)
    return spec.compile()


def room_scene(half_x: float = 2.0, half_y: float = 1.5, robot_xy=(0.5, -0.25)) -> mujoco.MjModel:
    """A closed box room with inner walls at x = ±half_x, y = ±half_y (metres); the robot at robot_xy."""
    spec = mujoco.MjSpec()
    wb = spec.worldbody
    t, h = 0.1, 1.0
    wb.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_BOX, size=[half_x + t, half_y + t, 0.05],
                pos=[0, 0, -0.05])
    for name, pos, size in (("wall_px", [half_x + t, 0, h], [t, half_y + 2 * t, h]),
                            ("wall_nx", [-half_x - t, 0, h], [t, half_y + 2 * t, h]),
                            ("wall_py", [0, half_y + t, h], [half_x + 2 * t, t, h]),
                            ("wall_ny", [0, -half_y - t, h], [half_x + 2 * t, t, h])):
        wb.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_BOX, size=size, pos=pos)
    spec.worldbody.add_body(name="marker")  # keeps body ids stable if the robot moves below
    robot = wb.add_body(name=ROBOT_BODY, pos=[robot_xy[0], robot_xy[1], 0])
    robot.add_geom(name="robot_column", type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[0.25, 0.65, 0],
                   pos=[0, 0, 0.65], group=GROUP_ROBOT)
    robot.add_site(name="lidar", pos=[0, 0, 0.3])
    robot.add_camera(name=CAMERA, pos=[0.1, 0, CAMERA_HEIGHT], fovy=90, xyaxes=_FORWARD_XYAXES)
    return spec.compile()


def grid_mesh(n: int = 200, size: float = 8.0, amplitude: float = 0.3) -> tuple[np.ndarray, np.ndarray]:
    """A wavy vertical sheet of ``2 n²`` triangles (n = 200: 80k faces), ``size`` m wide, in the local y-z
    plane (x is the wave), bottom edge at z = 0; an open surface, so not watertight."""
    y, z = np.meshgrid(np.linspace(-size / 2, size / 2, n + 1), np.linspace(0.0, 2.5, n + 1))
    x = amplitude * np.sin(3.0 * y) * np.cos(4.0 * z)
    verts = np.stack([x, y, z], -1).reshape(-1, 3)
    i, j = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    a = (i * (n + 1) + j).ravel()
    b, c, e = a + 1, a + n + 1, a + n + 2
    faces = np.concatenate([np.stack([a, b, e], 1), np.stack([a, e, c], 1)])
    return verts, faces


def heavy_scene(n_boxes: int = 200, mesh_n: int = 200, seed: int = 0) -> mujoco.MjModel:
    """Benchmark scene: box floor, ``n_boxes`` random boxes and an 80k-face mesh in view, plus the robot."""
    rng = np.random.default_rng(seed)
    spec = mujoco.MjSpec()
    wb = spec.worldbody
    wb.add_light(pos=[0, 0, 5], dir=[0, 0, -1])
    wb.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_BOX, size=[15, 15, 0.05], pos=[0, 0, -0.05])
    for k in range(n_boxes):
        xy = rng.uniform([1.0, -6.0], [12.0, 6.0])
        size = rng.uniform([0.05, 0.05, 0.1], [0.5, 0.5, 1.2])
        wb.add_geom(name=f"box{k}", type=mujoco.mjtGeom.mjGEOM_BOX, size=size, pos=[*xy, size[2]],
                    euler=[0, 0, rng.uniform(0, np.pi)])
    verts, faces = grid_mesh(mesh_n)
    mesh = spec.add_mesh(name="sheet", uservert=verts.ravel().tolist(), userface=faces.ravel().tolist())
    mesh.inertia = mujoco.mjtMeshInertia.mjMESH_INERTIA_SHELL
    wb.add_geom(name="sheet", type=mujoco.mjtGeom.mjGEOM_MESH, meshname="sheet", pos=[7, 0, 0],
                contype=0, conaffinity=0)
    add_robot(spec)
    return spec.compile()


def ray_depth(model, data, camera, width, height, hidden_groups, far):
    """Reference normalised planar depth by ``mj_multiRay``: one ray per pixel centre.

    Returns ``(depth (H, W) in [0, 1], geom id (H, W))``; planar depth = ray length × cos(angle to the
    optical axis); the camera's body is excluded and ``hidden_groups`` skipped, as in the renderer.
    """
    fx, fy, cx, cy = camera_intrinsics(model, camera, width, height)
    cam = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera)
    uu, vv = np.meshgrid(np.arange(width) + 0.5, np.arange(height) + 0.5)
    dirs = np.stack([(uu - cx) / fx, -(vv - cy) / fy, -np.ones_like(uu)], -1).reshape(-1, 3)
    cos = 1.0 / np.linalg.norm(dirs, axis=1)
    world = (dirs * cos[:, None]) @ data.cam_xmat[cam].reshape(3, 3).T
    n = len(world)
    geomid, dist = np.empty(n, np.int32), np.empty(n)
    groups = np.array([0 if g in hidden_groups else 1 for g in range(6)], np.uint8)
    mujoco.mj_multiRay(model, data, data.cam_xpos[cam].copy(), world.ravel(), groups, 1,
                       int(model.cam_bodyid[cam]), geomid, dist, None, n, 1e3)
    planar = np.where(geomid < 0, np.inf, dist * cos)
    return np.minimum(planar / far, 1.0).reshape(height, width), geomid.reshape(height, width)
