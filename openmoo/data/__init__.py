"""Demonstration datasets: versioned on-disk format, parallel resumable collection, reading."""

from openmoo.data.collect import MIXES, Plan, collect, make_plan
from openmoo.data.dataset import Dataset, check, plot_stats
from openmoo.data.format import FORMAT_VERSION, DatasetError, EpisodeFile

__all__ = ["FORMAT_VERSION", "MIXES", "Dataset", "DatasetError", "EpisodeFile", "Plan", "check", "collect", "make_plan", "plot_stats"]
