"""Certification of arm motions by bisection on reaches, for :class:`~manip_planner.collision.arm_checker.ArmValidityChecker`.

From a state with clearance lower bound ``c`` to a pair, the motion along a direction is free for as long
as the pair cannot close ``c`` (closing speeds per link from :meth:`SphereBroadPhase.speed_profile`). The
sphere kernels bisect on the uncovered part of each interval (:meth:`SphereBroadPhase.certify`); a state
whose spheres come within ``sphere_floor`` of touching gets its exact reach here (:func:`exact_reach`,
``mj_geomDistance`` on the same convex shapes), and the bisection resumes with it. Each function takes
the checker whose MuJoCo data, broad phases, padding and allowed contacts it uses (``checker``).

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
  ``mj_geomDistance`` on the exact convex shapes less ``distance_tolerance``, not from bounding-volume
  hierarchies;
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

import math

import mujoco
import numpy as np

from manip_planner.collision.broadphase.model import SphereBroadPhase

#: Outcomes of :func:`certify`.
PROVEN, COLLIDES, UNPROVEN = 0, 1, 2
#: ``distmax`` of the exact distance queries, m (a pair farther than this counts as this far).
EXACT_DISTMAX = 0.5
#: A ``near`` scope counts on a piece of a certified motion only this far (rad) inside its ball.
SCOPE_SHRINK = 1e-9


def exact_reach(
    checker, q: np.ndarray, v_link: np.ndarray, broad: SphereBroadPhase | None = None,
    mask: np.ndarray | None = None,
) -> float:
    """Provable free motion (rad) from a state whose spheres come near something; ``-1`` when ``q`` collides.

    The pairs whose spheres are within ``exact_below`` get their exact distance
    from ``mj_geomDistance``; when every such distance is positive the state is
    free (MuJoCo at zero margin would report nothing) and no ``mj_collision``
    is needed. Otherwise ``mj_collision`` decides. Counted.
    """
    checker.state_checks += 1
    if broad is None:  # the active set of ``q``
        broad, mask = checker._active(q)
    best, rows = broad.near_pairs(q, v_link, checker.exact_below)
    if not len(rows):
        return max(best, 0.0)
    checker.narrow_checks += 1
    m, d = checker.narrow.model, checker.narrow.data
    d.qpos[:] = q
    mujoco.mj_kinematics(m, d)
    tol, far = checker.distance_tolerance, EXACT_DISTMAX
    pad = checker.padding
    pg, og, link_of = checker._pair_geoms_list, checker._obstacle_geoms_list, checker._link_of_slot_list
    v = v_link.tolist()
    gd, sqrt = checker._bound.distance, math.sqrt  # mj_geomDistance, non-convergence caught
    touching = False
    for kind, i, j, bound, A, B in rows.tolist():
        i, j = int(i), int(j)
        if kind == 0.0:
            exact = gd(d, pg[i], og[j], far)
            speed = v[link_of[i]]
            if pad > 0.0:  # padded: a pair nearer than the padding makes the state invalid, outright
                exact -= pad
                if exact < tol:
                    return -1.0
        else:
            exact = gd(d, pg[i], pg[j], far)
            speed = v[link_of[i]] + v[link_of[j]]
        if exact <= tol:
            touching = True
            continue
        c = exact - tol if exact - tol > bound else bound
        # reach_from(c, A, B, speed), inlined: the larger of the quadratic and the linear root
        r = 2.0 * c / (A + sqrt(A * A + 4.0 * B * c)) if (A > 0.0 or B > 0.0) else math.inf
        if speed > 0.0 and c / speed > r:
            r = c / speed
        if r < best:
            best = r
    if touching:
        mujoco.mj_collision(m, d)
        if d.ncon and (mask is None or not checker.narrow.index.allowed_contacts(
                d.contact.geom1, d.contact.geom2, mask).all()):
            return -1.0
        return 0.0
    return max(best, 0.0)


def certify(
    checker, q0: np.ndarray, q1: np.ndarray, v_link: np.ndarray, min_reach: float, max_states: int,
    max_exact: int = 160,
) -> int:
    """Prove ``q0 -> q1`` free by bisection on reaches (counted).

    Returns :data:`PROVEN`, :data:`COLLIDES` or :data:`UNPROVEN`. States whose
    spheres come within ``sphere_floor`` of touching get their exact reach
    (:func:`exact_reach`), and the bisection resumes with it; a motion that
    needs more than ``max_exact`` of them is :data:`UNPROVEN` (a cost bound:
    such a motion hugs an obstacle along its length). With ``near`` scopes the
    motion is cut at their boundaries and every piece is proven with the pairs
    allowed on all of it (:meth:`ContactRules.pieces`); when some link does not
    move along the motion, each piece's start is checked whole with that piece's pairs
    (the bisection skips still links, which holds only from a start valid under them).
    """
    if not checker._scoped:
        status, _ = certify_piece(checker, q0, q1, v_link, min_reach, max_states, max_exact, checker.broad,
                                        checker._mask0)
        return status
    d = q1 - q0
    used = 0
    still = _still_links(checker.broad, v_link)
    for t0, t1, key in checker.rules.pieces(q0, q1, SCOPE_SHRINK):
        a = q0 if t0 == 0.0 else q0 + t0 * d
        b = q1 if t1 == 1.0 else q0 + t1 * d
        broad, mask = checker._broad_for(key), checker.rules.mask(key)
        if still and not _piece_start_valid(checker, a, broad, mask):
            return COLLIDES
        status, states = certify_piece(checker, a, b, v_link, min_reach, max_states - used, max_exact, broad, mask)
        used += states
        if status != PROVEN:
            return status
    return PROVEN


def _still_links(broad: SphereBroadPhase, v_link: np.ndarray) -> bool:
    """Whether some moving link (or held object) does not move along the motion (chain speed 0): the bisection
    skips it, which holds only if the piece's start is valid with the piece's own allowed pairs."""
    moving = broad.links_packed[5]
    return bool(np.any(moving & (v_link[: len(moving)] <= 0.0)))


def _piece_start_valid(checker, q: np.ndarray, broad: SphereBroadPhase, mask: np.ndarray | None) -> bool:
    """``q`` valid with a piece's active set (its broad phase and allowed mask), every link included (counted).
    A piece's pairs are those allowed on all of it, so its start may be valid only under a neighbour's looser set."""
    checker.state_checks += 1
    a, b = broad.clearance(q, 0.0)
    if a > 0.0 and b > 0.0:
        return True
    return checker._narrow_free(q, mask, broad)


def certify_piece(
    checker, q0: np.ndarray, q1: np.ndarray, v_link: np.ndarray, min_reach: float, max_states: int,
    max_exact: int, broad: SphereBroadPhase, mask: np.ndarray | None,
) -> tuple[int, int]:
    """:meth:`certify` of one piece with one active set: ``(status, states used)``."""
    if max_states <= 0:
        return UNPROVEN, 0
    known_s, known_r, stack = checker._known_s, checker._known_r, checker._stack
    n_known = 0
    used = 0
    top = 0
    while True:
        status, s, states, top = broad.certify(
            q0, q1, v_link, checker.sphere_floor, min_reach, max_states - used, known_s, known_r, n_known, stack, top
        )
        used += states
        checker.state_checks += states
        if status == 0:
            return PROVEN, used
        if status == 2:
            return UNPROVEN, used
        if status == 3:
            return COLLIDES, used
        if n_known >= min(max_exact, len(known_s)):
            return UNPROVEN, used
        length = math.sqrt(float((q1 - q0) @ (q1 - q0)))
        q = q1 if s == length else q0 + (s / length) * (q1 - q0)
        r = exact_reach(checker, q, v_link, broad, mask)
        if r < 0.0:
            return COLLIDES, used
        known_s[n_known], known_r[n_known] = s, r
        n_known += 1


__all__ = ["COLLIDES", "EXACT_DISTMAX", "PROVEN", "SCOPE_SHRINK", "UNPROVEN", "certify", "certify_piece", "exact_reach"]
