"""manip_planner: collision-free motion planning for robot arms with APF-guided RRT-Connect."""

from manip_planner.budget import Budget, CancelToken
from manip_planner.errors import (
    InvalidParameterError,
    InvalidStateError,
    ManipPlannerError,
    NonFiniteStateError,
    OutOfBoundsError,
    PlanningFailedError,
    SceneFileError,
    StateDimensionError,
    UnknownNameError,
)
from manip_planner.planners import APFSteering, Attraction, RRTConnect, StraightSteering, make_planner
from manip_planner.postprocess import BSplineSmoothing, DijkstraShortcut, Pipeline
from manip_planner.query import solve
from manip_planner.result import CheckCounts, PlanResult, Status, TreeData, path_length
from manip_planner.space import APFParams, PlanningSpace, SpaceBase
from manip_planner.worlds.maze2d import Circle, Maze2D, Rectangle, load_maze

__all__ = [
    "APFParams",
    "APFSteering",
    "Attraction",
    "BSplineSmoothing",
    "Budget",
    "CancelToken",
    "CheckCounts",
    "Circle",
    "DijkstraShortcut",
    "InvalidParameterError",
    "InvalidStateError",
    "ManipPlannerError",
    "Maze2D",
    "NonFiniteStateError",
    "OutOfBoundsError",
    "PlanResult",
    "PlanningFailedError",
    "PlanningSpace",
    "Pipeline",
    "RRTConnect",
    "Rectangle",
    "SceneFileError",
    "SpaceBase",
    "StateDimensionError",
    "Status",
    "StraightSteering",
    "TreeData",
    "UnknownNameError",
    "load_maze",
    "make_planner",
    "path_length",
    "solve",
]
__version__ = "0.1.0"
