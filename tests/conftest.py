"""Fixtures shared across the test folders."""

import gzip
import json
import shutil

import pytest


@pytest.fixture
def split_with_a_shared_episode_id(tmp_path):
    """A copy of the shipped val split whose small and medium scenes' first episodes are both episode "0";
    returns its data directory."""
    from mjsocial.suite.scenes import DEFAULT_DATA_DIR

    data = tmp_path / "splits"
    shutil.copytree(DEFAULT_DATA_DIR, data)
    for scene in ("val-000-small", "val-001-medium"):
        content = data / "val" / "content" / f"{scene}.json.gz"
        doc = json.loads(gzip.decompress(content.read_bytes()))
        doc["episodes"][0]["episode_id"] = "0"
        content.write_bytes(gzip.compress(json.dumps(doc).encode()))
    return data
