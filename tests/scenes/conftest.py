"""Fixtures for the scene-source tests."""

import pytest

from mjsocial.constants import AREA_CLASSES
from mjsocial.scenes import generate_apartment

SEEDS = (0, 1, 2, 3)


@pytest.fixture(scope="session")
def apartments():
    """{(area_class, seed): SceneMesh} for every class and SEEDS, without scan noise."""
    return {(c, s): generate_apartment(s, c) for c in AREA_CLASSES for s in SEEDS}

