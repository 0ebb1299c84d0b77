"""Reference trajectories for the nonlinear multirotor simulator (seed section TrajGen).

The protocol and shared helpers are in :mod:`~dnnmrft_cli.sim.reference`; the
trajectories in :mod:`~dnnmrft_cli.sim.figure_eight` (the seed's benchmark),
:mod:`~dnnmrft_cli.sim.set_points` (hover, steps) and :mod:`~dnnmrft_cli.sim.waypoints`.
This module gathers them under one name.
"""

from __future__ import annotations

from dnnmrft_cli.sim.figure_eight import FigureEight, parse_size
from dnnmrft_cli.sim.reference import Reference, Trajectory, dense_sample, peaks
from dnnmrft_cli.sim.set_points import Hover, Steps
from dnnmrft_cli.sim.waypoints import TimeCurve, Waypoints

__all__ = [
    "FigureEight",
    "Hover",
    "Reference",
    "Steps",
    "TimeCurve",
    "Trajectory",
    "Waypoints",
    "dense_sample",
    "parse_size",
    "peaks",
]
