"""Certification of the executed path: which corner blends keep the padding, and a proof of the whole path.

The trajectory of :mod:`manip_planner.execution.trajectory` follows the straight parts of the polyline
exactly and replaces each corner by a quadratic Bezier blend of half-length ``l_i`` (rad). This module
chooses the ``l_i`` and proves the executed path free:

* a blend is proven by reaches, as the certified motion validator proves a straight motion: at a state of
  the blend, :meth:`~manip_planner.collision.arm_checker.ArmValidityChecker.exact_reach` with speed bounds
  that hold for every direction the blend can take from there (:func:`cone_profile`: the blend's chords
  are ``s w`` with ``|w_k| <= max(|u_{i-1,k}|, |u_{i,k}|)``) gives how far it provably keeps the padding;
  the next state is taken there (:func:`certify_blend`), and the blend is proven when the reaches cover it
  to its end. A corner whose blend cannot be proven tries one a third as long,
  :attr:`TimeParameterization.blend_tries` times, and is then passed at rest (``l_i = 0``);
* every straight part (between two blends) is proven by the space's certified motion validator, at the
  padding, or at its departure's own floor on the first and last segment when the start or goal lies
  within the padding (:mod:`manip_planner.query.departure`); blends next to a departure keep the padding.
  A straight part whose own proof gives up is free when its whole segment is proven at the same padding
  (it lies on that segment);

Blends are proven with the active set without allowed contacts (a contact allowed near a goal is not
used on a blend). A space without the sphere broad phase gets no blends (every corner passed at rest).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from manip_planner.collision.certify import COLLIDES, PROVEN, UNPROVEN
from manip_planner.execution.trajectory import TimeParameterization, clean_path, max_blends
from manip_planner.query.budget import CancelToken
from manip_planner.query.departure import DEPARTURE_SLACK, obstacle_distance

#: States one blend may use before it counts as unproven.
BLEND_MAX_STATES = 64
#: A straight part shorter than this (rad) is checked as one state (rounding of blends that meet).
DEGENERATE = 1e-9
#: Smallest useful ball reach, rad.
MIN_REACH = 1e-6


@dataclass(frozen=True)
class PathCertificate:
    """What the certification of an executed path found.

    Attributes:
        blends: ``(N,)`` blend half-length per waypoint of the cleaned path, rad (0: passed at rest).
        proven: every blend and every straight part was proven free; ``None`` when the check was cut short
            (cancelled, or the budget ran out before the straight parts were proven).
        padding: the padding (m) proven outside the departures.
        floors: ``(start, goal)`` the padding (m) proven on a departure segment, ``None`` where there is none.
        tried: blends tried (every length counts); states: reach states used by the blends.
        out_of_time: corners left at rest because the stage's budget ran out before their blend was tried.
        message: what was given up or failed ("" when nothing).
    """

    blends: np.ndarray
    proven: bool | None
    padding: float
    floors: tuple[float | None, float | None] = (None, None)
    tried: int = 0
    states: int = 0
    out_of_time: int = 0
    message: str = ""
    failed_parts: tuple[int, ...] = field(default=())

    @property
    def clearance_bound(self) -> float:
        """A true lower bound (m) on the executed path's distance to the obstacles, departures included."""
        return min([self.padding] + [f for f in self.floors if f is not None])


def cone_profile(checker, u_in: np.ndarray, u_out: np.ndarray) -> np.ndarray:
    """Per-link speed bounds (m per unit of motion) for every motion ``s w`` with ``|w_k| <= max(|u_in,k|,
    |u_out,k|)``, in the layout of :meth:`SphereBroadPhase.speed_profile` (the chain bound ``R @ |w|`` and the
    bounding coordinates; both kernels' terms are linear in ``|w|``, so the elementwise bound bounds them)."""
    bound = np.maximum(np.abs(u_in), np.abs(u_out))
    return np.concatenate([checker.broad.chain_speeds(bound), bound])


def certify_blend(checker, corner: np.ndarray, u_in: np.ndarray, u_out: np.ndarray, length: float,
                  max_states: int = BLEND_MAX_STATES) -> tuple[int, int]:
    """Prove the blend ``q(t) = corner - l u_in + 2 l u_in t + l (u_out - u_in) t^2`` (``t`` in [0, 1]) free at the
    checker's padding: ``(PROVEN | COLLIDES | UNPROVEN, states used)``.

    From ``q(t)`` to ``q(t')`` the blend moves by ``2 l (t' - t) w`` with ``w = (1 - m) u_in + m u_out``
    (``m = (t + t') / 2``), so ``|w_k| <= max(|u_in,k|, |u_out,k|)``: a reach ``r`` of :func:`cone_profile`
    covers the blend up to ``t + r / (2 l)``, where the next state is taken."""
    profile = cone_profile(checker, u_in, u_out)
    start = corner - length * u_in
    w1, w2 = 2.0 * length * u_in, length * (u_out - u_in)
    speed = 2.0 * length  # |q'(t)| <= 2 l
    t, states = 0.0, 0
    while True:
        q = start + t * w1 + (t * t) * w2
        r = checker.exact_reach(q, profile, base_set=True)
        states += 1
        if r < 0.0:
            return COLLIDES, states
        if r < MIN_REACH:
            return UNPROVEN, states
        t += r / speed
        if t > 1.0:
            return PROVEN, states
        if states >= max_states:
            return UNPROVEN, states


def _floors(space, pts: np.ndarray) -> tuple[float | None, float | None]:
    """The departure floors (m) of the first and last segment: ``distance - DEPARTURE_SLACK`` of an end within
    the padding, ``None`` for an end that keeps it."""
    if space.padding <= 0.0:
        return None, None
    out = []
    for q in (pts[0], pts[-1]):
        out.append(None if space.is_valid(q) else max(0.0, obstacle_distance(space, q) - DEPARTURE_SLACK))
    return out[0], out[1]


def _can_blend(space) -> bool:
    checker = getattr(space, "checker", None)
    return bool(getattr(space, "certified", False)) and getattr(checker, "broad", None) is not None


def certify_path(
    space, path: np.ndarray, settings: TimeParameterization | None = None,
    deadline: float | None = None, cancel: CancelToken | None = None,
) -> PathCertificate:
    """Choose the blends of ``path`` (the longest proven among ``settings.max_blend`` and its thirds, per corner)
    and prove the whole executed path free (see the module).

    ``deadline`` (a ``time.perf_counter()`` value) bounds the blend search: corners not reached by then are
    passed at rest (counted in ``out_of_time``); the straight parts are proven regardless, unless ``cancel``
    is set (then ``proven`` is ``None``).
    """
    settings = TimeParameterization() if settings is None else settings
    pts = clean_path(path)
    n = len(pts)
    blends = np.zeros(n)
    floors = _floors(space, pts) if n >= 2 else (None, None)
    if n < 2:
        ok = bool(space.is_valid(pts[0])) if floors[0] is None else True
        return PathCertificate(blends, ok, space.padding, floors)
    u = np.diff(pts, axis=0)
    u /= np.linalg.norm(u, axis=1)[:, None]
    longest = max_blends(pts, settings.max_blend)
    tried = states = late = 0
    notes = []
    if settings.timing == "blend" and n > 2:
        if not _can_blend(space):
            notes.append("no blends: the space has no certified sphere broad phase (corners passed at rest)")
        else:
            checker = space.checker
            for i in range(1, n - 1):
                if longest[i] <= 0.0:
                    continue
                if cancel is not None and cancel.cancelled:
                    return PathCertificate(blends, None, space.padding, floors, tried, states, 0, "cancelled")
                if deadline is not None and time.perf_counter() > deadline:
                    late = int(np.count_nonzero(longest[i:-1] > 0.0))
                    notes.append(f"the trajectory stage's budget ran out: {late} corners passed at rest")
                    break
                length = float(longest[i])
                for _ in range(settings.blend_tries):
                    tried += 1
                    status, used = certify_blend(checker, pts[i], u[i - 1], u[i], length)
                    states += used
                    if status == PROVEN:
                        blends[i] = length
                        break
                    length /= 3.0
    failed = []
    last = n - 2
    for k in range(n - 1):
        if cancel is not None and cancel.cancelled:
            return PathCertificate(blends, None, space.padding, floors, tried, states, late, "cancelled")
        a = pts[k] + blends[k] * u[k]
        b = pts[k + 1] - blends[k + 1] * u[k]
        own = [f for f, on in ((floors[0], k == 0), (floors[1], k == last)) if on and f is not None]
        floor = min(own) if own else None
        check = space if floor is None else space.with_padding(floor)
        degenerate = float(np.linalg.norm(b - a)) <= DEGENERATE  # two blends meet: a state, not a motion
        if not (check.is_valid(a) if degenerate else check.is_motion_valid(a, b)):
            # The straight part lies on the segment pts[k] -> pts[k + 1]: if the whole segment is proven free
            # at the same padding, so is every part of it. (The bisection of a part can meet a near-tangent
            # state that the whole segment's bisection steps over, and give up where the segment is proven.)
            if degenerate or not check.is_motion_valid(pts[k], pts[k + 1]):
                failed.append(k)
    if failed:
        notes.append(f"straight parts {failed} of the executed path could not be proven free")
    return PathCertificate(blends, not failed, space.padding, floors, tried, states, late, "; ".join(notes),
                           tuple(failed))


__all__ = ["BLEND_MAX_STATES", "MIN_REACH", "PathCertificate", "certify_blend", "cone_profile", "certify_path"]
