"""Planner groups: the planners that run together on one benchmark run, and running them.

Each of our planners is a group of its own. The OMPL variants with the same settings
form one group, since they share one OMPL plan (see :mod:`manip_planner.bench.ompl_adapter`); so do the
RoboPlan variants with the same settings (:mod:`manip_planner.bench.roboplan_adapter`).
"""

from __future__ import annotations

from collections.abc import Sequence

from manip_planner.bench import ompl_adapter, roboplan_adapter
from manip_planner.bench.ompl_adapter import Outcome
from manip_planner.bench.problems import Problem
from manip_planner.planners.spec import PlannerSpec
from manip_planner.query.budget import Budget
from manip_planner.query.solve import solve
from manip_planner.spaces.base import PlanningSpace


def planner_groups(specs: Sequence[PlannerSpec]) -> list[tuple[PlannerSpec, ...]]:
    """Planners that run together: each of ours alone, the OMPL (or RoboPlan) variants with the same settings as
    one plan."""
    groups: list[list[PlannerSpec]] = []
    index: dict[tuple, int] = {}
    for s in specs:
        if s.is_reference:
            key = (s.is_ompl, s.settings)
            if key in index:
                groups[index[key]].append(s)
                continue
            index[key] = len(groups)
        groups.append([s])
    return [tuple(g) for g in groups]


def run_ours(spec: PlannerSpec, problem: Problem, space: PlanningSpace, start, goal, seed: int,
             time_limit: float) -> Outcome:
    """One query of our planner, end to end: plan, shorten, smooth and verify (``solve``'s own verification)."""
    planner = spec.build(space, apf=problem.apf)
    r = solve(space, start, goal, planner, spec.pipeline(), seed=seed, budget=Budget(time_limit=time_limit),
              verify=True)
    steer = planner.steering
    settings: dict[str, object] = {
        "step": float(steer.step_size if steer.step_size is not None else space.default_step_size),
        "resolution": float(space.resolution),
    }
    if getattr(steer, "params", None) is not None:
        settings.update(C=steer.params.attraction_gain, K=steer.params.repulsion_gain,
                        R=steer.params.influence_radius, attraction=steer.attraction.value,
                        goal_weight=steer.goal_weight)
        arm_apf = getattr(space, "apf", None)
        if arm_apf is not None and hasattr(arm_apf, "task_weight"):
            settings.update(task_weight=arm_apf.task_weight, orientation_scale=arm_apf.orientation_scale)
    times = dict(r.stage_times)  # the verification is part of the query, and of its time
    return Outcome(
        planner=spec.label,
        status=r.status.value,
        message=r.message,
        paths=dict(r.paths),
        path=r.path if r.solved else None,
        stage_times=times,
        stage_counts=dict(r.stage_counts),
        tree_sizes=r.tree_sizes,
        iterations=r.iterations,
        extra={"settings": settings, "verification_fallbacks": list(r.verification_fallbacks)},
    )


def run_group(group: Sequence[PlannerSpec], problem: Problem, space: PlanningSpace, start, goal, seed: int,
              time_limit: float) -> list[Outcome]:
    """The outcomes of one planner group on one run."""
    if group[0].is_roboplan:
        outs = roboplan_adapter.run_roboplan(space, start, goal, seed, time_limit, tuple(s.kind for s in group),
                                             planner_range=group[0].number("range"))
        for s, o in zip(group, outs, strict=True):
            o.planner = s.label
        return outs
    if group[0].is_ompl:
        ours = group[0].get("validator", "ompl") == "ours"
        outs = ompl_adapter.run_ompl(space, start, goal, seed, time_limit, tuple(s.kind for s in group),
                                     planner_range=group[0].number("range"),
                                     motion_validator=space.motion_validator if ours else None)
        by_kind = {o.planner: o for o in outs}
        result = []
        for s in group:
            o = by_kind[s.kind]
            o.planner = s.label
            result.append(o)
        return result
    return [run_ours(group[0], problem, space, start, goal, seed, time_limit)]


__all__ = ["planner_groups", "run_group", "run_ours"]
