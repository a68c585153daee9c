"""Fixtures for the scene-source tests; makes `scene_geometry.py` importable under importlib mode."""

import os
import sys

import pytest

from mjsocial.constants import AREA_CLASSES
from mjsocial.scenes import generate_apartment

sys.path.insert(0, os.path.dirname(__file__))  # for `import scene_geometry`

SEEDS = (0, 1, 2, 3)


@pytest.fixture(scope="session")
def apartments():
    """{(area_class, seed): SceneMesh} for every class and SEEDS, without scan noise."""
    return {(c, s): generate_apartment(s, c) for c in AREA_CLASSES for s in SEEDS}

