"""Per-vehicle records from snapshots, and the aggregates of the paper and beyond."""

from harl_aim.metrics.aggregate import Summary, summarize
from harl_aim.metrics.recorder import Recorder

__all__ = ["Recorder", "Summary", "summarize"]
