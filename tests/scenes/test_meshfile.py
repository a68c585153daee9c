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
    with pytest.raises(ValueError,
                       match=r"site\.obj lies up to 2\.00001e\+06 m from the origin.*centre, 1e\+06, 2e\+06"):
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


def _box(lo, hi):
    return trimesh.creation.box(bounds=[lo, hi])


def _room(length, width, height, ceiling=True, furniture=False):
    """A Z-up box room: a 0.1 m floor slab (top at z = 0), four 0.1 m walls, optionally a ceiling slab, a table
    and a bed."""
    parts = [_box([0, 0, -0.1], [length, width, 0]), _box([0, 0, 0], [length, 0.1, height]),
             _box([0, width - 0.1, 0], [length, width, height]), _box([0, 0, 0], [0.1, width, height]),
             _box([length - 0.1, 0, 0], [length, width, height])]
    if ceiling:
        parts.append(_box([0, 0, height], [length, width, height + 0.1]))
    if furniture:
        parts += [_box([1, 1, 0], [2.2, 1.8, 0.75]),
                  _box([length - 2, width - 1.5, 0], [length - 0.2, width - 0.2, 0.5])]
    return trimesh.util.concatenate(parts)


def _flat(ceiling=True):
    """A 10 x 8 m Z-up flat: outer walls, four inner ones with doorways, a table and a bed."""
    walls = [([0, 0], [10, 0.15]), ([0, 7.85], [10, 8]), ([0, 0], [0.15, 8]), ([9.85, 0], [10, 8]), ([4, 0], [4.1, 3]),
             ([4, 4], [4.1, 8]), ([4.1, 5], [7, 5.1]), ([8, 5], [9.85, 5.1])]
    parts = [_box([0, 0, -0.1], [10, 8, 0])] + [_box([*a, 0], [*b, 2.6]) for a, b in walls]
    parts += [_box([1, 1, 0], [2.2, 1.8, 0.75]), _box([6, 1, 0], [8, 2.5, 0.5])]
    if ceiling:
        parts.append(_box([0, 0, 2.6], [10, 8, 2.7]))
    return trimesh.util.concatenate(parts)


def _scan_room(length, width, height, ceiling=True):
    """The inner surfaces of a room alone, one sheet each, as a scan has them (open, not watertight)."""
    def quad(corners):
        return trimesh.Trimesh(corners, [[0, 1, 2], [0, 2, 3]]).subdivide().subdivide()

    L, W, H = length, width, height
    sheets = [quad([[0, 0, 0], [L, 0, 0], [L, W, 0], [0, W, 0]]), quad([[0, 0, 0], [0, 0, H], [L, 0, H], [L, 0, 0]]),
              quad([[0, W, 0], [L, W, 0], [L, W, H], [0, W, H]]), quad([[0, 0, 0], [0, W, 0], [0, W, H], [0, 0, H]]),
              quad([[L, 0, 0], [L, 0, H], [L, W, H], [L, W, 0]])]
    if ceiling:
        sheets.append(quad([[0, 0, H], [0, W, H], [L, W, H], [L, 0, H]]))
    return trimesh.util.concatenate(sheets)


# name: (Z-up mesh, whether its Y-up export is refused when read as .obj under "auto"). The ratio of the level areas
# (meshfile.UP_AXIS_MARGIN's comment) is in the second column's comment: right way up / wrong way up.
UP_AXIS_CASES = {
    "room_5x4": (lambda: _room(5, 4, 2.5), True),                                       # 0.64 / 1.56
    "room_5x4_open": (lambda: _room(5, 4, 2.5, ceiling=False), True),                   # 0.62 / 1.61
    "room_3x3_open_furnished": (lambda: _room(3, 3, 2.5, ceiling=False, furniture=True), True),   # 0.61 / 1.63
    "room_8x6_furnished": (lambda: _room(8, 6, 2.5, furniture=True), True),             # 0.41 / 2.45
    "flat": (_flat, True),                                                              # 0.32 / 3.12
    "flat_open": (lambda: _flat(ceiling=False), True),                                  # 0.31 / 3.23
    "floor_only_scan_with_a_box": (lambda: trimesh.util.concatenate([_scan_room(6, 4, 2.5).submesh(
        [np.arange(32)], append=True), _box([1, 1, 0], [1.5, 1.5, 0.5])]), True),          # 0.01 / unbounded
    "scan_room_5x4": (lambda: _scan_room(5, 4, 2.5), True),                             # 0.62 / 1.60
    "scan_room_5x4_open": (lambda: _scan_room(5, 4, 2.5, ceiling=False), True),         # 0.62 / 1.60
    # A corridor reads as well on its side (a floor, a ceiling, one wall missing): not refused either way.
    "corridor_2m": (lambda: _room(20, 2, 2.5), False),                                  # 1.23 / 0.81
    "corridor_1.5m_open": (lambda: _room(20, 1.5, 2.5, ceiling=False), False),          # 1.53 / 0.65
    "corridor_1.5m_open_along_y": (lambda: _room(1.5, 20, 2.5, ceiling=False), True),   # 0.13 / 7.80
    "closet_1.4m": (lambda: _room(1.4, 1.4, 2.4), False),                               # 1.63 / 0.61
}


@pytest.mark.parametrize("case", UP_AXIS_CASES)
def test_a_mesh_read_the_wrong_way_up_is_refused_naming_the_up_axis_to_pass(tmp_path, case, caplog):
    """Blender exports .obj Y-up; "auto" read every .obj Z-up, and a Y-up room became a scene on its wall (floor
    found at -4.0 m), reported as OK. The same rooms stored Z-up load as before, with their floor at z = 0."""
    make, refused = UP_AXIS_CASES[case]
    z_up, y_up = tmp_path / f"{case}.z.obj", tmp_path / f"{case}.y.obj"
    make().export(z_up)
    make().apply_transform(np.linalg.inv(Y_UP_TO_Z_UP)).export(y_up)
    assert load_mesh_file(z_up).floor_height == pytest.approx(0.0, abs=1e-6)
    if refused:
        with pytest.raises(ValueError, match=rf"mesh file {re.escape(str(y_up))}: its largest level surface .* read "
                                             r"z-up and .* read y-up .*pass --up-axis y \(up_axis='y'\)"):
            load_mesh_file(y_up)
    else:
        load_mesh_file(y_up)
    with caplog.at_level("WARNING", logger="mjsocial.scenes.meshfile"):
        scene = load_mesh_file(y_up, up_axis="y")            # told: no check, no warning
        assert scene.floor_height == pytest.approx(0.0, abs=1e-6)
        assert not caplog.text
        try:                                                 # told wrong: obeyed, with a warning if it shows
            load_mesh_file(y_up, up_axis="z")
        except ValueError as err:                            # a flat's walls read as floors
            assert "floors a storey apart" in str(err) and case.startswith("flat")
            assert str(err).endswith("if it has one storey, these are walls read as floors: pass --up-axis y")
    assert ("looks y-up (--up-axis y)" in caplog.text) == refused


def test_a_z_up_gltf_is_refused_under_auto_and_loads_when_told(caplog):
    """habitat-sim's simple_room.glb is Z-up against glTF's convention: "auto" read it Y-up, a scene on its side."""
    path = pathlib.Path(__file__).resolve().parents[2] / "assets" / "real-meshes" / "simple_room.glb"
    with pytest.raises(ValueError, match=r"simple_room\.glb: .* is 4\.0 m² read y-up and 118\.3 m² \(29\.57 times "
                                         r"that\) read z-up .*not y-up as assumed for \.glb files: pass --up-axis z"):
        load_mesh_file(path)
    assert load_mesh_file(path, up_axis="z").floor_height == pytest.approx(0.145, abs=0.005)
    assert load_mesh_file(path.with_name("stage_floor1.glb")).mesh.extents[2] < 2.0   # Y-up, as assumed


def _two_storeys(upper_width=8.0):
    """A ground storey 8 x 6 x 2.5 m (floor top at z = 0) and an upper one 8 x ``upper_width`` x 2.9 m on it (floor
    top at z = 2.6, under the mesh's half height; closed by a ceiling slab), both furnished."""
    ground = _room(8, 6, 2.5, ceiling=False, furniture=True)
    upper = _room(8, upper_width, 2.9, furniture=True)
    upper.apply_translation([0, 0, 2.6])
    return trimesh.util.concatenate([ground, upper])


@pytest.mark.parametrize("upper_width", [8.0, 6.0])
def test_a_mesh_of_two_storeys_is_refused_naming_both_floors(tmp_path, upper_width):
    """The largest upward-facing area in the lower half was taken for the floor: the upper storey's when it was the
    larger, and the build table named no floor height."""
    path = tmp_path / "house.obj"
    _two_storeys(upper_width).export(path)
    if upper_width > 6:
        assert detect_floor_height(_two_storeys(upper_width)) == pytest.approx(2.6)   # what was built
    area = 8 * upper_width
    with pytest.raises(ValueError, match=rf"house\.obj: 2 floors a storey apart or more \(48\.0 m² at z = 0\.00 m, "
                                         rf"{area:.1f} m² at z = 2\.60 m, read z-up\).*Split the mesh per storey"):
        load_mesh_file(path)


@pytest.mark.parametrize("make", [lambda: _room(8, 6, 2.5, furniture=True), _flat, lambda: _flat(ceiling=False),
                                  lambda: trimesh.util.concatenate([_room(8, 6, 4.5), _box([1, 0, 0], [3, 0.6, 2.1])])])
def test_one_storey_has_one_floor_level(make):
    """A ceiling slab's top (a roof: nothing above it), furniture tops and a 2.1 m wardrobe in a 4.5 m hall are no
    second storey."""
    from mjsocial.scenes.meshfile import floor_levels

    [(z, _)] = floor_levels(make())
    assert z == pytest.approx(0.0)


def test_a_storey_as_tall_as_one_in_feet_is_warned_of(tmp_path, caplog):
    """A flat in feet loaded without a word as a scene 3.3 times too large (its extent is building scale)."""
    metres, feet = tmp_path / "flat.obj", tmp_path / "flat_ft.obj"
    _flat().export(metres)
    _flat().apply_scale(1 / 0.3048).export(feet)
    with caplog.at_level("WARNING", logger="mjsocial.scenes.meshfile"):
        load_mesh_file(metres)
        assert not caplog.text
        load_mesh_file(feet)
    assert re.search(r"flat_ft\.obj: it rises 8\.9 m above its floor, one storey \(\d+ m² of floor\): is it in feet\?",
                     caplog.text), caplog.text
