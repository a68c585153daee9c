"""Episodes: start pose, point goal and people, stored in the Social-HM3D schema.

- :class:`~mjsocial.episodes.episode.Episode` / :class:`~mjsocial.episodes.episode.HumanSpec`: the
  dataclasses, in the MuJoCo frame (Z up, metres, radians; yaw 0 faces +x).
- :mod:`mjsocial.episodes.schema`: read and write habitat-lab PointNav-v1 / Social-HM3D ``.json.gz`` files
  (Habitat's Y-up frame, converted at the file boundary), validate episodes against a scene's navmap, find a
  scene from its id.
- :func:`~mjsocial.episodes.sampler.sample_episodes`: a deterministic PointNav-style generator with people.
"""

from mjsocial.episodes.episode import Episode, HumanSpec
from mjsocial.episodes.sampler import (EpisodeParams, EpisodeSamplingError, check_room_for_episodes, sample_episodes,
                                       stable_hash)
from mjsocial.episodes.schema import (
    EpisodeFormatError,
    episode_to_json,
    from_habitat,
    read_episode_file,
    read_split,
    read_split_files,
    resolve_scene,
    rotation_to_yaw,
    scene_name,
    split_files,
    split_names,
    to_habitat,
    validate_episodes,
    write_episode_file,
    write_split,
    yaw_to_rotation,
)

__all__ = [
    "Episode", "EpisodeFormatError", "EpisodeParams", "EpisodeSamplingError", "HumanSpec", "check_room_for_episodes",
    "episode_to_json", "from_habitat", "read_episode_file", "read_split", "read_split_files", "resolve_scene",
    "rotation_to_yaw", "sample_episodes", "scene_name", "split_files", "split_names", "stable_hash", "to_habitat",
    "validate_episodes", "write_episode_file", "write_split", "yaw_to_rotation",
]
