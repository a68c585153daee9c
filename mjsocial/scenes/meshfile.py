"""Any mesh file trimesh reads (.glb / .gltf / .obj / .ply ...) as a scene mesh in the MuJoCo frame.

glTF is Y-up by its specification (so are Habitat's HM3D meshes); MuJoCo is Z-up. Both frames are
right-handed, and Habitat (x, y, z) maps to MuJoCo (x, -z, y): a +90 deg rotation about x.
"""

from __future__ import annotations

import hashlib
import logging
import pathlib

import numpy as np
import trimesh

from mjsocial.scenes.types import SceneMesh

log = logging.getLogger(__name__)

UP_AXES = ("auto", "y", "z")
_Y_UP_SUFFIXES = (".glb", ".gltf")
# Habitat / glTF (x, y, z) -> MuJoCo (x, -z, y).
Y_UP_TO_Z_UP = np.array([[1.0, 0.0, 0.0, 0.0],
                         [0.0, 0.0, -1.0, 0.0],
                         [0.0, 1.0, 0.0, 0.0],
                         [0.0, 0.0, 0.0, 1.0]])

FLOOR_MAX_TILT_COS = 0.985    # faces whose normal is within ~10 deg of +z count as horizontal
FLOOR_BIN = 0.02              # m, height bins of the upward-facing area histogram
FLOOR_SEARCH_SHARE = 0.5      # the floor is looked for in this lower share of the mesh's height
FLOOR_MIN_COVER = 0.10        # least floor area, as a share of the xy bounding box, to count as a floor
# The up axis the geometry says. A floor is the largest level surface in the lower half of the mesh along its up axis
# (`level_area`); read on its side, that surface is the largest wall. For a bare box room L x W x H (H up) the wrong
# reading's level area is to the right one's as W : H, and the right reading's to the wrong one's as H : W (the wall
# across the other axis against the floor): the ratio is the extent along the assumed up axis over the extent along the
# other. Measured (tests/scenes/test_meshfile.py `UP_AXIS_CASES`), other reading's area / assumed reading's, wrong way
# up: 5 x 4 x 2.5 m room 1.56-1.61 (with or without ceiling), 3 x 3 m open room with furniture 1.63, 8 x 6 m 2.45,
# 10 x 8 m flat 3.1, a floor-only scan unbounded, habitat-sim's simple_room.glb (a Z-up glTF) 30, stage_floor1.glb
# unbounded; right way up: rooms and flats 0.3-0.64, a 2 m wide corridor 1.23, a 1.5 m wide open-topped one 1.53, a
# 1.4 m closet 1.63. A corridor reads as well on its side (0.65-0.81 wrong way up) and passes either way.
UP_AXIS_MARGIN = 2.0          # this ratio or more: the other axis is up, whatever the extents
UP_AXIS_STOREY_MARGIN = 1.5   # this or more, if read the other way the mesh is MIN_STOREY_HEIGHT tall or more
# m, the least height of a storey (building codes ask 2.1-2.4 m of headroom): what tells a room read on its side
# (its true height, 2.5 m, across the other axis) from a corridor or closet narrower than 2/3 of its height
MIN_STOREY_HEIGHT = 2.0
# m, a single storey rising this far above its floor is as tall as a 2.4-3 m storey measured in feet (7.9-9.8),
# with a roof or a raised ceiling: a mesh in feet loads (its extent is building scale, unlike cm or mm) as a
# scene 3.3 times too large, its doors 3 m wide. Warned of, not refused: a hall can be this tall.
FEET_RISE = (6.5, 14.0)

MIN_VERTICES = 4              # distinct triangle corners; MuJoCo compiles no mesh with fewer
MIN_AREA = 1e-6               # m², total surface area: below a square millimetre there is no scene
# m, the most a scene may span along x, y or z: building scale. A mesh in the wrong unit lands past it (a
# 10 m flat in millimetres spans 10 000, a 3 m room in centimetres 300), before it asks for an absurd
# grid: at the navigability map's 5 cm cells (AssetParams.navmap_resolution) 200 m per side is already
# 4000 x 4000 = 16 M cells, each with up to 16 path-graph edges.
MAX_EXTENT = 200.0
#: m, the farthest a vertex may lie from the origin: MuJoCo stores meshes as 32-bit floats, 1 mm apart at
#: 10 km (at 1e6 m, georeferenced coordinates, 6 cm: the hulls collapsed and MuJoCo refused them only after
#: the decomposition, naming no offset). Nothing is recentred here: the episodes' coordinates are the mesh's.
MAX_OFFSET = 1e4


def mesh_scene_name(path) -> str:
    """The scene name `load_mesh_file` gives ``path`` by default: the file name up to its first dot, the rule
    by which episodes find their scene (`mjsocial.episodes.scene_name`: HM3D's ``TEEsavR23oF.basis.glb``
    is ``TEEsavR23oF``). With the stem instead, ``rooms.v2.obj`` was built as scene ``rooms.v2`` and then
    looked for as ``rooms``. ValueError for a name with nothing before its first dot."""
    from mjsocial.episodes.schema import scene_name

    name = scene_name(str(path))
    if not name:
        raise ValueError(f"mesh file {path}: its name has nothing before the first dot to name the scene by; "
                         f"rename it")
    return name


def load_mesh_file(path, up_axis: str = "auto", name: str | None = None) -> SceneMesh:
    """Load ``path`` as one Z-up triangle mesh, with the height of its floor.

    path:    a file trimesh can read; a scene is flattened with its node transforms applied.
    up_axis: "y" (rotate Y-up to Z-up), "z" (keep as is) or "auto": "y" for .glb/.gltf, else "z",
             checked against the geometry (`check_up_axis`): where the other axis clearly has more
             level area (a floor) than the assumed one, a ValueError names both areas and the up_axis
             to pass (nothing is rotated unasked). Some glTF files break the convention (habitat-sim's
             simple_room.glb is Z-up, as its stage config says), and Blender exports .obj Y-up by
             default. An explicit "y" or "z" is obeyed; where the geometry disagrees it is logged as a
             warning.
    name:    scene name; default the file name up to its first dot (`mesh_scene_name`).

    floor_height is the height of the largest upward-facing horizontal area in the lower half of the
    mesh (faces wound either way: `detect_floor_height`); a mesh with no such area covering
    FLOOR_MIN_COVER of its footprint (a single object) stands on its lowest point instead. A mesh with
    two floors or more a storey apart (`floor_levels`) is refused, naming their heights. Raises
    FileNotFoundError or ValueError naming the file: for NaN or infinite vertex coordinates (counted in
    the file as written, before trimesh's processing would drop them and their faces), fewer than
    MIN_VERTICES distinct corners, less than MIN_AREA of surface, no extent along x or y, or more than
    MAX_EXTENT metres along any axis (a unit mistake: the mesh must be in metres; nothing is rescaled).
    """
    path = pathlib.Path(path).expanduser().resolve()
    if up_axis not in UP_AXES:
        raise ValueError(f"up_axis must be one of {UP_AXES}, got {up_axis!r} (loading {path})")
    if not path.is_file():
        raise FileNotFoundError(f"mesh file not found: {path}")
    # trimesh's processing (merging duplicate vertices, on by default for most formats) also drops
    # non-finite vertices with their faces, silently: check the file as written first. Processing the
    # raw load afterwards would not match trimesh's own (its glTF loader never processes), so read twice.
    _check_finite(_read(path, process=False), path)
    mesh = _flatten(_read(path, process=True), path)
    y_up = up_axis == "y" or (up_axis == "auto" and path.suffix.lower() in _Y_UP_SUFFIXES)
    if y_up:
        mesh.apply_transform(Y_UP_TO_Z_UP)
    _check_geometry(mesh, path, "y" if y_up else "z")
    check_up_axis(mesh, path, "y" if y_up else "z", given=up_axis != "auto")
    levels = floor_levels(mesh)
    if len(levels) > 1:   # the largest in the lower half was taken, silently: an upper storey as often as not
        found = ", ".join(f"{area:.1f} m² at z = {z:.2f} m" for z, area in levels)
        raise ValueError(f"mesh file {path}: {len(levels)} floors a storey apart or more ({found}, read "
                         f"{'y' if y_up else 'z'}-up): a scene has one floor. Split the mesh per storey (cut it at "
                         f"a height between two floors, e.g. in Blender) and build each file as a scene; if it has "
                         f"one storey, these are walls read as floors: pass --up-axis {'z' if y_up else 'y'}")
    floor_height = detect_floor_height(mesh)
    rise = float(mesh.bounds[1, 2]) - floor_height
    if len(levels) == 1 and FEET_RISE[0] <= rise <= FEET_RISE[1]:   # one storey, as tall as one measured in feet
        log.warning("mesh file %s: it rises %.1f m above its floor, one storey (%s): is it in feet? A storey of "
                    "2.4-3 m is 8-10 ft; mjsocial reads metres, so scale the mesh by 0.3048 if it is (a hall this "
                    "tall is fine as it is)", path, rise, f"{levels[0][1]:.0f} m² of floor")
    return SceneMesh(
        name=name or mesh_scene_name(path), mesh=mesh, floor_height=floor_height,
        solid_parts=None, doorways=[], floor_area=None, scan_like=not mesh.is_watertight,
        source={"generator": "file", "path": str(path), "sha256": _sha256(path)})


def level_area(mesh: trimesh.Trimesh, axis: int, sign: float = 1.0) -> float:
    """m², the largest area of faces perpendicular to ``axis`` (0, 1, 2: x, y, z; normals within ~10 deg of
    it, facing either way) at one level (`FLOOR_BIN` bins, a bin either side) in the lower
    `FLOOR_SEARCH_SHARE` of the mesh along ``sign`` times ``axis``: the floor if that is up, else the largest
    wall."""
    along = np.abs(mesh.face_normals[:, axis]) > FLOOR_MAX_TILT_COS
    centres = sign * mesh.triangles_center[:, axis]
    lo, hi = np.sort(sign * mesh.bounds[:, axis])
    level = along & (centres <= lo + FLOOR_SEARCH_SHARE * (hi - lo))
    if not level.any():
        return 0.0
    bins = np.maximum(np.floor((centres[level] - lo) / FLOOR_BIN).astype(np.int64), 0)
    areas = np.bincount(bins, weights=mesh.area_faces[level])
    best = int(np.argmax(areas))
    return float(areas[max(best - 1, 0):best + 2].sum())


def check_up_axis(mesh: trimesh.Trimesh, path: pathlib.Path, up_axis: str, given: bool) -> None:
    """Compare the up axis ``mesh`` was read with (``up_axis``, "y" or "z" of the file; ``mesh`` is Z-up now)
    with its geometry, by `level_area`: the other axis is the up axis the geometry says when its level area
    would count as a floor (`FLOOR_MIN_COVER` of the footprint across it) and is `UP_AXIS_MARGIN` times this
    one's, or `UP_AXIS_STOREY_MARGIN` times with the mesh `MIN_STOREY_HEIGHT` tall or more along it (a room
    no deeper than that ratio times its height cannot be told from its walls, and passes). Then a ValueError
    naming ``path``, both areas and the up_axis to pass; or, for an up axis the user ``given``, a logged
    warning: theirs is obeyed."""
    other = "z" if up_axis == "y" else "y"
    # Read y-up, the file's z is -y now (Y_UP_TO_Z_UP); read z-up, its y is y.
    area, other_area = level_area(mesh, 2), level_area(mesh, 1, -1.0 if up_axis == "y" else 1.0)
    x, height, depth = mesh.extents     # read the other way up, its height is along y
    ratio = other_area / area if area > 0 else np.inf
    clear = ratio >= UP_AXIS_MARGIN or (ratio >= UP_AXIS_STOREY_MARGIN and height >= MIN_STOREY_HEIGHT)
    if not (clear and other_area >= FLOOR_MIN_COVER * x * depth):
        return
    measured = (f"its largest level surface in its lower half is {area:.1f} m² read {up_axis}-up and "
                f"{other_area:.1f} m² ({ratio:.2f} times that) read {other}-up")
    if given:
        log.warning("mesh file %s: read %s-up as asked, but %s: it looks %s-up (--up-axis %s)",
                    path, up_axis, measured, other, other)
        return
    raise ValueError(f"mesh file {path}: {measured} (a floor is the largest; read the wrong way up, it is a wall), "
                     f"so it looks {other}-up, not {up_axis}-up as assumed for {path.suffix or 'its'} files: pass "
                     f"--up-axis {other} (up_axis={other!r}); --up-axis {up_axis} reads it {up_axis}-up anyway")


def _read(path: pathlib.Path, process: bool):
    try:
        return trimesh.load(str(path), process=process)
    except Exception as err:   # trimesh raises many types for unknown or corrupt formats
        raise ValueError(f"cannot read mesh file {path}: {type(err).__name__}: {err}") from err


def _check_finite(loaded, path: pathlib.Path) -> None:
    """ValueError naming ``path`` if any triangle mesh in ``loaded`` has a NaN or infinite vertex."""
    geoms = loaded.geometry.values() if isinstance(loaded, trimesh.Scene) else [loaded]
    vertices = [np.asarray(g.vertices) for g in geoms if isinstance(g, trimesh.Trimesh)]
    bad = sum(int((~np.isfinite(v)).any(axis=1).sum()) for v in vertices)
    if bad:
        raise ValueError(f"mesh file {path}: {bad} of {sum(map(len, vertices))} vertices are not finite "
                         f"(NaN or infinite coordinates); fix or remove them")


def _check_geometry(mesh: trimesh.Trimesh, path: pathlib.Path, up_axis: str) -> None:
    """ValueError naming ``path`` if the Z-up ``mesh`` is degenerate or not plausibly in metres."""
    vertices = np.asarray(mesh.vertices)
    if not np.isfinite(vertices).all():    # the file's vertices were finite: a node transform is not
        raise ValueError(f"mesh file {path}: its scene's node transforms make vertices non-finite")
    used = np.zeros(len(vertices), bool)
    used[np.asarray(mesh.faces).ravel()] = True
    corners = _distinct_rows(vertices[used], MIN_VERTICES)
    if corners < MIN_VERTICES:
        raise ValueError(f"mesh file {path}: its triangles have {corners} distinct corners; a scene needs "
                         f"at least {MIN_VERTICES}")
    extent = mesh.bounds[1] - mesh.bounds[0]
    sides = " x ".join(f"{e:.6g}" for e in extent)
    if (extent > MAX_EXTENT).any():
        raise ValueError(f"mesh file {path} spans {sides} m (x, y, z), more than the {MAX_EXTENT:g} m a "
                         f"scene may span per side: is it in millimetres or centimetres? Convert it to "
                         f"metres (scale by 0.001 or 0.01); it is not rescaled here")
    offset = float(np.abs(mesh.bounds).max())
    if offset > MAX_OFFSET:
        raise ValueError(f"mesh file {path} lies up to {offset:.6g} m from the origin, more than {MAX_OFFSET:g} m: "
                         f"32-bit mesh vertices lose millimetres out there; move it near the origin (subtract its "
                         f"centre, {', '.join(f'{c:.6g}' for c in mesh.bounds.mean(axis=0))})")
    if not mesh.area >= MIN_AREA:
        raise ValueError(f"mesh file {path}: its triangles have {mesh.area:.3g} m² of area in all "
                         f"(less than {MIN_AREA:g} m²): degenerate")
    if not (extent[:2] > 0).all():
        raise ValueError(f"mesh file {path} spans {sides} m (x, y, z, read {up_axis}-up): no horizontal "
                         f"extent; is the up axis right (--up-axis / up_axis)?")


def _distinct_rows(rows: np.ndarray, at_most: int) -> int:
    """How many distinct rows ``rows`` has, counted up to ``at_most`` (in ``at_most`` passes, no sort)."""
    n = 0
    while len(rows) and n < at_most:
        rows, n = rows[(rows != rows[0]).any(axis=1)], n + 1
    return n


def _flatten(loaded, path: pathlib.Path) -> trimesh.Trimesh:
    """One triangle mesh from what trimesh loaded; ValueError naming ``path`` if there is none."""
    if isinstance(loaded, trimesh.Scene):
        meshes = {k: g for k, g in loaded.geometry.items() if isinstance(g, trimesh.Trimesh)}
        if not meshes or not any(len(g.faces) for g in meshes.values()):
            raise ValueError(f"mesh file {path} has no triangles")
        loaded = loaded.to_geometry() if hasattr(loaded, "to_geometry") else loaded.dump(concatenate=True)
    if not isinstance(loaded, trimesh.Trimesh):
        raise ValueError(f"mesh file {path} holds no triangle mesh (got {type(loaded).__name__})")
    if len(loaded.faces) == 0:
        raise ValueError(f"mesh file {path} has no triangles")
    return loaded


def detect_floor_height(mesh: trimesh.Trimesh) -> float:
    """z (metres) of the floor of a Z-up ``mesh``; see ``load_mesh_file``.

    Faces wound the other way round are read as such: a closed mesh whose volume comes out negative is
    inside out (its floor faces "down", and a floor slab's underside "up": that underside was taken for the
    floor); an open one (a scan) whose upward faces cover no floor is tried with its downward ones.
    """
    height = _facing_up(mesh, _floor_facing)
    return float(mesh.bounds[0, 2]) if height is None else height


def _facing_up(mesh: trimesh.Trimesh, find):
    """``find(mesh, normal_z)`` with the faces' up read as `detect_floor_height` reads it: flipped for a closed
    mesh whose volume comes out negative, and for an open one, tried the other way round where the first
    finds nothing (None, or no level)."""
    normal_z = mesh.face_normals[:, 2]
    if mesh.is_watertight and mesh.volume < 0:
        normal_z = -normal_z
    found = find(mesh, normal_z)
    if found in (None, []) and not mesh.is_watertight:
        found = find(mesh, -normal_z)
    return found


def floor_levels(mesh: trimesh.Trimesh) -> list[tuple[float, float]]:
    """(z in m, area in m²) of every floor of a Z-up ``mesh``, by z: each an upward-facing horizontal area
    (faces wound as `detect_floor_height` reads them) covering `FLOOR_MIN_COVER` of the footprint at one
    height (`FLOOR_BIN`, a bin either side), with `MIN_STOREY_HEIGHT` of the mesh above it (a roof, the top
    of a ceiling slab, has none), and none larger within `MIN_STOREY_HEIGHT` (a bed, a table, a step: the
    same storey). A one-storey mesh has one floor, or none (a single object, a mesh less than
    MIN_STOREY_HEIGHT tall); a building one per storey."""
    return sorted(_facing_up(mesh, _levels_facing))


def _levels_facing(mesh: trimesh.Trimesh, normal_z: np.ndarray) -> list[tuple[float, float]]:
    centers, areas = mesh.triangles_center, mesh.area_faces
    zmin, zmax = mesh.bounds[:, 2]
    up = (normal_z > FLOOR_MAX_TILT_COS) & (centers[:, 2] <= zmax - MIN_STOREY_HEIGHT)
    if not up.any():
        return []
    extent = mesh.bounds[1, :2] - mesh.bounds[0, :2]
    z, a = centers[up, 2], areas[up]
    bins = np.maximum(np.floor((z - zmin) / FLOOR_BIN).astype(np.int64), 0)
    per_bin = np.bincount(bins, weights=a)
    level = np.convolve(per_bin, np.ones(3), mode="same")      # a floor on a bin edge falls into two bins
    apart = int(np.ceil(MIN_STOREY_HEIGHT / FLOOR_BIN))
    found = []
    while level.size and level.max() >= FLOOR_MIN_COVER * extent[0] * extent[1]:
        best = int(np.argmax(level))
        sel = np.abs(bins - best) <= 1
        found.append((float(np.average(z[sel], weights=a[sel])), float(a[sel].sum())))
        level[max(best - apart + 1, 0):best + apart] = 0.0
    return found


def _floor_facing(mesh: trimesh.Trimesh, normal_z: np.ndarray) -> float | None:
    """The height of the largest horizontal area facing +z (by ``normal_z``) in the lower part of ``mesh``,
    or None if there is none covering `FLOOR_MIN_COVER` of the footprint."""
    centers, areas = mesh.triangles_center, mesh.area_faces
    zmin, zmax = mesh.bounds[:, 2]
    top = zmin + FLOOR_SEARCH_SHARE * (zmax - zmin)
    up = (normal_z > FLOOR_MAX_TILT_COS) & (centers[:, 2] <= top)
    extent = mesh.bounds[1, :2] - mesh.bounds[0, :2]
    if not up.any():
        return None
    z, a = centers[up, 2], areas[up]
    # A triangle's centre can round to just below the mesh's lowest corner: clip, or bincount refuses it.
    bins = np.maximum(np.floor((z - zmin) / FLOOR_BIN).astype(np.int64), 0)
    best = int(np.argmax(np.bincount(bins, weights=a)))
    sel = np.abs(bins - best) <= 1              # a floor on a bin edge falls into two bins
    if a[sel].sum() < FLOOR_MIN_COVER * extent[0] * extent[1]:
        return None
    return float(np.average(z[sel], weights=a[sel]))


def _sha256(path: pathlib.Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()
