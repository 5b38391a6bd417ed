"""Joint-space planning space of an arm, composed OMPL-style from four objects.

* the state space: the joint limits (box), sampling, Euclidean distance, interpolation
  (:class:`~manip_planner.spaces.base.SpaceBase`);
* the state validity checker: :class:`~manip_planner.collision.arm_checker.ArmValidityChecker`,
  a sphere broad phase in front of MuJoCo's exact check at zero margin;
* the motion validator: by default
  :class:`~manip_planner.collision.motion.CertifiedMotionValidator`, which proves every
  motion free by clearance over speed (the checker's sphere model bounds how fast
  each link moves, m/rad), or a
  :class:`~manip_planner.collision.motion.DiscreteMotionValidator` with ``certified=False``;
* the potential field: :class:`~manip_planner.spaces.arm_field.ArmPotentialField`.

Held objects: :meth:`ArmSpace.attach` and :meth:`ArmSpace.detach` return a *new*
space (the old one, and every planner holding it, is unchanged): data flows one
way, from robot + scene to space.

Obstacle pairs and the robot's checked self pairs are both certified. The
explicit-resolution check (``is_motion_valid(q0, q1, resolution)`` with a
resolution finer than the space's) is a plain discrete check at that
resolution: the independent check of verification.
"""

from __future__ import annotations

import copy
import dataclasses
from typing import TypedDict, cast

import mujoco
import numpy as np

from manip_planner import precompile
from manip_planner.collision.arm_checker import ArmValidityChecker, check_padding
from manip_planner.collision.broadphase.spheres import robot_spheres
from manip_planner.collision.contacts import default_touch, welded_links
from manip_planner.collision.motion import (
    CertifiedMotionValidator,
    DiscreteMotionValidator,
    MotionValidator,
    ReachChecker,
)
from manip_planner.collision.mujoco import held_geom_name
from manip_planner.collision.validity import ClearanceChecker, ExplainingChecker, PaddedChecker
from manip_planner.errors import HeldObjectCollisionError, InvalidParameterError, StateDimensionError, UnknownNameError
from manip_planner.query.result import CheckCounts
from manip_planner.robot.loader import Robot, load_robot
from manip_planner.scene.cell import HeldObject
from manip_planner.scene.scene import Obstacle, Scene, load_scene
from manip_planner.spaces.arm_compiled import ArmWorld, LoopCounts
from manip_planner.spaces.arm_field import ArmAPF, ArmPotentialField
from manip_planner.spaces.base import APFParams, SpaceBase
from manip_planner.startup import first_use

#: Seconds of CPU a first sphere fit takes (the Panda: about 4 s), for sharing a cold compile.
SPHERE_FIT_CPU_S = 4.0

#: Spaces at other paddings an :class:`ArmSpace` keeps built (see :meth:`ArmSpace.with_padding`).
_PADDED_KEPT = 8


class _ArmSettings(TypedDict):
    """The keyword settings an :class:`ArmSpace` was built with (its derived spaces are built with the same)."""

    resolution: float | None
    step_size: float | None
    apf_params: APFParams | None
    apf: ArmAPF | None
    certified: bool
    padding: float | None
    field: str


#: The space's methods that a compiled planner loop computes itself (from the packed world): a subclass that
#: overrides one of them gets no compiled world, and planners take the Python loop, which calls them.
COMPILED_LOOP_METHODS = ("clip", "distance", "is_valid", "_is_valid", "states_valid", "_are_valid",
                         "is_motion_valid", "motions_valid", "apf_force", "repulsion", "attraction")


class ArmSpace(SpaceBase):
    """Joint space of ``robot`` among ``scene``'s obstacles.

    Args:
        robot, scene: a :class:`Robot` / :class:`Scene` or their names.
        resolution: joint-space grid of motion checks, rad (default: the robot's).
        step_size: default planner step, rad (default: the robot's).
        apf_params: default gains C, K and radius R (m) (default: the robot's).
        apf: arm APF settings (default: the robot's).
        certified: prove motions free (:class:`CertifiedMotionValidator`); ``False``
            checks states every ``resolution`` only (:class:`DiscreteMotionValidator`).
        checker: the state validity checker (default: :class:`ArmValidityChecker`).
        padding: the distance (m) every state keeps from the obstacles (default: the robot's
            ``[planning] padding``; ignored when ``checker`` is given, which has its own).
        field: the potential field's implementation, ``"compiled"`` (numba, on the sphere model) or
            ``"python"`` (the MuJoCo reference); see :class:`ArmPotentialField`.

    A space owns MuJoCo and Pinocchio data that every check reuses: use one
    space per thread (or process).
    """

    def __init__(
        self,
        robot: Robot | str,
        scene: Scene | str,
        *,
        resolution: float | None = None,
        step_size: float | None = None,
        apf_params: APFParams | None = None,
        apf: ArmAPF | None = None,
        certified: bool = True,
        checker: ClearanceChecker | None = None,
        padding: float | None = None,
        field: str = "compiled",
    ) -> None:
        robot = load_robot(robot) if isinstance(robot, str) else robot
        scene = load_scene(scene) if isinstance(scene, str) else scene
        self._settings = _ArmSettings(resolution=resolution, step_size=step_size, apf_params=apf_params, apf=apf,
                                      certified=certified, padding=padding, field=field)
        desc = robot.description
        super().__init__(
            robot.lower,
            robot.upper,
            desc.resolution if resolution is None else resolution,
            desc.step_size if step_size is None else step_size,
        )
        self.robot, self.scene = robot, scene
        self.name = f"{robot.name}/{scene.name}"
        d = desc.apf
        self._apf_params = apf_params or APFParams(d.attraction_gain, d.repulsion_gain, d.influence_radius)
        self.apf = apf or ArmAPF(d.task_weight, d.orientation_scale, d.links)
        with first_use(self.name) as progress:  # a first use fits spheres and compiles kernels (then cached)
            if checker is None:
                pad = check_padding(desc.padding if padding is None else padding)
                kernels = precompile.start(head_start=SPHERE_FIT_CPU_S)  # cold kernels compile meanwhile
                robot_spheres(robot)
                progress.step(f"{robot.name} spheres ready")
                kernels.finish()
                progress.step("kernels compiled")
                checker = ArmValidityChecker(robot, scene, padding=pad)
                progress.step("collision kernels ready")
            self.field = ArmPotentialField(robot, scene, self._apf_params, self.apf, field)
            progress.step("potential field ready")
        self._lo, self._hi = (self.lower - 1e-9).tolist(), (self.upper + 1e-9).tolist()
        self._use_checker(checker, bool(certified))
        self._padded: dict[float, ArmSpace] = {}
        if isinstance(self.checker, PaddedChecker):
            for i in range(len(scene.held)):
                self._check_welded(i)

    def _use_checker(self, checker: ClearanceChecker, certified: bool) -> None:
        self.checker = checker
        self.certified = certified
        # a runtime Protocol check costs about 0.2 ms: made once here, not in padding and counts (every stage)
        self._checker_padded = isinstance(checker, PaddedChecker)
        if certified and not isinstance(checker, ReachChecker):
            raise InvalidParameterError(f"certified motions need a checker that proves motions free (speed_profile, "
                                        f"certify); {type(checker).__name__} does not: give certified=False")
        self.motion_validator: MotionValidator = (
            CertifiedMotionValidator(checker)
            if isinstance(checker, ReachChecker) and certified
            else DiscreteMotionValidator(checker, self.resolution)
        )
        self._fine: dict[float, DiscreteMotionValidator] = {}
        self._world: ArmWorld | None = None
        self._world_checked = False

    @property
    def padding(self) -> float:
        """The distance (m) valid states keep from the obstacles (0 for a checker without padding)."""
        return float(cast(PaddedChecker, self.checker).padding) if self._checker_padded else 0.0

    def with_padding(self, padding: float) -> ArmSpace:
        """This space at another padding (m): the same robot, scene, field and MuJoCo models, its own
        checker (:meth:`ArmValidityChecker.with_padding`), validators and counters. Built on first use
        and kept (the newest few paddings; ``self`` for its own padding); use it in this space's thread.

        Raises:
            InvalidParameterError: a negative padding, one above ``MAX_PADDING``, or a checker without padding.
        """
        p = check_padding(padding)
        if p == self.padding:
            return self
        out = self._padded.get(p)
        if out is None:
            if not isinstance(self.checker, PaddedChecker):
                raise InvalidParameterError(f"{type(self.checker).__name__} has no padding")
            out = copy.copy(self)
            out._padded = {}
            out._settings = {**self._settings, "padding": p}
            out._use_checker(self.checker.with_padding(p), self.certified)
            if len(self._padded) >= _PADDED_KEPT:  # departures ask for arbitrary paddings: keep the newest few
                self._padded.pop(next(iter(self._padded)))
            self._padded[p] = out
        return out

    # ----------------------------------------------------------------- held objects
    def attach(
        self,
        obstacle: Obstacle | str,
        link: str,
        *,
        at: object = None,
        touch: tuple[str, ...] | None = None,
        name: str = "",
    ) -> ArmSpace:
        """A new space in which ``link`` holds ``obstacle`` (this space is unchanged).

        Args:
            obstacle: the name of one obstacle of the scene (it leaves the obstacles; its pose relative to
                ``link`` is taken at configuration ``at``, which is then required), or an :class:`Obstacle`
                whose ``pos`` / ``quat_wxyz`` are in ``link``'s body frame (m).
            link: the carrying link.
            at: a configuration (name or joint values, rad) at which the held object must not touch a link it
                may not touch (checked when given).
            touch: links it may touch (default: ``link`` and its adjacent links).
            name: label (default: the obstacle's name).

        Raises:
            UnknownNameError: unknown link, obstacle or configuration (the message lists the valid names).
            InvalidParameterError: several obstacles share the name, or ``at`` is missing for a named obstacle.
            HeldObjectCollisionError: at ``at`` the held object touches a link it may not touch.
        """
        if link not in self.robot.links:
            raise UnknownNameError(f"{self.robot.name} link to attach to", link, self.robot.links)
        q_at = None if at is None else self.configuration(at, "attach configuration")
        obstacles = list(self.scene.obstacles)
        if isinstance(obstacle, str):
            hits = [i for i, o in enumerate(obstacles) if o.name == obstacle]
            if not hits:
                raise UnknownNameError("obstacle to attach", obstacle, {o.name for o in obstacles if o.name})
            if len(hits) > 1:
                raise InvalidParameterError(f"{len(hits)} obstacles are named {obstacle!r}; attach needs one")
            if q_at is None:
                raise InvalidParameterError(f"attaching obstacle {obstacle!r} by name needs `at`, the configuration "
                                            "at which the link holds it")
            from manip_planner.collision.contacts import relative_shape

            shape = relative_shape(self.robot, q_at, obstacles.pop(hits[0]), link)
        elif isinstance(obstacle, Obstacle):
            shape = obstacle
        else:
            raise InvalidParameterError(f"attach takes an obstacle name or an Obstacle, got {type(obstacle).__name__}")
        held = HeldObject(shape, link, touch, name)
        left = {o.name for o in obstacles}
        allowed = tuple(a for a in self.scene.allowed if a.obstacle in left)
        scene = dataclasses.replace(self.scene, obstacles=tuple(obstacles), held=self.scene.held + (held,),
                                    allowed=allowed)
        space = ArmSpace(self.robot, scene, **self._settings)
        if q_at is not None:
            space.check_held(q_at)
        return space

    def _check_welded(self, i: int) -> None:
        """Held object ``i`` must not touch a link welded to its carrier that it may not touch (their relative pose
        never changes, so this is checked once, here)."""
        h = self.scene.held[i]
        touch = default_touch(self.robot, h.link) if h.touch is None else h.touch
        checker = self.checker
        assert isinstance(checker, PaddedChecker), "called for a MuJoCo-backed checker only (see __init__)"
        m, d = checker.narrow.model, checker.narrow.data
        mujoco.mj_kinematics(m, d)
        g = m.geom(held_geom_name(i)).id
        fromto = np.zeros(6)
        for link in welded_links(self.robot, h.link):
            if link in touch:
                continue
            body = m.body(link).id
            for k in np.flatnonzero(m.geom_bodyid == body):
                dist = mujoco.mj_geomDistance(m, d, g, int(k), 0.01, fromto)
                if dist < 0:
                    raise HeldObjectCollisionError(
                        f"held object {h.name!r} touches {link} ({-1000 * dist:.1f} mm deep), which is welded to "
                        f"{h.link} and not among the links it may touch ({', '.join(touch)})")

    def check_held(self, q: np.ndarray) -> None:
        """Raise :class:`HeldObjectCollisionError` if at ``q`` a held object touches a link it may not touch."""
        if not isinstance(self.checker, PaddedChecker):
            raise InvalidParameterError(
                f"{type(self.checker).__name__} has no MuJoCo checker to find held-object contacts")
        narrow = self.checker.narrow
        bad = [c for c in narrow.contacts(np.asarray(q, dtype=float))
               if (c.geom1.startswith("held object") or c.geom2.startswith("held object"))
               and (c.geom1 in self.robot.links or c.geom2 in self.robot.links)]
        if bad:
            pairs = "; ".join(f"{c.geom1} - {c.geom2} ({-1000 * c.dist:.1f} mm deep)" for c in bad)
            raise HeldObjectCollisionError(f"a held object touches a link it may not touch: {pairs}")

    def detach(self, name: str, *, at: object = None) -> ArmSpace:
        """A new space without the held object ``name``; with ``at`` (a configuration) it stays in the scene as an
        obstacle where the link leaves it at ``at``.

        Raises:
            UnknownNameError: no held object of that name (the message lists them).
        """
        names = [h.name for h in self.scene.held]
        if name not in names:
            raise UnknownNameError("held object", name, names)
        i = names.index(name)
        h = self.scene.held[i]
        obstacles = self.scene.obstacles
        if at is not None:
            import pinocchio as pin

            from manip_planner.collision.contacts import held_world_pose

            p, R = held_world_pose(self.robot, self.configuration(at, "detach configuration"), h)
            qt = pin.Quaternion(R)
            d = h.shape
            obstacles = obstacles + (dataclasses.replace(d, pos=tuple(p.tolist()), quat_wxyz=(qt.w, qt.x, qt.y, qt.z),
                                                         name=h.name),)
        held = self.scene.held[:i] + self.scene.held[i + 1 :]
        slots = set(self.robot.links) | {x.name for x in held} | {"gripper", "arm"}
        allowed = tuple(a for a in self.scene.allowed if a.link in slots)
        return ArmSpace(self.robot, dataclasses.replace(self.scene, obstacles=obstacles, held=held, allowed=allowed),
                        **self._settings)

    # ----------------------------------------------------------------- naming
    def coordinate_name(self, i: int) -> str:
        return self.robot.joint_names[i]

    def default_apf_params(self) -> APFParams:
        return self._apf_params

    def configuration(self, value: object, what: str = "configuration") -> np.ndarray:
        """A named configuration (scene's for this robot, then the robot's) or checked joint values.

        Raises:
            UnknownNameError: unknown name; the message lists the valid names.
            InvalidStateError: wrong length, NaN, or outside the joint limits.
        """
        if isinstance(value, str):
            scene_named = self.scene.named_configurations(self.robot.name)
            if value in scene_named:
                return self.validate_state(scene_named[value], f"{what} {value!r}")
            if value not in self.robot.configurations:
                names = set(scene_named) | set(self.robot.configurations)
                raise UnknownNameError(f"{self.robot.name} configuration", value, names)
            return self.robot.configurations[value].copy()
        return self.validate_state(value, what)

    def named_configurations(self) -> dict[str, np.ndarray]:
        """Every named configuration usable here (robot's, overridden by the scene's)."""
        out = {k: v.copy() for k, v in self.robot.configurations.items()}
        out.update({k: np.asarray(v, dtype=float) for k, v in self.scene.named_configurations(self.robot.name).items()})
        return out

    # --------------------------------------------------------------- validity
    def _in_bounds(self, q: np.ndarray) -> bool:
        # plain Python on 6-7 floats is faster than NumPy's ufunc dispatch here
        for x, lo, hi in zip(q.tolist(), self._lo, self._hi, strict=False):
            if not lo <= x <= hi:
                return False
        return True

    def _is_valid(self, q: np.ndarray) -> bool:
        q = np.asarray(q, dtype=float)
        return self._in_bounds(q) and self.checker.is_valid(q)

    def is_valid(self, q: np.ndarray) -> bool:
        """True when ``q`` is inside the joint limits and collision-free (counted)."""
        return self._is_valid(q)

    def states_valid(self, qs: np.ndarray) -> bool:
        """True when every row of ``qs`` (``(N, dof)``) is within the limits and collision-free; rows are
        checked in order and counted, stopping at the first collision."""
        qs = np.asarray(qs, dtype=float)
        if qs.ndim != 2 or qs.shape[1] != self.dof:
            raise StateDimensionError(f"states must be an (N, {self.dof}) array, got shape {qs.shape}")
        if np.any(qs < self.lower - 1e-9) or np.any(qs > self.upper + 1e-9):
            return False
        return self.checker.all_valid(qs)

    def fine_validator(self, resolution: float) -> DiscreteMotionValidator:
        """The discrete validator at ``resolution`` rad (the independent check), built on first use."""
        v = self._fine.get(resolution)
        if v is None:
            v = self._fine[resolution] = DiscreteMotionValidator(self.checker, resolution)
        return v

    def is_motion_valid(self, q0: np.ndarray, q1: np.ndarray, resolution: float | None = None) -> bool:
        """True when ``q0 -> q1`` is free; ``q0`` is assumed valid.

        ``resolution=None`` (or one no finer than the space's) uses the space's
        motion validator; a finer ``resolution`` checks exactly that grid.
        """
        q1 = np.asarray(q1, dtype=float)
        if not self._in_bounds(q1):
            return False
        if resolution is not None and resolution < self.resolution:
            return self.fine_validator(resolution).is_valid(q0, q1)
        return self.motion_validator.is_valid(q0, q1)

    def motions_valid(self, q0s: np.ndarray, q1s: np.ndarray) -> np.ndarray:
        """Validity of many motions ``q0s[i] -> q1s[i]`` at the space's motion validator."""
        return np.array([self.is_motion_valid(a, b) for a, b in zip(q0s, q1s, strict=False)], dtype=bool)

    def _are_valid(self, qs: np.ndarray) -> bool:
        return self.checker.all_valid(np.asarray(qs, dtype=float))

    def counts(self) -> CheckCounts:
        """Checks done so far by this space's checker and validators (monotonic)."""
        motions = self.motion_validator.motion_checks + sum(v.motion_checks for v in self._fine.values())
        return CheckCounts(
            self.checker.state_checks,
            motions,
            0,
            cast(PaddedChecker, self.checker).narrow_checks if self._checker_padded else 0,
        )

    def state_check_count(self) -> int:
        return self.checker.state_checks

    def explain(self, q: np.ndarray) -> str:
        """Names of the pairs in collision at ``q`` ("" when free); for messages."""
        if not isinstance(self.checker, ExplainingChecker):
            return ""
        return self.checker.explain(np.asarray(q, dtype=float))

    # ------------------------------------------------------------ compiled loops
    def compiled_world(self) -> ArmWorld | None:
        """The packed world of compiled planner loops (:mod:`~manip_planner.spaces.arm_compiled`), or ``None``
        when a motion check or a field evaluation of this space needs Python: uncertified motions, another
        checker, the reference field, ``near`` scopes, or a subclass that overrides a method the loop stands in
        for (:data:`COMPILED_LOOP_METHODS`: a constrained space projects and checks its constraints there).
        Built on first use; valid in this space's thread."""
        if not all(getattr(type(self), m) is getattr(ArmSpace, m) for m in COMPILED_LOOP_METHODS):
            return None  # checked on every call: a copy made into a subclass keeps the parent's world
        if self._world is None and not self._world_checked:
            self._world_checked = True
            validator = self.motion_validator
            if isinstance(self.checker, ArmValidityChecker) and isinstance(validator, CertifiedMotionValidator):
                certify = self.checker.compiled_certification(validator.min_reach, validator.max_states)
                field = self.field.compiled_buffers()
                if certify is not None and field is not None:
                    bounds = np.ascontiguousarray(np.stack([self.lower, self.upper, np.asarray(self._lo),
                                                            np.asarray(self._hi)]), dtype=np.float64)
                    self._world = ArmWorld(bounds, certify, field)
        return self._world

    def record_compiled(self, counts: LoopCounts) -> None:
        """Add what a compiled loop on :meth:`compiled_world` did to this space's counters."""
        validator = self.motion_validator
        assert isinstance(validator, CertifiedMotionValidator) and isinstance(self.checker, ArmValidityChecker)
        validator.record(counts.motions, counts.unproven)
        self.checker.record_certified(counts.states, counts.exact_states)
        self.field.record_calls(counts.apf_calls)

    # --------------------------------------------------------------------- APF
    def attraction(self, q: np.ndarray, target: np.ndarray) -> np.ndarray:
        return self.field.attraction(q, target)

    def repulsion(self, q: np.ndarray, influence_radius: float) -> np.ndarray:
        return self.field.repulsion(q, influence_radius)

    def ee_attraction(self, q: np.ndarray, target: np.ndarray) -> np.ndarray:
        return self.field.ee_attraction(q, target)

    def apf_force(
        self,
        q: np.ndarray,
        target: np.ndarray,
        params: APFParams,
        goal: np.ndarray | None = None,
        goal_weight: float = 1.0,
    ) -> np.ndarray:
        """The potential field's net force (see :meth:`ArmPotentialField.force`)."""
        return self.field.force(q, target, params, goal, goal_weight)

    def proximity_model(self, radius: float):
        """The APF's margin-R model for ``radius`` (m)."""
        return self.field.proximity_model(radius)

    def clearance_pairs(self, q: np.ndarray, radius: float) -> int:
        """Number of (link geom, obstacle) pairs within ``radius`` m at ``q`` (for tests and reports)."""
        return self.field.clearance_pairs(q, radius)

    @property
    def apf_calls(self) -> int:
        return self.field.apf_calls


__all__ = ["COMPILED_LOOP_METHODS", "ArmAPF", "ArmSpace"]
