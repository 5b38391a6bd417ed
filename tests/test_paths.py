"""Path geometry (manip_planner.paths): length, turning angles and densification, edge cases included."""

from __future__ import annotations

import math

import numpy as np
import pytest

from manip_planner.errors import InvalidParameterError, NonFiniteStateError, StateDimensionError
from manip_planner.paths import densify, path_length, segment_lengths, turning_angles


# --------------------------------------------------------------------------- path_length
def test_path_length_of_no_path_is_nan() -> None:
    assert math.isnan(path_length(None))
    assert math.isnan(path_length(np.zeros((0, 3))))
    assert math.isnan(path_length([]))


def test_path_length_of_one_state_and_of_repeated_states_is_zero() -> None:
    assert path_length(np.array([[1.0, 2.0]])) == 0.0
    assert path_length(np.array([[1.0, 2.0]] * 4)) == 0.0


def test_path_length_sums_euclidean_segments() -> None:
    path = np.array([[0.0, 0.0], [3.0, 4.0], [3.0, 4.0], [3.0, 0.0]])  # 5 + 0 + 4
    assert path_length(path) == pytest.approx(9.0, abs=1e-12)
    assert segment_lengths(path) == pytest.approx([5.0, 0.0, 4.0], abs=1e-12)
    assert path_length(path.tolist()) == pytest.approx(9.0, abs=1e-12)  # any sequence of states


def test_path_length_rejects_a_flat_array() -> None:
    with pytest.raises(StateDimensionError):
        path_length(np.array([1.0, 2.0, 3.0]))


# --------------------------------------------------------------------------- turning_angles
def test_turning_angles_edge_cases() -> None:
    assert math.isnan(turning_angles(None)) and math.isnan(turning_angles(np.zeros((0, 2))))
    assert turning_angles(np.array([[0.0, 0.0]])) == 0.0
    assert turning_angles(np.array([[0.0, 0.0], [1.0, 1.0]])) == 0.0
    assert turning_angles(np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [5.0, 0.0]])) == pytest.approx(0.0, abs=1e-12)


def test_turning_angles_skip_repeated_states() -> None:
    corner = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]])
    repeated = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 0.0], [1.0, 0.0], [1.0, 1.0]])
    assert turning_angles(corner) == pytest.approx(math.pi / 2, abs=1e-12)
    assert turning_angles(repeated) == pytest.approx(math.pi / 2, abs=1e-12)
    # a reversal is pi, a zig-zag the sum of its corners
    assert turning_angles(np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 0.0]])) == pytest.approx(math.pi, abs=1e-12)
    zig = np.array([[0.0, 0.0], [1.0, 1.0], [2.0, 0.0], [3.0, 1.0]])
    assert turning_angles(zig) == pytest.approx(math.pi, abs=1e-12)  # two right angles


# --------------------------------------------------------------------------- densify
def test_densify_of_no_state_and_of_one_state_is_a_copy() -> None:
    empty = np.zeros((0, 3))
    out = densify(empty, 0.1)
    assert out.shape == (0, 3)
    one = np.array([[0.5, -0.5]])
    out = densify(one, 0.1, 5)
    assert np.array_equal(out, one) and out is not one
    out[0, 0] = 9.0
    assert one[0, 0] == 0.5  # a copy, not a view


def test_densify_keeps_repeated_states_and_cuts_the_others() -> None:
    path = np.array([[0.0, 0.0], [0.0, 0.0], [1.0, 0.0], [1.0, 0.0]])
    out = densify(path, 0.25)
    # one step for each zero-length segment (the repeated state stays), four for the unit one
    assert len(out) == 1 + 1 + 4 + 1
    assert np.array_equal(out[[0, 1, 5, 6]], path)
    assert np.allclose(out[2:5, 0], [0.25, 0.5, 0.75], rtol=0, atol=1e-15)
    assert np.array_equal(densify(np.array([[1.0, 2.0]] * 3), 0.1), np.array([[1.0, 2.0]] * 3))


def test_densify_step_is_euclidean_and_uses_the_fewest_equal_steps() -> None:
    path = np.array([[0.0, 0.0], [3.0, 4.0]])  # length 5
    for step, n in ((1.0, 5), (0.99, 6), (5.0, 1), (7.0, 1), (math.inf, 1)):
        out = densify(path, step)
        assert len(out) == n + 1, step
        assert np.allclose(segment_lengths(out), 5.0 / n, rtol=1e-12)


@pytest.mark.parametrize("seed", range(20))
def test_densify_point_cap_holds_with_repeated_states(seed: int) -> None:
    """At most ``max_points`` states (or the waypoints), every waypoint bit for bit and in order, and
    the uncapped result whenever that fits under the cap."""
    rng = np.random.default_rng(seed)
    path = rng.uniform(-2, 2, size=(int(rng.integers(2, 10)), 3))
    for i in rng.integers(0, len(path) - 1, size=2):  # repeated states
        path = np.insert(path, i + 1, path[i], axis=0)
    step = float(rng.uniform(0.01, 0.5))
    full = densify(path, step)
    assert segment_lengths(full).max() <= step * (1 + 1e-12)
    for cap in (1, 2, len(path), len(path) + 1, 30, 200, 10_000, len(full) - 2, len(full) - 1, len(full)):
        out = densify(path, step, cap)
        assert len(out) <= max(cap, len(path))
        if len(full) <= cap:
            assert np.array_equal(out, full)
        j = 0
        for q in path:  # every waypoint, in order, exactly
            while j < len(out) and not np.array_equal(out[j], q):
                j += 1
            assert j < len(out), "a waypoint was lost or reordered"
            j += 1
        assert path_length(out) == pytest.approx(path_length(path), rel=1e-12)


def test_densify_rejects_bad_input() -> None:
    path = np.array([[0.0, 0.0], [1.0, 1.0]])
    for bad in (0.0, -1.0, math.nan):
        with pytest.raises(InvalidParameterError, match="max_step"):
            densify(path, bad)
    for bad in (0, -3, 2.5):
        with pytest.raises(InvalidParameterError, match="max_points"):
            densify(path, 0.1, bad)
    with pytest.raises(NonFiniteStateError):
        densify(np.array([[0.0, 0.0], [math.nan, 1.0]]), 0.1)
    with pytest.raises(StateDimensionError):
        densify(np.array([0.0, 1.0, 2.0]), 0.1)
