"""The asset pipeline end to end on a tiny scene: decomposition, quality, cache, MJCF."""

import dataclasses
import json
from pathlib import Path

import mujoco
import numpy as np
import pytest
import trimesh

from mjsocial import constants
from mjsocial.asset import cache, decompose, quality
from mjsocial.asset.navmap import NavMap
from mjsocial.asset.scene_asset import AssetParams, SceneAsset, asset_key, build_scene_asset
from mjsocial.scenes.types import Doorway


def test_decomposition_keeps_the_doorway_and_the_floor(two_rooms_asset):
    q = two_rooms_asset.quality
    assert q["ok"], two_rooms_asset.info["quality_problems"]
    assert q["doorways_passable"] == 1
    assert q["stolen_floor"] < 0.03
    assert two_rooms_asset.navmap.num_components == 1
    # Walls and a table: at least one hull per wall box, all convex and inside the scene's bounds.
    assert len(two_rooms_asset.hulls) >= 7
    for v, _ in two_rooms_asset.hulls:
        assert v.min(axis=0)[2] >= -1e-6 and v.max(axis=0)[2] <= constants.STEP_HEIGHT + 2.0


def test_navmap_from_hulls_matches_the_rooms(two_rooms_asset):
    nm = two_rooms_asset.navmap
    assert nm.resolution <= 0.05
    # Free floor inside each room, the table blocked, the walls blocked, the doorway crossable.
    assert nm.is_navigable([2.0, 1.5]) and nm.is_navigable([6.0, 2.5])
    assert not nm.is_navigable([1.75, 4.0])
    assert not nm.is_navigable([4.0, 1.0])
    assert nm.geodesic_distance([3.0, 2.5], [5.0, 2.5]) == pytest.approx(2.0, abs=0.05)
    # The room interiors are 7.6 x 4.6 m minus a 0.1 m wall and a 1.5 x 1 m table.
    assert nm.free_area == pytest.approx(7.6 * 4.6 - 0.1 * 3.6 - 1.5, rel=0.05)


def test_quality_detects_a_closed_doorway_and_a_split():
    free = np.ones((60, 100), bool)
    free[:, 48:52] = False
    free[25:35, 48:52] = True            # a 0.5 m gap: open for the original...
    original = NavMap(free, (0, 0), 0.05, 0.1)
    closed = free.copy()
    closed[25:35, 48:52] = False         # ...closed by the "hulls"
    decomposed = NavMap(closed, (0, 0), 0.05, 0.1)
    door = Doorway(np.array([2.5, 1.5]), np.array([1.0, 0.0]), 0.5)
    assert quality.doorway_passable(original, door)
    assert not quality.doorway_passable(decomposed, door)
    q = quality.measure(original, decomposed, [door], max_stolen_floor=0.03)
    assert not q.ok and q.blocked_doorways == [0] and q.split_components == 1
    assert any("doorways [0]" in p for p in q.problems())



def test_a_doorway_reached_only_by_a_long_detour_is_not_passable():
    """A wall with two 0.5 m gaps; the hulls close the second: its doorway counts as blocked even though
    the rooms stay connected through the first gap, 2 m away (the detour limit)."""
    free = np.ones((60, 100), bool)
    free[:, 48:52] = False
    free[10:20, 48:52] = True
    free[40:50, 48:52] = True
    closed = free.copy()
    closed[40:50, 48:52] = False
    door = Doorway(np.array([2.5, 2.25]), np.array([1.0, 0.0]), 0.5)
    assert quality.doorway_passable(NavMap(free, (0, 0), 0.05, 0.1), door)
    decomposed = NavMap(closed, (0, 0), 0.05, 0.1)
    assert decomposed.num_components == 1 and not quality.doorway_passable(decomposed, door)


def test_a_room_the_hulls_fill_entirely_counts_as_split_off():
    free = np.zeros((40, 100), bool)
    free[5:35, 5:45] = True
    free[5:35, 55:95] = True
    gone = free.copy()
    gone[:, 50:] = False
    assert quality.split_components(NavMap(free, (0, 0), 0.05, 0.1), NavMap(gone, (0, 0), 0.05, 0.1)) == 1


def test_a_floor_wound_downwards_is_still_floor():
    """occupancy.floor_cells takes horizontal faces of either winding (scans often point floors down)."""
    from mjsocial.asset import occupancy

    vertices = np.array([[0, 0, 0], [2, 0, 0], [2, 1, 0], [0, 1, 0]], float)
    faces = np.array([[0, 1, 2], [0, 2, 3]])
    grid = occupancy.Grid.covering([0, 0], [2, 1], 0.05)
    x, y = grid.centres(0, grid.shape[0], 0, grid.shape[1])
    inside = (x > 0) & (x < 2) & (y > 0) & (y < 1)
    for wound in (faces, faces[:, ::-1]):
        floor = occupancy.floor_cells(vertices, wound, grid, 0.0, 0.05, 0.0)
        assert inside.sum() == 800 and floor[inside].all()

def test_failed_quality_is_retried_finer_and_reported(tmp_path, make_two_rooms):
    params = AssetParams(max_stolen_floor=1e-6, max_retries=1)
    asset = build_scene_asset(make_two_rooms(), params, cache_dir=tmp_path, workers=1)
    attempts = asset.info["attempts"]
    assert len(attempts) == 2
    assert attempts[1]["params"]["threshold"] < attempts[0]["params"]["threshold"]
    # The finer CoACD parameters are part of each piece's cache key: the retry reuses no piece's hulls.
    assert attempts[0]["decomposed"] == attempts[0]["pieces"]
    assert attempts[1]["cached"] == 0 and attempts[1]["decomposed"] == attempts[1]["pieces"]
    assert not asset.quality["ok"]
    assert "steal" in asset.info["quality_problems"][0]


def test_cache_hit_is_identical(two_rooms_asset, two_rooms_cache, make_two_rooms):
    again = build_scene_asset(make_two_rooms(), cache_dir=two_rooms_cache)
    assert again.info.get("from_cache")
    assert len(again.hulls) == len(two_rooms_asset.hulls)
    for (va, fa), (vb, fb) in zip(again.hulls, two_rooms_asset.hulls):
        assert np.array_equal(va, vb) and np.array_equal(fa, fb)
    assert np.array_equal(again.navmap.free, two_rooms_asset.navmap.free)


def test_decomposition_is_deterministic(two_rooms_asset, tmp_path, make_two_rooms):
    fresh = build_scene_asset(make_two_rooms(), cache_dir=tmp_path, workers=2)
    assert not fresh.info.get("from_cache")
    for (va, fa), (vb, fb) in zip(fresh.hulls, two_rooms_asset.hulls):
        assert np.array_equal(va, vb) and np.array_equal(fa, fb)


def test_corrupted_cache_entries_are_rebuilt(tmp_path, make_two_rooms):
    asset = build_scene_asset(make_two_rooms(), cache_dir=tmp_path, workers=1)
    entry = tmp_path / "scenes" / asset.info["key"]
    hulls_file = entry / "hulls.npz"
    hulls_file.write_bytes(hulls_file.read_bytes()[:100])           # truncated
    part = sorted((tmp_path / "parts").iterdir())[0]
    part.write_bytes(part.read_bytes()[:-10] + b"0123456789")       # bytes flipped at the end
    with pytest.raises(ValueError, match="hulls.npz"):
        SceneAsset.load(entry)
    rebuilt = build_scene_asset(make_two_rooms(), cache_dir=tmp_path, workers=1)
    assert not rebuilt.info.get("from_cache")
    assert rebuilt.info["attempts"][0]["decomposed"] == 1            # only the corrupt piece re-ran
    assert SceneAsset.load(entry).info["num_hulls"] == asset.info["num_hulls"]


def test_stale_entries_are_not_reused(make_two_rooms):
    base = asset_key(make_two_rooms(), AssetParams())
    finer = AssetParams(decomposition=dataclasses.replace(decompose.DecompositionParams(), threshold=0.04))
    assert asset_key(make_two_rooms(), finer) != base
    moved = make_two_rooms()
    moved.mesh.vertices[0] += 0.01
    assert asset_key(moved, AssetParams()) != base
    # The doorways are checked and retried on, the floor area sets the area class: both are content.
    assert asset_key(dataclasses.replace(make_two_rooms(), doorways=[]), AssetParams()) != base
    assert asset_key(dataclasses.replace(make_two_rooms(), floor_area=95.0), AssetParams()) != base
    assert asset_key(dataclasses.replace(make_two_rooms(), name="other", source={"file": "x"}), AssetParams()) == base


def test_cache_hit_takes_the_requesting_scenes_name_and_source(two_rooms_cache, make_two_rooms):
    copy = dataclasses.replace(make_two_rooms(), name="copy_of_two_rooms", source={"file": "copy.obj"})
    again = build_scene_asset(copy, cache_dir=two_rooms_cache)
    assert again.info.get("from_cache")
    assert again.name == "copy_of_two_rooms" and again.info["source"] == {"file": "copy.obj"}


def test_cache_arrays_round_trip_and_detect_edits(tmp_path):
    path = tmp_path / "a.npz"
    cache.save_arrays(path, {"x": np.arange(5.0)})
    assert np.array_equal(cache.load_arrays(path)["x"], np.arange(5.0))
    assert cache.load_arrays(tmp_path / "missing.npz") is None
    path.write_bytes(b"not a zip")
    assert cache.load_arrays(path) is None


def test_any_damaged_byte_makes_a_cache_miss_not_a_crash(tmp_path):
    """One byte of a zip's central directory or an .npy header used to raise NotImplementedError or
    tokenize.TokenError out of the build; a cache file that cannot be read is a miss, rebuilt."""
    path = tmp_path / "a.npz"
    cache.save_arrays(path, {"vertices": np.arange(12.0).reshape(4, 3), "faces": np.zeros((2, 3), np.int32)})
    good = path.read_bytes()
    damaged = {"compression method": good.index(b"PK\x01\x02") + 10, "npy header": good.index(b"{'descr'") + 1}
    for what, at in damaged.items():
        for value in {241, ord("("), 0} - {good[at]}:
            edited = bytearray(good)
            edited[at] = value
            path.write_bytes(bytes(edited))
            assert cache.load_arrays(path) is None, (what, value)
    rng = np.random.default_rng(0)
    for at in rng.choice(len(good), size=200, replace=False):   # anywhere else: a miss or the same arrays
        edited = bytearray(good)
        edited[at] ^= 0xFF
        path.write_bytes(bytes(edited))
        loaded = cache.load_arrays(path)
        assert loaded is None or np.array_equal(loaded["vertices"], np.arange(12.0).reshape(4, 3))


def test_mjcf_collides_with_hulls_and_renders_the_mesh(two_rooms_asset):
    spec = two_rooms_asset.spec()
    model = spec.compile()
    floor = model.geom("floor")
    assert floor.type == mujoco.mjtGeom.mjGEOM_BOX
    assert model.geom_pos[floor.id][2] + model.geom_size[floor.id][2] == pytest.approx(two_rooms_asset.floor_height)
    hull_ids = [i for i in range(model.ngeom) if model.geom(i).name.startswith("hull_")]
    assert len(hull_ids) == len(two_rooms_asset.hulls)
    assert all(model.geom_group[i] == constants.GROUP_COLLISION and model.geom_contype[i] for i in hull_ids)
    vis = model.geom("scene_visual")
    assert model.geom_contype[vis.id] == 0 and model.geom_conaffinity[vis.id] == 0
    assert model.geom_group[vis.id] == constants.GROUP_SCENE_VISUAL
    assert model.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    # A ball dropped on a wall top rests on the hull (collision works), one in a room rests on the floor.
    spec = two_rooms_asset.spec()
    for name, pos in (("on_wall", [4.0, 4.0, 2.3]), ("in_room", [2.0, 1.0, 0.5])):
        body = spec.worldbody.add_body(name=name, pos=pos)
        body.add_freejoint()
        body.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.1, 0, 0], mass=1.0)
    model = spec.compile()
    data = mujoco.MjData(model)
    for _ in range(round(3.0 / model.opt.timestep)):                           # 3 s
        mujoco.mj_step(model, data)
    assert data.body("on_wall").xpos[2] == pytest.approx(2.0 + 0.1, abs=0.01)    # collision_top crops at 2 m
    assert data.body("in_room").xpos[2] == pytest.approx(0.1, abs=0.01)


def test_save_load_round_trip(two_rooms_asset, tmp_path):
    two_rooms_asset.save(tmp_path / "s")
    back = SceneAsset.load(tmp_path / "s")
    assert back.name == "two_rooms" and back.area_class == "small"
    assert np.array_equal(back.navmap.navigable, two_rooms_asset.navmap.navigable)
    assert back.doorways[0].width == 1.0
    (tmp_path / "s" / "scene.json").write_text("{")
    with pytest.raises(FileNotFoundError, match="scene.json"):
        SceneAsset.load(tmp_path / "s")


def test_an_edited_array_in_a_valid_zip_fails_its_digest(tmp_path):
    """An entry rewritten as a well-formed npz whose payload no longer matches its digest is rejected."""
    path = tmp_path / "a.npz"
    cache.save_arrays(path, {"x": np.arange(5.0), "y": np.ones((2, 3), np.int32)})
    with np.load(path) as f:
        stored = {k: f[k] for k in f.files}
    stored["x"] = stored["x"] + 1.0                   # same dtype and shape, other values
    np.savez(path, **stored)
    assert cache.load_arrays(path) is None
    stored["x"] = np.arange(5.0).reshape(5, 1)        # same bytes, another shape
    np.savez(path, **stored)
    assert cache.load_arrays(path) is None
    hulls = [(np.eye(3), np.array([[0, 1, 2]], np.int32))]
    cache.save_hulls(tmp_path / "h.npz", hulls)
    with np.load(tmp_path / "h.npz") as f:
        stored = {k: f[k] for k in f.files}
    stored["vertices"] = stored["vertices"] * 2.0
    np.savez(tmp_path / "h.npz", **stored)
    assert cache.load_hulls(tmp_path / "h.npz") is None


def test_an_edited_scene_json_fails_its_digest(two_rooms_asset, tmp_path):
    directory = two_rooms_asset.save(tmp_path / "s")
    wrapper = json.loads((directory / "scene.json").read_text())
    assert cache.load_json(directory / "scene.json") == wrapper["content"]
    wrapper["content"]["floor_height"] = 0.5           # valid JSON, the old sha256 kept
    (directory / "scene.json").write_text(json.dumps(wrapper))
    assert cache.load_json(directory / "scene.json") is None
    with pytest.raises(FileNotFoundError, match="scene.json"):
        SceneAsset.load(directory)


def test_a_file_swapped_for_another_valid_one_is_refused(two_rooms_asset, tmp_path):
    """navmap.npz replaced by a well-formed one of other content (its own digest correct): scene.json's
    checksum of the file no longer matches, and the load names the file."""
    directory = two_rooms_asset.save(tmp_path / "s")
    nm = two_rooms_asset.navmap
    cache.save_arrays(directory / "navmap.npz", {"free": ~nm.free, "origin": nm.origin,
                                                 "resolution": np.array(nm.resolution),
                                                 "robot_radius": np.array(nm.robot_radius)})
    assert cache.load_arrays(directory / "navmap.npz") is not None
    with pytest.raises(ValueError, match="navmap.npz"):
        SceneAsset.load(directory)


def test_another_format_version_is_refused(two_rooms_asset, tmp_path):
    directory = two_rooms_asset.save(tmp_path / "s")
    meta = cache.load_json(directory / "scene.json")
    meta["format_version"] = meta["format_version"] + 1
    cache.save_json(directory / "scene.json", meta)
    with pytest.raises(ValueError, match="format_version"):
        SceneAsset.load(directory)


def test_asset_key_covers_floor_height_scan_like_and_solid_parts(make_two_rooms):
    base = asset_key(make_two_rooms(), AssetParams())
    assert asset_key(dataclasses.replace(make_two_rooms(), floor_height=0.1), AssetParams()) != base
    assert asset_key(dataclasses.replace(make_two_rooms(), scan_like=True), AssetParams()) != base
    # The solids are what a procedural scene decomposes: moving one (the visual mesh unchanged) is new content.
    moved = make_two_rooms()
    moved.solid_parts[-1].vertices[:, 0] += 0.5
    assert asset_key(moved, AssetParams()) != base


def test_piece_key_covers_every_coacd_parameter():
    v, f = np.eye(3), np.array([[0, 1, 2]])
    params = decompose.DecompositionParams()
    base = decompose.piece_key(v, f, params.coacd_kwargs(False))
    assert decompose.piece_key(v, f, params.coacd_kwargs(True)) != base
    assert decompose.piece_key(v, f, params.finer().coacd_kwargs(False)) != base
    for name in ("threshold", "resolution", "mcts_nodes", "mcts_iterations", "mcts_max_depth", "max_ch_vertex",
                 "seed", "preprocess_resolution"):
        changed = dataclasses.replace(params, **{name: getattr(params, name) * 2 + 1})
        assert decompose.piece_key(v, f, changed.coacd_kwargs(False)) != base, name


def _wall_scene(length=9.0):
    """A 1 m deep floor strip and a ``length`` m long, 3 m tall wall box standing on it."""
    floor = trimesh.creation.box(bounds=[[-0.5, -0.5, -0.05], [length + 0.5, 1.5, 0.0]])
    wall = trimesh.creation.box(bounds=[[0.0, 0.4, 0.0], [length, 0.6, 3.0]])
    return trimesh.util.concatenate([floor, wall]), wall


def test_surface_pieces_drop_the_floor_crop_at_the_collision_top_and_tile():
    mesh, _ = _wall_scene()
    params = decompose.DecompositionParams()           # tile 4 m, collision top 2 m, floor layer 3 cm
    pieces = decompose.surface_pieces(mesh, 0.0, params)
    assert pieces
    lo = np.min([v.min(axis=0) for v, _ in pieces], axis=0)
    hi = np.max([v.max(axis=0) for v, _ in pieces], axis=0)
    # The wall from the floor up to 2 m along its whole length; nothing of the floor strip.
    np.testing.assert_allclose([lo[0], hi[0], lo[1], hi[1]], [0.0, 9.0, 0.4, 0.6], atol=1e-9)
    assert lo[2] == pytest.approx(0.0) and hi[2] == pytest.approx(2.0)
    for v, f in pieces:
        assert np.all(v[f][..., 2].max(axis=1) > 0.03)  # no floor-layer face
        extent = v.max(axis=0) - v.min(axis=0)
        assert extent[0] <= 4.0 + 1e-9 and extent[1] <= 4.0 + 1e-9
    assert len(pieces) == 3                             # ceil(9 / 4) tiles along the wall


def test_solid_pieces_crop_and_tile():
    _, wall = _wall_scene()
    pieces = decompose.solid_pieces([wall], 0.0, decompose.DecompositionParams())
    assert len(pieces) == 3
    for v, _ in pieces:
        extent = v.max(axis=0) - v.min(axis=0)
        assert extent[0] <= 4.0 + 1e-6 and v[:, 2].max() == pytest.approx(2.0, abs=1e-6)
    assert sum(trimesh.Trimesh(v, f).volume for v, f in pieces) == pytest.approx(9.0 * 0.2 * 2.0, rel=1e-5)


def test_floor_box_covers_the_scene(two_rooms_asset):
    """The floor box spans at least the scene's 8 m x 5 m footprint (and at most a few cells more)."""
    model = two_rooms_asset.spec(visual=False).compile()
    floor = model.geom("floor")
    pos, size = model.geom_pos[floor.id], model.geom_size[floor.id]
    for axis, extent in ((0, 8.0), (1, 5.0)):
        lo, hi = pos[axis] - size[axis], pos[axis] + size[axis]
        assert lo <= 0.0 and hi >= extent, (axis, lo, hi)
        assert lo >= -0.5 and hi <= extent + 0.5, (axis, lo, hi)


def test_collision_bits_follow_the_robot_collision_table(two_rooms_asset):
    """Floor and hulls have contype = conaffinity = 1 (mjsocial.robot.model's table): a robot-like body
    (contype 1, conaffinity 3) touches a wall, a body with a human's bits (contype 2, conaffinity 0) does not
    (free bodies: MuJoCo never collides mocap bodies with the static world, whatever the bits)."""
    spec = two_rooms_asset.spec(visual=False)
    for name, y, (ct, ca) in (("robot_like", 3.5, (1, 3)), ("human_like", 4.5, (2, 0))):
        body = spec.worldbody.add_body(name=name, pos=[4.0, y, 1.0])   # inside the middle wall
        body.add_freejoint()
        body.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_CAPSULE, size=[0.3, 0.5, 0], contype=ct,
                      conaffinity=ca)
    model = spec.compile()
    for i in range(model.ngeom):
        name = model.geom(i).name
        if name == "floor" or name.startswith("hull_"):
            assert (model.geom_contype[i], model.geom_conaffinity[i]) == (1, 1), name
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    pairs = [{model.geom(c.geom1).name, model.geom(c.geom2).name} for c in data.contact[:data.ncon]]
    scene = lambda names: any(n == "floor" or n.startswith("hull_") for n in names)
    assert any("robot_like" in p and scene(p) for p in pairs)
    assert not any("human_like" in p and scene(p) for p in pairs)


def test_occupancy_band_is_measured_from_the_floor_height(two_rooms_asset, make_two_rooms):
    """The same rooms 2 m higher up (floor at z = 2): the table (0.75 m tall) still blocks, the rooms are free."""
    from mjsocial.asset import scene_asset

    up = np.array([0.0, 0.0, 2.0])
    scene = make_two_rooms()
    raised = dataclasses.replace(scene, mesh=scene.mesh.copy().apply_translation(up), floor_height=2.0)
    hulls = [(v + up, f) for v, f in two_rooms_asset.hulls]
    params = AssetParams()
    grid = scene_asset._grid(raised.mesh, params.navmap_resolution)
    floor = np.ones(grid.shape, bool)
    for nm in (scene_asset.hull_navmap(hulls, raised, params, grid, floor),
               scene_asset.original_navmap(raised, params, grid, floor)):
        assert nm.is_navigable([2.0, 1.5]) and nm.is_navigable([6.0, 2.5])
        assert not nm.is_navigable([1.75, 4.0]) and not nm.is_navigable([4.0, 1.0])


SHIPPED = Path(__file__).resolve().parents[2] / "assets" / "splits"


def test_shipped_scene_seeds_are_the_split_bases_plus_the_index():
    """train, val and test draw scenes from disjoint seed ranges (0, 1e6, 2e6 + index), as the shipped
    scenes record in their source."""
    from mjsocial import dataset

    bases = {"train": 0, "val": 1_000_000, "test": 2_000_000}
    dirs = sorted((SHIPPED / "scenes").iterdir())
    assert len(dirs) == 9
    for d in dirs:
        split, index, _ = d.name.split("-")
        seed = json.loads((d / "scene.json").read_text())["content"]["info"]["source"]["seed"]
        assert seed == bases[split] + int(index) == dataset.scene_seed(split, int(index)), d.name
    ranges = [(dataset.scene_seed(s, 0), dataset.scene_seed(s, 999_999)) for s in ("train", "val", "test")]
    assert all(a[1] < b[0] for a, b in zip(ranges, ranges[1:]))


def test_scene_summaries_of_the_shipped_scenes():
    """`scenes info`'s rows, against the figures in each scene.json read directly."""
    from mjsocial import dataset

    rows = {r["scene"]: r for r in dataset.read_summaries(SHIPPED)}
    assert len(rows) == 9
    for name, row in rows.items():
        info = json.loads((SHIPPED / "scenes" / name / "scene.json").read_text())["content"]["info"]
        q = info["quality"]
        area = info["floor_area"]
        assert row["stolen_floor_pct"] == round(100 * q["stolen_floor"], 2), name
        assert 0.0 < row["stolen_floor_pct"] <= 3.0, name      # within the 3 % limit, in percent
        assert row["doorways"] == f"{q['doorways_passable']}/{q['doorways_total']}", name
        assert row["area_m2"] == round(area, 1)
        assert row["class"] == ("small" if area < 40 else "medium" if area < 80 else "large") == name.split("-")[2]
        assert row["hulls"] == info["num_hulls"] and row["quality_ok"] is True


def test_an_unwritable_cache_is_refused_before_the_work(tmp_path, make_two_rooms):
    """A cache that cannot take the new entry used to fail after the whole decomposition."""
    in_the_way = tmp_path / "cache"
    in_the_way.write_text("a file where the cache directory should be")
    with pytest.raises(OSError, match=rf"cache directory {in_the_way} is not writable .*--cache-dir"):
        build_scene_asset(make_two_rooms(), cache_dir=in_the_way)


def test_an_interrupted_decomposition_keeps_the_pieces_it_finished(tmp_path, make_two_rooms, monkeypatch):
    """Pieces used to be cached only once all were done: a Ctrl-C threw the finished ones away."""
    real, calls = decompose._run_coacd, []

    def interrupted_at_the_third(*args):
        calls.append(1)
        if len(calls) == 3:
            raise KeyboardInterrupt
        return real(*args)

    monkeypatch.setattr(decompose, "_run_coacd", interrupted_at_the_third)
    with pytest.raises(KeyboardInterrupt):
        build_scene_asset(make_two_rooms(), cache_dir=tmp_path, workers=1)
    assert len(list((tmp_path / "parts").glob("*.npz"))) == 2
    monkeypatch.setattr(decompose, "_run_coacd", real)
    asset = build_scene_asset(make_two_rooms(), cache_dir=tmp_path, workers=1)
    assert asset.info["attempts"][0]["cached"] == 2
    assert asset.info["attempts"][0]["decomposed"] == asset.info["attempts"][0]["pieces"] - 2


def test_the_shipped_scene_xml_files_are_what_their_assets_write():
    """`scene.xml` is an export for users to open in MuJoCo; after a change to the MJCF (e.g. the drawing
    quality) the shipped ones went stale: rewrite them with `dataset.save_asset` (or rebuild the split)."""
    from mjsocial.suite.scenes import DEFAULT_DATA_DIR

    scenes = sorted((DEFAULT_DATA_DIR / "scenes").iterdir())
    assert scenes
    for directory in scenes:
        assert (directory / "scene.xml").read_text() == SceneAsset.load(directory).spec().to_xml(), directory.name


def test_no_visual_face_lies_in_the_floor_box_s_top():
    """Drawn in one plane, the visual mesh's floor faces z-fought with the floor box: every RGB frame's floor
    was striped (159 such faces in val-001-medium). The box draws the floor there, at the same depth."""
    from mjsocial.suite.scenes import DEFAULT_DATA_DIR

    asset = SceneAsset.load(DEFAULT_DATA_DIR / "scenes" / "val-001-medium")
    model = asset.spec().compile()
    mesh = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_MESH, "scene_visual")
    start, count = model.mesh_faceadr[mesh], model.mesh_facenum[mesh]
    faces = model.mesh_face[start:start + count] + model.mesh_vertadr[mesh]
    heights = model.mesh_vert[faces][..., 2]   # the mesh is in the world frame (a world-body geom at the origin)
    assert count > 0 and not np.all(np.abs(heights - asset.floor_height) < 1e-4, axis=1).any()
    assert count < len(asset.visual_faces)   # the floor's faces were the ones left out
