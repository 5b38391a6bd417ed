"""Following a Cartesian path in joint space: IK along the path, continuous from the current configuration.

:func:`follow` walks a :class:`~manip_planner.cartesian.path.CartesianPath` from its start in steps of
path length (at most ``max_step`` m, never across a pose of the path). For each step it

1. solves IK for the step's pose by damped least squares (compiled:
   :mod:`~manip_planner.cartesian.ik_kernel`), seeded at the last waypoint and with the joint step per
   iteration capped, so the solution stays on the branch it started on;
2. refuses a step whose joints move more than ``max_joint_step`` rad (any joint) or whose straight
   joint-space motion leaves the path by more than ``max_deviation`` m / ``max_angle_deviation``
   rad at ``deviation_checks`` interior points (forward kinematics);
3. certifies the joint-space motion with the space's motion validator (the certified one by default:
   padding, allowed contacts and held objects as for planned motions).

A refused step is halved, down to ``min_step`` m. A step refused there is tried once more with IK seeded at the
last waypoint itself (not the extrapolation); refused again, it ends the walk with its reason
(:class:`StopReason`). To tell the reasons apart, IK for that pose is also solved from the last waypoint with the
joint limits lifted (a solution inside the limits found this way is judged as a step like any other); before a
collision stops a redundant arm, IK is seeded at a few points along its self-motion (``SELF_MOTION_STEPS``), and a
configuration found there that passes every check is taken. After an
accepted step the step grows back (doubles, up to ``max_step``). The result keeps the waypoints reached and the
fraction of the path length they cover, as MoveIt's ``computeCartesianPath`` does.

A start that is collision-free but nearer an obstacle than the padding is followed at the padding
``max(0, d - 1 mm)`` (``d``: its exact distance), as planned departures are
(:func:`manip_planner.query.departure.departure_floor`).
"""

from __future__ import annotations

import enum
import math
import time
import weakref
from dataclasses import dataclass, field

import numpy as np

from manip_planner.cartesian.ik_kernel import frame_pose, leaves_segment, solve_ik
from manip_planner.cartesian.path import CartesianPath
from manip_planner.collision.broadphase.model import pack_chain
from manip_planner.errors import InvalidParameterError, UnknownNameError, check_positive
from manip_planner.query.departure import departure_floor


class StopReason(enum.Enum):
    """Why a Cartesian move ended, judged on the smallest step (``min_step``) past the last waypoint.

    * ``COLLISION``: IK gives a continuous configuration (no joint jump, the frame stays on the path) within the
      limits, but the motion to it is not free (or the start is not);
    * ``JOINT_LIMIT``: no continuous configuration within the limits, but one past them (IK with the limits
      lifted); the message names the joints past their limits;
    * ``JUMP``: the pose is reachable only by a jump of the joints (or a joint motion that leaves the path);
    * ``UNREACHABLE``: IK finds no configuration for the pose, with or without the limits, from the last
      waypoint, the move's start or a few random seeds (``FAR_SEEDS``).
    """

    COMPLETED = "completed"
    COLLISION = "collision"
    JOINT_LIMIT = "joint_limit"
    UNREACHABLE = "unreachable"
    JUMP = "jump"


@dataclass(frozen=True)
class CartesianSettings:
    """Settings of :func:`follow`.

    Attributes:
        max_step, min_step: largest and smallest step along the path, m of path length.
        max_joint_step: largest change of any joint between consecutive waypoints, rad.
        max_deviation, max_angle_deviation: how far (m, rad) the straight joint-space motion between two
            waypoints may leave the path at its interior check points.
        deviation_checks: interior points checked per step (forward kinematics).
        ik_position_tolerance, ik_orientation_tolerance: IK convergence at each waypoint, m and rad.
        ik_iterations: LM iterations per waypoint.
        ik_max_step: largest joint step per LM iteration (Euclidean norm), rad.
        ik_damping: LM damping (added to the error-scaled term ``0.1 |e|^2``).
    """

    max_step: float = 0.02
    min_step: float = 1e-3
    max_joint_step: float = 0.15
    max_deviation: float = 2e-4
    max_angle_deviation: float = 2e-3
    deviation_checks: int = 3
    ik_position_tolerance: float = 2e-5
    ik_orientation_tolerance: float = 2e-4
    ik_iterations: int = 30
    ik_max_step: float = 0.2
    ik_damping: float = 1e-6

    def __post_init__(self) -> None:
        for name in (
            "max_step",
            "min_step",
            "max_joint_step",
            "max_deviation",
            "max_angle_deviation",
            "ik_position_tolerance",
            "ik_orientation_tolerance",
            "ik_max_step",
            "ik_damping",
        ):
            check_positive(name, getattr(self, name))
        if self.min_step > self.max_step:
            raise InvalidParameterError(f"min_step ({self.min_step}) must not exceed max_step ({self.max_step})")
        for name in ("deviation_checks", "ik_iterations"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
                raise InvalidParameterError(f"{name} must be an integer >= 1, got {v!r}")


@dataclass(frozen=True)
class CartesianResult:
    """What :func:`follow` reached.

    Attributes:
        reason: why it stopped (``COMPLETED`` when the whole path was followed).
        fraction: share of the path length reached, in [0, 1].
        path: ``(N, dof)`` joint waypoints from the start (rad); ``N >= 1``.
        s: ``(N,)`` path length of each waypoint, m.
        cartesian: the path followed.
        frame: the frame that follows it.
        padding: the padding (m) the motion was certified at.
        message: what stopped it, in words.
        time: seconds.
        stats: counts: ``ik_iterations``, ``steps`` tried, ``motion_checks``, refusals by kind.
        blocked: ``(dof,)`` IK's configuration (rad) for the pose just past the stop, the one the last refusal
            judged: in collision (``COLLISION``), past the limits (``JOINT_LIMIT``) or far (``JUMP``); None when
            the move completed, the start is not free, or IK found none (``UNREACHABLE``).
    """

    reason: StopReason
    fraction: float
    path: np.ndarray
    s: np.ndarray
    cartesian: CartesianPath = field(repr=False)
    frame: str
    padding: float
    message: str = ""
    time: float = 0.0
    stats: dict[str, int] = field(default_factory=dict)
    blocked: np.ndarray | None = field(default=None, repr=False)

    @property
    def completed(self) -> bool:
        return self.reason is StopReason.COMPLETED

    def summary(self) -> dict[str, object]:
        return {
            "reason": self.reason.value,
            "fraction": self.fraction,
            "completed": self.completed,
            "waypoints": int(len(self.path)),
            "frame": self.frame,
            "padding_m": self.padding,
            "length_m": self.cartesian.length,
            "message": self.message,
            "time_s": self.time,
            "stats": dict(self.stats),
            "blocked": None if self.blocked is None else self.blocked.tolist(),
            "path": self.path.tolist(),
        }


#: Per robot, per frame: the packed chain, the frame's joint and placement, and the joints it hangs from
#: (read-only arrays, shared by every call on that robot).
_FRAME_CHAINS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


#: The packed chain's arrays that the kernels take: parent, q index, kind, R, p, axis.
_ChainArrays = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]


def _frame_chain(robot, frame: str) -> tuple[_ChainArrays, int, np.ndarray, np.ndarray, np.ndarray]:
    """``(chain, joint, R, p, ancestor)`` of ``frame`` (see :mod:`manip_planner.cartesian.ik_kernel`), cached."""
    per_robot = _FRAME_CHAINS.setdefault(robot, {})
    if frame not in per_robot:
        model = robot.model
        names = [f.name for f in model.frames]
        if frame not in names:
            raise UnknownNameError(f"{robot.name} frame", frame, names)
        f = model.frames[model.getFrameId(frame)]
        packed = pack_chain(robot)
        chain: _ChainArrays = (
            np.ascontiguousarray(packed.parent),
            np.ascontiguousarray(packed.q_index),
            np.ascontiguousarray(packed.kind),
            np.ascontiguousarray(packed.R),
            np.ascontiguousarray(packed.p),
            np.ascontiguousarray(packed.axis),
        )
        fj = int(f.parentJoint) - 1
        fR = np.ascontiguousarray(f.placement.rotation, dtype=float)
        fp = np.ascontiguousarray(f.placement.translation, dtype=float)
        ancestor = np.zeros(len(chain[0]), dtype=np.bool_)
        j = fj
        while j >= 0:
            ancestor[j] = True
            j = int(chain[0][j])
        for a in (*chain, fR, fp, ancestor):
            a.setflags(write=False)
        per_robot[frame] = (chain, fj, fR, fp, ancestor)
    return per_robot[frame]


#: LM iterations of the IK that tells the stop reasons apart (limits lifted, no stall exit).
THOROUGH_IK_ITERATIONS = 200

class _Tracker:
    """IK and forward kinematics of one frame, in compiled code (:mod:`manip_planner.cartesian.ik_kernel`); one
    instance per call."""

    def __init__(self, robot, frame: str, settings: CartesianSettings) -> None:
        self.chain, self.fj, self.fR, self.fp, self.ancestor = _frame_chain(robot, frame)
        parent = self.chain[0]
        self.lo, self.hi = np.asarray(robot.lower, float), np.asarray(robot.upper, float)
        self._no_lo, self._no_hi = np.full(len(self.lo), -np.inf), np.full(len(self.hi), np.inf)
        self.s = settings
        self.params = np.array([settings.ik_position_tolerance, settings.ik_orientation_tolerance,
                                float(settings.ik_iterations), settings.ik_max_step, settings.ik_damping, 1.0])
        # the reasons' IK (limits lifted): no stall exit and more iterations, as it runs once per stop
        self.params_thorough = self.params.copy()
        self.params_thorough[2], self.params_thorough[5] = float(THOROUGH_IK_ITERATIONS), 0.0
        J = len(parent)
        self._oR, self._op = np.empty((J, 3, 3)), np.empty((J, 3))
        self.iterations = 0

    def pose(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The frame's world position (m) and rotation at ``q``."""
        P, R = np.empty(3), np.empty((3, 3))
        frame_pose(np.ascontiguousarray(q, dtype=float), *self.chain, self.fj, self.fR, self.fp, self._oR, self._op,
                   P, R)
        return P, R

    def solve(self, q0: np.ndarray, p: np.ndarray, R: np.ndarray, bounded: bool = True) -> tuple[np.ndarray, bool]:
        """LM from ``q0`` to the pose (see :func:`~manip_planner.cartesian.ik_kernel.solve_ik`), within the joint
        limits or (``bounded=False``: the reasons' IK) with them lifted, no stall exit and
        :data:`THOROUGH_IK_ITERATIONS`; the configuration and whether it converged."""
        q = np.empty(len(q0))
        lo, hi = (self.lo, self.hi) if bounded else (self._no_lo, self._no_hi)
        params = self.params if bounded else self.params_thorough
        ok, steps = solve_ik(np.ascontiguousarray(q0, dtype=float), np.ascontiguousarray(p, dtype=float),
                             np.ascontiguousarray(R, dtype=float), *self.chain, self.ancestor, self.fj, self.fR,
                             self.fp, lo, hi, params, q)
        self.iterations += steps
        return q, bool(ok)

    def outside(self, q: np.ndarray) -> list[int]:
        """Indices of the joints outside their limits."""
        return np.flatnonzero((q < self.lo) | (q > self.hi)).tolist()


def _leaves_path(
    tr: _Tracker,
    path: CartesianPath,
    qa: np.ndarray,
    qb: np.ndarray,
    sa: float,
    sb: float,
    pa: np.ndarray,
    Ra: np.ndarray,
    pb: np.ndarray,
) -> bool:
    """True when the straight motion ``qa -> qb`` leaves the path between ``sa`` and ``sb`` (poses ``pa, Ra`` and
    ``pb``) by more than the tolerances at one of the interior check points."""
    st = tr.s
    n = st.deviation_checks
    if path.orientation == "hold":
        refs = np.broadcast_to(Ra, (n, 3, 3))
    else:
        refs = np.stack([path.pose_at(sa + k / (n + 1) * (sb - sa))[1] for k in range(1, n + 1)])
    return bool(leaves_segment(qa, qb, np.ascontiguousarray(pa, dtype=float), np.ascontiguousarray(pb, dtype=float),
                               np.ascontiguousarray(refs, dtype=float), st.max_deviation, st.max_angle_deviation,
                               *tr.chain, tr.fj, tr.fR, tr.fp))


#: Steps (rad, along the unit null-space direction of the frame's Jacobian) of the self-motion seeds tried at a
#: collision stop.
SELF_MOTION_STEPS = (0.05, -0.05, 0.1, -0.1, 0.2, -0.2)


def _self_motion_seeds(robot, q: np.ndarray) -> list[np.ndarray]:
    """IK seeds beside ``q`` along its self-motion (the null space of the frame's 6-row Jacobian, when it has one:
    a 7-joint arm); empty for a non-redundant arm."""
    import pinocchio as pin

    data = robot.model.createData()
    J = pin.computeFrameJacobian(robot.model, data, q, robot.ee_frame_id, pin.LOCAL_WORLD_ALIGNED)
    _, sv, Vt = np.linalg.svd(J)
    if len(q) <= 6 or (len(sv) == 6 and sv[-1] < 1e-9):
        return []
    n = Vt[-1]
    lo, hi = np.asarray(robot.lower, float), np.asarray(robot.upper, float)
    return [np.clip(q + t * n, lo, hi) for t in SELF_MOTION_STEPS]


#: Random seeds (besides the move's start) IK tries before a stop is called ``UNREACHABLE``; their generator's seed.
FAR_SEEDS, FAR_SEED = 4, 0


def _far_solution(tr: _Tracker, q_start: np.ndarray, p: np.ndarray, R: np.ndarray) -> np.ndarray | None:
    """A configuration for the pose ``p, R`` with the limits lifted, by IK from the move's start and from
    :data:`FAR_SEEDS` configurations drawn uniformly within the limits (a generator seeded by :data:`FAR_SEED`:
    the same stop gives the same answer); ``None`` when none converges."""
    rng = np.random.default_rng(FAR_SEED)
    for seed in (q_start, *rng.uniform(tr.lo, tr.hi, size=(FAR_SEEDS, len(tr.lo)))):
        q, ok = tr.solve(seed, p, R, bounded=False)
        if ok:
            return q
    return None


def follow(
    space,
    start: np.ndarray,
    path: CartesianPath,
    *,
    frame: str | None = None,
    settings: CartesianSettings | None = None,
) -> CartesianResult:
    """Follow ``path`` with ``frame`` (default: the end effector) from configuration ``start``.

    The path must begin at the frame's pose at ``start`` (build it from that pose, e.g. with
    :func:`manip_planner.cartesian.plan.path_from`).

    Raises:
        InvalidParameterError: the path does not begin within 1 mm / 0.01 rad of the frame's pose at ``start``.
        UnknownNameError: unknown frame (valid frames listed).
        InvalidStateError: ``start`` malformed or outside the joint limits.
    """
    t0 = time.perf_counter()
    st = settings or CartesianSettings()
    robot = space.robot
    frame = robot.ee_frame if frame is None else frame
    tr = _Tracker(robot, frame, st)
    q = space.validate_state(start, "start").astype(float)
    p0, R0 = tr.pose(q)
    perr = float(np.linalg.norm(p0 - path.positions[0]))
    oerr = math.acos(min(1.0, max(-1.0, (float(np.trace(path.rotations[0].T @ R0)) - 1.0) / 2.0)))
    if perr > 1e-3 or oerr > 1e-2:
        raise InvalidParameterError(
            f"the Cartesian path must begin at {frame}'s pose at the start; it is {perr:.4f} m and {oerr:.4f} rad away"
        )
    stats = {
        "steps": 0,
        "motion_checks": 0,
        "refused_ik": 0,
        "refused_jump": 0,
        "refused_deviation": 0,
        "refused_collision": 0,
        "unbounded_ik": 0,
        "self_motion_ik": 0,
    }
    check = space
    if not space.is_valid(q) and space.padding > 0:
        check = space.with_padding(departure_floor(space, np.stack([q, q])))
    waypoints, ss = [q], [0.0]

    def done(reason: StopReason, message: str = "", blocked: np.ndarray | None = None) -> CartesianResult:
        stats["ik_iterations"] = tr.iterations
        P = np.array(waypoints)
        P.setflags(write=False)
        if blocked is not None:
            blocked = blocked.copy()
            blocked.setflags(write=False)
        frac = 1.0 if reason is StopReason.COMPLETED else min(1.0, ss[-1] / path.length)
        return CartesianResult(
            reason, frac, P, np.array(ss), path, frame, check.padding, message, time.perf_counter() - t0, stats,
            blocked,
        )

    if not check.is_valid(q):
        stats["start_invalid"] = 1
        return done(StopReason.COLLISION, f"the start is in collision: {space.explain(q) or 'within the padding'}")
    breaks = path.breaks
    s, ds, L = 0.0, st.max_step, path.length
    pa, Ra = path.pose_at(0.0)
    rate = np.zeros(len(q))  # dq/ds of the last accepted step: the next IK starts from the extrapolation

    def judge(q1: np.ndarray, s1: float, p: np.ndarray) -> tuple[StopReason | None, str]:
        """Why the converged IK solution ``q1`` for the pose at ``s1`` is refused as the next waypoint (None:
        accepted)."""
        jump = float(np.max(np.abs(q1 - q)))
        if jump > st.max_joint_step:
            stats["refused_jump"] += 1
            return StopReason.JUMP, (
                f"the joints jump {jump:.3f} rad (> {st.max_joint_step} rad) on a {s1 - s:.4f} m step at {s:.4f} m"
            )
        if _leaves_path(tr, path, q, q1, s, s1, pa, Ra, p):
            stats["refused_deviation"] += 1
            return StopReason.JUMP, f"the joint motion leaves the line on a {s1 - s:.4f} m step at {s:.4f} m"
        stats["motion_checks"] += 1
        if not check.is_motion_valid(q, q1):
            stats["refused_collision"] += 1
            hit = check.explain(q1)
            return StopReason.COLLISION, f"the motion to {s1:.4f} m is not free" + (f" ({hit})" if hit else "")
        return None, ""

    while s < L - 1e-12:
        nxt = float(breaks[np.searchsorted(breaks, s + 1e-12, side="right")])  # the next pose of the path
        s1 = min(s + ds, nxt)
        stats["steps"] += 1
        p, R = path.pose_at(s1)
        guess = np.minimum(np.maximum(q + rate * (s1 - s), tr.lo), tr.hi)
        q1, ok = tr.solve(guess, p, R)
        kind: StopReason | None
        blocked: np.ndarray | None = q1 if ok else None
        if ok:
            kind, why = judge(q1, s1, p)
        else:
            stats["refused_ik"] += 1
            kind = StopReason.UNREACHABLE
            why = f"IK finds no configuration within the limits for the pose at {s1:.4f} m"
        smallest = s1 - s <= st.min_step * (1 + 1e-9)
        if kind is not None and smallest and rate.any():
            rate = np.zeros(len(q))  # once more from the last waypoint itself, before anything else
            continue
        if kind is not None and smallest and kind is not StopReason.COLLISION:
            # The stop's reason, by its definition (StopReason): IK from the last waypoint with the limits lifted
            # tells a limit in the way from a pose reachable only by a jump, or not at all.
            qu, ok_u = tr.solve(q, p, R, bounded=False)
            stats["unbounded_ik"] += 1
            outside = tr.outside(qu)
            if ok_u and not outside:
                kind, why = judge(qu, s1, p)
                q1 = blocked = qu
            elif ok_u and float(np.max(np.abs(qu - q))) <= st.max_joint_step and not _leaves_path(
                tr, path, q, qu, s, s1, pa, Ra, p
            ):
                names = ", ".join(robot.joint_names[i] for i in outside)
                kind, why = StopReason.JOINT_LIMIT, f"the pose at {s1:.4f} m needs {names} past its limit"
                blocked = qu
            elif ok_u and kind is StopReason.UNREACHABLE:
                kind, why = StopReason.JUMP, f"the pose at {s1:.4f} m is reachable only by a jump of the joints"
                blocked = qu
            if kind is StopReason.UNREACHABLE:  # before calling it unreachable: IK from elsewhere, limits lifted
                far = _far_solution(tr, waypoints[0], p, R)
                if far is not None:
                    kind, blocked = StopReason.JUMP, far
                    why = f"the pose at {s1:.4f} m is reachable only by a jump of the joints"
        if kind is StopReason.COLLISION and smallest and blocked is not None:
            # a redundant arm: other configurations for the same pose lie along the self-motion; try a few
            for alt in _self_motion_seeds(robot, blocked):
                qa, ok_a = tr.solve(alt, p, R)
                stats["self_motion_ik"] += 1
                if ok_a:
                    kind_a, why_a = judge(qa, s1, p)
                    if kind_a is None:
                        kind, q1 = None, qa
                        break
        if kind is None:
            rate = (q1 - q) / (s1 - s)
            q, s, pa, Ra = q1, s1, p, R
            waypoints.append(q)
            ss.append(s)
            ds = min(2.0 * ds, st.max_step)
            continue
        if not smallest:
            ds = max(0.5 * (s1 - s), st.min_step)
            continue
        return done(kind, why, blocked)
    return done(StopReason.COMPLETED)


__all__ = ["CartesianResult", "CartesianSettings", "StopReason", "follow"]
