"""A robot in a scene loaded once, and the pytest fixture factory that shares it across tests."""

from __future__ import annotations

import functools
from collections.abc import Callable
from pathlib import Path
from typing import Any, Literal

import numpy as np

from manip_planner.api import ArmPlan
from manip_planner.api import plan as plan_query
from manip_planner.robot.loader import Robot, load_robot
from manip_planner.scene.scene import Scene, load_scene
from manip_planner.spaces.arm import ArmSpace


class Cell:
    """A robot in a scene, loaded once: for tests that plan many motions in the same cell.

    Attributes:
        robot: the :class:`~manip_planner.robot.loader.Robot`.
        scene: the :class:`~manip_planner.scene.scene.Scene`.
    """

    def __init__(self, robot: Robot, scene: Scene) -> None:
        self.robot, self.scene = robot, scene

    @functools.cached_property
    def space(self) -> ArmSpace:
        """A shared :class:`~manip_planner.spaces.arm.ArmSpace` of the cell, for checks and configurations
        (:meth:`plan` plans in a fresh one, so checks never change what a plan finds)."""
        return self.new_space()

    def new_space(self) -> ArmSpace:
        """A fresh :class:`~manip_planner.spaces.arm.ArmSpace` (about 10-50 ms to build)."""
        return ArmSpace(self.robot, self.scene)

    def configuration(self, value: object) -> np.ndarray:
        """A named configuration (the scene's, then the robot's) or checked joint values, rad."""
        return self.space.configuration(value)

    def plan(self, start: object, goal: object, **kwargs: Any) -> ArmPlan:
        """:func:`manip_planner.api.plan` in this cell. Each call plans in a fresh space, so that results
        depend only on the arguments (not on earlier calls); pass ``space=`` to override."""
        kwargs.setdefault("space", self.new_space())
        return plan_query(self.robot, self.scene, start, goal, **kwargs)

    def __repr__(self) -> str:
        return f"Cell({self.robot.name!r}, {self.scene.name!r})"


def load_cell(robot: Robot | str | Path, scene: Scene | str | Path) -> Cell:
    """A :class:`Cell` from a robot and a scene (names, description / scene file paths, or objects).

    Raises:
        UnknownNameError: unknown robot or scene name (the valid names are listed).
        SceneFileError: a malformed robot or scene file.
    """
    robot_obj = load_robot(robot) if isinstance(robot, (str, Path)) else robot
    scene_obj = load_scene(scene) if isinstance(scene, (str, Path)) else scene
    return Cell(robot_obj, scene_obj)


#: pytest's fixture scopes.
FixtureScope = Literal["session", "package", "module", "class", "function"]


def make_cell_fixture(robot: Robot | str | Path, scene: Scene | str | Path, *, scope: FixtureScope = "session",
                      name: str | None = None) -> Callable[[], Cell]:
    """A pytest fixture that loads ``robot`` in ``scene`` once per ``scope`` (default: the test session).

    Assign it to a module-level name in a test module or ``conftest.py``; that name is the fixture's
    name (or pass ``name=``)::

        panda_shelf = make_cell_fixture("panda", "shelf")

        def test_reach(panda_shelf):
            plan = panda_shelf.plan("home", "mid_left", seed=0)
            ...

    The fixture returns a :class:`Cell`; do not mutate its robot or scene.
    """
    import pytest  # here, not at the top: pytest is a test dependency, not one of the package's

    @pytest.fixture(scope=scope, name=name)
    def _cell() -> Cell:
        return load_cell(robot, scene)

    return _cell


__all__ = ["Cell", "load_cell", "make_cell_fixture"]
