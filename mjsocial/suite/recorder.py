"""Per-episode trajectory recording for the metrics (`mjsocial.metrics.EpisodeRecord`)."""

from __future__ import annotations

import numpy as np

from mjsocial import constants
from mjsocial.metrics import EpisodeRecord, Protocol, episode_metrics


class EpisodeRecorder:
    """Collects one episode's states (T+1) and per-step events (T), created anew for every episode.

    start_pose: (x m, y m, yaw rad) at reset; start_geodesic / start_euclidean: distances to the goal, m;
    shortest_path: the episode's geodesic start-goal length, m (SPL's l).
    """

    def __init__(self, start_pose, start_geodesic: float, start_euclidean: float, shortest_path: float,
                 max_steps: int, control_dt: float = constants.CONTROL_DT):
        self.poses = [np.asarray(start_pose, float)]
        self.geodesic = [float(start_geodesic)]
        self.euclidean = [float(start_euclidean)]
        self.actions, self.human_distances, self.human_collisions = [], [], []
        self.static_collisions, self.stop_called = [], []
        self.shortest_path = float(shortest_path)
        self.max_steps = int(max_steps)
        self.control_dt = float(control_dt)

    @property
    def num_steps(self) -> int:
        return len(self.actions)

    def add_step(self, *, pose, action, human_distances, human_collision: bool, static_collision: bool,
                 geodesic: float, euclidean: float, stop_called: bool) -> None:
        self.poses.append(np.asarray(pose, float))
        self.actions.append(np.asarray(action, float))
        self.human_distances.append(np.asarray(human_distances, float))
        self.human_collisions.append(bool(human_collision))
        self.static_collisions.append(bool(static_collision))
        self.geodesic.append(float(geodesic))
        self.euclidean.append(float(euclidean))
        self.stop_called.append(bool(stop_called))

    def record(self) -> EpisodeRecord:
        poses = np.array(self.poses)
        n_humans = len(self.human_distances[0]) if self.human_distances else 0
        return EpisodeRecord(
            robot_positions=poses[:, :2], robot_yaws=poses[:, 2], actions=np.array(self.actions),
            human_distances=np.array(self.human_distances).reshape(self.num_steps, n_humans),
            human_collisions=np.array(self.human_collisions), static_collisions=np.array(self.static_collisions),
            geodesic_to_goal=np.array(self.geodesic), euclidean_to_goal=np.array(self.euclidean),
            stop_called=np.array(self.stop_called), shortest_path_length=self.shortest_path,
            control_dt=self.control_dt, max_steps=self.max_steps)

    def metrics(self, protocol: Protocol) -> dict:
        return episode_metrics(self.record(), protocol)
