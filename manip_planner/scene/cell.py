"""What a robot cell declares besides its obstacles: allowed contacts and held objects.

* :class:`AllowedContact` (one entry of an allowed-collision matrix): contact between
  a link, or a *group* of links, and the obstacles of one name is not a collision.
  Groups: ``"gripper"`` is the link the robot's end-effector frame is attached to
  and every link below it in the URDF tree (Panda: ``panda_hand`` and both fingers;
  UR5: ``wrist_3_link`` and ``ee_link``); ``"arm"`` is every moving link. The name of
  a held object may stand for a link. With ``near`` (a named configuration: the
  scene's, e.g. an MBM problem's ``"start"`` / ``"goal"``, or the robot's) and
  ``within`` (rad), the contact is allowed only at states ``q`` with
  ``||q - near||_2 <= within`` (Euclidean distance in joint space, rad).
* :class:`HeldObject`: a primitive obstacle attached to a link, with its pose in that
  link's body frame (Pinocchio's link frame, m). It moves with the link, is checked
  against the scene's obstacles and against every link except those it may
  ``touch``: by default the link it is attached to and the links adjacent to it
  (joined by a joint, e.g. the Panda's hand and its fingers when held by
  ``panda_hand``). Links welded to the carrying link (carried by the same joint:
  the Panda's ``panda_link7``, hand and fingers) never move relative to the object:
  they are checked once, when it is attached (touching one that is not in ``touch``
  is a :class:`~manip_planner.errors.HeldObjectCollisionError`), like static pairs.
* :class:`StaticContactWarning`: a pair in which neither side can move (a static
  link of the robot, i.e. one before the first arm joint, against an obstacle)
  touches. Such a pair is no planning constraint: it is reported once, when the
  checker is built, and ignored.

Scene file sections (see :mod:`manip_planner.scene.scene`)::

    [[allow]]
    link = "gripper"            # a link, a group ("gripper", "arm") or a held object's name
    obstacle = "cube"           # every obstacle of this name
    near = "goal"               # optional: only within `within` rad of this named configuration
    within = 0.3                # rad, > 0; required with `near`

    [[held]]
    link = "panda_hand"         # the carrying link
    obstacle = "cube"           # an obstacle of the scene, taken out of the obstacles; its pose
                                # relative to the link is where it is at configuration `at`
    at = "start"                # named configuration at which the link holds it (with `obstacle`)
    # or a new primitive in the link frame: type, pos, quat_wxyz, half_extents / radius / length
    touch = ["panda_leftfinger"]  # optional: links it may touch (default: see above)
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

from manip_planner.errors import InvalidParameterError

if TYPE_CHECKING:  # pragma: no cover
    from manip_planner.scene.obstacle import Obstacle


class StaticContactWarning(UserWarning):
    """A static link of the robot touches a static obstacle (no planning constraint; the pair is ignored)."""


#: Shapes a held object may have (primitives; each has a covering-sphere model, see worlds/contacts.py).
HELD_TYPES = ("box", "cylinder", "sphere")

#: Link groups an :class:`AllowedContact` may name.
GROUPS = ("gripper", "arm")


@dataclass(frozen=True)
class AllowedContact:
    """Contact between ``link`` (a link, a group or a held object's name) and every obstacle named ``obstacle``
    is allowed; with ``near``, only at states within ``within`` rad (joint-space Euclidean) of that named
    configuration."""

    link: str
    obstacle: str
    near: str | None = None
    within: float | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.link, str) or not self.link:
            raise InvalidParameterError(f"an allowed contact needs a link name, got {self.link!r}")
        if not isinstance(self.obstacle, str) or not self.obstacle:
            raise InvalidParameterError(f"an allowed contact needs an obstacle name, got {self.obstacle!r}")
        if (self.near is None) != (self.within is None):
            raise InvalidParameterError("an allowed contact takes `near` and `within` together (or neither)")
        if self.within is not None:
            w = self.within
            if isinstance(w, bool) or not isinstance(w, (int, float)) or not math.isfinite(w) or w <= 0:
                raise InvalidParameterError(f"within must be a finite number of rad > 0, got {w!r}")
            object.__setattr__(self, "within", float(w))


@dataclass(frozen=True)
class HeldObject:
    """A primitive attached to ``link``.

    Attributes:
        shape: the primitive, its ``pos`` / ``quat_wxyz`` in the link's body frame (m).
        link: the carrying link.
        touch: links it may touch (``None``: the carrying link, its adjacent links and the links welded to it).
        name: label (default: the shape's name).
    """

    shape: "Obstacle"
    link: str
    touch: tuple[str, ...] | None = None
    name: str = ""

    def __post_init__(self) -> None:
        if not isinstance(self.link, str) or not self.link:
            raise InvalidParameterError(f"a held object needs a link name, got {self.link!r}")
        if getattr(self.shape, "type", None) not in HELD_TYPES:
            raise InvalidParameterError(f"a held object is one of {', '.join(HELD_TYPES)}, got "
                                        f"{getattr(self.shape, 'type', self.shape)!r}")
        if self.touch is not None:
            object.__setattr__(self, "touch", tuple(str(t) for t in self.touch))
        if not self.name:
            object.__setattr__(self, "name", self.shape.name or "held")


__all__ = ["AllowedContact", "GROUPS", "HELD_TYPES", "HeldObject", "StaticContactWarning"]
