"""Episode files in the Social-HM3D schema: habitat-lab's PointNav-v1 dataset with people, as Falcon reads it.

A split lives in a directory (Falcon: ``data/datasets/pointnav/social-hm3d``)::

    {directory}/{split}/{split}.json.gz            {"episodes": [...]}, empty when per-scene files exist
    {directory}/{split}/content/{scene}.json.gz    {"episodes": [...]} of one scene

One episode, in Habitat's frame (Y up, metres, radians)::

    {"episode_id": "...", "scene_id": "...",
     "start_position": [x, y, z],
     "start_rotation": [qx, qy, qz, qw],               # a yaw about +Y; habitat-sim agents face -Z at identity
     "goals": [{"position": [x, y, z], "radius": r}],  # exactly one goal; radius may be null
     "info": {"geodesic_distance": d,                  # m
              "human_num": n,                          # absent = 0 people
              "human_{i}_waypoint_0_position": [x, y, z],    # person i's start, i = 0..n-1
              "human_{i}_waypoint_0_rotation": theta,        # person i's start heading (see below)
              "human_{i}_waypoint_{k}_position": [x, y, z],  # k = 1..K (K >= 2), walked to in order
              ...},                                    # other info fields are carried through
     ...}                                              # as are other top-level fields (shortest_paths, ...)

Where the names come from: habitat-lab's ``PointNavDatasetV1`` (``{split}.json.gz`` + ``content/{scene}
.json.gz``, ``NavigationEpisode`` / ``NavigationGoal`` fields, ``info["geodesic_distance"]`` from its
PointNav generator) and Falcon's ``MultiAgentPointNavTask.reset`` (``human_num``,
``human_{i}_waypoint_0_position`` / ``_rotation`` as the start of agent i+1) and
``OracleNavRandCoordAction_Obstacle.reset`` (``human_{i}_waypoint_{k}_position``, k = 1, 2, as the goals).

Frames. Habitat (x, y, z) is MuJoCo (x, -z, y). ``start_rotation`` is a unit quaternion [x, y, z, w]
about Habitat's +Y by theta; a habitat-sim agent faces -Z at identity, so it then faces
(-sin theta, 0, -cos theta) in Habitat, which is (-sin theta, cos theta) in MuJoCo: MuJoCo yaw
psi = theta + pi/2 (yaw 0, facing +x, is the quaternion [0, -sin(pi/4), 0, cos(pi/4)]).
``human_{i}_waypoint_0_rotation`` is an articulated agent's ``base_rot``: theta about +Y with the agent's
+X forward, so it faces (cos theta, 0, -sin theta) in Habitat, (cos theta, sin theta) in MuJoCo: psi = theta.

Files are written deterministically (sorted keys, gzip mtime 0, no file name in the gzip header): the same
episodes give byte-identical files. Any problem in a file raises `EpisodeFormatError` naming the file, the
episode and the field.
"""

from __future__ import annotations

import gzip
import json
import math
import os
import re
import zlib
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path

import numpy as np

from mjsocial.asset.cache import atomic_write_bytes
from mjsocial.asset.navmap import NavMap
from mjsocial.checks import is_finite, is_real, loads_json
from mjsocial.constants import HUMAN_RADIUS, ROBOT_RADIUS
from mjsocial.episodes.episode import Episode, HumanSpec

CONTENT_SCENES_PATH = "{data_path}/content/{scene}.json.gz"  # habitat-lab's default, the only one read
DEFAULT_SCENE_PATH_PREFIX = "data/scene_datasets/"            # habitat-lab strips it from scene ids
MESH_SUFFIXES = (".glb", ".gltf", ".obj", ".ply")
FLOOR_TOLERANCE = 0.5         # m, a position this far above or below the floor is on another storey
#: info.geodesic_distance may differ from the scene map's shortest path by this much (m, fraction of it): the
#: sampler writes the map's own; A*'s tie-breaks move it by up to 10 cm on 8 m (measured), another planner's more.
GEODESIC_TOLERANCE = (0.1, 0.1)
MAX_TILT = 1e-3               # rad, a start_rotation may tilt the up axis this much (round-off)

_TOP_LEVEL_FIELDS = ("episode_id", "scene_id", "start_position", "start_rotation", "goals", "info")


class EpisodeFormatError(ValueError):
    """An episode file or episode that cannot be used; the message names the file, the episode and the field."""


# --------------------------------------------------------------------------------------------------
# Frames
def to_habitat(position) -> np.ndarray:
    """(..., 3) MuJoCo world x, y, z (Z up, m) -> Habitat x, y, z (Y up, m)."""
    p = np.asarray(position, dtype=np.float64)
    return np.stack([p[..., 0], p[..., 2], -p[..., 1]], axis=-1)


def from_habitat(position) -> np.ndarray:
    """(..., 3) Habitat x, y, z (Y up, m) -> MuJoCo world x, y, z (Z up, m)."""
    p = np.asarray(position, dtype=np.float64)
    return np.stack([p[..., 0], -p[..., 2], p[..., 1]], axis=-1)


def _quaternion(yaw: float) -> list[float]:
    theta = yaw - math.pi / 2
    return [0.0, math.sin(theta / 2), 0.0, math.cos(theta / 2)]


def _yaw(rotation: Sequence[float]) -> float:
    return math.remainder(2.0 * math.atan2(rotation[1], rotation[3]) + math.pi / 2, 2.0 * math.pi)


def yaw_to_rotation(yaw: float) -> list[float]:
    """MuJoCo yaw (rad about +z, 0 = facing +x) -> Habitat ``start_rotation`` [x, y, z, w].

    The quaternion returned reads back (`rotation_to_yaw`) to a yaw that gives this same quaternion, so that
    rewriting a file this module wrote is byte-identical despite round-off (it settles in at most a few
    steps; the loop bound only guards against a cycle, where the result is still within an ulp).
    """
    q = _quaternion(yaw)
    for _ in range(8):
        again = _quaternion(_yaw(q))
        if again == q:
            break
        q = again
    return q


def rotation_to_yaw(rotation: Sequence[float]) -> float:
    """Habitat ``start_rotation`` [x, y, z, w] (a yaw about +Y) -> MuJoCo yaw in [-pi, pi] (rad about +z).

    Raises ValueError if it is not a unit quaternion or it tilts the up axis by more than `MAX_TILT`.
    """
    x, y, z, w = (float(v) for v in rotation)
    norm = math.sqrt(x * x + y * y + z * z + w * w)
    if not abs(norm - 1.0) <= 1e-3:
        raise ValueError(f"not a unit quaternion [x, y, z, w] (norm {norm:.6g})")
    if not 2.0 * math.hypot(x, z) / norm <= MAX_TILT:
        # Read as [w, x, y, z] (scipy's and MuJoCo's order), a yaw about +Y has its 2nd and 4th entries zero.
        order = (", as a yaw about +Y would in the order [w, x, y, z]: habitat writes [x, y, z, w]"
                 if 2.0 * math.hypot(y, w) / norm <= MAX_TILT else "")
        raise ValueError(f"not a rotation about +Y only: it tilts the up axis by "
                         f"{math.degrees(2.0 * math.hypot(x, z) / norm):.3g} deg{order}")
    return _yaw([x, y, z, w])


def scene_name(scene_id: str) -> str:
    """The scene's short name, as habitat-lab names content files.

    ``"hm3d/val/00800-TEEsavR23oF/TEEsavR23oF.basis.glb"`` -> ``"TEEsavR23oF"``; ``"apartment_3"`` -> itself.
    """
    return Path(scene_id).name.split(".")[0]


def resolve_scene(scene_id: str, scenes_dir: str | Path) -> Path:
    """Where the scene of ``scene_id`` is: a scene asset directory or a mesh file.

    Tried in order: ``scenes_dir/<scene_name>/scene.json`` (a built `SceneAsset`; its directory is returned),
    then, for a mesh scene id (``.glb/.gltf/.obj/.ply``, e.g. Social-HM3D's
    ``hm3d/val/00800-TEEsavR23oF/TEEsavR23oF.basis.glb``), ``scenes_dir/<scene_id>`` with habitat-lab's
    ``data/scene_datasets/`` prefix removed. Raises FileNotFoundError naming the scene id and what was tried.
    """
    scenes_dir = Path(scenes_dir)
    candidates = [scenes_dir / scene_name(scene_id) / "scene.json"]
    relative = scene_id.removeprefix(DEFAULT_SCENE_PATH_PREFIX)
    if Path(relative).suffix.lower() in MESH_SUFFIXES:
        candidates.append(scenes_dir / relative)
    for path in candidates:
        if path.is_file():
            return path.parent if path.name == "scene.json" else path
    raise FileNotFoundError(f"scene {scene_id!r} not found in scenes directory {scenes_dir}; tried "
                            + ", ".join(str(p) for p in candidates))


# --------------------------------------------------------------------------------------------------
# Reading
def _short(value) -> str:
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


class _Fields:
    """Reads the fields of one episode, raising errors that name the file, the episode and the field."""

    def __init__(self, source, index: int, raw: dict):
        self.source, self.raw = source, raw
        eid = raw.get("episode_id")
        self.where = f"{source}: episode {eid!r} (#{index})" if isinstance(eid, str) else f"{source}: episode #{index}"

    def error(self, field: str, problem: str) -> EpisodeFormatError:
        return EpisodeFormatError(f"{self.where}: field '{field}': {problem}")

    def get(self, mapping: dict, key: str, field: str):
        if key not in mapping:
            raise self.error(field, "missing")
        return mapping[key]

    def string(self, field: str) -> str:
        value = self.get(self.raw, field, field)
        if not isinstance(value, str) or not value:
            raise self.error(field, f"expected a non-empty string, got {_short(value)}")
        return value

    def number(self, value, field: str) -> float:
        if not is_real(value):
            raise self.error(field, f"expected a number, got {_short(value)}")
        if not is_finite(value):
            raise self.error(field, f"not finite: {_short(value)}")
        return float(value)

    def position(self, value, field: str) -> np.ndarray:
        """A Habitat-frame [x, y, z] list -> MuJoCo (3,) metres."""
        if not isinstance(value, list) or len(value) != 3 or not all(is_real(v) for v in value):
            raise self.error(field, f"expected [x, y, z], 3 numbers in metres (Habitat frame), got {_short(value)}")
        if not all(is_finite(v) for v in value):
            raise self.error(field, f"not finite: {_short(value)}")
        return from_habitat(value)

    def yaw(self, field: str) -> float:
        value = self.get(self.raw, field, field)
        if not isinstance(value, list) or len(value) != 4 or not all(is_real(v) for v in value):
            raise self.error(field, f"expected a quaternion [x, y, z, w], got {_short(value)}")
        if not all(is_finite(v) for v in value):
            raise self.error(field, f"not finite: {_short(value)}")
        try:
            return rotation_to_yaw(value)
        except ValueError as e:
            raise self.error(field, f"{e}: {value!r}") from None


def _parse_goal(fields: _Fields) -> tuple[np.ndarray, float | None]:
    goals = fields.get(fields.raw, "goals", "goals")
    if not isinstance(goals, list) or len(goals) != 1:
        raise fields.error("goals", f"expected a list of exactly one goal, got {_short(goals)}")
    goal = goals[0]
    if not isinstance(goal, dict):
        raise fields.error("goals[0]", f"expected an object with position and radius, got {_short(goal)}")
    unknown = sorted(set(goal) - {"position", "radius"})
    if unknown:
        raise fields.error(f"goals[0].{unknown[0]}", "unknown goal field (a PointNav goal has position and radius)")
    position = fields.position(fields.get(goal, "position", "goals[0].position"), "goals[0].position")
    radius = goal.get("radius")
    if radius is not None:
        radius = fields.number(radius, "goals[0].radius")
        if radius < 0:
            raise fields.error("goals[0].radius", f"negative: {radius!r}")
    return position, radius


def _parse_humans(fields: _Fields, info: dict) -> list[HumanSpec]:
    """Pops the people's fields from ``info`` (a copy of the file's info) and returns them."""
    absent = "human_num" not in info
    num = info.pop("human_num", 0)
    if not isinstance(num, int) or isinstance(num, bool) or num < 0:
        raise fields.error("info.human_num", f"expected an integer >= 0, got {_short(num)}")
    humans = []
    for i in range(num):
        key = f"human_{i}_waypoint_0_position"
        start = fields.position(fields.get(info, key, f"info.{key}"), f"info.{key}")
        info.pop(key)
        key = f"human_{i}_waypoint_0_rotation"
        yaw = fields.number(fields.get(info, key, f"info.{key}"), f"info.{key}")  # base_rot: psi = theta
        info.pop(key)
        waypoints, k = [], 1
        while f"human_{i}_waypoint_{k}_position" in info:
            key = f"human_{i}_waypoint_{k}_position"
            waypoints.append(fields.position(info.pop(key), f"info.{key}"))
            k += 1
        if len(waypoints) < 2:
            raise fields.error(f"info.human_{i}_waypoint_{k}_position",
                               "missing (each person needs waypoints 1 and 2 at least)")
        stray = sorted(key for key in info if re.fullmatch(rf"human_{i}_waypoint_\d+_position", key))
        if stray:
            raise fields.error(f"info.{stray[0]}", f"waypoints must be numbered 1..K without gaps, "
                                                   f"but human_{i}_waypoint_{k}_position is missing")
        humans.append(HumanSpec(start_position=start, start_yaw=yaw, waypoints=np.stack(waypoints)))
    # People's fields without a human_num were carried through as unknown fields: the people dropped without
    # a word (Falcon's reset reads human_num). Fields beyond a human_num given are
    # ignored, as Falcon ignores them.
    people = sorted(key for key in info if re.fullmatch(r"human_\d+_waypoint_\d+_(position|rotation)", key))
    if absent and people:
        raise fields.error("info.human_num", f"missing, but info holds people's fields ({people[0]}, ...): set "
                                             f"human_num to the number of people (0 to have none)")
    return humans


def _parse_episode(raw, index: int, source) -> Episode:
    if not isinstance(raw, dict):
        raise EpisodeFormatError(f"{source}: episode #{index}: expected an object, got {_short(raw)}")
    fields = _Fields(source, index, raw)
    episode_id = fields.string("episode_id")
    scene_id = fields.string("scene_id")
    start = fields.position(fields.get(raw, "start_position", "start_position"), "start_position")
    yaw = fields.yaw("start_rotation")
    goal, radius = _parse_goal(fields)
    info = fields.get(raw, "info", "info")
    if not isinstance(info, dict):
        raise fields.error("info", f"expected an object, got {_short(info)}")
    info = dict(info)
    geodesic = fields.number(fields.get(info, "geodesic_distance", "info.geodesic_distance"),
                             "info.geodesic_distance")
    info.pop("geodesic_distance")
    if not geodesic > 0:
        raise fields.error("info.geodesic_distance", f"must be > 0 m (SPL divides by it), got {geodesic!r}")
    humans = _parse_humans(fields, info)
    extra = {k: v for k, v in raw.items() if k not in _TOP_LEVEL_FIELDS}
    return Episode(episode_id=episode_id, scene_id=scene_id, start_position=start, start_yaw=yaw,
                   goal_position=goal, goal_radius=radius, geodesic_distance=geodesic, humans=humans,
                   info=info, extra=extra)


def _load_document(path: Path) -> dict:
    try:
        text = gzip.decompress(path.read_bytes()).decode("utf-8")
    except (OSError, EOFError, zlib.error) as e:  # gzip.BadGzipFile is an OSError
        raise EpisodeFormatError(f"{path}: not a readable gzip file ({e})") from None
    except UnicodeDecodeError as e:
        raise EpisodeFormatError(f"{path}: not UTF-8 text ({e})") from None
    try:
        doc = loads_json(text)
    except ValueError as e:  # a JSONDecodeError, a key given twice, or an integer past Python's 4300-digit limit
        raise EpisodeFormatError(f"{path}: not valid JSON ({e})") from None
    if not isinstance(doc, dict) or not isinstance(doc.get("episodes"), list):
        raise EpisodeFormatError(f"{path}: field 'episodes': expected an object with a list 'episodes', "
                                 f"got {_short(doc)}")
    return doc


def read_episode_file(path: str | Path) -> list[Episode]:
    """The episodes of one ``.json.gz`` file, converted to the MuJoCo frame."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such episode file")
    doc = _load_document(path)
    return [_parse_episode(raw, i, path) for i, raw in enumerate(doc["episodes"])]


def split_names(directory: str | Path) -> list[str]:
    """The splits of a split directory, sorted: its folders ``<split>`` holding ``<split>/<split>.json.gz``
    (`split_files` reads no other; the directory's ``scenes`` folder, say, is not one)."""
    directory = Path(directory)
    if not directory.is_dir():
        return []
    return sorted(d.name for d in directory.iterdir() if (d / f"{d.name}.json.gz").is_file())


def split_files(directory: str | Path, split: str) -> list[Path]:
    """The episode files of a split in reading order: ``{split}/{split}.json.gz``, then each
    ``content/*.json.gz`` in file-name order (habitat-lab's ``PointNavDatasetV1`` layout)."""
    split_dir = Path(directory) / split
    top = split_dir / f"{split}.json.gz"
    if not top.is_file():
        plain = top.with_suffix("")   # val.json: habitat-lab reads only the gzip-compressed name too
        hint = f"; {plain.name} is there: compress it (gzip {plain.name})" if plain.is_file() else ""
        raise FileNotFoundError(f"{top}: no such episode file (split {split!r} of {directory}){hint}")
    content_path = _load_document(top).get("content_scenes_path", CONTENT_SCENES_PATH)
    if content_path != CONTENT_SCENES_PATH:
        raise EpisodeFormatError(f"{top}: field 'content_scenes_path': only {CONTENT_SCENES_PATH!r} is "
                                 f"supported, got {_short(content_path)}")
    content = split_dir / "content"
    unread = sorted(p.name for p in content.glob("*") if p.name.lower().endswith(".json")
                    or (p.name.lower().endswith(".json.gz") and not p.name.endswith(".json.gz")))
    if unread:
        raise EpisodeFormatError(f"{content}: {', '.join(unread)}: episode files are read only as gzip-compressed "
                                 f"'<scene>.json.gz' (habitat's layout); compress or rename them")
    return [top] + sorted(content.glob("*.json.gz"))


def read_split_files(directory: str | Path, split: str) -> list[tuple[Path, list[Episode]]]:
    """Each file of `split_files` with its episodes. Raises `EpisodeFormatError` if a ``(scene_id,
    episode_id)`` pair appears twice, naming both files: evaluation keys episodes by that pair."""
    files, seen = [], {}
    for path in split_files(directory, split):
        episodes = read_episode_file(path)
        for index, episode in enumerate(episodes):
            key = (episode.scene_id, episode.episode_id)
            if key in seen:
                raise EpisodeFormatError(f"{path}: episode #{index}: (scene_id, episode_id) {key!r} is already "
                                         f"taken by {seen[key]}")
            seen[key] = f"episode #{index} of {path}"
        files.append((path, episodes))
    return files


def read_split(directory: str | Path, split: str) -> list[Episode]:
    """All episodes of a split, in the order of `split_files`."""
    return [episode for _, episodes in read_split_files(directory, split) for episode in episodes]


# --------------------------------------------------------------------------------------------------
# Writing
def _generated_info_keys(episode: Episode) -> list[str]:
    """``info`` keys of ``episode.info`` that the writer would overwrite or the reader would consume."""
    taken = []
    for key in episode.info:
        m = re.fullmatch(r"human_(\d+)_waypoint_(\d+)_(position|rotation)", key)
        if key in ("geodesic_distance", "human_num") or (
                m and int(m[1]) < episode.num_humans and (m[3] == "position" or m[2] == "0")):
            taken.append(key)
    return taken


def _check_writable(episode: Episode, value, field: str) -> None:
    """Carried fields (unknown info keys, extra top-level keys; habitat's encoder writes NaN and Infinity)
    must be finite to be written as strict JSON: a ValueError naming the episode and the field if not."""
    if isinstance(value, float) and not math.isfinite(value):
        raise ValueError(f"episode {episode.episode_id!r} of {episode.scene_id!r}: field '{field}' is {value!r}, "
                         f"which strict JSON cannot hold; remove or replace it before writing")
    if isinstance(value, dict):
        for key, item in value.items():
            _check_writable(episode, item, f"{field}.{key}")
    elif isinstance(value, (list, tuple)):
        for index, item in enumerate(value):
            _check_writable(episode, item, f"{field}[{index}]")


def episode_to_json(episode: Episode) -> dict:
    """One episode as the JSON object of the Social-HM3D schema (Habitat frame)."""
    taken = _generated_info_keys(episode) + sorted(set(episode.extra) & set(_TOP_LEVEL_FIELDS))
    if taken:
        raise ValueError(f"episode {episode.episode_id!r}: info/extra field {taken[0]!r} is written from the "
                         f"episode's own fields; remove it")
    for field, value in [*((f"info.{k}", v) for k, v in episode.info.items()), *episode.extra.items()]:
        _check_writable(episode, value, field)
    info = dict(episode.info)
    info["geodesic_distance"] = episode.geodesic_distance
    info["human_num"] = episode.num_humans
    for i, human in enumerate(episode.humans):
        info[f"human_{i}_waypoint_0_position"] = to_habitat(human.start_position).tolist()
        info[f"human_{i}_waypoint_0_rotation"] = human.start_yaw  # base_rot: theta = psi
        for k, waypoint in enumerate(human.waypoints, start=1):
            info[f"human_{i}_waypoint_{k}_position"] = to_habitat(waypoint).tolist()
    return {
        **episode.extra,
        "episode_id": episode.episode_id,
        "scene_id": episode.scene_id,
        "start_position": to_habitat(episode.start_position).tolist(),
        "start_rotation": yaw_to_rotation(episode.start_yaw),
        "goals": [{"position": to_habitat(episode.goal_position).tolist(), "radius": episode.goal_radius}],
        "info": info,
    }


def episode_file_bytes(episodes: Iterable[Episode]) -> bytes:
    """The bytes `write_episode_file` writes for ``episodes``: ``{"episodes": [...]}`` as JSON with sorted keys
    and no spaces, gzip-compressed (level 9) with mtime 0 and no file name in its header."""
    text = json.dumps({"episodes": [episode_to_json(e) for e in episodes]}, sort_keys=True,
                      separators=(",", ":"), allow_nan=False)
    return gzip.compress(text.encode("utf-8"), compresslevel=9, mtime=0)


def write_episode_file(path: str | Path, episodes: Iterable[Episode]) -> Path:
    """Write ``{"episodes": [...]}`` to ``path`` (gzip JSON, deterministic bytes: `episode_file_bytes`; atomic)."""
    path = Path(path)
    atomic_write_bytes(path, episode_file_bytes(episodes))
    return path


_GZIP_HEADER = b"\x1f\x8b\x08\x00\x00\x00\x00\x00"   # deflate, no flags (no file name), mtime 0


def could_be_built(path: str | Path, scene: str | None = None) -> bool:
    """Whether ``path`` may be a file `mjsocial scenes build` wrote (`write_split`): the top-level
    ``{split}.json.gz`` (``scene`` None) or the content file of ``scene``.

    Such a file is gzip with no file name and mtime 0 in its header, holding JSON exactly as
    `episode_file_bytes` writes it (sorted keys, no spaces) and only the field ``episodes``: empty in a top-level
    file, every episode of its own scene (``scene_id`` = ``scene``) in a content file. habitat-lab's and
    Falcon's files are not: ``gzip.open`` puts the file's name and a time in the header, ``json.dumps`` spaces
    its separators, and their scene ids are paths (``hm3d/val/00800-TEEsavR23oF/TEEsavR23oF.basis.glb``).
    False for anything unreadable. The test is one way: a file that passes it may still hold other episodes
    than a build would write (another ``--seed``); only its bytes can tell.
    """
    try:
        data = Path(path).read_bytes()
        text = gzip.decompress(data).decode("utf-8")
        doc = json.loads(text)
        canonical = json.dumps(doc, sort_keys=True, separators=(",", ":"), allow_nan=False)
    except (OSError, EOFError, zlib.error, UnicodeDecodeError, ValueError, RecursionError):
        return False
    if data[:8] != _GZIP_HEADER or text != canonical or not isinstance(doc, dict) or set(doc) != {"episodes"}:
        return False
    episodes = doc["episodes"]
    if scene is None:
        return episodes == []
    return isinstance(episodes, list) and all(isinstance(e, dict) and e.get("scene_id") == scene for e in episodes)


def check_split_target(directory: str | Path, split: str, scenes: Iterable[str], overwrite: bool = False) -> Path:
    """The split directory ``directory/split``, once checked to take content files of exactly ``scenes``.

    Raises ValueError for a scene name that cannot be a file name, FileExistsError if ``content/`` already
    holds files of other scenes (`read_split` would mix them in), or, unless ``overwrite``, if the split's
    top-level file or one of ``scenes``' content files exists and is not one `mjsocial scenes build` may have
    written (`could_be_built`: habitat's own files, say), since writing the split would replace it.
    `write_split` runs it; run it before building the scenes too, so that a clash is found before the work.
    """
    scenes = set(scenes)
    for scene in scenes:
        if not scene or "/" in scene or "\\" in scene or scene.startswith("."):
            raise ValueError(f"scene name {scene!r} cannot be a content file name")
    split_dir = Path(directory) / split
    content = split_dir / "content"
    stale = sorted(p.name for p in content.glob("*.json.gz") if p.name[:-len(".json.gz")] not in scenes)
    if stale:
        raise FileExistsError(f"{content}: holds episode files of other scenes ({', '.join(stale)}); "
                              f"write the split to an empty directory or remove them (or, to evaluate on "
                              f"them, build the scenes alone: --no-episodes)")
    targets = [(split_dir / f"{split}.json.gz", None)] + [(content / f"{s}.json.gz", s) for s in sorted(scenes)]
    foreign = [path for path, scene in targets if os.path.lexists(path) and not could_be_built(path, scene)]
    if foreign and not overwrite:
        raise FileExistsError(f"{', '.join(map(str, foreign))}: episode file(s) that `mjsocial scenes build` did not "
                              f"write (not its byte layout, or episodes of other scene ids: habitat's or "
                              f"Social-HM3D's files, say), which writing split {split!r} would replace with sampled "
                              f"episodes; to evaluate on them, build the scenes alone (--no-episodes, "
                              f"episodes_per_scene=0), or write to another directory, or pass --overwrite "
                              f"(overwrite=True) to replace them")
    return split_dir


def split_file_bytes(directory: str | Path, split: str,
                     episodes_by_scene: Mapping[str, Sequence[Episode]]) -> dict[Path, bytes]:
    """What `write_split` writes: each file's path and bytes, the top-level ``{split}.json.gz`` first."""
    split_dir = Path(directory) / split
    files = {split_dir / f"{split}.json.gz": episode_file_bytes([])}
    for scene in sorted(episodes_by_scene):
        files[split_dir / "content" / f"{scene}.json.gz"] = episode_file_bytes(episodes_by_scene[scene])
    return files


def replaced_files(files: Mapping[Path, bytes]) -> list[Path]:
    """Those of ``files`` (path -> the bytes to write there) that exist with other bytes (or cannot be read)."""
    def same(path: Path, data: bytes) -> bool:
        try:
            return path.read_bytes() == data
        except OSError:
            return False

    return [path for path, data in files.items() if os.path.lexists(path) and not same(path, data)]


def write_split(directory: str | Path, split: str, episodes_by_scene: Mapping[str, Sequence[Episode]],
                overwrite: bool = False) -> Path:
    """Write a split: an empty ``{split}/{split}.json.gz`` and one ``content/{scene}.json.gz`` per scene.

    ``episodes_by_scene`` maps a content file name (habitat-lab uses `scene_name`) to its episodes.
    Raises FileExistsError if ``content/`` already holds files of other scenes (`read_split` would mix
    them in), or, unless ``overwrite``, if a file it writes exists with other bytes (a rewrite of the same
    episodes is byte-identical and goes ahead); nothing is written then. Returns the split directory.
    """
    split_dir = check_split_target(directory, split, episodes_by_scene, overwrite=overwrite)
    files = split_file_bytes(directory, split, episodes_by_scene)
    replaced = replaced_files(files)
    if replaced and not overwrite:
        raise FileExistsError(f"{', '.join(map(str, replaced))}: exist with other episodes than split {split!r} "
                              f"would write; nothing was written: write to another directory, or pass "
                              f"--overwrite (overwrite=True) to replace them")
    for path, data in files.items():
        atomic_write_bytes(path, data)
    return split_dir


# --------------------------------------------------------------------------------------------------
# Validation against a scene
def _describe(position: np.ndarray) -> str:
    habitat = np.round(to_habitat(position), 3).tolist()
    return f"{np.round(position, 3).tolist()} m (MuJoCo x, y, z) = {habitat} (Habitat x, y, z)"


#: Episodes that do not fit their scene, named in full in `validate_episodes`' error; the rest are counted.
MAX_LISTED_PROBLEMS = 10


def validate_episodes(episodes: Iterable[Episode], navmap: NavMap, floor_height: float, source,
                      floor_tolerance: float = FLOOR_TOLERANCE) -> None:
    """Check that episodes fit their scene; raise `EpisodeFormatError` naming every one that does not (the
    first problem of each, the first `MAX_LISTED_PROBLEMS` in full), so that a split is fixed in one pass.

    Every start, goal, human start and human waypoint must lie within ``floor_tolerance`` m of
    ``floor_height`` (m, MuJoCo z) and on ``navmap``'s navigable cells; the goal must be reachable from the
    start, and each person's waypoints from that person's start; no person may start touching the robot
    (centres closer than ``ROBOT_RADIUS + HUMAN_RADIUS``: the episode would end in a collision at once), nor
    two people start inside each other (closer than ``2 * HUMAN_RADIUS``);
    ``info.geodesic_distance`` (SPL's shortest path) may be no shorter than the straight line and must agree
    with the map's shortest path within `GEODESIC_TOLERANCE` (about 3 ms of search per episode).
    ``source`` (a file or a name) starts each message, followed by the episode and the field as the file
    spells it.
    """
    episodes = list(episodes)
    problems = []
    for index, episode in enumerate(episodes):
        problem = _episode_problem(episode, navmap, floor_height, floor_tolerance)
        if problem is not None:
            problems.append(f"{source}: episode {episode.episode_id!r} (#{index}): {problem}")
    if len(problems) == 1:
        raise EpisodeFormatError(problems[0])
    if problems:
        listed = "\n  ".join(problems[:MAX_LISTED_PROBLEMS])
        more = f"\n  ... and {len(problems) - MAX_LISTED_PROBLEMS} more" if len(problems) > MAX_LISTED_PROBLEMS else ""
        raise EpisodeFormatError(f"{source}: {len(problems)} of {len(episodes)} episodes do not fit their scene:"
                                 f"\n  {listed}{more}")


def _off_the_map(navmap: NavMap, xy: np.ndarray) -> str:
    """Why the point ``xy`` (m) is not navigable, for the error: off the grid; not free floor; or free floor
    too close to an obstacle for the robot's centre, with its clearance and the nearest navigable point."""
    i, j = navmap.world_to_cell(xy)
    if not (0 <= i < navmap.shape[0] and 0 <= j < navmap.shape[1]):
        return "outside the map"
    if not navmap.free[i, j]:
        return "blocked: no free floor there (an obstacle, or no floor)"
    nearest = navmap.nearest_navigable(xy)
    return (f"blocked: free floor {navmap.clearance(xy):.2f} m from the nearest blocked cell, where the robot's "
            f"centre needs {navmap.robot_radius} m, its radius (cells of {navmap.resolution} m, distances between "
            f"cell centres); the nearest navigable point is {np.round(nearest, 3).tolist()} m, "
            f"{float(np.linalg.norm(nearest - xy)):.2f} m away")


def _episode_problem(episode: Episode, navmap: NavMap, floor_height: float, floor_tolerance: float) -> str | None:
    """The first way ``episode`` does not fit its scene (`validate_episodes`), or None."""
    points = [("start_position", episode.start_position), ("goals[0].position", episode.goal_position)]
    for i, human in enumerate(episode.humans):
        points.append((f"info.human_{i}_waypoint_0_position", human.start_position))
        points += [(f"info.human_{i}_waypoint_{k}_position", w) for k, w in enumerate(human.waypoints, 1)]
    for field, p in points:
        if not abs(p[2] - floor_height) <= floor_tolerance:
            return (f"field '{field}': {_describe(p)} is {p[2] - floor_height:+.3f} m off the floor height "
                    f"{floor_height:.3f} m (tolerance {floor_tolerance} m): another storey?")
        if not navmap.is_navigable(p[:2]):
            return f"field '{field}': {_describe(p)} is not on the navigable map ({_off_the_map(navmap, p[:2])})"
    for i, human in enumerate(episode.humans):
        gap = float(np.linalg.norm(human.start_position[:2] - episode.start_position[:2]))
        if gap < ROBOT_RADIUS + HUMAN_RADIUS:
            return (f"field 'info.human_{i}_waypoint_0_position': {_describe(human.start_position)} is {gap:.3f} m "
                    f"from start_position {_describe(episode.start_position)}: the person would start touching "
                    f"the robot (contact below {ROBOT_RADIUS + HUMAN_RADIUS} m between centres)")
    starts = [human.start_position[:2] for human in episode.humans]
    for i in range(len(starts)):
        for j in range(i):
            gap = float(np.linalg.norm(starts[i] - starts[j]))
            if gap < 2 * HUMAN_RADIUS:
                return (f"field 'info.human_{i}_waypoint_0_position': {_describe(episode.humans[i].start_position)} "
                        f"is {gap:.3f} m from human {j}'s start {_describe(episode.humans[j].start_position)}: the "
                        f"two would start inside each other (contact below {2 * HUMAN_RADIUS} m between centres)")
    groups = [(episode.start_position, [("goals[0].position", episode.goal_position)], "the start")]
    for i, human in enumerate(episode.humans):
        groups.append((human.start_position,
                       [(f"info.human_{i}_waypoint_{k}_position", w) for k, w in enumerate(human.waypoints, 1)],
                       f"human {i}'s start"))
    for origin, targets, origin_name in groups:
        component = navmap.component(origin[:2])
        for field, p in targets:
            if navmap.component(p[:2]) != component:
                return f"field '{field}': {_describe(p)} is not reachable from {origin_name} {_describe(origin)}"
    return _geodesic_problem(episode, navmap)


def _geodesic_problem(episode: Episode, navmap: NavMap) -> str | None:
    start, goal, claimed = episode.start_position[:2], episode.goal_position[:2], episode.geodesic_distance
    straight = float(np.linalg.norm(goal - start))
    if claimed < straight - 1e-6:
        return (f"field 'info.geodesic_distance': {claimed!r} m, shorter than the straight line from "
                f"start_position to goals[0].position ({straight:.3f} m), which no path is: SPL divides by it; "
                f"write the map's value (`NavMap.geodesic_distance`)")
    shortest = navmap.geodesic_distance(start, goal, search="astar")
    absolute, relative = GEODESIC_TOLERANCE
    if abs(claimed - shortest) > absolute + relative * shortest:
        return (f"field 'info.geodesic_distance': {claimed!r} m, where the scene map's shortest path from "
                f"start_position to goals[0].position is {shortest:.3f} m (straight line {straight:.3f} m; "
                f"tolerance {absolute} m + {relative:.0%}): SPL divides by it; write the map's value "
                f"(`NavMap.geodesic_distance`)")
    return None
