"""What every scene source produces: a triangle mesh in the MuJoCo frame, plus what the source knows."""

from __future__ import annotations

import dataclasses

import numpy as np
import trimesh


@dataclasses.dataclass(frozen=True)
class Doorway:
    """A doorway the robot must be able to pass.

    center: (2,) x, y of the doorway's middle, metres, MuJoCo world frame.
    normal: (2,) unit vector across the doorway (the direction of passage).
    width:  clear width between the jambs, metres.
    """

    center: np.ndarray
    normal: np.ndarray
    width: float


@dataclasses.dataclass
class SceneMesh:
    """One indoor scene as a triangle mesh, like a scanned reconstruction.

    mesh:        the whole scene (floor, walls, furniture), Z up, metres; the floor's top is at
                 ``floor_height``.
    floor_height: z of the walkable floor surface, metres.
    solid_parts: watertight solids (walls, furniture pieces) whose union is the non-floor geometry, when
                 the source knows them (procedural scenes without scan noise); None for scans and files.
                 The asset pipeline boolean-unites them and decomposes with CoACD preprocessing off.
    doorways:    doorways known to the source (procedural plans); empty for mesh files.
    floor_area:  interior floor area in m² when the source knows it, else None (measured from the navmap).
    scan_like:   True when the mesh is noisy / has holes (decompose with CoACD preprocessing on).
    source:      JSON-serialisable description of where the mesh came from (generator and its
                 parameters, or the file path and its sha256).
    """

    name: str
    mesh: trimesh.Trimesh
    floor_height: float = 0.0
    solid_parts: list[trimesh.Trimesh] | None = None
    doorways: list[Doorway] = dataclasses.field(default_factory=list)
    floor_area: float | None = None
    scan_like: bool = False
    source: dict = dataclasses.field(default_factory=dict)
