"""Results are built once and never changed: frozen PlanResult / ArmPlan, and the stages' own statuses."""

from __future__ import annotations

import copy
import dataclasses
import pickle
import time

import numpy as np
import pytest

import manip_planner as mp
import manip_planner.api as api
from manip_planner.query.budget import Budget, CancelToken
from manip_planner.errors import InvalidParameterError
from manip_planner.query.result import FrozenDict, PlanResult, Status


@pytest.fixture(scope="module")
def maze():
    return mp.load_maze("maze_2d")


@pytest.fixture(scope="module")
def solved(maze) -> PlanResult:
    r = mp.solve(maze, (2, 2), (48, 24), "apf-rrt-connect", seed=1)
    assert r.solved and r.verified
    return r


def test_a_solved_result_cannot_be_changed(solved):
    with pytest.raises(dataclasses.FrozenInstanceError):
        solved.status = Status.TIMEOUT
    with pytest.raises(dataclasses.FrozenInstanceError):
        solved.path = None
    for mapping in (solved.paths, solved.stage_times, solved.stage_counts):
        assert isinstance(mapping, FrozenDict)
        key = next(iter(mapping))
        with pytest.raises(TypeError, match="read-only"):
            mapping[key] = mapping[key]
        with pytest.raises(TypeError, match="read-only"):
            mapping.update({})
        with pytest.raises(TypeError, match="read-only"):
            del mapping[key]
    assert dict(solved.stage_times) == solved.stage_times  # a mutable copy is one call away


def test_a_result_survives_pickle_copy_and_replace(solved):
    for other in (pickle.loads(pickle.dumps(solved)), copy.deepcopy(solved)):
        assert other.status is Status.SOLVED and np.array_equal(other.path, solved.path)
        assert dict(other.stage_times) == dict(solved.stage_times) and isinstance(other.paths, FrozenDict)
    renamed = dataclasses.replace(solved, planner="renamed", stage_times={"plan": 1.0})
    assert renamed.planner == "renamed" and isinstance(renamed.stage_times, FrozenDict)
    assert solved.planner != "renamed" and "shortened" in solved.stage_times


@pytest.mark.parametrize("status", [s for s in Status if not s.solved])
def test_a_failed_result_cannot_carry_a_final_path(solved, status):
    with pytest.raises(InvalidParameterError, match="cannot carry a final path"):
        dataclasses.replace(solved, status=status)
    with pytest.raises(InvalidParameterError, match="cannot carry a final path"):
        dataclasses.replace(solved, status=status, path=None)  # verified=True without a path
    failed = dataclasses.replace(solved, status=status, path=None, verified=False)
    assert failed.path is None and not failed.verified and failed.paths == solved.paths


def test_solve_fails_without_a_path(maze):
    """A budget that runs out gives a failure status, no final path, not verified."""
    for budget in (Budget(time_limit=None, max_iterations=1), Budget(time_limit=1e-6)):
        r = mp.solve(maze, (2, 2), (48, 24), "rrt-connect", seed=0, budget=budget)
        assert not r.solved and r.path is None and not r.verified, (budget, r.status)


# --------------------------------------------------------------------------------- ArmPlan stages
def _plan(**kwargs) -> api.ArmPlan:
    return mp.plan("panda", "shelf", "home", "mid_right", seed=0, **kwargs)


def test_a_trajectory_stage_out_of_budget_keeps_a_proven_trajectory_and_says_so(monkeypatch):
    """Past the trajectory stage's deadline the blend search stops: the remaining corners are passed at rest,
    the executed path is still proven free, the message says what was given up, and the core result is
    the solved, verified result ``solve`` returned."""
    real = api.certify_path
    seen = []

    def past_deadline(space, path, settings, deadline=None, cancel=None):
        seen.append(deadline)
        return real(space, path, settings, time.perf_counter() - 1.0, cancel)  # the real proof, deadline passed

    monkeypatch.setattr(api, "certify_path", past_deadline)
    out = _plan(playback=None)
    assert seen, "the trajectory stage did not run"
    assert out.status is Status.SOLVED and out.trajectory_status is Status.SOLVED and out.trajectory_valid is True
    assert out.trajectory.corners > 0 and out.trajectory.corners_blended == 0 and out.trajectory.method == "stop-and-go"
    assert "budget ran out" in out.message and f"{out.trajectory.corners} corners passed at rest" in out.message
    assert out.result.status is Status.SOLVED and out.result.verified and out.path is not None
    s = out.summary()
    assert s["stage_status"] == {"plan": "solved", "trajectory": "solved", "playback": None}
    assert s["trajectory"]["collision_free"] is True and s["trajectory"]["clearance_bound_m"] == out.space.padding
    with pytest.raises(dataclasses.FrozenInstanceError):
        out.message = ""


def test_an_unproven_trajectory_is_its_stage_s_failure_not_a_silent_fallback(monkeypatch):
    real = api.certify_path

    def unproven(*args, **kwargs):
        return dataclasses.replace(real(*args, **kwargs), proven=False, message="straight parts [2] could not be proven")

    monkeypatch.setattr(api, "certify_path", unproven)
    out = _plan(playback=None)
    assert out.status is Status.VERIFICATION_FAILED and out.trajectory_status is Status.VERIFICATION_FAILED
    assert out.result.status is Status.SOLVED and out.trajectory_valid is False
    assert out.trajectory is not None and out.trajectory.method == "blend"  # not replaced by stop-and-go
    assert "could not be proven" in out.message and out.playback is None


def test_a_cancel_during_playback_is_the_playback_s_status(monkeypatch):
    token = CancelToken()
    real_play = api.Player.play
    monkeypatch.setattr(api.Player, "play", lambda self, traj, cancel=None: (token.cancel(), real_play(self, traj, cancel))[1])
    out = _plan(budget=Budget(time_limit=5.0, cancel=token))
    assert out.status is Status.CANCELLED and out.playback_status is Status.CANCELLED
    assert out.trajectory_status is Status.SOLVED and out.result.status is Status.SOLVED
    assert out.playback is not None and out.playback.cancelled


def test_a_full_plan_has_every_stage_solved():
    out = _plan()
    assert out.solved and out.result.solved
    assert out.trajectory_status is Status.SOLVED and out.playback_status is Status.SOLVED


def test_an_unsolved_plan_has_no_stages_after_planning():
    out = _plan(budget=Budget(time_limit=None, max_iterations=1))
    assert out.result.status is Status.ITERATION_LIMIT and out.path is None
    assert out.trajectory_status is None and out.playback_status is None and out.trajectory is None
    assert out.status is out.result.status
    with pytest.raises(InvalidParameterError):
        dataclasses.replace(out, trajectory_status=Status.SOLVED)
