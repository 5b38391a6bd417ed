"""Path constraints (an axis within a tolerance of a direction, a position in a box) kept along planned paths."""

from manip_planner.constraints.kinds import Constraint, OrientationConstraint, PositionConstraint
from manip_planner.constraints.space import ConstrainedArmSpace, constrain

__all__ = ["ConstrainedArmSpace", "Constraint", "OrientationConstraint", "PositionConstraint", "constrain"]
