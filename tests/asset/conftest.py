"""A tiny two-room scene (8 m x 5 m, one 1 m doorway, a table) built from boxes, and its asset."""

import numpy as np
import pytest
import trimesh

from mjsocial.asset.scene_asset import build_scene_asset
from mjsocial.scenes.types import Doorway, SceneMesh


def _box(lo, hi):
    return trimesh.creation.box(bounds=[lo, hi])


def two_rooms() -> SceneMesh:
    h = 2.5
    parts = [_box([0, 0, 0], [8, 0.2, h]), _box([0, 4.8, 0], [8, 5, h]), _box([0, 0, 0], [0.2, 5, h]),
             _box([7.8, 0, 0], [8, 5, h]), _box([3.95, 0, 0], [4.05, 2.0, h]), _box([3.95, 3.0, 0], [4.05, 5, h]),
             _box([1, 3.5, 0], [2.5, 4.5, 0.75])]
    floor = _box([0, 0, -0.05], [8, 5, 0])
    return SceneMesh(name="two_rooms", mesh=trimesh.util.concatenate([floor] + parts), solid_parts=parts,
                     doorways=[Doorway(np.array([4.0, 2.5]), np.array([1.0, 0.0]), 1.0)],
                     floor_area=7.6 * 4.6, source={"generator": "test", "name": "two_rooms"})


@pytest.fixture(scope="session")
def make_two_rooms():
    return two_rooms


@pytest.fixture(scope="session")
def two_rooms_cache(tmp_path_factory):
    return tmp_path_factory.mktemp("cache")


@pytest.fixture(scope="session")
def two_rooms_asset(two_rooms_cache):
    return build_scene_asset(two_rooms(), cache_dir=two_rooms_cache, workers=1)
