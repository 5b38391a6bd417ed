"""Certification of arm motions by bisection on reaches, for
:class:`~manip_planner.collision.arm_checker.ArmValidityChecker`.

From a state with clearance lower bound ``c`` to a pair, the motion along a direction is free for as long
as the pair cannot close ``c`` (closing speeds per link from :meth:`SphereBroadPhase.speed_profile`). One
compiled call per motion (:func:`~manip_planner.collision.broadphase.certify_kernel.certify_motion`) bisects
on the uncovered part of each interval, with sphere reaches, and with exact reaches (GJK on MuJoCo's
convex shapes, :mod:`~manip_planner.collision.broadphase.exact`) at states whose spheres come within
``sphere_floor`` of touching. With ``near`` scopes the motion is cut at their boundaries and every piece
is proven with the pairs allowed on all of it (:meth:`ContactRules.pieces`): one compiled call per piece.

Method: adaptive dynamic collision checking, after F. Schwarzer, M. Saha and J.-C. Latombe, "Adaptive
dynamic collision checking for single and multiple articulated robots in complex environments", IEEE
Transactions on Robotics 21(3), 2005: a segment is free when bounds on how far the objects' points travel
along it are smaller than the distance lower bounds at its two ends; otherwise it is split. Differences:

* reaches: from a state with clearance ``c`` the motion is free for an arc length the pairs cannot close;
  ``[a, b]`` is covered when ``reach(a) + reach(b) >= b - a``, with the state's reach (the minimum over its
  pairs) at each end, where the paper tests each pair of objects on its own;
* closing speeds per covering sphere and state: displacement after ``s`` at most ``A s + B s^2`` (``A`` from
  the sphere centre's distances to the moving joint axes now, ``B`` how fast they can grow), and never more
  than the link's chain bound ``v s`` (the paper's kind of bound); a self pair closes at both links' sum;
* distance lower bounds from the covering spheres, and near contact (spheres within ``sphere_floor``) from
  GJK's dual lower bound on the exact convex shapes less ``distance_tolerance``
  (:mod:`~manip_planner.collision.broadphase.gjk`), not from bounding-volume hierarchies;
* bisection at the middle of an interval's uncovered part ``[a + reach(a), b - reach(b)]``, end state first,
  depth first;
* padding: the test runs on ``distance - padding`` (grown obstacles in the broad phase, exact obstacle
  distances less the padding); self pairs keep zero padding;
* allowed contacts are masked out of the pairs; ``near`` scopes cut the motion into pieces, each proven with
  the pairs allowed on all of it;
* a motion not proven within ``min_reach``, ``max_states`` and ``max_exact`` is rejected (:data:`UNPROVEN`),
  never assumed free.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import numpy as np

from manip_planner.collision.broadphase.certify_kernel import CertifyStatus, certify_motion
from manip_planner.collision.broadphase.exact import ShapePack, flatten_shapes
from manip_planner.collision.broadphase.model import SphereBroadPhase
from manip_planner.collision.contacts import ContactRules

#: Outcomes of :meth:`MotionCertifier.certify` (the members of :class:`CertifyStatus`).
PROVEN, COLLIDES, UNPROVEN = CertifyStatus.PROVEN, CertifyStatus.COLLIDES, CertifyStatus.UNPROVEN
#: A ``near`` scope counts on a piece of a certified motion only this far (rad) inside its ball.
SCOPE_SHRINK = 1e-9
_STATUSES = tuple(CertifyStatus)  # by value: a tuple lookup is cheaper than CertifyStatus(value)
#: Most exact states of one motion (a cost bound: such a motion hugs an obstacle along its length).
MAX_EXACT = 160


#: Speed (m per unit of motion) given to links that do not move along a scoped motion
#: (see :func:`_still_links_watched`).
STILL_LINK_SPEED = 1e-12


def _still_links_watched(broad: SphereBroadPhase, v_link: np.ndarray) -> np.ndarray:
    """``v_link`` with every moving link (or held object) whose chain speed along the motion is 0 given
    :data:`STILL_LINK_SPEED`: the kernels skip a link of zero speed, which holds only from a start valid with the
    same allowed pairs, and a piece of a scoped motion may start valid only under its neighbour's looser set. At
    a tiny speed the link's pairs are bounded at every state the bisection visits (touching ones exactly), at a
    reach so long that they cost no extra states."""
    moving = np.asarray(broad.links_packed.moving, dtype=bool)
    L = len(moving)
    still = moving & (v_link[:L] <= 0.0)
    if not still.any():
        return v_link
    out = np.array(v_link, dtype=float)
    out[:L][still] = STILL_LINK_SPEED
    return out


class CertifyBuffers(NamedTuple):
    """The compiled certifier's inputs (:func:`~manip_planner.collision.broadphase.certify_kernel.certify_motion`).

    Attributes:
        speed_radii: ``(L, dof)`` per slot and joint, the chain bound of the slot's speed (m per rad of that joint).
        ints, floats, scratch, geom_link: the broad phase's packed model
            (:mod:`~manip_planner.collision.broadphase.layout`).
        shape_ints, shape_floats: the exact shapes (:func:`~manip_planner.collision.broadphase.exact.flatten_shapes`).
        stack, rows: the certifier's scratch (``(K, 4)``, ``(R, 6)``).
        floor, threshold, padding, tolerance: m (see :class:`~manip_planner.collision.certify.MotionCertifier`).
        min_reach: rad; max_states, max_exact: the caps of one motion.
    """

    speed_radii: np.ndarray
    ints: np.ndarray
    floats: np.ndarray
    scratch: np.ndarray
    geom_link: np.ndarray
    shape_ints: np.ndarray
    shape_floats: np.ndarray
    stack: np.ndarray
    rows: np.ndarray
    floor: float
    threshold: float
    padding: float
    tolerance: float
    min_reach: float
    max_states: int
    max_exact: int


class MotionCertifier:
    """Proves straight arm motions free; owns its scratch buffers (one per thread, like its checker).

    Args:
        rules: the allowed contacts (their ``near`` scopes cut motions into pieces).
        broad_for: the sphere broad phase of an active set (a key of ``rules``).
        shapes: the exact shapes, in the broad phases' slot order then the obstacles'.
        padding: m, taken off exact obstacle distances (the broad phases' obstacles are grown by it).
        tolerance: m, taken off every exact distance.
        sphere_floor: a state whose spheres come within this (m) gets its exact reach.
        exact_below: pairs whose spheres come within this (m) get exact distances there.

    Attributes:
        states, exact_states: states bounded so far, and of those the ones that needed exact distances.
    """

    def __init__(
        self, rules: ContactRules, broad_for: Callable[[tuple[bool, ...]], SphereBroadPhase], shapes: ShapePack,
        *, padding: float, tolerance: float, sphere_floor: float, exact_below: float,
    ) -> None:
        self.rules = rules
        self.broad_for = broad_for
        self.shapes = shapes
        self._si, self._sf = flatten_shapes(shapes)
        self.padding, self.tolerance = float(padding), float(tolerance)
        self.sphere_floor, self.exact_below = float(sphere_floor), float(exact_below)
        self.states = 0
        self.exact_states = 0
        self._stack = np.empty((8192, 4))
        self._rows = np.empty((64, 6))

    def certify(
        self, q0: np.ndarray, q1: np.ndarray, v_link: np.ndarray, min_reach: float, max_states: int,
        max_exact: int = MAX_EXACT,
    ) -> CertifyStatus:
        """Prove ``q0 -> q1`` free: :data:`PROVEN`, :data:`COLLIDES` or :data:`UNPROVEN` (counted)."""
        if not self.rules.scope_centres:
            return self.piece(q0, q1, v_link, min_reach, max_states, max_exact, self.broad_for(()))[0]
        d = q1 - q0
        used = 0
        v_link = _still_links_watched(self.broad_for(()), v_link)
        for t0, t1, key in self.rules.pieces(q0, q1, SCOPE_SHRINK):
            a = q0 if t0 == 0.0 else q0 + t0 * d
            b = q1 if t1 == 1.0 else q0 + t1 * d
            status, states = self.piece(a, b, v_link, min_reach, max_states - used, max_exact, self.broad_for(key))
            used += states
            if status != PROVEN:
                return status
        return PROVEN

    def buffers(self, speed_radii: np.ndarray, min_reach: float, max_states: int,
                max_exact: int = MAX_EXACT) -> CertifyBuffers | None:
        """The inputs of the compiled certification of this certifier's motions (no ``near`` scope: one active set),
        for compiled loops; ``None`` with ``near`` scopes (their motions are cut into pieces in Python)."""
        if self.rules.scope_centres:
            return None
        ints, floats, scratch, geom_link = self.broad_for(()).packed_model()
        return CertifyBuffers(np.array(speed_radii, dtype=np.float64), ints, floats, scratch, geom_link,
                              self._si, self._sf, self._stack, self._rows, self.sphere_floor, self.exact_below,
                              self.padding, self.tolerance, float(min_reach), int(max_states), int(max_exact))

    def record(self, states: int, exact_states: int) -> None:
        """Count ``states`` bounded (``exact_states`` of them exactly) by a compiled loop with :meth:`buffers`."""
        self.states += int(states)
        self.exact_states += int(exact_states)

    def warm_up(self, q: np.ndarray, v_link: np.ndarray) -> None:
        """Run the compiled certification once (so that compiling or loading numba's cache happens here, not
        inside a query's budget); counters unchanged."""
        n, e = self.states, self.exact_states
        broad = self.broad_for(())
        self.piece(q, q + 0.1, v_link, 1e-9, 4, 2, broad)
        self.states, self.exact_states = n, e

    def piece(
        self, q0: np.ndarray, q1: np.ndarray, v_link: np.ndarray, min_reach: float, max_states: int,
        max_exact: int, broad: SphereBroadPhase,
    ) -> tuple[CertifyStatus, int]:
        """:meth:`certify` of one piece with one active set's broad phase: ``(status, states used)``."""
        if max_states <= 0:
            return UNPROVEN, 0
        ints, floats, scratch, geom_link = broad.packed_model()
        status, states, exact = certify_motion(
            np.asarray(q0, dtype=float), np.asarray(q1, dtype=float), v_link, ints, floats, scratch, self._si, self._sf,
            geom_link, self.sphere_floor, self.exact_below, self.padding, self.tolerance, float(min_reach),
            int(max_states), int(max_exact), self._stack, self._rows,
        )
        self.states += int(states)
        self.exact_states += int(exact)
        return _STATUSES[status], int(states)


__all__ = ["COLLIDES", "CertifyBuffers", "CertifyStatus", "MAX_EXACT", "MotionCertifier", "PROVEN", "SCOPE_SHRINK",
           "UNPROVEN"]
