"""The asset pipeline end to end on a tiny scene: decomposition, quality, cache, MJCF."""

import dataclasses

import mujoco
import numpy as np
import pytest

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
