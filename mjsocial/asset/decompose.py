"""Collision geometry: CoACD convex decomposition of a scene, piece by piece, in parallel, cached.

Two routes, as measured on these machines (DESIGN.md):
- solids (procedural scenes): the watertight parts are boolean-united with manifold3d, cropped to the
  collision height, split into connected components and spatial tiles (each still watertight), and each
  piece is decomposed with CoACD's voxel preprocessing **off** (fast, steals ~1 % floor, keeps doors open);
- surfaces (scans, mesh files): the floor layer is removed (the MJCF has a box floor), the rest is cropped
  and cut into tiles, and each tile is decomposed with preprocessing **on** (CoACD remeshes it first).

Each piece's hulls are cached under ``cache_dir/parts/<sha256>.npz`` keyed by the piece's vertex and face
bytes, the CoACD parameters and the CoACD version, so retries and rebuilds only redo what changed.
Frame: MuJoCo world, metres, Z up.
"""

from __future__ import annotations

import concurrent.futures
import dataclasses
import hashlib
import json
import multiprocessing
from importlib import metadata
from pathlib import Path

import numpy as np
import trimesh

from mjsocial.asset import cache

Hull = tuple[np.ndarray, np.ndarray]  # (V, 3) float64 vertices, (F, 3) int32 faces


@dataclasses.dataclass(frozen=True)
class DecompositionParams:
    """CoACD parameters (names as in ``coacd.run_coacd``) and how the scene is cut into pieces."""

    threshold: float = 0.05            # CoACD concavity threshold; smaller = finer
    preprocess_resolution: int = 50    # voxels per axis of a piece when preprocessing is on
    resolution: int = 2000             # CoACD's surface sampling resolution
    mcts_nodes: int = 20
    mcts_iterations: int = 150
    mcts_max_depth: int = 3
    max_ch_vertex: int = 64            # vertices per hull (MuJoCo collides small hulls faster)
    seed: int = 0
    tile_size: float = 4.0             # m, pieces larger than this are cut into tiles
    collision_top: float = 2.0         # m above the floor; the robot is 1.3 m tall, humans are mocap
    floor_layer: float = 0.03          # m, surface faces this close above the floor are the floor

    def finer(self) -> "DecompositionParams":
        """The parameters of the next retry: lower concavity threshold, finer voxels, smaller tiles."""
        return dataclasses.replace(self, threshold=self.threshold * 0.6,
                                   preprocess_resolution=int(self.preprocess_resolution * 1.6),
                                   tile_size=self.tile_size * 0.75)

    def coacd_kwargs(self, preprocess: bool) -> dict:
        return dict(threshold=self.threshold, preprocess_mode="on" if preprocess else "off",
                    preprocess_resolution=self.preprocess_resolution, resolution=self.resolution,
                    mcts_nodes=self.mcts_nodes, mcts_iterations=self.mcts_iterations,
                    mcts_max_depth=self.mcts_max_depth, max_ch_vertex=self.max_ch_vertex, seed=self.seed)


def coacd_version() -> str:
    return metadata.version("coacd")


# --------------------------------------------------------------------------------------------------
# Cutting a scene into pieces


def _to_manifold(vertices: np.ndarray, faces: np.ndarray):
    import manifold3d

    m = manifold3d.Manifold(manifold3d.Mesh(vert_properties=np.asarray(vertices, np.float32),
                                            tri_verts=np.asarray(faces, np.uint32)))
    if m.status() != manifold3d.Error.NoError:
        raise ValueError(f"solid part is not a valid manifold ({m.status()})")
    return m


def _from_manifold(m) -> tuple[np.ndarray, np.ndarray]:
    mesh = m.to_mesh()
    return np.asarray(mesh.vert_properties, np.float64)[:, :3], np.asarray(mesh.tri_verts, np.int64)


def _tile_boxes(lo, hi, tile: float):
    nx, ny = (np.maximum(1, np.ceil((np.asarray(hi) - np.asarray(lo)) / tile))).astype(int)
    xs, ys = np.linspace(lo[0], hi[0], nx + 1), np.linspace(lo[1], hi[1], ny + 1)
    for a in range(nx):
        for b in range(ny):
            yield (xs[a], ys[b]), (xs[a + 1], ys[b + 1])


def solid_pieces(parts: list[trimesh.Trimesh], floor_height: float, params: DecompositionParams):
    """Union the watertight ``parts``, crop to the collision height, split into components and tiles."""
    import manifold3d

    solids = [_to_manifold(p.vertices, p.faces) for p in parts]
    union = manifold3d.Manifold.batch_boolean(solids, manifold3d.OpType.Add)
    top = floor_height + params.collision_top
    union = union.trim_by_plane((0.0, 0.0, -1.0), -top)  # keep z <= top
    pieces = []
    for comp in union.decompose():
        x0, y0, z0, x1, y1, z1 = comp.bounding_box()
        if max(x1 - x0, y1 - y0) <= params.tile_size:
            pieces.append(_from_manifold(comp))
            continue
        for (ax, ay), (bx, by) in _tile_boxes((x0, y0), (x1, y1), params.tile_size):
            box = manifold3d.Manifold.cube((bx - ax, by - ay, z1 - z0 + 1.0)).translate((ax, ay, z0 - 0.5))
            for piece in (comp ^ box).decompose():
                if piece.num_tri() > 0 and piece.volume() > 1e-7:
                    pieces.append(_from_manifold(piece))
    return pieces


def surface_pieces(mesh: trimesh.Trimesh, floor_height: float, params: DecompositionParams):
    """Drop the floor layer, crop to the collision height and cut the surface mesh into tiles."""
    tris = mesh.vertices[mesh.faces]
    z = tris[..., 2]
    is_floor = z.max(axis=1) <= floor_height + params.floor_layer
    keep = ~is_floor & (z.min(axis=1) <= floor_height + params.collision_top)
    body = trimesh.Trimesh(mesh.vertices, mesh.faces[keep], process=False)
    body.remove_unreferenced_vertices()
    if len(body.faces) == 0:
        return []
    body = trimesh.intersections.slice_mesh_plane(
        body, plane_normal=[0, 0, -1], plane_origin=[0, 0, floor_height + params.collision_top], cap=False)
    lo, hi = body.bounds[0, :2], body.bounds[1, :2]
    pieces = []
    for (ax, ay), (bx, by) in _tile_boxes(lo, hi, params.tile_size):
        tile = body
        for normal, origin in (([1, 0, 0], [ax, 0, 0]), ([-1, 0, 0], [bx, 0, 0]),
                               ([0, 1, 0], [0, ay, 0]), ([0, -1, 0], [0, by, 0])):
            if len(tile.faces) == 0:
                break
            tile = trimesh.intersections.slice_mesh_plane(tile, plane_normal=normal, plane_origin=origin,
                                                          cap=False)
        if len(tile.faces) >= 4 and tile.area > 1e-4:
            pieces.append((np.asarray(tile.vertices, np.float64), np.asarray(tile.faces, np.int64)))
    return pieces


# --------------------------------------------------------------------------------------------------
# Decomposing pieces


def piece_key(vertices: np.ndarray, faces: np.ndarray, kwargs: dict) -> str:
    h = hashlib.sha256()
    h.update(np.ascontiguousarray(vertices, np.float64).tobytes())
    h.update(np.ascontiguousarray(faces, np.int64).tobytes())
    h.update(json.dumps(kwargs, sort_keys=True).encode())
    h.update(coacd_version().encode())
    return h.hexdigest()


def _run_coacd(vertices: np.ndarray, faces: np.ndarray, kwargs: dict) -> list[Hull]:
    import coacd

    coacd.set_log_level("error")
    parts = coacd.run_coacd(coacd.Mesh(np.asarray(vertices, np.float64), np.asarray(faces, np.int64)), **kwargs)
    return [(np.asarray(v, np.float64), np.asarray(f, np.int32)) for v, f in parts]


def decompose_pieces(pieces, params: DecompositionParams, preprocess: bool, cache_dir: Path,
                     workers: int = 2) -> tuple[list[Hull], dict]:
    """CoACD on every piece (cached per piece); returns the hulls and counts of cache hits and misses."""
    kwargs = params.coacd_kwargs(preprocess)
    keys = [piece_key(v, f, kwargs) for v, f in pieces]
    results: dict[int, list[Hull]] = {}
    todo = []
    for i, key in enumerate(keys):
        hulls = cache.load_hulls(cache_dir / "parts" / f"{key}.npz")
        if hulls is None:
            todo.append(i)
        else:
            results[i] = hulls

    def done(i: int, hulls: list[Hull]) -> None:  # cached at once: an interrupted build keeps its pieces
        results[i] = hulls
        cache.save_hulls(cache_dir / "parts" / f"{keys[i]}.npz", hulls)

    if workers > 1 and len(todo) > 1:
        ctx = multiprocessing.get_context("spawn")  # never fork: GL state in the parent hangs children
        # Largest pieces first, so that no worker is left with a big one at the end.
        order = sorted(todo, key=lambda i: -len(pieces[i][1]))
        with concurrent.futures.ProcessPoolExecutor(min(workers, len(todo)), mp_context=ctx) as pool:
            futures = {pool.submit(_run_coacd, *pieces[i], kwargs): i for i in order}
            try:
                for future in concurrent.futures.as_completed(futures):  # a dead worker: BrokenProcessPool
                    done(futures[future], future.result())
            except BaseException:
                # A Ctrl-C or a failed piece: stop now. CoACD's C++ does not see a KeyboardInterrupt, and the
                # executor would otherwise wait for the running pieces and then run every queued one.
                running = list((getattr(pool, "_processes", None) or {}).values())  # shutdown forgets them
                pool.shutdown(wait=False, cancel_futures=True)
                for process in running:
                    process.terminate()
                raise
    else:
        for i in todo:
            done(i, _run_coacd(*pieces[i], kwargs))
    hulls = [h for i in range(len(pieces)) for h in results[i]]
    return hulls, {"pieces": len(pieces), "decomposed": len(todo), "cached": len(pieces) - len(todo)}
