"""Mesh files: the real habitat-sim test meshes load Z-up with their floor; bad input fails clearly."""

import hashlib
import pathlib
import re

import numpy as np
import pytest
import trimesh

from mjsocial.scenes import load_mesh_file
from mjsocial.scenes.meshfile import MAX_EXTENT, Y_UP_TO_Z_UP, detect_floor_height

REAL = pathlib.Path("/work/shared/real-meshes")
needs_real = pytest.mark.skipif(not REAL.is_dir(), reason=f"{REAL} not present")


@needs_real
def test_simple_room_is_z_up_with_floor_slab_top():
    # This glTF breaks the Y-up convention: habitat-sim's simple_room.stage_config.json says up = +z.
    scene = load_mesh_file(REAL / "simple_room.glb", up_axis="z")
    (x0, y0, z0), (x1, y1, z1) = scene.mesh.bounds
    assert x1 - x0 > 10 and y1 - y0 > 10 and 2.0 < z1 - z0 < 2.5
    assert scene.floor_height == pytest.approx(0.145, abs=0.005)
    assert scene.name == "simple_room" and scene.solid_parts is None and scene.doorways == []


@needs_real
def test_stage_floor_is_rotated_to_z_up():
    scene = load_mesh_file(REAL / "stage_floor1.glb")
    extent = scene.mesh.extents
    assert extent[0] > 19 and extent[1] > 19 and extent[2] < 2.0
    assert abs(scene.floor_height) < 0.02
    # (x, y, z) glTF -> (x, -z, y) MuJoCo
    raw = load_mesh_file(REAL / "stage_floor1.glb", up_axis="z").mesh.vertices
    np.testing.assert_allclose(scene.mesh.vertices, np.c_[raw[:, 0], -raw[:, 2], raw[:, 1]], atol=1e-12)


@needs_real
def test_chair_stands_on_its_lowest_point():
    scene = load_mesh_file(REAL / "chair.glb")
    extent = scene.mesh.extents
    assert extent[2] > max(extent[0], extent[1])          # a chair is taller than wide once Z-up
    assert scene.floor_height == pytest.approx(scene.mesh.bounds[0, 2])
    # what faces up (seat, arms) is at sitting height above that floor: the chair is not upside down
    m = scene.mesh
    up = m.face_normals[:, 2] > 0.9
    seat = np.average(m.triangles_center[up, 2], weights=m.area_faces[up]) - scene.floor_height
    assert 0.3 < seat < 0.8


@needs_real
def test_source_names_path_and_hash():
    path = REAL / "chair.glb"
    scene = load_mesh_file(path, name="my-chair")
    assert scene.name == "my-chair"
    assert scene.source == {"generator": "file", "path": str(path.resolve()),
                            "sha256": hashlib.sha256(path.read_bytes()).hexdigest()}


@pytest.mark.parametrize("suffix", [".obj", ".ply", ".glb"])
def test_round_trip_and_up_axis(tmp_path, suffix):
    room = trimesh.creation.box(bounds=[[0, 0, -0.1], [4, 3, 0]])      # a floor slab, Z-up
    box = trimesh.creation.box(bounds=[[1, 1, 0], [2, 2, 1.5]])
    mesh = trimesh.util.concatenate([room, box])
    if suffix == ".glb":                                              # store it Y-up, as glTF wants
        mesh.apply_transform(np.linalg.inv(Y_UP_TO_Z_UP))
    path = tmp_path / f"room{suffix}"
    mesh.export(path)
    scene = load_mesh_file(path)
    np.testing.assert_allclose(scene.mesh.bounds, [[0, 0, -0.1], [4, 3, 1.5]], atol=1e-6)
    assert scene.floor_height == pytest.approx(0.0, abs=1e-6)
    assert scene.name == "room"


def test_missing_file(tmp_path):
    path = tmp_path / "nope.glb"
    with pytest.raises(FileNotFoundError, match="nope.glb"):
        load_mesh_file(path)


def test_unreadable_file(tmp_path):
    path = tmp_path / "garbage.glb"
    path.write_bytes(b"this is not a glb")
    with pytest.raises(ValueError, match="garbage.glb"):
        load_mesh_file(path)


def test_unknown_format(tmp_path):
    path = tmp_path / "scene.notamesh"
    path.write_text("hello")
    with pytest.raises(ValueError, match="scene.notamesh"):
        load_mesh_file(path)


@pytest.mark.parametrize("name, text", [("empty.obj", ""), ("points.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\n")])
def test_empty_mesh(tmp_path, name, text):
    path = tmp_path / name
    path.write_text(text)
    with pytest.raises(ValueError, match=name):
        load_mesh_file(path)


def test_point_cloud_is_not_a_mesh(tmp_path):
    path = tmp_path / "cloud.ply"
    trimesh.PointCloud(np.random.default_rng(0).random((10, 3))).export(path)
    with pytest.raises(ValueError, match="cloud.ply"):
        load_mesh_file(path)


def test_bad_up_axis(tmp_path):
    path = tmp_path / "room.obj"
    trimesh.creation.box().export(path)
    with pytest.raises(ValueError, match=r"'w'.*room\.obj"):
        load_mesh_file(path, up_axis="w")


_TWO_FACES = "f 1 2 3\nf 2 3 4\n"


@pytest.mark.parametrize("name, text", [
    ("nan.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nv nan 1 1\n" + _TWO_FACES),
    ("inf.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nv inf 1 1\n" + _TWO_FACES),
    ("nan.ply", "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\n"
                "property float z\nelement face 2\nproperty list uchar int vertex_indices\nend_header\n"
                "0 0 0\n1 0 0\n0 1 0\nnan 1 1\n3 0 1 2\n3 1 2 3\n"),
])
def test_non_finite_vertices_are_an_error_not_dropped_faces(tmp_path, name, text):
    # trimesh's processing would drop the vertex and its face and load the rest.
    path = tmp_path / name
    path.write_text(text)
    with pytest.raises(ValueError, match=rf"{re.escape(str(path))}: 1 of 4 vertices are not finite"):
        load_mesh_file(path)


def test_non_finite_vertex_in_gltf(tmp_path):
    # trimesh's glTF loader never processes: the NaN would reach the asset build.
    box = trimesh.creation.box()
    vertices = box.vertices.copy()
    vertices[0, 0] = np.nan
    path = tmp_path / "nan.glb"
    trimesh.Trimesh(vertices, box.faces, process=False).export(path)
    with pytest.raises(ValueError, match=r"nan\.glb: 1 of 8 vertices are not finite"):
        load_mesh_file(path)


@pytest.mark.parametrize("bounds, sides", [
    ([[0, 0, -100], [10_000, 8_000, 0]], "10000 x 8000 x 100 m"),    # a 10 m x 8 m flat in millimetres
    ([[0, 0, 0], [1e30, 1e30, 1]], "1e+30 x 1e+30 x 1 m"),            # an int64 grid overflow before
])
# trimesh's vertex merging casts 1e30 to int64 (a RuntimeWarning) before the extent check can refuse it
@pytest.mark.filterwarnings("ignore:invalid value encountered in cast:RuntimeWarning")
def test_a_mesh_too_large_to_be_in_metres_is_refused_not_rescaled(tmp_path, bounds, sides):
    path = tmp_path / "flat.obj"
    trimesh.creation.box(bounds=bounds).export(path)
    with pytest.raises(ValueError, match=rf"flat\.obj spans {re.escape(sides)} .*millimetres or centimetres"):
        load_mesh_file(path)


def test_a_mesh_far_from_the_origin_is_refused_before_its_vertices_lose_millimetres(tmp_path):
    """Georeferenced coordinates (1e6 m) collapsed the 32-bit hulls; MuJoCo refused them after the
    decomposition ("coplanar vertices"), naming no offset."""
    path = tmp_path / "site.obj"
    trimesh.creation.box(bounds=[[1e6, 2e6, -0.1], [1e6 + 8, 2e6 + 6, 3]]).export(path)
    with pytest.raises(ValueError, match=r"site\.obj lies up to 2\.00001e\+06 m from the origin.*centre, 1e\+06, 2e\+06"):
        load_mesh_file(path)
    near = tmp_path / "near.obj"
    trimesh.creation.box(bounds=[[5e3, -5e3, -0.1], [5e3 + 8, -5e3 + 6, 3]]).export(near)
    assert load_mesh_file(near).floor_height == pytest.approx(0.0, abs=0.11)


def test_a_building_sized_mesh_loads(tmp_path):
    path = tmp_path / "hall.obj"
    trimesh.creation.box(bounds=[[0, 0, -0.1], [MAX_EXTENT, 50, 3]]).export(path)
    assert load_mesh_file(path).mesh.extents[0] == pytest.approx(MAX_EXTENT)


@pytest.mark.parametrize("name, vertices, faces, message", [
    ("tri.obj", [[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]], "3 distinct corners; a scene needs at least 4"),
    ("line.obj", [[0, 0, 0], [1, 0, 0], [2, 0, 0], [3, 0, 0]], [[0, 1, 2], [1, 2, 3]], "0 m² of area"),
    ("wall.obj", [[0, 0, 0], [4, 0, 0], [0, 0, 3], [4, 0, 3]], [[0, 1, 2], [1, 3, 2]],
     r"spans 4 x 0 x 3 m \(x, y, z, read z-up\): no horizontal extent"),
])
def test_degenerate_mesh_is_refused_before_mujoco(tmp_path, name, vertices, faces, message):
    path = tmp_path / name
    trimesh.Trimesh(vertices, faces, process=False).export(path)
    with pytest.raises(ValueError, match=rf"{re.escape(name)}.*{message}"):
        load_mesh_file(path)


@pytest.mark.parametrize("height", np.round(np.arange(-3.0, 3.0, 0.1), 2))
def test_a_bare_floor_plane_below_its_walls_is_found_at_any_height(tmp_path, height):
    """A floor that is one upward-facing plane at the mesh's lowest z (a scan's layout): its triangles'
    centres can round to just below that z, which put them in bin -1 and failed 10 of these 60 heights."""
    def box(lo, hi):
        lo, hi = np.array(lo, float), np.array(hi, float)
        centre = trimesh.transformations.translation_matrix((lo + hi) / 2)
        return trimesh.creation.box(extents=hi - lo, transform=centre)

    h = float(height)
    floor = trimesh.Trimesh([[0, 0, h], [5, 0, h], [5, 4, h], [0, 4, h]], [[0, 1, 2], [0, 2, 3]])
    walls = [box((0, 0, h), (5, 0.1, h + 2.5)), box((0, 3.9, h), (5, 4, h + 2.5)), box((0, 0, h), (0.1, 4, h + 2.5))]
    trimesh.util.concatenate([floor] + walls).export(tmp_path / "room.obj")
    assert load_mesh_file(tmp_path / "room.obj").floor_height == pytest.approx(h, abs=1e-9)


def _room_on_a_slab():
    """A 6 x 4 m floor slab 0.1 m thick (top at z = 0) and a 2.5 m wall on it: closed, wound outward."""
    slab = trimesh.creation.box([6, 4, 0.1])
    slab.apply_translation([0, 0, -0.05])
    wall = trimesh.creation.box([0.2, 4, 2.5])
    wall.apply_translation([3, 0, 1.25])
    return trimesh.util.concatenate([slab, wall]), wall


def test_the_floor_is_found_whichever_way_the_faces_are_wound(tmp_path):
    """Only faces pointing up counted: an inside-out mesh stood on its slab's underside (z = -0.1), and a scan
    whose floor faces down on a stray triangle 0.3 m below it."""
    room, wall = _room_on_a_slab()
    assert detect_floor_height(room) == pytest.approx(0.0, abs=1e-9)
    inside_out = room.copy()
    inside_out.invert()
    assert inside_out.is_watertight and inside_out.volume < 0
    assert detect_floor_height(inside_out) == pytest.approx(0.0, abs=1e-9)
    inside_out.export(tmp_path / "inside_out.obj")
    assert load_mesh_file(tmp_path / "inside_out.obj").floor_height == pytest.approx(0.0, abs=1e-6)
    sheet = trimesh.creation.box([6, 4, 0.001])
    floor_down = trimesh.Trimesh(sheet.vertices, sheet.faces[sheet.face_normals[:, 2] < -0.9])   # at z = -0.0005
    stray = trimesh.Trimesh([[0, 0, -0.3], [0.1, 0, -0.3], [0, 0.1, -0.3]], [[0, 1, 2]])
    scan = trimesh.util.concatenate([floor_down, stray, wall])
    assert not scan.is_watertight
    assert detect_floor_height(scan) == pytest.approx(0.0, abs=1e-3)   # the sheet and the wall's underside
