"""B-spline smoothing with re-validation and local repair.

The (densified) input path is the control polygon of a clamped B-spline
(scipy). The curve starts and ends exactly at the path's endpoints, and since
it is a limit of corner cutting it is never longer than its control polygon.
The curve is sampled densely and every sample-to-sample motion is checked.
Where a piece collides, the control points that shape it are repeated
``degree`` times, which pulls the curve onto the control polygon there; if
every control point ends up repeated the curve *is* the input polyline, so
the repair always ends with a valid path.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.interpolate import BSpline

from manip_planner.query.budget import BudgetClock
from manip_planner.errors import InvalidParameterError, check_positive
from manip_planner.paths import densify, path_length
from manip_planner.spaces.base import PlanningSpace


@dataclass(frozen=True)
class BSplineSmoothing:
    """Settings of the smoothing pass.

    Attributes:
        degree: spline degree (3 = cubic).
        control_spacing: longest control-polygon segment (space units); smaller
            keeps the curve closer to the path. ``None``: 2x the space's step size.
        sample_spacing: distance between curve samples (space units); ``None``:
            the space's default step size / 2. Each sample-to-sample motion is
            checked at the space's resolution.
        max_control_points: cap on the control polygon's size. A longer input is down-sampled to
            this many control points (endpoints kept); if the curve then fails its check where
            the repair cannot fix it, the input comes back unchanged.
    """

    degree: int = 3
    control_spacing: float | None = None
    sample_spacing: float | None = None
    max_control_points: int = 80
    stage: str = "smoothed"

    def __post_init__(self) -> None:
        if int(self.degree) != self.degree or not 1 <= self.degree <= 5:
            raise InvalidParameterError(f"degree must be an integer in 1..5, got {self.degree!r}")
        for name in ("control_spacing", "sample_spacing"):
            value = getattr(self, name)
            if value is not None:
                check_positive(name, value)
        check_positive("max_control_points", self.max_control_points)

    def apply(self, space: PlanningSpace, path: np.ndarray, clock: BudgetClock) -> np.ndarray:
        if len(path) <= 2:
            return path.copy()
        spacing = self.control_spacing if self.control_spacing is not None else 2.0 * space.default_step_size
        if len(path) > self.max_control_points:  # down-sample a long input; the curve is checked as usual
            keep = np.unique(np.linspace(0, len(path) - 1, int(self.max_control_points)).round().astype(int))
            ctrl = path[keep]
        else:
            ctrl = densify(path, spacing, self.max_control_points)
        k = min(self.degree, len(ctrl) - 1)
        m = len(ctrl)
        mult = np.ones(m, dtype=int)
        if self.sample_spacing is not None:
            sample_step = self.sample_spacing
        else:
            sample_step = 0.5 * space.default_step_size
        while not clock.exhausted():
            curve, first, last = _evaluate(ctrl, mult, k, sample_step)
            bad = _invalid_segments(space, curve, clock)
            if bad is None:
                break  # out of time: the input is valid
            if not bad.size:
                return curve
            before = mult.copy()
            for i in bad:
                mult[first[i] : last[i + 1] + 1] = k
            if np.array_equal(before, mult):
                break  # the curve is already the control polygon where it fails
        return path.copy()


#: Sample segments checked per batch between two looks at the clock.
_CHECK_CHUNK = 16


def _invalid_segments(space: PlanningSpace, curve: np.ndarray, clock: BudgetClock) -> np.ndarray | None:
    """Indices ``i`` of the invalid motions ``curve[i] -> curve[i+1]``, or ``None`` if time ran out."""
    bad = []
    for i in range(0, len(curve) - 1, _CHECK_CHUNK):
        if clock.out_of_time():
            return None
        j = min(i + _CHECK_CHUNK, len(curve) - 1)
        bad.extend((i + np.flatnonzero(~space.motions_valid(curve[i:j], curve[i + 1 : j + 1]))).tolist())
    return np.asarray(bad, dtype=int)


def _evaluate(ctrl: np.ndarray, mult: np.ndarray, k: int, sample_step: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Sample the clamped B-spline whose control points are ``ctrl`` repeated ``mult`` times.

    Returns the samples ``(S, dof)`` and, per sample, the first and last index
    of the original control points that shape the curve there.
    """
    expanded_idx = np.repeat(np.arange(len(ctrl)), mult)
    c = ctrl[expanded_idx]
    n = len(c)
    inner = np.linspace(0.0, 1.0, n - k + 1)[1:-1]
    t = np.concatenate([np.zeros(k + 1), inner, np.ones(k + 1)])
    polygon = path_length(ctrl)
    samples = max(int(np.ceil(polygon / sample_step)) + 1, 2 * len(ctrl))
    u = np.linspace(0.0, 1.0, samples)
    curve = BSpline(t, c, k)(u)
    curve[0], curve[-1] = ctrl[0], ctrl[-1]
    span = np.clip(np.searchsorted(t, u, side="right") - 1, k, n - 1)
    return curve, expanded_idx[span - k], expanded_idx[span]
