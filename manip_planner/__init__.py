"""manip_planner: collision-free motion planning for robot arms with APF-guided RRT-Connect."""

import importlib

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
from manip_planner.query.goals import GoalSet, JointGoal, PoseGoal, PositionGoal
from manip_planner.planners import APFSteering, Attraction, RRTConnect, StraightSteering, make_planner
from manip_planner.postprocess import BSplineSmoothing, DijkstraShortcut, Pipeline
from manip_planner.query.solve import solve
from manip_planner.query.result import CheckCounts, PlanResult, Status, TreeData, path_length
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
    # arms (imported on first use: they load MuJoCo, Pinocchio and toppra)
    *sorted(
        [
            "ArmAPF", "ArmPlan", "ArmSpace", "CollisionChecker", "GoalRegion", "IKSettings", "IKSolver", "KinematicPlayback", "MBMProblem", "Obstacle",
            "PDPlayback", "PlaybackReport", "Player", "ProximityModel", "Robot", "Scene", "TimeParameterization",
            "Trajectory", "available_robots", "available_scenes", "load_mbm_problem", "load_mbm_problems",
            "load_robot", "load_scene", "plan", "plan_mbm", "play", "stop_and_go", "time_parameterize",
        ]
    ),
]
__version__ = "0.1.0"

_LAZY = {
    "manip_planner.api": ("ArmPlan", "plan", "plan_mbm"),
    "manip_planner.collision.mujoco": ("CollisionChecker", "ProximityModel"),
    "manip_planner.query.ik": ("GoalRegion", "IKSettings", "IKSolver"),
    "manip_planner.execution.playback": ("KinematicPlayback", "PDPlayback", "PlaybackReport", "Player", "play"),
    "manip_planner.robot.loader": ("Robot", "available_robots", "load_robot"),
    "manip_planner.scene.scene": ("MBMProblem", "Obstacle", "Scene", "available_scenes", "load_mbm_problem", "load_mbm_problems", "load_scene"),
    "manip_planner.execution.trajectory": ("TimeParameterization", "Trajectory", "stop_and_go", "time_parameterize"),
    "manip_planner.spaces.arm": ("ArmAPF", "ArmSpace"),
}


def __getattr__(name: str):
    """Import the arm API on first use (PEP 562), so that ``import manip_planner`` stays light."""
    for module, names in _LAZY.items():
        if name in names:
            value = getattr(importlib.import_module(module), name)
            globals()[name] = value
            return value
    raise AttributeError(f"module 'manip_planner' has no attribute {name!r}")
