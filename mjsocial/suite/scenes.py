"""What the socialnav task loads: episodes of a split, their scene assets, and one compiled model per scene.

`EpisodeSource` reads a split directory (see `mjsocial.dataset`), validates every episode against its
scene's navigability map (a start inside an obstacle is an error naming the file, episode and field), and
keeps the episodes of the requested area classes. `SceneModel` is one scene made simulable: the static
scene, the robot and `max_humans` mocap people compiled into one `mujoco.MjModel`, with the ids the
task needs. The source loads every scene's asset once (it validates the episodes against them) and keeps
the `EpisodeSource.ASSETS_KEPT` it handed out last (and those still in use); the task keeps the
`SceneModel`s (and their depth cameras' GL contexts) of only the `TaskConfig.scene_cache_size` scenes it
used last, and rebuilds one that comes up again.
"""

from __future__ import annotations

import collections
import dataclasses
import os
import weakref
from pathlib import Path

import mujoco
import numpy as np

from mjsocial import constants
from mjsocial.asset.scene_asset import SceneAsset
from mjsocial.paths import assets_dir
from mjsocial.episodes import Episode, read_split_files, scene_name, split_names, validate_episodes
from mjsocial.humans.model import Humans, add_humans
from mjsocial.humans.orca import ObstacleSet
from mjsocial.humans.walls import wall_polygons
from mjsocial.robot import Robot, add_robot

#: The prebuilt splits shipped with the repository.
DEFAULT_DATA_DIR = assets_dir() / "splits"


# Contact sensors `SceneModel.build` adds: MuJoCo counts, at every physics step, the contacts between the
# robot (its whole subtree) and the scene's collision hulls, and between the robot and each person.
STATIC_CONTACT_SENSOR = "contact/static"
HUMAN_CONTACT_SENSOR = "contact/{}"  # .format(person's body name)


@dataclasses.dataclass
class SceneModel:
    """One scene compiled with the robot and the people; ids for contacts and accessors.

    ``static_contact_sensor`` and ``human_contact_sensors`` index ``data.sensordata``: each is the number
    of contacts MuJoCo found at the last step between the robot and the collision hulls (not the floor),
    and between the robot and person ``i``.
    """

    asset: SceneAsset
    model: mujoco.MjModel
    robot: Robot
    humans: Humans
    static_contact_sensor: int
    human_contact_sensors: np.ndarray  # (max_humans,) int
    obstacles: ObstacleSet      # ORCA's static obstacles from the scene's walls
    visual: bool = True         # has the scene's visual mesh (depth mode); state mode has only the hulls

    def view_option(self) -> mujoco.MjvOption:
        """What an RGB view of this scene shows: MuJoCo's default geom groups (the visual mesh and floor,
        the people, the robot); in a model without the visual mesh, the collision hulls in its place, so
        that the walls and furniture the robot bumps into are drawn."""
        option = mujoco.MjvOption()
        if not self.visual:
            option.geomgroup[constants.GROUP_COLLISION] = 1
        return option

    @classmethod
    def build(cls, asset: SceneAsset, base: str, max_humans: int, visual: bool = True) -> "SceneModel":
        spec = asset.spec(visual=visual)
        robot_name = "robot"
        add_robot(spec, base=base, name=robot_name, floor_height=asset.floor_height)
        add_humans(spec, max_humans)
        robot_root = f"{robot_name}/base"  # add_robot's root body (mjsocial.robot.model)
        _add_contact_sensor(spec, STATIC_CONTACT_SENSOR, robot_root, "world")  # the hulls (mjsocial.asset.mjcf)
        for i in range(max_humans):
            _add_contact_sensor(spec, HUMAN_CONTACT_SENSOR.format(f"human_{i}"), robot_root, f"human_{i}")
        model = spec.compile()
        robot = Robot.from_model(model)
        adr = {model.sensor(i).name: int(model.sensor_adr[i]) for i in range(model.nsensor)}
        return cls(
            asset=asset, model=model, robot=robot, humans=Humans(model),
            static_contact_sensor=adr[STATIC_CONTACT_SENSOR],
            human_contact_sensors=np.array([adr[HUMAN_CONTACT_SENSOR.format(f"human_{i}")]
                                            for i in range(max_humans)], dtype=int),
            obstacles=ObstacleSet.from_polygons(wall_polygons(asset.navmap)),
            visual=bool(visual and len(asset.visual_faces)),   # `scene_spec` adds the mesh only then
        )


def _add_contact_sensor(spec: mujoco.MjSpec, name: str, subtree: str, body: str) -> None:
    """A sensor counting the contacts between the subtree of body ``subtree`` and the geoms of ``body``."""
    spec.add_sensor(name=name, type=mujoco.mjtSensor.mjSENS_CONTACT,
                    objtype=mujoco.mjtObj.mjOBJ_XBODY, objname=subtree,
                    reftype=mujoco.mjtObj.mjOBJ_BODY, refname=body,
                    intprm=[1, 0, 1])  # data: "found" (the count); no reduction; one slot


def episode_key(key, name: str) -> str | tuple[str, str]:
    """An episode id (a string) or a (scene_id, episode_id) pair (a tuple, list or 1-D array of two strings) as
    a plain string or 2-tuple of plain strings; a ValueError naming ``name`` for anything else."""
    pair = isinstance(key, (tuple, list)) or (isinstance(key, np.ndarray) and key.ndim == 1)
    parts = tuple(key) if pair else (key,)
    if not all(isinstance(k, str) for k in parts) or (pair and len(parts) != 2):
        raise ValueError(f"{name}: {key!r} is neither an episode id (a string) nor a (scene_id, episode_id) pair "
                         f"of strings")
    parts = tuple(str(k) for k in parts)   # numpy's strings as plain ones
    return parts if pair else parts[0]


class EpisodeSource:
    """The episodes of one split of a split directory, with their scenes loaded on demand.

    data_dir:     a directory written by `mjsocial scenes build` (default: the shipped `assets/splits`).
    split:        "train", "val", "test", or any ``<split>`` folder in ``data_dir``.
    area_classes: keep episodes whose scene is of these classes.
    episode_ids:  keep only these ``(scene_id, episode_id)`` pairs or plain episode ids, in this order.

    Every scene is loaded once at construction, to validate its episodes; afterwards the source keeps the
    `ASSETS_KEPT` assets it handed out last, and any asset still in use elsewhere (a task's compiled
    `SceneModel` holds its own): asked again, it hands out that same object, else it loads the scene anew.
    A scene's navigability map grows caches as it is used (the goals' distance fields, the people's paths,
    A*'s landmarks: 15 MB for the large val scene's 194 × 261 cells after 3000 steps; they grow with the
    grid), and the source kept every scene's: a shuffled run over many scenes held every visited one's.
    """

    ASSETS_KEPT = 8

    def __init__(self, data_dir: str | Path | None, split: str, area_classes=constants.AREA_CLASSES,
                 episode_ids=None):
        if data_dir is not None and not isinstance(data_dir, (str, os.PathLike)):
            raise ValueError(f"data_dir must be a path (str or os.PathLike) or None, got {data_dir!r}")
        if not isinstance(split, str) or not split:
            raise ValueError(f"split must be the name of a split folder, e.g. 'val', got {split!r}")
        if Path(split).name != split or split in (".", ".."):
            raise ValueError(f"split must be the name of a split folder in data_dir, e.g. 'val', got the path "
                             f"{split!r}: for a directory written by `mjsocial scenes build`, pass data_dir=DIR "
                             f"and split=<name> (its splits: DIR/<name>/<name>.json.gz)")
        self.data_dir = Path(data_dir) if data_dir is not None else DEFAULT_DATA_DIR
        self._assets: collections.OrderedDict[str, SceneAsset] = collections.OrderedDict()  # least recent first
        self._in_use: weakref.WeakValueDictionary[str, SceneAsset] = weakref.WeakValueDictionary()
        split_dir = self.data_dir / split
        if not split_dir.is_dir():
            found = split_names(self.data_dir)
            raise FileNotFoundError(f"{split_dir}: no such split directory (splits of {self.data_dir}: "
                                    f"{', '.join(found) or 'none'})")
        if isinstance(area_classes, str):
            raise ValueError(f"area_classes must be a sequence of classes, got the string {area_classes!r}")
        if isinstance(episode_ids, (set, frozenset)):
            raise ValueError(f"episode_ids must be an ordered sequence (a list or tuple: the episodes play in its "
                             f"order), got a {type(episode_ids).__name__}, whose order changes from run to run")
        if episode_ids is not None and not isinstance(episode_ids, (str, bytes)):
            try:
                episode_ids = list(episode_ids)   # a tuple, an array, an iterator
            except TypeError:
                raise ValueError(f"episode_ids must be a non-empty list of episode ids or (scene_id, episode_id) "
                                 f"pairs, got {episode_ids!r}") from None
        if isinstance(episode_ids, (str, bytes)) or episode_ids == []:
            raise ValueError(f"episode_ids must be a non-empty list of episode ids or (scene_id, episode_id) "
                             f"pairs, got {episode_ids!r}")
        episodes: list[Episode] = []
        other_classes: dict[tuple[str, str], str] = {}   # episodes left out by area class -> their class
        files = read_split_files(self.data_dir, split)
        for path, file_episodes in files:
            by_scene: dict[str, list[Episode]] = {}
            for ep in file_episodes:
                by_scene.setdefault(ep.scene_id, []).append(ep)
            for scene_id, eps in by_scene.items():
                try:
                    asset = self.asset(scene_id)
                except FileNotFoundError as err:   # which file asked for it, and which episodes
                    raise FileNotFoundError(f"{path}: episode {eps[0].episode_id!r}"
                                            f"{f' and {len(eps) - 1} more' if len(eps) > 1 else ''}: {err}") from None
                if asset.area_class in area_classes:
                    validate_episodes(eps, asset.navmap, asset.floor_height, source=path)
                    episodes.extend(eps)
                else:
                    other_classes.update({(e.scene_id, e.episode_id): asset.area_class for e in eps})
        if not episodes:
            read = ", ".join(str(p.relative_to(self.data_dir)) for p, _ in files)
            if not other_classes:
                raise ValueError(f"{split_dir}: its episode files hold no episodes (read: {read})")
            counts = collections.Counter(other_classes.values())
            raise ValueError(f"{split_dir}: no episodes for area classes {tuple(area_classes)}; its episodes are "
                             f"in {', '.join(f'{c} ({n})' for c, n in sorted(counts.items()))} scenes")
        if episode_ids is not None:
            episodes = self._select(episodes, episode_ids, other_classes, split, area_classes)
        self.split = split
        self.episodes = episodes

    def __len__(self) -> int:
        return len(self.episodes)

    def _select(self, episodes, episode_ids, other_classes, split, area_classes) -> list[Episode]:
        """``episode_ids`` (plain ids or (scene_id, episode_id) pairs) looked up among ``episodes``, in order."""
        index = {(e.scene_id, e.episode_id): e for e in episodes}   # unique: read_split_files checks
        by_id: dict[str, list[Episode]] = {}
        for e in episodes:
            by_id.setdefault(e.episode_id, []).append(e)
        chosen = []
        for key in episode_ids:
            key = episode_key(key, "episode_ids")
            pair = isinstance(key, tuple)
            found = ([index[key]] if key in index else []) if pair else by_id.get(key, [])
            elsewhere = [] if found else [k for k in other_classes if (k if pair else k[1]) == key]
            if elsewhere:
                raise ValueError(f"episode {key!r} of split {split!r} is in scene {elsewhere[0][0]!r}, a "
                                 f"{other_classes[elsewhere[0]]} scene: not one of this task's area classes "
                                 f"{tuple(area_classes)}")
            if not found:
                raise ValueError(f"episode {key!r} is not in split {split!r} of {self.data_dir}")
            if len(found) > 1:
                raise ValueError(f"episode id {key!r} is in several scenes of split {split!r} "
                                 f"({', '.join(e.scene_id for e in found)}): give (scene_id, episode_id)")
            if any(e is found[0] for e in chosen):
                raise ValueError(f"episode_ids names episode {(found[0].scene_id, found[0].episode_id)!r} twice; "
                                 f"each episode once (the task plays them in turn, round and round)")
            chosen.append(found[0])
        return chosen

    def find(self, key) -> int:
        """The index in `episodes` of ``key``, an episode id or a (scene_id, episode_id) pair (`episode_key`);
        ValueError if no episode has it, or if several scenes use that id."""
        key = episode_key(key, "episode_id")
        pair = isinstance(key, tuple)
        matches = [i for i, e in enumerate(self.episodes)
                   if ((e.scene_id, e.episode_id) if pair else e.episode_id) == key]
        if not matches:
            raise ValueError(f"unknown episode_id {key!r}; this task has {len(self.episodes)} episodes")
        if len(matches) > 1:
            raise ValueError(f"episode_id {key!r} is in several scenes of this task "
                             f"({', '.join(self.episodes[i].scene_id for i in matches)}): give (scene_id, episode_id)")
        return matches[0]

    def asset(self, scene_id: str) -> SceneAsset:
        """The scene asset of ``scene_id``: the one kept or still in use, else loaded (see the class doc)."""
        asset = self._assets.get(scene_id) or self._in_use.get(scene_id)
        if asset is None:
            directory = self.data_dir / "scenes" / scene_name(scene_id)   # as `resolve_scene` looks for it
            if not (directory / "scene.json").exists():
                raise FileNotFoundError(f"scene {scene_id!r}: no scene asset at {directory} "
                                        f"(build it with `mjsocial scenes build`)")
            asset = SceneAsset.load(directory)
            self._in_use[scene_id] = asset
        self._assets[scene_id] = asset
        self._assets.move_to_end(scene_id)
        while len(self._assets) > self.ASSETS_KEPT:
            self._assets.popitem(last=False)
        return asset

    def scene_id_of(self, asset: SceneAsset) -> str | None:
        """The scene id whose asset ``asset`` is (one this source handed out and someone still holds), or None."""
        return next((scene_id for scene_id, held in self._in_use.items() if held is asset), None)
