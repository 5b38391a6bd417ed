"""What an arm space hands to a compiled planner loop: its packed buffers, once per space, and the counters
the loop reports back.

:meth:`ArmSpace.compiled_world() <manip_planner.spaces.arm.ArmSpace.compiled_world>` returns an
:class:`ArmWorld` when every motion check and field evaluation of the space can run in compiled code (a
certified space on :class:`~manip_planner.collision.arm_checker.ArmValidityChecker`, the compiled field, no
``near`` scopes), else ``None`` (the planner then runs its Python loop). The buffers are the space's own: the
world is valid for the space's thread, and only while the space lives. Units: rad, m.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from manip_planner.collision.certify import CertifyBuffers


class FieldBuffers(NamedTuple):
    """The compiled field's inputs (:func:`~manip_planner.spaces.arm_field_kernel.field_eval`).

    Attributes:
        ints, floats: the packed field model.
        allowed: ``(slots, obstacles) int8`` allowed-contact mask (constant: no ``near`` scopes).
        task_weight, orientation_scale_sq, min_distance: the arm APF settings (m for the distance).
    """

    ints: np.ndarray
    floats: np.ndarray
    allowed: np.ndarray
    task_weight: float
    orientation_scale_sq: float
    min_distance: float


class ArmWorld(NamedTuple):
    """An arm space's packed world for compiled loops.

    Attributes:
        bounds: ``(4, dof)``: lower and upper joint limits (rad), then the same widened by 1e-9 rad (the limits'
            test of a motion's end).
        certify: the certifier's buffers; field: the field's.
    """

    bounds: np.ndarray
    certify: CertifyBuffers
    field: FieldBuffers


class LoopCounts(NamedTuple):
    """What a compiled loop did, for the space's counters.

    Attributes:
        motions: motion checks; unproven: of those, the ones not provable within the caps;
        states: states bounded; exact_states: of those, states that needed exact distances;
        apf_calls: field evaluations with repulsion.
    """

    motions: int
    unproven: int
    states: int
    exact_states: int
    apf_calls: int


__all__ = ["ArmWorld", "CertifyBuffers", "FieldBuffers", "LoopCounts"]
