"""The trajectory a controller can use: samples at a stated rate from the trajectory object, JSON, CSV (atomic)."""

from __future__ import annotations

import json

import numpy as np
import pytest

import manip_planner as mp
from manip_planner.cli import main
from manip_planner.errors import InvalidParameterError
from manip_planner.execution.export import TrajectorySamples, read_csv, sample_trajectory, write_csv

GOAL = [0.5, -0.3, 0.4, -1.9, 0.2, 1.9, 0.3]


@pytest.fixture(scope="module")
def planned():
    out = mp.plan("panda", "table", "home", GOAL, seed=0, time_limit=2.0, playback=None)
    assert out.result.status is mp.Status.SOLVED, out.result.message
    return out


def test_samples_at_the_stated_rate_start_and_end_at_rest(planned):
    s = planned.trajectory_samples(rate=50.0)
    robot = planned.robot
    assert s.rate_hz == 50.0 and s.joint_names == robot.joint_names and s.units == ("rad",) * 7
    dt = np.diff(s.times)
    np.testing.assert_allclose(dt[:-1], 0.02, rtol=0, atol=1e-12)
    assert 0 < dt[-1] <= 0.02 + 1e-12 and s.times[0] == 0.0
    assert s.duration == pytest.approx(planned.trajectory.duration, abs=1e-12)
    np.testing.assert_allclose(s.positions[0], robot.configurations["home"], atol=1e-9)
    np.testing.assert_allclose(s.positions[-1], GOAL, atol=1e-9)
    np.testing.assert_allclose(s.velocities[[0, -1]], 0.0, atol=1e-9)
    assert np.all(np.abs(s.velocities) <= robot.velocity_limits * (1 + 1e-6))
    assert np.all(np.abs(s.accelerations) <= robot.acceleration_limits * (1 + 1e-6))


def test_velocities_and_accelerations_are_the_derivatives_of_the_positions(planned):
    """Trapezoid integration of the sampled velocities reproduces the positions, and of the accelerations
    the velocities, to second order in the step (an independent check of the three columns)."""
    s = planned.trajectory_samples(rate=1000.0)
    dt = np.diff(s.times)[:, None]
    dq = np.diff(s.positions, axis=0)
    dv = np.diff(s.velocities, axis=0)
    amax = planned.robot.acceleration_limits
    assert np.all(np.abs(dq - 0.5 * (s.velocities[1:] + s.velocities[:-1]) * dt) <= amax * dt**2 + 1e-9)
    # between TOPP-RA's grid points the acceleration jumps; the trapezoid error is then at most amax * dt
    err = np.abs(dv - 0.5 * (s.accelerations[1:] + s.accelerations[:-1]) * dt)
    assert np.all(err <= 2 * amax * dt + 1e-9)
    assert np.median(err / dt) < 0.05 * amax.min()


def test_samples_are_the_trajectory_objects_own_evaluation(planned):
    s = sample_trajectory(planned.trajectory, planned.robot.joint_names, 73.0)
    ref = planned.trajectory.sample(73.0)
    np.testing.assert_array_equal(s.times, ref.times)
    np.testing.assert_array_equal(s.accelerations, ref.accelerations)
    for t in (0.1, 0.5 * s.duration):
        k = int(round(t * 73.0))
        np.testing.assert_allclose(planned.trajectory.at(s.times[k]), s.positions[k], atol=1e-12)


def test_csv_round_trip_with_header_and_units(planned, tmp_path):
    s = planned.trajectory_samples(rate=20.0)
    path = write_csv(s, tmp_path / "traj.csv")
    header, values = read_csv(path)
    assert header[0] == "time_s" and header[1] == "panda_joint1_pos_rad"
    assert header[8] == "panda_joint1_vel_rad_s" and header[15] == "panda_joint1_acc_rad_s2" and len(header) == 22
    np.testing.assert_array_equal(values[:, 0], s.times)
    np.testing.assert_array_equal(values[:, 1:8], s.positions)
    np.testing.assert_array_equal(values[:, 15:22], s.accelerations)


def test_a_failed_csv_write_leaves_the_old_file(planned, tmp_path):
    s = planned.trajectory_samples(rate=20.0)
    bad = TrajectorySamples(s.rate_hz, s.joint_names, s.units, s.times, s.positions[:-1], s.velocities,
                            s.accelerations, s.method)
    target = tmp_path / "traj.csv"
    target.write_text("old\n")
    with pytest.raises(ValueError):
        write_csv(bad, target)
    assert target.read_text() == "old\n" and [p.name for p in tmp_path.iterdir()] == ["traj.csv"]


@pytest.mark.parametrize("rate", [0.0, -5.0, float("nan"), float("inf"), 1e9])
def test_bad_rates_are_typed_errors(planned, rate):
    with pytest.raises(InvalidParameterError, match="rate"):
        planned.trajectory_samples(rate)


def test_cli_json_and_csv(tmp_path, capsys):
    j, c = tmp_path / "plan.json", tmp_path / "plan.csv"
    goal = ",".join(str(v) for v in GOAL)
    code = main(["plan", "--scene", "table", "--goal", goal, "--playback", "none", "--json", str(j), "--csv", str(c),
                 "--rate", "40", "--time-limit", "2"])
    assert code == 0, capsys.readouterr()
    data = json.loads(j.read_text())
    ts = data["trajectory_samples"]
    assert ts["rate_hz"] == 40.0 and ts["joint_names"] == data["joint_names"]
    assert ts["units"]["velocity"] == ["rad/s"] * 7 and len(ts["positions"]) == len(ts["time_s"])
    assert ts["duration_s"] == pytest.approx(data["trajectory"]["duration_s"])
    np.testing.assert_allclose(ts["positions"][-1], GOAL, atol=1e-9)
    header, values = read_csv(c)
    assert len(values) == len(ts["time_s"]) and values[:, 0].tolist() == ts["time_s"]


@pytest.mark.parametrize("rate", ["0", "nan", "-1"])
def test_cli_bad_rate_is_refused_before_any_work(tmp_path, rate, capsys):
    c = tmp_path / "plan.csv"
    assert main(["plan", "--scene", "table", "--rate", rate, "--csv", str(c)]) == 2
    assert "--rate" in capsys.readouterr().err and not c.exists()


def test_cli_csv_and_json_on_one_path_are_refused(tmp_path, capsys):
    same = tmp_path / "out.txt"
    assert main(["plan", "--scene", "table", "--json", str(same), "--csv", str(same)]) == 2
    err = capsys.readouterr().err
    assert "--json" in err and "--csv" in err and not same.exists()
