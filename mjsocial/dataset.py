"""Splits on disk: scenes built into assets, with their episodes, deterministically from seeds.

A split directory (what `mjsocial scenes build` writes and what the suite loads)::

    DIR/
      scenes/<scene>/scene.json, visual.npz, hulls.npz, navmap.npz, scene.xml   (one SceneAsset each)
      <split>/<split>.json.gz                 {"episodes": []}      (Social-HM3D / habitat layout)
      <split>/content/<scene>.json.gz         {"episodes": [...]}

Scene seeds never overlap between splits (``SPLIT_SEED_BASE``), so train, val and test hold disjoint scenes.
"""

from __future__ import annotations

import dataclasses
import logging
import time
from pathlib import Path

from mjsocial import checks, constants
from mjsocial.asset import cache
from mjsocial.asset.scene_asset import AssetParams, SceneAsset, build_scene_asset

log = logging.getLogger(__name__)

SPLITS = ("train", "val", "test")
SPLIT_SEED_BASE = {"train": 0, "val": 1_000_000, "test": 2_000_000}


def scene_seed(split: str, index: int) -> int:
    """The generator seed of scene ``index`` of ``split``; disjoint between splits."""
    if split not in SPLIT_SEED_BASE:
        raise ValueError(f"unknown split {split!r}; expected one of {', '.join(SPLITS)}")
    if not 0 <= index < 1_000_000:
        raise ValueError(f"scene index must be in [0, 1e6), got {index}")
    return SPLIT_SEED_BASE[split] + index


@dataclasses.dataclass(frozen=True)
class SplitSpec:
    """What `build_split` makes: ``num_scenes`` procedural apartments cycling through ``area_classes``, with
    ``episodes_per_scene`` sampled episodes each; 0 samples none and writes no split (the scenes only, for
    episodes of one's own: habitat's, say)."""

    split: str
    num_scenes: int
    episodes_per_scene: int
    area_classes: tuple[str, ...] = constants.AREA_CLASSES
    scan_like: bool = False
    episode_seed: int = 0

    def __post_init__(self):
        for name, least in (("num_scenes", 1), ("episodes_per_scene", 0)):
            value = getattr(self, name)
            if not checks.is_integer(value) or value < least:
                raise ValueError(f"SplitSpec.{name} must be an integer >= {least}, got {value!r}")


def scene_name(split: str, index: int, area_class: str) -> str:
    return f"{split}-{index:03d}-{area_class}"


def build_split(out_dir: str | Path, spec: SplitSpec, asset_params: AssetParams = AssetParams(),
                cache_dir: str | Path | None = None, workers: int = 2, mesh_files=(),
                up_axis: str = "auto", overwrite: bool = False) -> list[dict]:
    """Build ``spec``'s scenes (or the given mesh files, read with ``up_axis``), save the assets and
    write the episodes.

    An episode file of the split that exists and would be written with other bytes is never replaced unless
    ``overwrite``: one `mjsocial scenes build` cannot have written (`check_split_target`: habitat's, say) is
    refused before any scene is built; one it may have written (a build with another seed, say) once the
    scenes are built, before anything is written (their decompositions are cached: building again repeats
    none). A rebuild with the same arguments writes the same bytes and needs no ``overwrite``.
    With ``spec.episodes_per_scene`` 0 only the scenes are built and saved: no episodes are sampled, no split
    file is written or checked, and a mesh is not held to the sampler's least room (the episodes one brings are
    checked against the scene as the task loads them); a scene another split's episodes use is still refused.
    Returns one summary row per scene (see `scene_summary`).
    """
    from mjsocial.episodes import sample_episodes, write_split
    from mjsocial.episodes.schema import check_split_target, replaced_files, split_file_bytes
    from mjsocial.scenes import generate_apartment, load_mesh_file, mesh_scene_name

    if not checks.is_integer(workers) or workers < 1:
        raise ValueError(f"workers must be an integer >= 1, got {workers!r}")
    for c in spec.area_classes:
        if c not in constants.AREA_CLASSES:
            raise ValueError(f"unknown area class {c!r}; expected one of {', '.join(constants.AREA_CLASSES)}")
    out = Path(out_dir)
    sources = []
    if mesh_files:
        taken: dict[str, Path] = {}
        for path in map(Path, mesh_files):
            # Each scene is written to scenes/<name> and content/<name>.json.gz: a second file of the same
            # name would overwrite the first.
            name = mesh_scene_name(path)
            if name in taken:
                raise ValueError(f"mesh files {taken[name]} and {path} would both be scene {name!r}: rename one")
            taken[name] = path
        names = list(taken)
    else:
        names = []
        for i in range(spec.num_scenes):
            area = spec.area_classes[i % len(spec.area_classes)]
            names.append(scene_name(spec.split, i, area))
            sources.append(lambda i=i, area=area: generate_apartment(
                scene_seed(spec.split, i), area, scan_like=spec.scan_like, name=scene_name(spec.split, i, area)))
    sampled = spec.episodes_per_scene > 0
    if sampled:
        check_split_target(out, spec.split, names, overwrite)   # a clash with an existing split, before any work
    _check_scenes_of_other_splits(out, spec.split, names)
    if mesh_files:
        # Every file is read and checked before the first is decomposed (minutes each): a bad second file
        # used to fail only after the first's decomposition.
        loaded = [load_mesh_file(path, up_axis=up_axis) for path in taken.values()]
        for path, scene in zip(taken.values(), loaded):
            if sampled:
                _check_room_before_decomposing(scene, path, asset_params)
        sources = [lambda scene=scene: scene for scene in loaded]

    # Nothing is written until every scene is built and has its episodes: a scene that failed (its episodes
    # not sampled, say) left the others' assets saved and no split, the good scenes' episodes lost. Each
    # decomposition is cached, so building again after a fix repeats none of them.
    episodes_by_scene, rows, built = {}, [], []
    for make in sources:
        scene = make()
        t0 = time.perf_counter()
        asset = build_scene_asset(scene, asset_params, cache_dir=cache_dir, workers=workers)
        seconds = time.perf_counter() - t0
        built.append((asset, compiled_spec(asset)))   # MuJoCo's refusal names the scene now, not at the end
        if sampled:
            episodes_by_scene[asset.name] = sample_episodes(
                asset.navmap, scene_id=asset.name, area_class=asset.area_class,
                num_episodes=spec.episodes_per_scene, seed=spec.episode_seed, floor_height=asset.floor_height)
        rows.append(scene_summary(asset) | {"seconds_this_run": round(seconds, 2)})
        log.info("scene %s: %s", asset.name, rows[-1])
        cut_off = unreachable_area(asset.navmap)
        if sampled and cut_off > UNREACHABLE_REPORT_M2:
            log.warning("scene %s: %.1f m² of its navigable floor is cut off from the %.1f m² its episodes are "
                        "drawn in (a doorway narrower than the robot?): no episode goes there", asset.name,
                        cut_off, asset.navmap.navigable_area - cut_off)
    replaced = replaced_files(split_file_bytes(out, spec.split, episodes_by_scene)) if sampled else []
    if replaced and not overwrite:   # before the assets too: the old episodes keep the scenes they were made on
        raise FileExistsError(f"{', '.join(map(str, replaced))}: exist with other episodes than this build's "
                              f"(another --seed or --episodes-per-scene, or edited since); nothing was written. The "
                              f"scenes' decompositions are cached: pass --overwrite to replace the files, or write "
                              f"to another --out, and building again repeats none of them")
    for asset, scene_spec in built:
        _write_asset(asset, scene_spec, out / "scenes" / asset.name)
    if sampled:
        write_split(out, spec.split, episodes_by_scene, overwrite=overwrite)
    return rows


def check_split_episodes(out_dir: str | Path, split: str, scenes) -> int:
    """Check the episodes of ``out_dir/split`` that lie in ``scenes`` (scene names, as `scene_name` gives them)
    against those scenes' saved assets, as the task does when the split loads (`validate_episodes`); returns
    how many were checked. For `build_split` without episodes (``episodes_per_scene`` 0), whose split files
    are one's own: their problems show at the build, not at the first evaluation. Raises `EpisodeFormatError`
    naming each episode that does not fit."""
    from mjsocial.episodes import read_split_files, validate_episodes
    from mjsocial.episodes import scene_name as episode_scene

    scenes, assets, checked = set(scenes), {}, 0
    for path, episodes in read_split_files(out_dir, split):
        by_scene = {}
        for episode in episodes:
            if episode_scene(episode.scene_id) in scenes:
                by_scene.setdefault(episode_scene(episode.scene_id), []).append(episode)
        for name, mine in by_scene.items():
            asset = assets.setdefault(name, SceneAsset.load(Path(out_dir) / "scenes" / name))
            validate_episodes(mine, asset.navmap, asset.floor_height, source=path)
            checked += len(mine)
    return checked


def _check_room_before_decomposing(scene, path: Path, asset_params: AssetParams) -> None:
    """EpisodeSamplingError naming ``path`` for a mesh too small for one episode (`check_room_for_episodes`, on
    the mesh's own navigability map, `mesh_navmap`): a 1.4 m closet was found so only after its decomposition
    and the sampler's 2000 tries, 6.5 minutes. A mesh with no room for the robot at all is left to
    `build_scene_asset`'s own error (is it a single object?), raised before it decomposes anything."""
    from mjsocial.asset.scene_asset import mesh_navmap
    from mjsocial.episodes import EpisodeSamplingError, check_room_for_episodes

    navmap = mesh_navmap(scene, asset_params)
    if navmap.num_components:
        try:
            check_room_for_episodes(navmap, scene.name)
        except EpisodeSamplingError as err:
            raise EpisodeSamplingError(f"mesh file {path} (measured on the mesh before its decomposition, floor at "
                                       f"z = {scene.floor_height:.2f} m): {err}") from None


def _check_scenes_of_other_splits(out: Path, split: str, names) -> None:
    """Refuse a scene that ``out/scenes`` holds and another split's episodes use: `scenes/` is shared by all
    the splits, and building it again (another mesh of the same name) replaced it under their episodes."""
    from mjsocial.episodes import split_names

    for other in split_names(out):
        if other == split:
            continue
        used = sorted(name for name in names if (out / other / "content" / f"{name}.json.gz").is_file())
        if used:
            raise FileExistsError(f"{out / 'scenes'}: split {other!r} has episodes in scene(s) {', '.join(used)}; "
                                  f"building split {split!r} would replace them under those episodes: rename the "
                                  f"mesh file(s) or write to another directory")


def save_asset(asset: SceneAsset, directory: Path) -> None:
    """`SceneAsset.save` plus the scene's MJCF as ``scene.xml``, for users to open in MuJoCo.

    The MJCF is compiled before anything is written, and `SceneAsset.save` writes scene.json after its
    arrays: a scene MuJoCo cannot load leaves no scene.json, so `read_summaries` never lists it.
    Raises ValueError naming the scene and its source when MuJoCo refuses it.
    """
    _write_asset(asset, compiled_spec(asset), directory)


def compiled_spec(asset: SceneAsset):
    """The scene's MJCF spec (`mujoco.MjSpec`), once MuJoCo compiles it; ValueError naming the scene and its
    source if it does not."""
    spec = asset.spec()
    try:
        spec.compile()
    except ValueError as err:   # mujoco's compiler errors name the element, not the scene
        raise ValueError(f"scene {asset.name!r} (source {asset.info.get('source')}): MuJoCo cannot compile "
                         f"its MJCF: {err}") from err
    return spec


def _write_asset(asset: SceneAsset, spec, directory: Path) -> None:
    cache.atomic_write_bytes(directory / "scene.xml", spec.to_xml().encode())
    asset.save(directory)


#: m² of navigable floor cut off from the region episodes are drawn in (the largest) that a build reports
UNREACHABLE_REPORT_M2 = 0.5


def unreachable_area(navmap) -> float:
    """m² of navigable floor outside the largest connected region, where the episodes are drawn: a room
    behind a doorway narrower than the robot, say, that no episode ever goes to."""
    areas = navmap.component_areas()[1:]
    return float(areas.sum() - areas.max()) if len(areas) else 0.0


def scene_summary(asset: SceneAsset) -> dict:
    info = asset.info
    q = info["quality"]
    return {
        "scene": asset.name,
        "area_m2": round(asset.floor_area, 1),
        "class": asset.area_class,
        "hulls": info["num_hulls"],
        "stolen_floor_pct": round(100 * q["stolen_floor"], 2),
        "doorways": f"{q['doorways_passable']}/{q['doorways_total']}",
        "quality_ok": q["ok"],
        "navigable_m2": round(info["navigable_area"], 1),
        "unreachable_m2": round(unreachable_area(asset.navmap), 1),
        "floor_z_m": round(asset.floor_height, 2),   # where the robot stands: a mesh file's floor as detected
        "triangles": info["visual_faces"],
        "build_s": round(info["build_seconds"], 1),
    }


def read_summaries(directory: str | Path) -> list[dict]:
    """Summary rows of every scene asset under ``directory/scenes`` (for `mjsocial scenes info`)."""
    root = Path(directory) / "scenes"
    if not root.is_dir():
        raise FileNotFoundError(f"{directory}: no scenes/ directory (build one with `mjsocial scenes build`)")
    rows = [scene_summary(SceneAsset.load(d)) for d in sorted(root.iterdir()) if (d / "scene.json").exists()]
    if not rows:
        raise FileNotFoundError(f"{root}: no scene assets (directories with a scene.json)")
    return rows


def format_table(rows: list[dict]) -> str:
    """A plain-text table of dict rows with the keys of the first row as columns."""
    cols = list(rows[0])
    cells = [[str(r[c]) for c in cols] for r in rows]
    widths = [max(len(c), *(len(row[k]) for row in cells)) for k, c in enumerate(cols)]
    line = lambda vals: "  ".join(v.rjust(w) if k else v.ljust(w) for k, (v, w) in enumerate(zip(vals, widths)))
    return "\n".join([line(cols), line(["-" * w for w in widths]), *map(line, cells)])
