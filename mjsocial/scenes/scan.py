"""Make clean solids look like a scanned reconstruction: dense triangles, surface noise, small holes.

Frame: MuJoCo world, Z up, metres; the floor's top is at z = 0.
"""

from __future__ import annotations

import manifold3d
import numpy as np
import trimesh
from scipy import spatial

NOISE_STD = 0.0025           # m, Gaussian displacement of each vertex along its normal
NOISE_CLIP = 0.005           # m, displacements are clipped to +-this
HOLE_RADIUS = (0.05, 0.15)   # m, holes remove the faces whose centroid lies within this of a seed point
HOLES_PER_M2 = 0.02          # holes per square metre of surface
PROTECT_RADIUS = 1.0         # m, no holes in the floor within this of a protected point (a doorway)
_FLOOR_TOL = 0.02            # m, faces this close to z = 0 facing up are floor


def degrade(solids: list[trimesh.Trimesh], rng: np.random.Generator, min_faces: int,
            protected_xy: np.ndarray) -> trimesh.Trimesh:
    """One scan-like mesh from watertight ``solids`` (floor slab, walls, furniture).

    Each solid is refined to near-uniform triangles (edges short enough that the total reaches
    ``min_faces``), its vertices are pushed along their normals by clipped Gaussian noise, and a few
    small patches of faces are deleted, never on the floor within ``PROTECT_RADIUS`` of a point of
    ``protected_xy`` ((k, 2) x, y in metres). The result is not watertight.
    """
    area = sum(s.area for s in solids)
    edge = np.sqrt(2.2 * area / min_faces)
    while True:
        refined = [_refine(s, edge) for s in solids]
        mesh = trimesh.util.concatenate(refined)
        if len(mesh.faces) >= min_faces:
            break
        edge *= 0.85

    normals = mesh.vertex_normals
    shift = np.clip(rng.normal(0.0, NOISE_STD, len(mesh.vertices)), -NOISE_CLIP, NOISE_CLIP)
    vertices = mesh.vertices + shift[:, None] * normals

    centers = mesh.triangles_center
    floor = (np.abs(centers[:, 2]) < _FLOOR_TOL) & (mesh.face_normals[:, 2] > 0.9)
    protected = np.zeros(len(mesh.faces), dtype=bool)
    if len(protected_xy):
        near, _ = spatial.cKDTree(protected_xy).query(centers[:, :2])
        protected = floor & (near < PROTECT_RADIUS)
    n_holes = max(3, int(round(HOLES_PER_M2 * area)))
    weights = np.where(protected, 0.0, mesh.area_faces)
    seeds = rng.choice(len(mesh.faces), size=n_holes, replace=False, p=weights / weights.sum())
    radii = rng.uniform(*HOLE_RADIUS, size=n_holes)
    tree = spatial.cKDTree(centers)
    drop = np.zeros(len(mesh.faces), dtype=bool)
    for seed, radius in zip(seeds, radii):
        drop[tree.query_ball_point(centers[seed], radius)] = True
    out = trimesh.Trimesh(vertices=vertices, faces=mesh.faces[~(drop & ~protected)], process=False)
    out.remove_unreferenced_vertices()
    return out


def _refine(solid: trimesh.Trimesh, edge: float) -> trimesh.Trimesh:
    """``solid`` split into triangles with edges of at most ``edge`` metres, still watertight."""
    m = manifold3d.Manifold(manifold3d.Mesh(vert_properties=np.asarray(solid.vertices, dtype=np.float32),
                                            tri_verts=np.asarray(solid.faces, dtype=np.uint32)))
    out = m.refine_to_length(edge).to_mesh()
    return trimesh.Trimesh(vertices=np.asarray(out.vert_properties[:, :3], dtype=float),
                           faces=np.asarray(out.tri_verts, dtype=np.int64), process=False)
