"""What the socialnav task loads: episodes of a split, their scene assets, and one compiled model per scene.

`EpisodeSource` reads a split directory (see `mjsocial.dataset`), validates every episode against its
scene's navigability map (a start inside an obstacle is an error naming the file, episode and field), and
keeps the episodes of the requested area classes. `SceneModel` is one scene made simulable: the static
scene, the robot and `max_humans` mocap people compiled into one `mujoco.MjModel`, with the ids the
task needs. Both are cached per scene for the life of the task.
"""

from __future__ import annotations

import dataclasses
import functools
from pathlib import Path

import mujoco
import numpy as np

from mjsocial import constants
from mjsocial.asset.scene_asset import SceneAsset
from mjsocial.paths import assets_dir
from mjsocial.episodes import Episode, read_episode_file, validate_episodes
from mjsocial.humans.model import Humans, add_humans
from mjsocial.humans.orca import ObstacleSet
from mjsocial.humans.walls import wall_polygons
from mjsocial.robot import Robot, add_robot

#: The prebuilt splits shipped with the repository.
DEFAULT_DATA_DIR = assets_dir() / "splits"


# Geom kinds, as bits: a contact's two kinds OR-ed together tell what touched what.
ROBOT, HUMAN, STATIC = 1, 2, 4
ROBOT_HUMAN, ROBOT_STATIC = ROBOT | HUMAN, ROBOT | STATIC


@dataclasses.dataclass
class SceneModel:
    """One scene compiled with the robot and the people; ids for contacts and accessors."""

    asset: SceneAsset
    model: mujoco.MjModel
    robot: Robot
    humans: Humans
    geom_kind: np.ndarray       # (ngeom,) int: ROBOT, HUMAN, STATIC (collision hulls, not the floor) or 0
    obstacles: ObstacleSet      # ORCA's static obstacles from the scene's walls

    @classmethod
    def build(cls, asset: SceneAsset, base: str, max_humans: int, visual: bool = True) -> "SceneModel":
        spec = asset.spec(visual=visual)
        add_robot(spec, base=base, floor_height=asset.floor_height)
        add_humans(spec, max_humans)
        model = spec.compile()
        robot = Robot.from_model(model)
        names = [model.geom(i).name for i in range(model.ngeom)]
        kind = np.zeros(model.ngeom, np.int64)
        kind[model.body_rootid[model.geom_bodyid] == model.body_rootid[robot.body_id]] = ROBOT
        kind[[n.startswith("human_") for n in names]] = HUMAN
        kind[[n.startswith("hull_") for n in names]] = STATIC
        return cls(
            asset=asset, model=model, robot=robot, humans=Humans(model),
            geom_kind=kind,
            obstacles=ObstacleSet.from_polygons(wall_polygons(asset.navmap)),
        )


class EpisodeSource:
    """The episodes of one split of a split directory, with their scenes loaded on demand.

    data_dir:     a directory written by `mjsocial scenes build` (default: the shipped `assets/splits`).
    split:        "train", "val", "test", or any ``<split>`` folder in ``data_dir``.
    area_classes: keep episodes whose scene is of these classes.
    episode_ids:  keep only these ``(scene_id, episode_id)`` pairs or plain episode ids, in this order.
    """

    def __init__(self, data_dir: str | Path | None, split: str, area_classes=constants.AREA_CLASSES,
                 episode_ids=None):
        self.data_dir = Path(data_dir) if data_dir is not None else DEFAULT_DATA_DIR
        split_dir = self.data_dir / split
        if not split_dir.is_dir():
            found = sorted(p.name for p in self.data_dir.iterdir() if p.is_dir()) if self.data_dir.is_dir() else []
            raise FileNotFoundError(f"{split_dir}: no such split directory (found: {', '.join(found) or 'nothing'})")
        files = sorted((split_dir / "content").glob("*.json.gz")) or [split_dir / f"{split}.json.gz"]
        episodes: list[Episode] = []
        for path in files:
            file_episodes = read_episode_file(path)
            by_scene: dict[str, list[Episode]] = {}
            for ep in file_episodes:
                by_scene.setdefault(ep.scene_id, []).append(ep)
            for scene_id, eps in by_scene.items():
                asset = self.asset(scene_id)
                if asset.area_class in area_classes:
                    validate_episodes(eps, asset.navmap, asset.floor_height, source=path)
                    episodes.extend(eps)
        if episode_ids is not None:
            index = {(e.scene_id, e.episode_id): e for e in episodes}
            by_id = {e.episode_id: e for e in episodes}
            chosen = []
            for key in episode_ids:
                ep = index.get(tuple(key)) if isinstance(key, (tuple, list)) else by_id.get(key)
                if ep is None:
                    raise ValueError(f"episode {key!r} is not in split {split!r} of {self.data_dir}")
                chosen.append(ep)
            episodes = chosen
        if not episodes:
            raise ValueError(f"{split_dir}: no episodes for area classes {tuple(area_classes)}")
        self.split = split
        self.episodes = episodes

    def __len__(self) -> int:
        return len(self.episodes)

    @functools.lru_cache(maxsize=None)
    def asset(self, scene_id: str) -> SceneAsset:
        directory = self.data_dir / "scenes" / Path(scene_id).name
        if not (directory / "scene.json").exists():
            raise FileNotFoundError(f"scene {scene_id!r}: no scene asset at {directory} "
                                    f"(build it with `mjsocial scenes build`)")
        return SceneAsset.load(directory)
