"""Cartesian moves: a frame along straight lines or through poses (see :mod:`manip_planner.cartesian.path`,
:mod:`manip_planner.cartesian.follow`)."""

from manip_planner.cartesian.follow import CartesianResult, CartesianSettings, StopReason, follow
from manip_planner.cartesian.path import CartesianPath, parse_delta

__all__ = ["CartesianPath", "CartesianResult", "CartesianSettings", "StopReason", "follow", "parse_delta"]
