"""Per-run metrics, after the OMPL benchmark's: times per stage, lengths, smoothness, clearance, work, validity.

:func:`evaluate` turns one planner's :class:`~manip_planner.bench.ompl_adapter.Outcome`
into one flat, JSON-ready record (one line of ``runs.jsonl``). Every metric is
computed here, the same way for every planner, from the paths alone (and the
space), never from what a planner says about itself:

* lengths: joint-space (space units) and end-effector (m; the point itself in the maze), after every stage;
* smoothness: the sum of turning angles between consecutive segments (rad; 0 for a straight line);
* clearance: the smallest distance to an obstacle along the final path (space's distance units);
* validity: an independent check of the final path at a finer resolution than
  the planners use, which densifies the path itself and tests every state with
  ``is_valid`` (so it does not rely on the space's motion check).
"""

from __future__ import annotations

import math
import weakref
from collections.abc import Callable
from typing import TYPE_CHECKING, TypeVar

import numpy as np

from manip_planner.paths import densify, path_length, segment_lengths, turning_angles
from manip_planner.query.result import CheckCounts
from manip_planner.spaces.base import PaddedSpace, PlanningSpace

if TYPE_CHECKING:
    from manip_planner.execution.trajectory import Trajectory

_Space = TypeVar("_Space", bound=PlanningSpace)

#: The independent check tests states this fraction of the space's resolution apart.
INDEPENDENT_RESOLUTION_FACTOR = 0.1
#: A second, coarser independent check at the project's verification grid
#: (:data:`manip_planner.query.VERIFY_RESOLUTION_FACTOR`), recorded as ``valid_verify_grid``.
VERIFY_GRID_FACTOR = 0.25
#: Most states the independent check tests on one path (the step grows beyond that).
INDEPENDENT_MAX_STATES = 20_000
#: Clearance and end-effector length are sampled at most this many states per path.
SAMPLE_MAX_STATES = 200
#: A run whose total time exceeds ``time_limit * (1 + tolerance) + slack`` overran its budget.
OVERRUN_TOLERANCE = 0.05
OVERRUN_SLACK_S = 0.02

#: Stage names of the paths, in the order they can appear, and their record suffixes.
PATH_STAGES = ("raw", "shortened", "smoothed", "simplified")
#: Stage names of the times, and their record keys.
TIME_STAGES = {"plan": "time_plan_s", "shortened": "time_shorten_s", "smoothed": "time_smooth_s",
               "simplify": "time_simplify_s", "verify": "time_verify_s"}

#: Keys that every record has (the test suite checks them).
REQUIRED_KEYS = (
    "planner", "problem", "scene", "source", "split", "seed", "run_seed", "solved", "status",
    "time_limit_s", "time_plan_s", "time_shorten_s", "time_smooth_s", "time_simplify_s", "time_verify_s",
    "time_param_s",
    "time_total_s", "length_raw", "length_final", "ee_length_raw", "ee_length_final", "smoothness_final",
    "clearance_min_final", "waypoints_final", "state_checks", "motion_checks", "nearest_queries",
    "tree_nodes", "valid_independent", "independent_resolution", "valid_verify_grid", "problem_valid",
)


#: Arm clearance is measured up to this distance (m); farther counts as this.
ARM_CLEARANCE_CAP_M = 0.3
#: The proven clearance lower bound is refined to within this of the smallest sampled distance (m).
LOWER_BOUND_TIGHT_M = 5e-4

_FK: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()
_PROXIMITY: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def end_effector_positions(space: PlanningSpace, states: np.ndarray) -> np.ndarray | None:
    """World positions of the end effector at ``states`` (``(N, 3)`` m), the states themselves for the
    2D point robot, or ``None`` if the space has no end effector."""
    robot = getattr(space, "robot", None)
    if robot is not None and hasattr(robot, "model") and hasattr(robot, "ee_frame_id"):
        import pinocchio as pin

        data = _FK.get(space)
        if data is None:
            data = _FK[space] = robot.model.createData()
        out = np.empty((len(states), 3))
        for i, q in enumerate(states):
            pin.forwardKinematics(robot.model, data, np.asarray(q, dtype=float))
            out[i] = pin.updateFramePlacement(robot.model, data, robot.ee_frame_id).translation
        return out
    if space.dof == 2 and getattr(space, "name", "") == "maze2d":
        return np.asarray(states, dtype=float)
    return None


def ee_path_length(space: PlanningSpace, path: np.ndarray | None) -> float | None:
    """Length of the end effector's path (m; map units for the maze) along the joint-space polyline."""
    if path is None or len(path) == 0:
        return None
    states = densify(path, 2.0 * space.resolution, SAMPLE_MAX_STATES)
    pos = end_effector_positions(space, states)
    if pos is None:
        return None
    return path_length(pos)


def _clearance_fn(space: PlanningSpace) -> Callable[[np.ndarray], float] | None:
    fn = getattr(space, "clearance", None)
    if callable(fn):
        return fn
    robot, scene = getattr(space, "robot", None), getattr(space, "scene", None)
    if robot is None or scene is None:
        return None
    model = _PROXIMITY.get(space)
    if model is None:
        from manip_planner.collision.mujoco import ProximityModel

        model = _PROXIMITY[space] = ProximityModel(robot, scene, ARM_CLEARANCE_CAP_M)

    def arm_clearance(q: np.ndarray) -> float:
        prox = model.query(np.asarray(q, dtype=float))
        return float(min(prox.dist.min(), ARM_CLEARANCE_CAP_M)) if prox.size else ARM_CLEARANCE_CAP_M

    return arm_clearance


def min_clearance(space: PlanningSpace, path: np.ndarray | None) -> float | None:
    """Smallest robot-obstacle distance along ``path`` (sampled; map units for the maze, m for an arm,
    capped at :data:`ARM_CLEARANCE_CAP_M`), or ``None`` when the space cannot measure it."""
    if path is None or len(path) == 0:
        return None
    fn = _clearance_fn(space)
    if fn is None:
        return None
    states = densify(path, 2.0 * space.resolution, SAMPLE_MAX_STATES)
    return float(min(float(fn(q)) for q in states))


def path_and_playback_clearance(space: PlanningSpace, path: np.ndarray | None,
                                 trajectory: Trajectory | None = None) -> dict[str, object]:
    """Exact clearance of an arm's final path, of its executed trajectory and of its PD playback (m, capped at
    :data:`ARM_CLEARANCE_CAP_M`), and the playback's steps with a robot-obstacle contact; ``{}`` for other
    spaces or no path.

    The path's sampled clearance is :func:`manip_planner.testing.path_clearance` (``mj_geomDistance`` of every
    moving-link / obstacle pair at the waypoints and at states ``space.resolution / 4`` apart, the verification
    grid): an upper bound of the path's minimum. ``clearance_lower_bound_final`` is a proven lower bound of it, by
    the dense oracle (:class:`manip_planner.testing.dense.DenseOracle`: coal distances and a Lipschitz bound
    between samples, refined to within :data:`LOWER_BOUND_TIGHT_M` of the smallest sampled distance).
    ``trajectory`` is the one :func:`manip_planner.plan` would execute (the bench's trajectory stage,
    :func:`manip_planner.bench.tasks.time_parameterizer`; run here when not given); its clearance is taken
    at its 1 kHz samples (``trajectory_clearance_1khz``), and it is played with :class:`PDPlayback`, whose
    clearance is taken at every 4th 2 ms step (joined by states ``space.resolution`` apart).
    Keys: ``clearance_exact_final``, ``clearance_lower_bound_final``, ``trajectory_clearance_1khz``,
    ``playback_contact_steps``, ``playback_clearance``.
    """
    from manip_planner.spaces.arm import ArmSpace

    if path is None or len(path) == 0 or not isinstance(space, ArmSpace):
        return {}
    robot, scene = space.robot, space.scene
    from manip_planner.bench.trajectory_stage import time_parameterizer
    from manip_planner.execution.playback import PDPlayback, Player
    from manip_planner.testing import path_clearance

    cap = ARM_CLEARANCE_CAP_M
    out: dict[str, object] = {"clearance_exact_final": min(path_clearance(space, path, cap).distance, cap)}
    path = np.asarray(path, dtype=float)
    out["clearance_lower_bound_final"] = clearance_lower_bound(space, path)
    try:
        if trajectory is None:
            stage = time_parameterizer(space)
            if stage is None:
                return out
            trajectory = stage(space, path)[0]
        dense = trajectory.sample(1000.0).positions
        out["trajectory_clearance_1khz"] = min(path_clearance(space, dense, cap, 1.0).distance, cap)
        report = Player(robot, scene, PDPlayback()).play(trajectory)
    except Exception as exc:  # a failed parameterisation is a fact of the run, not a crash
        out["playback_error"] = f"{type(exc).__name__}: {exc}"
        return out
    out["playback_contact_steps"] = int(report.obstacle_contacts)
    out["playback_clearance"] = min(path_clearance(space, report.positions[::4], cap).distance, cap)
    return out


def clearance_lower_bound(space: PlanningSpace, path: np.ndarray) -> float | None:
    """A proven lower bound (m, at most :data:`ARM_CLEARANCE_CAP_M`) of the smallest distance between the moving
    links (and held objects) and the obstacles along ``path``, allowed contacts aside; ``None`` when the dense
    oracle cannot model the space (not a URDF robot)."""
    from manip_planner.errors import ManipPlannerError
    from manip_planner.testing.dense import DenseOracle

    try:
        oracle = DenseOracle(space, padding=0.0)
    except ManipPlannerError:
        return None
    rep = oracle.check(path, padding=-math.inf, tight=LOWER_BOUND_TIGHT_M)
    if not rep.ok:  # a self pair the oracle could not prove apart: no bound is claimed
        return None
    return float(min(rep.lower_bound, ARM_CLEARANCE_CAP_M))


def _departure_space(space: _Space, path: np.ndarray | None) -> _Space:
    """``space`` at the padding ``path`` keeps everywhere, its departures from a start or goal within the
    padding included (:func:`manip_planner.query.departure.departure_floor`); ``space`` itself without padding."""
    if path is None or len(path) == 0 or not isinstance(space, PaddedSpace) or space.padding <= 0.0:
        return space
    from manip_planner.query.departure import departure_floor

    return space.with_padding(departure_floor(space, np.asarray(path, dtype=float)))


def independent_check(
    space: PlanningSpace,
    path: np.ndarray | None,
    start: np.ndarray,
    goal: np.ndarray,
    factor: float = INDEPENDENT_RESOLUTION_FACTOR,
) -> tuple[bool | None, str, int, float]:
    """Check ``path`` independently of the planner at ``factor x space.resolution``.

    Returns ``(valid, reason, states checked, resolution)``; ``valid`` is ``None`` for no path.
    The path must start at ``start``, end at ``goal``, stay in bounds, and every
    state of its densification (done here) must pass ``space.is_valid``.
    """
    resolution = float(space.resolution) * factor
    if path is None:
        return None, "no path", 0, resolution
    path = np.asarray(path, dtype=float)
    if path.ndim != 2 or path.shape[1] != space.dof or len(path) == 0:
        return False, f"malformed path of shape {path.shape}", 0, resolution
    if not np.all(np.isfinite(path)):
        return False, "NaN or infinity in the path", 0, resolution
    if not (np.allclose(path[0], start, rtol=0, atol=1e-9) and np.allclose(path[-1], goal, rtol=0, atol=1e-9)):
        return False, "the path does not join the start to the goal", 0, resolution
    if np.any(path < space.lower - 1e-9) or np.any(path > space.upper + 1e-9):
        return False, "the path leaves the bounds", 0, resolution
    states = densify(path, resolution, INDEPENDENT_MAX_STATES)
    if len(states) >= INDEPENDENT_MAX_STATES:
        resolution = float(segment_lengths(states).max())
    batch = getattr(space, "are_valid", None)
    if callable(batch):
        ok = np.asarray(batch(states), dtype=bool)
        bad = np.flatnonzero(~ok)
    else:
        bad = np.array([i for i, q in enumerate(states) if not space.is_valid(q)][:1], dtype=int)
    if bad.size:
        i = int(bad[0])
        return (
            False,
            f"state {i} of {len(states)} in collision: {np.round(states[i], 4).tolist()}",
            len(states),
            resolution,
        )
    return True, "", len(states), resolution


def _round(x: float | None, digits: int = 9) -> float | None:
    return None if x is None else float(round(x, digits))


def evaluate(
    outcome,
    space: PlanningSpace,
    start: np.ndarray,
    goal: np.ndarray,
    time_limit: float,
    identity: dict[str, object],
    problem_valid: bool,
    time_parameterize: Callable[[PlanningSpace, np.ndarray], tuple[Trajectory, dict]] | None = None,
    independent_factor: float = INDEPENDENT_RESOLUTION_FACTOR,
) -> dict[str, object]:
    """One ``runs.jsonl`` record for ``outcome``.

    Args:
        outcome: what the planner produced (an :class:`~manip_planner.bench.ompl_adapter.Outcome`).
        space, start, goal: the query.
        time_limit: the run's budget, s; a total beyond it (with a small tolerance) is an overrun (a failure).
        identity: planner, problem, scene, source, split, seed, run_seed ... (copied into the record).
        problem_valid: whether start and goal are both free (computed once per problem).
        time_parameterize: optional trajectory stage ``(space, path) -> (trajectory, record columns)``
            (:func:`manip_planner.bench.tasks.time_parameterizer`); it is applied to every planner's final
            path alike and is not part of ``time_total_s``.
    """
    rec: dict[str, object] = dict(identity)
    times = outcome.stage_times
    total = float(sum(times.values()))
    status = outcome.status
    solved = outcome.solved and outcome.path is not None
    message = outcome.message
    if solved and total > time_limit * (1.0 + OVERRUN_TOLERANCE) + OVERRUN_SLACK_S:
        solved, status = False, "overrun"
        message = f"took {total:.3f} s of a {time_limit:g} s budget"
    rec.update(solved=solved, status=status, message=message, time_limit_s=time_limit, problem_valid=problem_valid)
    for stage, key in TIME_STAGES.items():
        rec[key] = _round(times.get(stage))
    rec["time_total_s"] = _round(total)

    final = outcome.path if outcome.path is not None else None
    for stage in PATH_STAGES:
        p = outcome.paths.get(stage)
        has = p is not None and len(p) > 0  # no path: null in the record (path_length and turning_angles give nan)
        rec[f"length_{stage}"] = _round(path_length(p)) if has else None
        rec[f"ee_length_{stage}"] = _round(ee_path_length(space, p)) if p is not None else None
        rec[f"smoothness_{stage}"] = _round(turning_angles(p)) if has else None
    has = final is not None and len(final) > 0
    rec["length_final"] = _round(path_length(final)) if has else None
    rec["ee_length_final"] = _round(ee_path_length(space, final))
    rec["smoothness_final"] = _round(turning_angles(final)) if has else None
    rec["clearance_min_final"] = _round(min_clearance(space, final))
    rec["waypoints_final"] = None if final is None else int(len(final))

    total_counts = CheckCounts()
    for c in outcome.stage_counts.values():
        total_counts = total_counts + c
    rec["state_checks"] = int(total_counts.state_checks)
    rec["motion_checks"] = int(total_counts.motion_checks)
    rec["nearest_queries"] = int(total_counts.nearest_queries)
    rec["checks_by_stage"] = {k: int(v.state_checks) for k, v in outcome.stage_counts.items()}
    rec["tree_sizes"] = [int(s) for s in outcome.tree_sizes]
    rec["tree_nodes"] = int(sum(outcome.tree_sizes))
    rec["iterations"] = outcome.iterations

    checked = _departure_space(space, final)
    valid, reason, n_states, res = independent_check(checked, final, start, goal, independent_factor)
    rec["valid_independent"] = valid
    rec["resolution"] = float(space.resolution)
    rec["independent_resolution"] = _round(res)
    rec["independent_states"] = n_states
    rec["invalid_reason"] = reason if valid is False else ""
    rec["valid_verify_grid"] = independent_check(checked, final, start, goal, VERIFY_GRID_FACTOR)[0]
    rec["padding"] = float(getattr(space, "padding", 0.0))
    rec["time_param_s"] = None
    rec["trajectory_duration_s"] = None
    traj = None
    if final is not None and time_parameterize is not None:
        try:
            traj, cols = time_parameterize(space, final)
            rec.update({k: (_round(v) if isinstance(v, float) else v) for k, v in cols.items()})
        except Exception as exc:  # a failed parameterisation is a fact of the run, not a crash
            rec["trajectory_error"] = f"{type(exc).__name__}: {exc}"
    rec.update(path_and_playback_clearance(space, final, traj))
    if valid is False:  # keep the evidence: the path the check rejected
        rec["path_final"] = np.round(np.asarray(final, dtype=float), 9).tolist()
    rec.update({k: v for k, v in outcome.extra.items()})
    return rec


__all__ = [
    "INDEPENDENT_RESOLUTION_FACTOR",
    "OVERRUN_SLACK_S",
    "OVERRUN_TOLERANCE",
    "REQUIRED_KEYS",
    "ee_path_length",
    "end_effector_positions",
    "evaluate",
    "independent_check",
    "min_clearance",
    "clearance_lower_bound",
    "path_and_playback_clearance",
]
