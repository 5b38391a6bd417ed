"""Post-processing passes: Dijkstra shortening and B-spline smoothing, run as a pipeline."""

from manip_planner.postprocess.bspline import BSplineSmoothing
from manip_planner.postprocess.pipeline import NO_POSTPROCESSING, PathPass, Pipeline
from manip_planner.postprocess.shortcut import DijkstraShortcut

__all__ = ["BSplineSmoothing", "DijkstraShortcut", "NO_POSTPROCESSING", "PathPass", "Pipeline"]
