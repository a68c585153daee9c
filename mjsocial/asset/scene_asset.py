"""SceneAsset: a scene made ready for simulation (visual mesh, CoACD hulls, navigability map, MJCF).

`build_scene_asset` turns a `SceneMesh` into a `SceneAsset`: it decomposes the collision geometry with
CoACD, rasterises the navigability map from the hulls, measures the decomposition against the original
mesh, retries with finer parameters when a doorway closes or too much floor is stolen, and caches the
result under a key made of the mesh, the parameters and the library versions. `SceneAsset.save` / `load`
store one asset in a directory (this is what `assets/` ships).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import logging
import tempfile
import time
from importlib import metadata
from pathlib import Path

import numpy as np
import trimesh

import mjsocial
from mjsocial import constants
from mjsocial.asset import cache, decompose, occupancy, quality
from mjsocial.asset.navmap import NavMap
from mjsocial.scenes.types import Doorway, SceneMesh

log = logging.getLogger(__name__)

FORMAT_VERSION = 1


@dataclasses.dataclass(frozen=True)
class AssetParams:
    """Everything that changes what `build_scene_asset` produces (part of the cache key)."""

    decomposition: decompose.DecompositionParams = decompose.DecompositionParams()   # watertight solids
    # Scans and mesh files: CoACD remeshes each tile first (preprocessing on), so a smaller tree search
    # suffices; measured on a 50k-triangle scan tile: 25 s and 41 hulls, against 65 s and 46 hulls with
    # CoACD's defaults (the quality checks still retry finer when a door closes or floor is stolen).
    scan_decomposition: decompose.DecompositionParams = decompose.DecompositionParams(
        mcts_iterations=100, mcts_max_depth=2)
    navmap_resolution: float = 0.05          # m per cell (≤ 5 cm)
    robot_radius: float = constants.ROBOT_RADIUS
    step_height: float = constants.STEP_HEIGHT
    robot_height: float = constants.ROBOT_HEIGHT
    floor_tolerance: float = 0.03            # m, horizontal surfaces this close to the floor height are floor
    floor_gap_closing: float = 0.15          # m, scan holes narrower than this in the floor are closed
    max_stolen_floor: float = 0.03           # share of free floor the hulls may occupy
    max_retries: int = 2                     # finer decompositions tried after a failed quality check

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


@dataclasses.dataclass
class SceneAsset:
    """A simulation-ready scene. Frame: MuJoCo world, metres, Z up.

    visual_vertices / visual_faces: the full mesh, rendered but never collided with.
    hulls:    convex (vertices, faces) parts used for collision.
    navmap:   navigability at robot height from the hulls, inflated by the robot radius.
    info:     source, parameters, quality report, timings and counts (JSON-serialisable).
    """

    name: str
    visual_vertices: np.ndarray
    visual_faces: np.ndarray
    hulls: list[decompose.Hull]
    navmap: NavMap
    floor_height: float
    doorways: list[Doorway]
    info: dict

    @property
    def floor_area(self) -> float:
        """Interior floor area in m²: the source's figure if it has one, else the free floor measured."""
        area = self.info.get("floor_area")
        return float(area) if area is not None else self.navmap.free_area

    @property
    def area_class(self) -> str:
        return constants.area_class(self.floor_area)

    @property
    def quality(self) -> dict:
        return self.info["quality"]

    def spec(self, **kwargs):
        """A fresh `mujoco.MjSpec` of the static scene; see `mjsocial.asset.mjcf.scene_spec`."""
        from mjsocial.asset import mjcf

        return mjcf.scene_spec(self, **kwargs)

    # ----------------------------------------------------------------------------------------------
    def save(self, directory: str | Path) -> Path:
        """Write the asset to ``directory`` (scene.json, visual.npz, hulls.npz, navmap.npz)."""
        d = Path(directory)
        d.mkdir(parents=True, exist_ok=True)
        cache.save_arrays(d / "visual.npz", {"vertices": self.visual_vertices.astype(np.float32),
                                             "faces": self.visual_faces.astype(np.int32)})
        cache.save_hulls(d / "hulls.npz", self.hulls)
        nm = self.navmap
        cache.save_arrays(d / "navmap.npz", {"free": nm.free, "origin": nm.origin,
                                             "resolution": np.array(nm.resolution),
                                             "robot_radius": np.array(nm.robot_radius)})
        cache.save_json(d / "scene.json", {
            "files": {n: cache.file_sha256(d / n) for n in _FILES},
            "format_version": FORMAT_VERSION, "name": self.name, "floor_height": self.floor_height,
            "doorways": _doorways_json(self.doorways),
            "info": self.info})
        return d

    @classmethod
    def load(cls, directory: str | Path) -> "SceneAsset":
        """Read an asset written by `save`; a missing or corrupt file is an error naming it."""
        d = Path(directory)
        meta = cache.load_json(d / "scene.json")
        if meta is None:
            raise FileNotFoundError(f"{d / 'scene.json'}: missing or corrupt scene asset metadata")
        if meta.get("format_version") != FORMAT_VERSION:
            raise ValueError(f"{d / 'scene.json'}: format_version {meta.get('format_version')!r}, "
                             f"this mjsocial reads {FORMAT_VERSION}")
        for n in _FILES:
            if meta.get("files", {}).get(n) != cache.file_sha256(d / n):
                raise ValueError(f"{d / n}: missing, or not the file {d / 'scene.json'} was written with")
        visual = _require(cache.load_arrays(d / "visual.npz"), d / "visual.npz")
        hulls = _require(cache.load_hulls(d / "hulls.npz"), d / "hulls.npz")
        nav = _require(cache.load_arrays(d / "navmap.npz"), d / "navmap.npz")
        navmap = NavMap(free=nav["free"], origin=nav["origin"], resolution=float(nav["resolution"]),
                        robot_radius=float(nav["robot_radius"]))
        doorways = [Doorway(np.array(x["center"]), np.array(x["normal"]), x["width"]) for x in meta["doorways"]]
        return cls(name=meta["name"], visual_vertices=visual["vertices"].astype(np.float64),
                   visual_faces=visual["faces"], hulls=hulls, navmap=navmap,
                   floor_height=float(meta["floor_height"]), doorways=doorways, info=meta["info"])


_FILES = ("visual.npz", "hulls.npz", "navmap.npz")


def _require(value, path: Path):
    if value is None:
        raise ValueError(f"{path}: missing, truncated or corrupt (its checksum does not match)")
    return value


# --------------------------------------------------------------------------------------------------
# Building


def versions() -> dict:
    return {"mjsocial": mjsocial.__version__, "coacd": decompose.coacd_version(),
            "trimesh": metadata.version("trimesh"), "manifold3d": metadata.version("manifold3d")}


def _doorways_json(doorways) -> list[dict]:
    return [{"center": list(map(float, x.center)), "normal": list(map(float, x.normal)), "width": float(x.width)}
            for x in doorways]


def asset_key(scene: SceneMesh, params: AssetParams) -> str:
    """sha256 of everything the asset's content depends on: the input geometry, the doorways (checked, and
    retried on), the floor area (the area class), the parameters and the library versions. The scene's
    name and source are not in it: a cached asset takes the requesting scene's."""
    h = hashlib.sha256()
    meshes = [scene.mesh] + list(scene.solid_parts or [])
    for m in meshes:
        h.update(np.ascontiguousarray(m.vertices, np.float64).tobytes())
        h.update(np.ascontiguousarray(m.faces, np.int64).tobytes())
    h.update(json.dumps({"params": params.to_dict(), "versions": versions(), "format": FORMAT_VERSION,
                         "floor_height": scene.floor_height, "scan_like": scene.scan_like,
                         "solid": scene.solid_parts is not None, "doorways": _doorways_json(scene.doorways),
                         "floor_area": scene.floor_area}, sort_keys=True).encode())
    return h.hexdigest()


def _grid(mesh: trimesh.Trimesh, resolution: float) -> occupancy.Grid:
    return occupancy.Grid.covering(mesh.bounds[0, :2], mesh.bounds[1, :2], resolution)


def _check_writable(cache_dir: Path) -> None:
    """OSError naming ``cache_dir`` unless files can be created in it (before a build that must save there)."""
    try:
        cache_dir.mkdir(parents=True, exist_ok=True)
        tempfile.TemporaryFile(dir=cache_dir).close()
    except OSError as err:
        raise OSError(f"cache directory {cache_dir} is not writable ({err.strerror or err}); a scene that is not "
                      f"cached already needs one: pass another (--cache-dir / cache_dir)") from err


def original_navmap(scene: SceneMesh, params: AssetParams, grid: occupancy.Grid,
                    floor: np.ndarray) -> NavMap:
    """Navigability of the original mesh itself (the reference the hulls are measured against)."""
    v, f = np.asarray(scene.mesh.vertices), np.asarray(scene.mesh.faces)
    band = (scene.floor_height + params.step_height, scene.floor_height + params.robot_height)
    occupied = occupancy.surface_cells(v, f, grid, *band)
    return NavMap(floor & ~occupied, grid.origin, grid.resolution, params.robot_radius)


def mesh_navmap(scene: SceneMesh, params: AssetParams = AssetParams()) -> NavMap:
    """The navigability of ``scene``'s mesh itself, on the grid `build_scene_asset` uses, before any
    decomposition (seconds, not minutes): the hulls enclose the mesh's surfaces, so the map they give the
    robot has no more room (CoACD's remeshing of a scan aside, by a voxel)."""
    grid = _grid(scene.mesh, params.navmap_resolution)
    v, f = np.asarray(scene.mesh.vertices), np.asarray(scene.mesh.faces)
    floor = occupancy.floor_cells(v, f, grid, scene.floor_height, params.floor_tolerance, params.floor_gap_closing)
    return original_navmap(scene, params, grid, floor)


def hull_navmap(hulls, scene: SceneMesh, params: AssetParams, grid: occupancy.Grid,
                floor: np.ndarray) -> NavMap:
    """Navigability from the collision hulls: what the simulated robot can actually reach."""
    band = (scene.floor_height + params.step_height, scene.floor_height + params.robot_height)
    occupied = occupancy.hull_cells(hulls, grid, *band)
    return NavMap(floor & ~occupied, grid.origin, grid.resolution, params.robot_radius)


def build_scene_asset(scene: SceneMesh, params: AssetParams = AssetParams(), cache_dir: str | Path | None = None,
                      workers: int = 2, use_cache: bool = True) -> SceneAsset:
    """Decompose, measure and cache ``scene``; returns the cached asset when a valid one exists.

    A cached entry whose files are truncated or fail their checksums is rebuilt. If the decomposition
    still fails its quality checks after ``params.max_retries`` finer attempts, the asset is returned
    with ``info["quality"]["ok"] == False`` and the problems listed in ``info["quality_problems"]``.
    """
    cache_dir = Path(cache_dir) if cache_dir is not None else cache.default_cache_dir()
    key = asset_key(scene, params)
    entry = cache_dir / "scenes" / key
    if use_cache and (entry / "scene.json").exists():
        try:
            asset = SceneAsset.load(entry)
            log.info("scene %s: loaded from cache %s", scene.name, entry)
            asset.name = scene.name                 # the same content may have been built under another name
            asset.info["source"] = scene.source
            asset.info["from_cache"] = True
            return asset
        except (ValueError, FileNotFoundError, KeyError) as err:
            log.warning("scene %s: cache entry %s is corrupt (%s); rebuilding", scene.name, entry, err)

    t0 = time.perf_counter()
    grid = _grid(scene.mesh, params.navmap_resolution)
    v, f = np.asarray(scene.mesh.vertices), np.asarray(scene.mesh.faces)
    floor = occupancy.floor_cells(v, f, grid, scene.floor_height, params.floor_tolerance, params.floor_gap_closing)
    reference = original_navmap(scene, params, grid, floor)
    if not reference.navigable.any():   # before the decomposition's minutes, not after them
        raise ValueError(f"scene {scene.name!r} (source {scene.source}): no floor where the robot fits: the "
                         f"mesh has no navigable cell at its floor height z = {scene.floor_height:.3f} m. Is it a "
                         f"single object, or read with the wrong up axis (--up-axis / up_axis)?")
    _check_writable(cache_dir)

    dparams = params.decomposition if scene.solid_parts is not None else params.scan_decomposition
    attempts = []
    for attempt in range(params.max_retries + 1):
        ta = time.perf_counter()
        if scene.solid_parts is not None:
            pieces, preprocess = decompose.solid_pieces(scene.solid_parts, scene.floor_height, dparams), False
        else:
            pieces, preprocess = decompose.surface_pieces(scene.mesh, scene.floor_height, dparams), True
        hulls, counts = decompose.decompose_pieces(pieces, dparams, preprocess, cache_dir, workers)
        navmap = hull_navmap(hulls, scene, params, grid, floor)
        q = quality.measure(reference, navmap, scene.doorways, params.max_stolen_floor)
        attempts.append({"params": dataclasses.asdict(dparams), "preprocess": preprocess, "hulls": len(hulls),
                         "seconds": time.perf_counter() - ta, **counts, "quality": q.to_dict()})
        if q.ok:
            break
        log.warning("scene %s attempt %d: %s", scene.name, attempt, "; ".join(q.problems()))
        if attempt < params.max_retries:
            dparams = dparams.finer()

    info = {
        "key": key, "source": scene.source, "params": params.to_dict(), "versions": versions(),
        "floor_area": scene.floor_area, "measured_free_area": navmap.free_area,
        "navigable_area": navmap.navigable_area, "num_hulls": len(hulls),
        "visual_faces": int(len(f)), "quality": q.to_dict(), "quality_problems": q.problems(),
        "reference_navigable_area": reference.navigable_area, "attempts": attempts,
        "build_seconds": time.perf_counter() - t0,
    }
    asset = SceneAsset(name=scene.name, visual_vertices=v.astype(np.float64), visual_faces=f.astype(np.int32),
                       hulls=hulls, navmap=navmap, floor_height=float(scene.floor_height),
                       doorways=list(scene.doorways), info=info)
    asset.save(entry)
    return asset
