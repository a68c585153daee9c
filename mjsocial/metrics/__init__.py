"""Episode metrics (SR, SPL, PSC, H-Coll, Total and extras), evaluation protocols and aggregation."""

from mjsocial.metrics.aggregate import aggregate
from mjsocial.metrics.episode import EpisodeRecord, episode_metrics, total_score
from mjsocial.metrics.protocols import PROTOCOLS, Protocol, get_protocol

__all__ = ["EpisodeRecord", "PROTOCOLS", "Protocol", "aggregate", "episode_metrics", "get_protocol", "total_score"]
