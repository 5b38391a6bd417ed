"""``manip-planner bench --goals pose``: the MBM goals as end-effector poses, through the same runner."""

from __future__ import annotations

import json

import mujoco
import numpy as np
import pytest

from manip_planner.bench import runner
from manip_planner.bench.problems import select_problems
from manip_planner.cli import main as cli_main
from manip_planner.errors import InvalidParameterError, UnknownNameError
from manip_planner.robot.loader import load_robot


def _mujoco_ee(robot, q):
    """The end effector's world pose by MuJoCo's own forward kinematics (independent of Pinocchio)."""
    model = robot.mj_spec().compile()
    data = mujoco.MjData(model)
    for name, v in zip(robot.joint_names, q, strict=False):
        data.qpos[model.joint(name).qposadr[0]] = v
    mujoco.mj_kinematics(model, data)
    b = model.body(robot.ee_frame).id
    return data.xpos[b].copy(), data.xmat[b].reshape(3, 3).copy()


def test_pose_goals_reach_the_goal_pose_within_tolerance():
    probs = select_problems("mbm", split="dev", scenes=["box"], count=3)
    res = runner.run_benchmark(probs, "apf-rrt-connect", time_limit=2.0, workers=0, progress=False, goals="pose")
    assert res.meta["goals"] == "pose"
    robot = load_robot("panda")
    for rec, p in zip(res.records, probs, strict=False):
        assert rec["goals"] == "pose" and rec["status"] == "solved" and rec["valid_independent"]
        assert rec["pose_error_m"] <= 1e-3 and rec["pose_error_rad"] <= 0.01
        # the end pose against the goal configuration's pose, both by MuJoCo
        pa, Ra = _mujoco_ee(robot, np.asarray(rec["pose_goal_end"]))
        pb, Rb = _mujoco_ee(robot, p.goal)
        assert np.linalg.norm(pa - pb) <= 1.01e-3
        assert np.arccos(np.clip((np.trace(Ra.T @ Rb) - 1) / 2, -1, 1)) <= 0.0101


def test_pose_goals_are_refused_where_they_do_not_apply():
    probs = select_problems("mbm", split="dev", scenes=["box"], count=1)
    with pytest.raises(InvalidParameterError, match="our planners"):
        runner.run_benchmark(probs, "apf-rrt-connect,ompl-rrtconnect", workers=0, progress=False, goals="pose")
    with pytest.raises(UnknownNameError, match="goal kind"):
        runner.run_benchmark(probs, "apf-rrt-connect", workers=0, progress=False, goals="cartesian")
    with pytest.raises(InvalidParameterError, match="arm problems"):
        runner.run_benchmark(
            select_problems("maze", split="dev"), "apf-rrt-connect", workers=0, progress=False, goals="pose"
        )


def test_cli_bench_goals_pose(tmp_path):
    out = tmp_path / "run"
    assert (
        cli_main(
            [
                "bench",
                "--problems",
                "mbm/box",
                "--split",
                "dev",
                "--count",
                "2",
                "--planners",
                "apf-rrt-connect",
                "--goals",
                "pose",
                "--workers",
                "0",
                "--out",
                str(out),
                "--no-progress",
                "--no-report",
            ]
        )
        == 0
    )
    rows = [json.loads(line) for line in (out / "runs.jsonl").read_text().splitlines()]
    assert len(rows) == 2 and all(r["goals"] == "pose" and r["pose_error_m"] <= 1e-3 for r in rows)
