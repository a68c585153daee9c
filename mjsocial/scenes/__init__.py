"""Scene sources: procedural apartments and mesh files, each producing a ``SceneMesh`` (Z up, metres)."""

from mjsocial.scenes.meshfile import load_mesh_file, mesh_scene_name
from mjsocial.scenes.procedural import generate_apartment
from mjsocial.scenes.types import Doorway, SceneMesh

__all__ = ["Doorway", "SceneMesh", "generate_apartment", "load_mesh_file", "mesh_scene_name"]
