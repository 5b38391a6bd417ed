"""Validity of arm states: a sphere broad phase in front of MuJoCo's exact check at zero margin.

What "valid" means is MuJoCo's: no contact between the robot's collision
geometry (mesh convex hulls and URDF primitives) and an obstacle, or within
a checked self pair, with every margin at zero. The broad phase only saves
work: a state whose covering spheres are all clear is free (the spheres
contain the geometry); at any other state the pairs whose spheres touch get
exact lower bounds (compiled GJK on MuJoCo's own shapes, less
``distance_tolerance``), which decide it when they are all positive (and, with
a padding, when one is below the padding: the state is then invalid). Only a
state with a pair within ``distance_tolerance`` of touching goes to
``mj_kinematics`` + ``mj_collision``, which stays the judge there.

Clearance is a true lower bound (m): the sphere bound, raised where the
spheres of a pair come within ``exact_below`` of touching by the pair's
lower bound from compiled GJK on MuJoCo's own convex shapes
(:mod:`~manip_planner.collision.broadphase.exact`) less
``distance_tolerance``.

The cell's rules (:mod:`manip_planner.scene.cell`) hold everywhere here:

* a static link touching an obstacle is no constraint (neither can move): it is
  reported once, as a :class:`~manip_planner.scene.cell.StaticContactWarning`, when the
  checker is built; the broad phase never tests static links against obstacles,
  and MuJoCo never collides two world-welded bodies;
* allowed contacts (:class:`~manip_planner.collision.contacts.ContactRules`): the
  state's *active set* (which ``near`` scopes it lies in) picks the allowed mask;
  MuJoCo's contacts on allowed pairs are dropped, and the sphere broad phase of that
  active set skips those pairs (one broad phase per active set, built on first use);
  a motion is cut where it crosses a scope's boundary and each piece is certified
  with the pairs allowed on all of it (a scope counts on a piece only if the whole
  piece lies ``scope_shrink`` rad inside it);
* held objects are extra slots of the broad phase (their spheres move with their
  link, so reaches include them) and extra bodies of the MuJoCo model.

**Padding** ``p`` (m): with ``p > 0`` a state is valid when it is valid at zero
padding and no moving-link (or held-object) / obstacle pair is nearer than ``p``
(its exact lower bound less ``distance_tolerance`` is at least ``p``). Self pairs,
the static links and allowed contacts keep zero padding (the arm's own links are
modelled exactly and the SRDF already allows their contacts; the static base cannot
move away from anything; an allowed pair may touch). The one threshold enters in
one place: the broad phase's obstacles are grown by ``p``
(:func:`~manip_planner.collision.broadphase.model.pack_scene`), so every sphere bound, reach
and certification works on distance less ``p``, and every exact obstacle distance
here is taken less ``p``. The obstacle clearance reported is then the distance less
``p`` (negative: the state is invalid).
"""

from __future__ import annotations

import copy
import math
import warnings

import numpy as np

from manip_planner.collision.broadphase.exact import (
    ShapePack,
    Verdict,
    build_shape_pack,
    exact_reach,
    exact_tables,
    flatten_shapes,
    state_verdicts,
)
from manip_planner.collision.broadphase.model import SphereBroadPhase
from manip_planner.collision.broadphase.spheres import RobotSpheres
from manip_planner.collision.certify import (
    COLLIDES,
    MAX_EXACT,
    PROVEN,
    UNPROVEN,
    CertifyBuffers,
    CertifyStatus,
    MotionCertifier,
)
from manip_planner.collision.contacts import ContactRules
from manip_planner.collision.mujoco import CollisionChecker
from manip_planner.errors import InvalidParameterError, check_positive
from manip_planner.robot.loader import Robot
from manip_planner.scene.cell import StaticContactWarning
from manip_planner.scene.scene import Scene

#: Largest padding accepted, m.
MAX_PADDING = 0.2
#: Sphere bounds below this get exact distances in the padding checks ("at or below zero").
_JUST_ABOVE_ZERO = float(np.nextafter(0.0, 1.0))
_VALID, _UNDECIDED = int(Verdict.VALID), int(Verdict.UNDECIDED)


def static_contact_message(contacts) -> str:
    """The warning text for static pairs in contact (both sides named)."""
    pairs = "; ".join(f"{c.geom1} - {c.geom2} ({-1000 * c.dist:.3f} mm deep)" for c in contacts)
    return (f"static pairs in contact (neither side can move, so they are ignored): {pairs}")


class ArmValidityChecker:
    """Collision-free test and clearance lower bound of in-bounds arm states.

    Args:
        robot, scene: what to check.
        broad_phase: put the sphere broad phase in front of MuJoCo (``False``: MuJoCo for every state).
        spheres: the covering spheres (default: fitted from the collision meshes, cached on disk).
        exact_below: sphere bounds below this (m) are refined by exact distances (compiled GJK).
        sphere_floor: in certification, a state whose sphere bound is at or below this (m) gets exact distances
            (crawling on loose sphere bounds would cost more steps than one exact query).
        distance_tolerance: subtracted from every exact distance (m). The exact distances are GJK's dual lower
            bounds (:mod:`~manip_planner.collision.broadphase.gjk`), true bounds without it; the default 1 um is
            a margin over the shapes' placement (the kernel's FK and MuJoCo's agree to 1e-9 m, checked).
        padding: the distance (m) states keep from the obstacles (see the module's docstring);
            ``0 <= padding <= MAX_PADDING``.

    Attributes:
        narrow: the zero-margin MuJoCo checker (its ``model`` and ``data`` are reused by every check).
        broad: the sphere broad phase, or ``None``.
        state_checks: states checked; ``narrow_checks``: of those, states that reached MuJoCo;
            ``exact_checks``: states of certified motions that needed exact (compiled GJK) distances.
        shapes: the exact shapes (:class:`~manip_planner.collision.broadphase.exact.ShapePack`), or ``None``.
        certifier: proves motions (:class:`~manip_planner.collision.certify.MotionCertifier`), or ``None``.
        static_contacts: static-link / obstacle pairs in contact (ignored; warned about once, here).
        rules: the allowed contacts (:class:`ContactRules`).

    One checker owns MuJoCo data: use one per thread.
    """

    def __init__(
        self,
        robot: Robot,
        scene: Scene,
        *,
        broad_phase: bool = True,
        spheres: RobotSpheres | None = None,
        exact_below: float = 0.01,
        distance_tolerance: float = 1e-6,
        sphere_floor: float = 0.002,
        padding: float = 0.0,
    ) -> None:
        self.robot, self.scene = robot, scene
        self.padding = check_padding(padding)
        if self.padding > 0.0 and not broad_phase:
            raise InvalidParameterError("a padding needs the sphere broad phase (broad_phase=True)")
        self.exact_below = check_positive("exact_below", exact_below, allow_zero=True)
        self.distance_tolerance = check_positive("distance_tolerance", distance_tolerance, allow_zero=True)
        self.sphere_floor = check_positive("sphere_floor", sphere_floor, allow_zero=True)
        self.rules = ContactRules(robot, scene)
        self.narrow = CollisionChecker(robot, scene)
        self._scoped = bool(self.rules.scope_centres)
        self._key0 = tuple(False for _ in self.rules.scope_centres)
        self._mask0 = self.rules.mask(self._key0) if self.rules.any else None
        self.broad = (
            SphereBroadPhase(robot, scene, spheres, allowed=self._mask0, padding=self.padding)
            if broad_phase else None
        )
        self._broads = {self._key0: self.broad}
        self.static_contacts = self.narrow.static_contacts
        if self.static_contacts:
            warnings.warn(static_contact_message(self.static_contacts), StaticContactWarning, stacklevel=2)
        self.state_checks = 0
        self.narrow_checks = 0
        self.exact_checks = 0
        self.shapes: ShapePack | None = None
        self.certifier: MotionCertifier | None = None
        m = self.narrow.model
        idx = self.narrow.index
        self._robot_geoms = np.flatnonzero(idx.link_index >= 0)  # checker-model ids, in robot-model order
        self._obstacle_geoms = np.full(len(scene.obstacles), -1, dtype=np.int64)
        for g in np.flatnonzero(idx.obstacle_index >= 0):
            self._obstacle_geoms[idx.obstacle_index[g]] = g
        if self.broad is not None:
            alone = robot.mj_spec().compile()
            bodies = [alone.body(int(alone.geom_bodyid[g])).name for g in range(alone.ngeom)]
            mine = [m.body(int(m.geom_bodyid[g])).name for g in self._robot_geoms]
            if bodies != mine:  # pragma: no cover - both come from the same URDF
                raise RuntimeError("robot geoms differ between the robot model and the checker model")
            held_geoms = [int(np.flatnonzero(idx.held_index == h)[0]) for h in range(self.broad.n_held)]
            n_robot = len(self.broad.geoms) - self.broad.n_held
            self._pair_geoms = np.concatenate([self._robot_geoms[self.broad.geoms[:n_robot]],
                                               np.asarray(held_geoms, dtype=np.int64)]).astype(np.int64)
            probe = self.broad.geom_bounds(np.clip(np.zeros(robot.dof), robot.lower, robot.upper))[1]
            rows, cols = np.nonzero(np.triu(np.isfinite(probe) | (probe < 0), 1))  # geom pairs on checked self pairs
            self._self_rows, self._self_cols = rows.astype(np.int64), cols.astype(np.int64)
            q_ref = np.clip(np.zeros(robot.dof), robot.lower, robot.upper)
            q_check = np.clip(0.5 * np.nan_to_num(robot.lower + robot.upper) + 0.3, robot.lower, robot.upper)
            ints, floats, _, _ = self.broad.packed_model()
            self.shapes = build_shape_pack(m, self.narrow.data, self._pair_geoms, self.broad.slot_frames,
                                           self._obstacle_geoms, ints, floats, q_ref, q_check)
            self._shape_buffers = flatten_shapes(self.shapes)
            self.certifier = self._new_certifier()
            self._warm_up(q_ref)
        self._new_scratch()

    def _new_scratch(self) -> None:
        # scratch of the exact tables and reaches, refilled by every call (no state passes between calls)
        self._rows = np.empty((64, 6))
        self._row0 = np.zeros(1, dtype=np.int64)

    def _compiled(self) -> tuple[SphereBroadPhase, ShapePack]:
        """The broad phase and the exact shapes, which certification and exact distances need."""
        if self.broad is None or self.shapes is None:
            raise InvalidParameterError("exact distances and certification need the sphere broad phase "
                                        "(broad_phase=True)")
        return self.broad, self.shapes

    def _certifier(self) -> MotionCertifier:
        if self.certifier is None:
            raise InvalidParameterError("certification needs the sphere broad phase (broad_phase=True)")
        return self.certifier

    def _warm_up(self, q: np.ndarray) -> None:
        """Compile (or load) the exact kernels here rather than in the first query; counters unchanged."""
        broad, shapes = self._compiled()
        v = broad.speed_profile(np.ones(self.robot.dof))
        self._certifier().warm_up(q, v)
        self.exact_tables(q, broad, self.exact_below, self.exact_below)
        self._verdicts(q[None, :], np.zeros(1, dtype=np.int64), broad)
        ints, floats, scratch, slot_links = broad.packed_model()
        exact_reach(q, v, ints, floats, scratch, *self._shape_buffers, slot_links, self.exact_below, self.padding,
                    self.distance_tolerance, np.empty((64, 6)))

    def _new_certifier(self) -> MotionCertifier:
        return MotionCertifier(self.rules, self._broad_of, self._compiled()[1], padding=self.padding,
                               tolerance=self.distance_tolerance, sphere_floor=self.sphere_floor,
                               exact_below=self.exact_below)

    def _broad_of(self, key: tuple[bool, ...]) -> SphereBroadPhase:
        b = self.broad_for(key)
        if b is None:  # pragma: no cover - a certifier exists only with the broad phase
            raise InvalidParameterError("certification needs the sphere broad phase (broad_phase=True)")
        return b

    def with_padding(self, padding: float) -> ArmValidityChecker:
        """A checker of the same robot and scene at another padding (m); it shares this one's MuJoCo
        models and data (so: the same thread), and has its own broad phases and counters."""
        p = check_padding(padding)
        if p == self.padding:
            return self
        if self.broad is None:
            raise InvalidParameterError("a padding needs the sphere broad phase (broad_phase=True)")
        out = copy.copy(self)
        out.padding = p
        out.broad = SphereBroadPhase(self.robot, self.scene, self.broad.spheres, allowed=self._mask0, padding=p)
        out._broads = {self._key0: out.broad}
        out.state_checks = out.narrow_checks = out.exact_checks = 0
        out._new_scratch()
        out.certifier = out._new_certifier()
        return out

    # ------------------------------------------------------------------ active sets
    def broad_for(self, key: tuple[bool, ...]) -> SphereBroadPhase | None:
        """The broad phase of an active set (a key of :attr:`rules`; built on first use)."""
        b = self._broads.get(key)
        if b is None and self.broad is not None:
            b = self._broads[key] = SphereBroadPhase(self.robot, self.scene, self.broad.spheres,
                                                     allowed=self.rules.mask(key), padding=self.padding)
        return b

    def _active(self, q: np.ndarray) -> tuple[SphereBroadPhase | None, np.ndarray | None]:
        """The broad phase and the allowed mask at ``q``."""
        if not self._scoped:
            return self.broad, self._mask0
        key = self.rules.key(q)
        return self.broad_for(key), self.rules.mask(key)

    # ------------------------------------------------------------------ validity
    def _verdicts(self, qs: np.ndarray, rows: np.ndarray, broad: SphereBroadPhase | None) -> np.ndarray:
        """Compiled verdicts (:class:`~manip_planner.collision.broadphase.exact.Verdict`) of the rows ``rows`` of
        ``qs`` in ``broad``'s active set, from exact distances of the pairs the spheres leave undecided."""
        out = np.empty(len(rows), dtype=np.int64)
        own, shapes = self._compiled()
        ints, floats, scratch, _ = (broad or own).packed_model()
        state_verdicts(qs, rows, ints, floats, scratch, *self._shape_buffers, self.padding, self.distance_tolerance,
                       out)
        return out

    def _mujoco_free(self, q: np.ndarray, mask: np.ndarray | None, broad: SphereBroadPhase | None) -> bool:
        """MuJoCo's verdict at zero margin, then the padding (exact distances)."""
        self.narrow_checks += 1
        if not self.narrow.is_free(q, mask):
            return False
        return self.padding == 0.0 or self._padding_kept(q, broad)

    def _narrow_free(self, q: np.ndarray, mask: np.ndarray | None, broad: SphereBroadPhase | None) -> bool:
        """A state the spheres leave undecided: exact distances decide, or else MuJoCo."""
        if broad is not None and self.shapes is not None:
            v = int(self._verdicts(q[None, :], self._row0, broad)[0])
            if v != _UNDECIDED:
                return v == _VALID
        return self._mujoco_free(q, mask, broad)

    def _undecided_free(self, qs: np.ndarray, rows: np.ndarray, stop_at_invalid: bool) -> np.ndarray:
        """Validity of the rows ``rows`` of ``qs`` the broad phase left undecided (one active set: ``broad``),
        in row order; with ``stop_at_invalid`` the rows after the first invalid one are left False."""
        out = np.zeros(len(rows), dtype=bool)
        verdicts = self._verdicts(qs, rows, self.broad) if self.shapes is not None else np.full(len(rows), _UNDECIDED)
        for k, (i, v) in enumerate(zip(rows.tolist(), verdicts.tolist(), strict=True)):
            out[k] = (v == _VALID) if v != _UNDECIDED else self._mujoco_free(qs[i], self._mask0, self.broad)
            if stop_at_invalid and not out[k]:
                break
        return out

    def exact_tables(
        self, q: np.ndarray, broad: SphereBroadPhase | None, below_obstacle: float, below_self: float = -math.inf,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Per-pair lower bounds (m) at ``q`` in ``broad``'s active set: ``(G, O)`` moving slot / obstacle, the
        distance less the padding, and ``(G, G)`` self (``inf`` where a pair is not checked). Sphere bounds, and
        exact ones (compiled GJK less ``distance_tolerance``) where a sphere bound is below ``below_obstacle``
        / ``below_self`` (:func:`~manip_planner.collision.broadphase.exact.exact_tables`)."""
        own, shapes = self._compiled()
        broad = broad or own
        G, n_obs = len(broad.geoms), len(self.scene.obstacles)
        obs, slf = np.empty((G, n_obs)), np.empty((G, G))
        ints, floats, scratch, _ = broad.packed_model()
        exact_tables(np.asarray(q, dtype=float), ints, floats, scratch, *self._shape_buffers, G, self.padding,
                     self.distance_tolerance, float(below_obstacle), float(below_self), obs, slf)
        return obs, slf

    def _padding_kept(self, q: np.ndarray, broad: SphereBroadPhase | None) -> bool:
        """Every moving-link (held-object) / obstacle pair, allowed pairs aside, at least ``padding`` apart (exact
        distances of the pairs whose spheres come within it; ``broad``: the state's active set)."""
        obs, _ = self.exact_tables(q, broad, _JUST_ABOVE_ZERO)
        return not obs.size or float(obs.min()) >= 0.0

    def padding_violations(self, q: np.ndarray) -> list[tuple[str, str, float]]:
        """Moving-link / obstacle pairs nearer than the padding at ``q`` (allowed pairs aside):
        ``(link, obstacle, distance m)``, nearest first; exact lower bounds (compiled GJK less
        ``distance_tolerance``), not counted. Empty at zero padding."""
        if self.padding == 0.0 or self.broad is None:
            return []
        q = np.asarray(q, dtype=float)
        obs, _ = self.exact_tables(q, self._active(q)[0], _JUST_ABOVE_ZERO)
        label = self.narrow.index.label
        out = [(label(int(self._pair_geoms[i])), label(int(self._obstacle_geoms[j])), float(obs[i, j] + self.padding))
               for i, j in zip(*np.nonzero(obs < 0.0), strict=True)]
        return sorted(out, key=lambda t: t[2])

    def nearest_obstacle(self, q: np.ndarray, up_to: float) -> float:
        """Exact lower bound (m) of the distance between the moving links (and held objects) and the obstacles at
        ``q``, allowed pairs aside, looked for up to ``up_to`` (``up_to`` when none is nearer); not counted."""
        q = np.asarray(q, dtype=float)
        obs, _ = self.exact_tables(q, self._active(q)[0], up_to - self.padding)
        return float(min(up_to, float(obs.min()) + self.padding)) if obs.size else float(up_to)

    def _valid(self, q: np.ndarray) -> bool:
        broad, mask = self._active(q)
        if broad is not None:
            a, b = broad.clearance(q, 0.0)
            if a > 0.0 and b > 0.0:
                return True
        return self._narrow_free(q, mask, broad)

    def is_valid(self, q: np.ndarray) -> bool:
        """True when ``q`` is collision-free (counted)."""
        self.state_checks += 1
        if self._scoped:
            return self._valid(q)
        broad = self.broad  # the hot path, inlined: one active set
        if broad is not None:
            a, b = broad.clearance(q, 0.0)
            if a > 0.0 and b > 0.0:
                return True
        return self._narrow_free(q, self._mask0, broad)

    def _undecided(self, qs: np.ndarray) -> np.ndarray:
        if self.broad is None:
            return np.ones(len(qs), dtype=bool)
        a, b = self.broad.clearances(qs, 0.0)
        return ~((a > 0.0) & (b > 0.0))

    def _undecided_scoped(self, qs: np.ndarray) -> list[tuple[int, np.ndarray | None, SphereBroadPhase | None]]:
        """Rows the broad phase of their own active set leaves undecided, in row order, with their allowed masks
        and broad phases."""
        groups: dict[tuple[bool, ...], list[int]] = {}
        for i, q in enumerate(qs):  # the very test of the single-state path
            groups.setdefault(self.rules.key(q), []).append(i)
        out: list[tuple[int, np.ndarray | None, SphereBroadPhase | None]] = []
        for key, members in groups.items():
            rows = np.asarray(members, dtype=np.int64)
            broad, mask = self.broad_for(key), self.rules.mask(key)
            if broad is None:
                und = rows
            else:
                a, b = broad.clearances(qs[rows], 0.0)
                und = rows[~((a > 0.0) & (b > 0.0))]
            out += [(int(i), mask, broad) for i in und]
        out.sort(key=lambda x: x[0])
        return out

    def are_valid(self, qs: np.ndarray) -> np.ndarray:
        """Validity of every row of ``qs`` ``(N, dof)`` (counted)."""
        qs = np.asarray(qs, dtype=float)
        self.state_checks += len(qs)
        if self._scoped:
            out = np.ones(len(qs), dtype=bool)
            for i, mask, broad in self._undecided_scoped(qs):
                out[i] = self._narrow_free(qs[i], mask, broad)
            return out
        out = np.ones(len(qs), dtype=bool)
        rows = np.flatnonzero(self._undecided(qs)).astype(np.int64)
        if len(rows):
            out[rows] = self._undecided_free(qs, rows, False)
        return out

    def all_valid(self, qs: np.ndarray) -> bool:
        """True when every row is valid; the exact checks run in row order and stop at the first collision."""
        qs = np.asarray(qs, dtype=float)
        if not len(qs):
            return True
        self.state_checks += len(qs)
        if self._scoped:
            return all(self._narrow_free(qs[i], mask, broad) for i, mask, broad in self._undecided_scoped(qs))
        rows = np.flatnonzero(self._undecided(qs)).astype(np.int64)
        return not len(rows) or bool(self._undecided_free(qs, rows, True).all())

    # ------------------------------------------------------------------ clearance
    def _exact(self, q: np.ndarray, broad: SphereBroadPhase | None) -> tuple[float, float]:
        """Lower bounds at a state MuJoCo found free: exact distances of the pairs whose spheres come within
        ``exact_below``."""
        if broad is None:
            return 0.0, 0.0
        obs, slf = self.exact_tables(q, broad, self.exact_below, self.exact_below)
        a = float(obs.min()) if obs.size else math.inf
        if a < 0.0 and self.padding > 0.0:  # pragma: no cover - callers ask at states found valid
            return -1.0, -1.0
        pairs = slf[self._self_rows, self._self_cols]
        b = float(pairs.min()) if pairs.size else math.inf
        return max(a, 0.0), max(b, 0.0)

    def clearances(self, qs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(obstacle (N,), self (N,))`` lower bounds (m) for the rows of ``qs``; ``-1`` on invalid rows (counted).

        The obstacle bound is of the distance less the padding."""
        qs = np.asarray(qs, dtype=float)
        n = len(qs)
        if self._scoped:
            pairs = [self.clearance_pair(q) for q in qs]
            return np.array([p[0] for p in pairs]), np.array([p[1] for p in pairs])
        self.state_checks += n
        if self.broad is None:
            a, b = np.zeros(n), np.zeros(n)
        else:
            a, b = self.broad.clearances(qs)
        for i in np.flatnonzero((a <= 0.0) | (b <= 0.0)):
            if not self._narrow_free(qs[i], self._mask0, self.broad):
                a[i] = b[i] = -1.0
            else:
                a[i], b[i] = self._exact(qs[i], self.broad)
        return a, b

    def clearance_pair(self, q: np.ndarray) -> tuple[float, float]:
        """``(obstacle, self)`` lower bounds (m) at ``q`` (obstacle: distance less the padding);
        ``(-1, -1)`` when ``q`` is invalid (counted)."""
        self.state_checks += 1
        broad, mask = self._active(q)
        if broad is None:
            return (0.0, 0.0) if self._narrow_free(q, mask, broad) else (-1.0, -1.0)
        a, b = broad.clearance(q)
        if a > 0.0 and b > 0.0 and min(a, b) >= self.exact_below:
            return a, b
        if not self._narrow_free(q, mask, broad):
            return -1.0, -1.0
        return self._exact(q, broad)

    def clearance(self, q: np.ndarray) -> float:
        """``min(obstacle, self)`` lower bound (m) at ``q``; negative when ``q`` is invalid (counted)."""
        return min(self.clearance_pair(q))

    # ------------------------------------------------------------------ reach (for certification)
    def speed_profile(self, direction: np.ndarray) -> np.ndarray:
        """Per-link speed bounds (m per rad) along ``direction`` (see :meth:`SphereBroadPhase.speed_profile`)."""
        return self._compiled()[0].speed_profile(direction)

    def exact_reach(self, q: np.ndarray, v_link: np.ndarray, *, base_set: bool = False) -> float:
        """Provable free motion (rad) from ``q`` at link speeds ``v_link`` from exact distances of the pairs whose
        spheres come within ``exact_below`` (``-1``: ``q`` is invalid; see
        :func:`~manip_planner.collision.broadphase.exact.exact_reach`), in the active set of ``q`` or, with
        ``base_set``, in the one of no ``near`` scope; counted."""
        self.state_checks += 1
        self.exact_checks += 1
        q = np.asarray(q, dtype=float)
        self._compiled()[1]
        broad = self._broad_of(self.rules.key(q) if self._scoped and not base_set else self._key0)
        ints, floats, scratch, slot_links = broad.packed_model()
        r, _ = exact_reach(
            q,
            v_link,
            ints,
            floats,
            scratch,
            *self._shape_buffers,
            slot_links,
            self.exact_below,
            self.padding,
            self.distance_tolerance,
            self._rows,
        )
        return float(r)

    def certify(
        self, q0: np.ndarray, q1: np.ndarray, v_link: np.ndarray, min_reach: float, max_states: int,
        max_exact: int = MAX_EXACT,
    ) -> CertifyStatus:
        """Prove ``q0 -> q1`` free: :data:`PROVEN`, :data:`COLLIDES` or :data:`UNPROVEN` (see
        :meth:`~manip_planner.collision.certify.MotionCertifier.certify`; counted)."""
        c = self._certifier()
        n, e = c.states, c.exact_states
        out = c.certify(q0, q1, v_link, min_reach, max_states, max_exact)
        self.state_checks += c.states - n
        self.exact_checks += c.exact_states - e
        return out

    def compiled_certification(self, min_reach: float, max_states: int) -> CertifyBuffers | None:
        """The compiled certifier's inputs for loops that check motions in compiled code (see
        :meth:`MotionCertifier.buffers`), or ``None`` (no broad phase, or ``near`` scopes)."""
        if self.certifier is None or self.broad is None:
            return None
        return self.certifier.buffers(self.broad.speed_radii, min_reach, max_states)

    def record_certified(self, states: int, exact_states: int) -> None:
        """Count the states a compiled loop bounded with :meth:`compiled_certification`."""
        self._certifier().record(states, exact_states)
        self.state_checks += int(states)
        self.exact_checks += int(exact_states)

    def allowed_mask(self, q: np.ndarray) -> np.ndarray | None:
        """The ``(slots, obstacles)`` allowed-contact mask at ``q`` (``None``: nothing is allowed anywhere)."""
        return self._active(np.asarray(q, dtype=float))[1]

    def explain(self, q: np.ndarray) -> str:
        """Names of the pairs in collision at ``q``, or else of the pairs nearer than the padding
        ("" when valid); for messages."""
        q = np.asarray(q, dtype=float)
        text = self.narrow.explain(q, allowed=self._active(q)[1])
        if text:
            return text
        near = self.padding_violations(q)
        parts = [f"{a} - {b} ({1000 * x:.2f} mm apart)" for a, b, x in near[:4]]
        more = f" and {len(near) - 4} more" if len(near) > 4 else ""
        return ("; ".join(parts) + more + f", within the padding of {1000 * self.padding:g} mm") if near else ""


def check_padding(padding: float) -> float:
    """``padding`` as a float (m), or :class:`InvalidParameterError` unless ``0 <= padding <= MAX_PADDING``."""
    p = check_positive("padding", padding, allow_zero=True)
    if p > MAX_PADDING:
        raise InvalidParameterError(f"padding must be at most {MAX_PADDING} m, got {padding!r}")
    return p


__all__ = ["ArmValidityChecker", "COLLIDES", "MAX_PADDING", "PROVEN", "UNPROVEN", "check_padding"]
