"""Tasks: stages run one after another (pick and place as one call); see :mod:`manip_planner.tasks.spec`,
:mod:`manip_planner.tasks.load` and :mod:`manip_planner.tasks.run`."""

from manip_planner.tasks.load import load_task
from manip_planner.tasks.run import StageResult, TaskResult, run_task
from manip_planner.tasks.spec import AttachStage, CartesianStage, DetachStage, MoveStage, Task, pick_and_place

__all__ = [
    "AttachStage",
    "CartesianStage",
    "DetachStage",
    "MoveStage",
    "StageResult",
    "Task",
    "TaskResult",
    "load_task",
    "pick_and_place",
    "run_task",
]
