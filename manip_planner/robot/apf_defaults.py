"""The arm APF's fallback settings, defined once: :class:`APFDefaults`.

A robot's description file (``[apf]`` in ``robots/*.toml``) overrides any of them for that robot
(the Panda's ``repulsion_gain = 0.5`` was tuned on the MotionBenchMaker dev split); every key a
file leaves out takes the value here. :class:`~manip_planner.spaces.arm_field.ArmAPF` takes its
defaults from here too. (The maze's gains, after the original study, are
:class:`~manip_planner.spaces.base.APFParams`' own defaults.)
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class APFDefaults:
    """A robot's APF defaults (see :class:`manip_planner.spaces.arm_field.ArmAPF`).

    Attributes:
        links: links whose collision geometry the obstacles repel (empty: every moving link with geometry).
        influence_radius: R, m.
        attraction_gain, repulsion_gain: C and K (relative weights of two unit vectors).
        task_weight: weight of the end-effector (task-space) attraction relative
            to the joint-space attraction (weight 1).
        orientation_scale: metres of end-effector position error that count as
            one radian of orientation error, m/rad.
    """

    links: tuple[str, ...] = ()
    influence_radius: float = 0.06
    attraction_gain: float = 1.0
    repulsion_gain: float = 0.25
    task_weight: float = 1.0
    orientation_scale: float = 0.1


#: The fallback values (a description file without an ``[apf]`` table gets exactly these).
FALLBACK = APFDefaults()

__all__ = ["FALLBACK", "APFDefaults"]
