"""Plots, episode replays and self-contained HTML reports of adacorl's runs."""

from .plots import belief_figure, elbo_figure, parameter_figure, reward_figure, to_svg
from .replay import episode_frames, layout_of
from .report import Report, report_run

__all__ = ["to_svg", "elbo_figure", "parameter_figure", "belief_figure", "reward_figure",
           "episode_frames", "layout_of", "Report", "report_run"]
