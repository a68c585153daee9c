"""The mesh-file route on meshes no one here wrote (habitat-sim's test assets, shipped in assets/)."""

from pathlib import Path

import numpy as np
import pytest

from mjsocial.asset.scene_asset import build_scene_asset
from mjsocial.episodes import sample_episodes
from mjsocial.scenes import load_mesh_file

MESHES = Path(__file__).resolve().parents[2] / "assets" / "real-meshes"


@pytest.mark.slow
def test_simple_room_builds_with_its_floor_free_and_its_boxes_blocked(tmp_path):
    scene = load_mesh_file(MESHES / "simple_room.glb", up_axis="z")
    asset = build_scene_asset(scene, cache_dir=tmp_path)
    assert asset.quality["ok"], asset.info["quality_problems"]
    assert asset.quality["stolen_floor"] < 0.03
    assert asset.info["attempts"][0]["preprocess"]            # an open surface mesh: CoACD remeshes it
    nm = asset.navmap
    # A 10.5 x 10.8 m room: most of its floor is navigable, one connected region, the boxes are not.
    assert 80.0 < nm.navigable_area < 110.0
    largest = nm.largest_component()
    assert nm.component_areas()[largest] > 0.9 * nm.navigable_area
    episodes = sample_episodes(nm, "simple_room", asset.area_class, 5, seed=0, floor_height=asset.floor_height)
    assert len(episodes) == 5 and all(nm.is_navigable(e.goal_position[:2]) for e in episodes)
    model = asset.spec().compile()
    assert model.ngeom == len(asset.hulls) + 2                 # floor + hulls + the visual mesh


@pytest.mark.slow
def test_stage_floor_is_y_up_and_navigable(tmp_path):
    scene = load_mesh_file(MESHES / "stage_floor1.glb")        # glTF: Y-up, converted to Z-up
    asset = build_scene_asset(scene, cache_dir=tmp_path)
    assert asset.quality["ok"], asset.info["quality_problems"]
    assert asset.navmap.navigable_area > 150.0
    assert np.ptp(asset.visual_vertices[:, 2]) < 2.0            # a floor with low raised parts, lying flat


def test_a_single_object_has_no_floor_to_navigate_and_is_refused_before_decomposing(tmp_path):
    """It used to decompose for a minute, save a scene of 0 m² navigable (quality ok), and fail only when
    episodes were sampled, naming neither file nor scene."""
    scene = load_mesh_file(MESHES / "chair.glb")
    with pytest.raises(ValueError, match=r"scene 'chair' \(source .*chair.glb.*\): no floor where the robot "
                                         r"fits.*wrong up axis"):
        build_scene_asset(scene, cache_dir=tmp_path)
    assert not (tmp_path / "parts").exists() and not (tmp_path / "scenes").exists()
