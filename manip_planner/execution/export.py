"""A time-parameterised trajectory as a controller takes it: samples at a stated rate, as JSON or CSV.

:func:`sample_trajectory` evaluates a :class:`~manip_planner.execution.trajectory.Trajectory` at ``rate`` Hz
through its own exact evaluation (:meth:`Trajectory.sample`: the closed-form pieces of the blended or
stop-and-go timing), never by interpolating stored samples, and always includes the final
instant (so the last sample is the goal, at rest). :func:`write_csv` writes one row per sample::

    time_s,panda_joint1_pos_rad,...,panda_joint1_vel_rad_s,...,panda_joint1_acc_rad_s2,...

atomically (a temporary file in the same folder, then ``os.replace``). Units are rad, rad/s and
rad/s^2 for revolute joints and m, m/s, m/s^2 for prismatic ones.
"""

from __future__ import annotations

import csv
import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from manip_planner.atomic import atomic_open
from manip_planner.errors import InvalidParameterError
from manip_planner.execution.trajectory import Trajectory
from manip_planner.robot.model import Robot

#: Sampling rate of the exported trajectory unless one is given, Hz.
DEFAULT_RATE_HZ = 100.0
#: Highest sampling rate accepted, Hz.
MAX_RATE_HZ = 10_000.0
#: Most samples one export holds (a 1000 s trajectory at 1 kHz).
MAX_SAMPLES = 1_000_000


def check_rate(rate: float, flag: str = "rate") -> float:
    """``rate`` (Hz) if it is a finite number in (0, MAX_RATE_HZ], else :class:`InvalidParameterError`."""
    if isinstance(rate, bool) or not isinstance(rate, (int, float)) or not math.isfinite(rate) or not 0 < rate <= MAX_RATE_HZ:
        raise InvalidParameterError(f"{flag} must be a rate in Hz in (0, {MAX_RATE_HZ:g}], got {rate!r}")
    return float(rate)


@dataclass(frozen=True)
class TrajectorySamples:
    """A trajectory sampled at a fixed rate, plus its final instant.

    Attributes:
        rate_hz: the sampling rate, Hz (samples at ``k / rate_hz`` s, then ``duration``).
        joint_names: the joints, in column order.
        units: ``"rad"`` or ``"m"`` per joint (velocities and accelerations per s and per s^2).
        times: ``(T,)`` s.
        positions, velocities, accelerations: ``(T, dof)``.
        method: how it was timed (``"blend"`` or ``"stop-and-go"``).
    """

    rate_hz: float
    joint_names: tuple[str, ...]
    units: tuple[str, ...]
    times: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray
    accelerations: np.ndarray
    method: str

    @property
    def duration(self) -> float:
        return float(self.times[-1])

    def to_dict(self) -> dict[str, object]:
        """JSON-ready: rate, joint names and units, then ``time_s`` and per-sample rows of joint values."""
        return {
            "rate_hz": self.rate_hz,
            "method": self.method,
            "duration_s": self.duration,
            "joint_names": list(self.joint_names),
            "units": {"position": list(self.units), "velocity": [f"{u}/s" for u in self.units],
                      "acceleration": [f"{u}/s^2" for u in self.units], "time": "s"},
            "time_s": self.times.tolist(),
            "positions": self.positions.tolist(),
            "velocities": self.velocities.tolist(),
            "accelerations": self.accelerations.tolist(),
        }

    def csv_header(self) -> list[str]:
        """Column names: ``time_s``, then positions, velocities and accelerations of every joint, with units."""
        pos = [f"{n}_pos_{u}" for n, u in zip(self.joint_names, self.units)]
        vel = [f"{n}_vel_{u}_s" for n, u in zip(self.joint_names, self.units)]
        acc = [f"{n}_acc_{u}_s2" for n, u in zip(self.joint_names, self.units)]
        return ["time_s", *pos, *vel, *acc]


def joint_units(robot: Robot) -> tuple[str, ...]:
    """``"m"`` for each prismatic arm joint of ``robot`` (a :class:`~manip_planner.robot.loader.Robot`), else ``"rad"``."""
    model = robot.model
    out = []
    for name in robot.joint_names:
        short = model.joints[model.getJointId(name)].shortname()
        out.append("m" if short.startswith("JointModelP") else "rad")
    return tuple(out)


def sample_trajectory(trajectory: Trajectory, joint_names: tuple[str, ...] | list[str],
                      rate: float = DEFAULT_RATE_HZ, units: tuple[str, ...] | None = None) -> TrajectorySamples:
    """``trajectory`` evaluated at ``rate`` Hz (and at its end).

    Raises:
        InvalidParameterError: a rate outside (0, MAX_RATE_HZ], names that do not match the trajectory's
            joints, or more than MAX_SAMPLES samples.
    """
    rate = check_rate(rate)
    names = tuple(joint_names)
    if len(names) != trajectory.dof:
        raise InvalidParameterError(f"{len(names)} joint names for a trajectory of {trajectory.dof} joints")
    units = tuple(units) if units is not None else ("rad",) * len(names)
    if len(units) != len(names) or not set(units) <= {"rad", "m"}:
        raise InvalidParameterError(f"units must be 'rad' or 'm' for each of the {len(names)} joints, got {units!r}")
    if trajectory.duration * rate + 2 > MAX_SAMPLES:
        raise InvalidParameterError(f"{trajectory.duration:.1f} s at {rate:g} Hz is more than {MAX_SAMPLES} samples")
    s = trajectory.sample(rate)
    return TrajectorySamples(rate, names, units, np.asarray(s.times, dtype=float), np.asarray(s.positions, dtype=float),
                             np.asarray(s.velocities, dtype=float), np.asarray(s.accelerations, dtype=float), s.method)


def write_csv(samples: TrajectorySamples, path: str | os.PathLike[str]) -> Path:
    """Write ``samples`` as CSV (header row, then one row per sample, full float precision), atomically.

    Raises:
        OutputError: the file cannot be written (the old file, if any, is left as it was).
    """
    with atomic_open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(samples.csv_header())
        table = np.hstack([samples.times[:, None], samples.positions, samples.velocities, samples.accelerations])
        w.writerows([repr(float(v)) for v in row] for row in table)
    return Path(path)


def read_csv(path: str | os.PathLike[str]) -> tuple[list[str], np.ndarray]:
    """The header and the ``(T, 1 + 3 dof)`` values of a file written by :func:`write_csv`."""
    with open(path, newline="", encoding="utf-8") as fh:
        rows = list(csv.reader(fh))
    return rows[0], np.array([[float(v) for v in r] for r in rows[1:]], dtype=float)


__all__ = [
    "DEFAULT_RATE_HZ",
    "MAX_RATE_HZ",
    "TrajectorySamples",
    "check_rate",
    "joint_units",
    "read_csv",
    "sample_trajectory",
    "write_csv",
]
