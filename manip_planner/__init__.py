"""manip_planner: collision-free motion planning for robot arms with APF-guided RRT-Connect."""

import importlib
from typing import TYPE_CHECKING

from manip_planner.query.budget import Budget, CancelToken
from manip_planner.errors import (
    InvalidParameterError,
    InvalidStateError,
    ManipPlannerError,
    MissingFileError,
    NonFiniteStateError,
    OutOfBoundsError,
    OutputError,
    PlanningFailedError,
    SceneFileError,
    StateDimensionError,
    UnknownNameError,
)
if TYPE_CHECKING:  # the lazy names below, for type checkers
    from manip_planner.planners import APFSteering, Attraction, RRTConnect, StraightSteering, make_planner
    from manip_planner.postprocess import BSplineSmoothing, DijkstraShortcut, Pipeline
    from manip_planner.query.goals import GoalSet, JointGoal, PoseGoal, PositionGoal
    from manip_planner.query.result import CheckCounts, PlanResult, Status, TreeData, path_length
    from manip_planner.query.solve import solve
    from manip_planner.spaces.base import APFParams, PlanningSpace, SpaceBase
    from manip_planner.spaces.maze2d import Circle, Maze2D, Rectangle, load_maze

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
    "GoalSet",
    "InvalidParameterError",
    "InvalidStateError",
    "JointGoal",
    "ManipPlannerError",
    "MissingFileError",
    "Maze2D",
    "NonFiniteStateError",
    "OutOfBoundsError",
    "OutputError",
    "PlanResult",
    "PlanningFailedError",
    "PlanningSpace",
    "Pipeline",
    "PoseGoal",
    "PositionGoal",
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
    # arms (imported on first use: they load MuJoCo and Pinocchio)
    *sorted(
        [
            "ArmAPF", "ArmPlan", "ArmSpace", "CollisionChecker", "GoalRegion", "IKSettings", "IKSolver", "KinematicPlayback", "MBMProblem", "Obstacle",
            "PDPlayback", "PlaybackReport", "Player", "ProximityModel", "Robot", "Scene", "TimeParameterization",
            "Trajectory", "available_robots", "available_scenes", "load_mbm_problem", "load_mbm_problems",
            "load_robot", "load_scene", "plan", "plan_cartesian", "plan_mbm", "play", "stop_and_go",
            "time_parameterize",
            "CartesianPath", "CartesianPlan", "CartesianSettings",
        ]
    ),
]
__version__ = "0.1.0"

_LAZY = {
    # imported on first use like the arm API: numba, scipy and MuJoCo stay out of ``import manip_planner``
    "manip_planner.query.goals": ("GoalSet", "JointGoal", "PoseGoal", "PositionGoal"),
    "manip_planner.planners": ("APFSteering", "Attraction", "RRTConnect", "StraightSteering", "make_planner"),
    "manip_planner.postprocess": ("BSplineSmoothing", "DijkstraShortcut", "Pipeline"),
    "manip_planner.query.solve": ("solve",),
    "manip_planner.query.result": ("CheckCounts", "PlanResult", "Status", "TreeData", "path_length"),
    "manip_planner.spaces.base": ("APFParams", "PlanningSpace", "SpaceBase"),
    "manip_planner.spaces.maze2d": ("Circle", "Maze2D", "Rectangle", "load_maze"),
    "manip_planner.api": ("ArmPlan", "plan", "plan_mbm"),
    "manip_planner.cartesian.plan": ("CartesianPlan", "plan_cartesian"),
    "manip_planner.cartesian": ("CartesianPath", "CartesianSettings"),
    "manip_planner.collision.mujoco": ("CollisionChecker", "ProximityModel"),
    "manip_planner.query.ik": ("GoalRegion", "IKSettings", "IKSolver"),
    "manip_planner.execution.playback": ("KinematicPlayback", "PDPlayback", "PlaybackReport", "Player", "play"),
    "manip_planner.robot.loader": ("Robot", "available_robots", "load_robot"),
    "manip_planner.scene.scene": ("MBMProblem", "Obstacle", "Scene", "available_scenes", "load_mbm_problem", "load_mbm_problems", "load_scene"),
    "manip_planner.execution.trajectory": ("TimeParameterization", "Trajectory", "stop_and_go", "time_parameterize"),
    "manip_planner.spaces.arm": ("ArmAPF", "ArmSpace"),
}


def __getattr__(name: str):
    """Import the API on first use (PEP 562), so that ``import manip_planner`` stays light (under 1 s:
    ``python -X importtime -c "import manip_planner"``; benchmarks/startup.py)."""
    for module, names in _LAZY.items():
        if name in names:
            value = getattr(importlib.import_module(module), name)
            globals()[name] = value
            return value
    raise AttributeError(f"module 'manip_planner' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
