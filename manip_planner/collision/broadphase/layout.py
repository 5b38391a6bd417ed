"""The packed data layout of the compiled collision layer: one NamedTuple per pack.

:class:`~manip_planner.collision.broadphase.model.SphereBroadPhase` builds these once per robot, scene,
padding and allowed-contact mask; :func:`~manip_planner.collision.broadphase.packed.pack` flattens them
into two buffers ``(ints, floats)`` and :func:`~manip_planner.collision.broadphase.packed.unpack` returns
views of the buffers as the same NamedTuples inside compiled code (numba reads their fields by name).
The exact shapes are :class:`~manip_planner.collision.broadphase.exact.ShapePack`.

Sizes: ``J`` joints (Pinocchio's order, which is topological), ``S`` spheres, ``L`` slots (the robot's
links with geometry, then one per held object), ``P`` checked self pairs of slots, ``O`` obstacles.
Units: m, rad.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np


class Chain(NamedTuple):
    """The kinematic chain.

    Attributes:
        parent: ``(J,) int64`` parent joint, ``-1`` for the base.
        q_index: ``(J,) int64`` the joint's coordinate in ``q``.
        kind: ``(J,) int64`` ``kernel.REVOLUTE`` or ``kernel.PRISMATIC``.
        R, p: ``(J, 3, 3)``, ``(J, 3)`` the joint's placement in its parent's frame.
        axis: ``(J, 3)`` unit axis in the joint's frame.
        base_R, base_p: ``(3, 3)``, ``(3,)`` the base frame in the world.
    """

    parent: np.ndarray
    q_index: np.ndarray
    kind: np.ndarray
    R: np.ndarray
    p: np.ndarray
    axis: np.ndarray
    base_R: np.ndarray
    base_p: np.ndarray


class Spheres(NamedTuple):
    """The covering spheres, grouped by slot (slot ``l`` owns ``Links.start[l] : Links.end[l]``).

    Attributes:
        joint: ``(S,) int64`` the joint that carries the sphere (``-1``: the base).
        centre: ``(S, 3)`` centre in that joint's frame.
        radius: ``(S,)``.
    """

    joint: np.ndarray
    centre: np.ndarray
    radius: np.ndarray


class Links(NamedTuple):
    """The slots (links, then held objects).

    Attributes:
        start, end: ``(L,) int64`` the slot's sphere range.
        joint: ``(L,) int64`` the joint that carries it (``-1``: the base).
        centre, radius: ``(L, 3)``, ``(L,)`` a sphere around all its spheres (joint frame; radius -1: none).
        moving: ``(L,)`` nonzero when some joint moves the slot (static links are not tested against obstacles).
    """

    start: np.ndarray
    end: np.ndarray
    joint: np.ndarray
    centre: np.ndarray
    radius: np.ndarray
    moving: np.ndarray


class Obstacles(NamedTuple):
    """The scene's primitives as the sphere kernels see them (grown by the padding).

    Attributes:
        kind: ``(O,) int64`` ``kernel.BOX``, ``kernel.CYLINDER`` or ``kernel.SPHERE``.
        R, p: ``(O, 3, 3)``, ``(O, 3)`` world pose.
        size: ``(O, 3)`` MuJoCo's size triple of the (grown) kernel shape.
        skip: ``(L, O) int64`` nonzero where the slot / obstacle contact is allowed (never tested).
    """

    kind: np.ndarray
    R: np.ndarray
    p: np.ndarray
    size: np.ndarray
    skip: np.ndarray


class Scratch(NamedTuple):
    """Per-call work space (views of one buffer): joint frames and world centres at the current state.

    Attributes:
        oR, op: ``(J, 3, 3)``, ``(J, 3)`` world rotation and origin of every joint frame.
        sphere_w: ``(S, 3)`` world sphere centres; ``link_w``: ``(L, 3)`` world slot centres.
    """

    oR: np.ndarray
    op: np.ndarray
    sphere_w: np.ndarray
    link_w: np.ndarray


__all__ = ["Chain", "Links", "Obstacles", "Scratch", "Spheres"]
