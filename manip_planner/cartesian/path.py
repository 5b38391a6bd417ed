"""Cartesian paths: a frame's poses along straight lines, its orientation held or slerped.

A :class:`CartesianPath` is a list of poses (position in m, rotation matrix, world frame) joined by
segments on which the position moves on the straight line between the two poses and the orientation
either stays the first pose's (``"hold"``) or turns at a constant rate about one axis (``"slerp"``,
the geodesic ``R0 exp(u log(R0^T R1))``). Both move with one parameter ``u`` in [0, 1] per segment.

The path is measured in one length, m: a segment's length is ``|dp| + rotation_scale * angle``
(``rotation_scale`` m per rad, default 0.1), so a pure rotation has a length too. Fractions achieved
and the step sizes of :mod:`manip_planner.cartesian.follow` are in this length.

:func:`parse_delta` reads the CLI's relative moves (``"dz=-0.1"``, ``"dx=0.05,rz=0.3"``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from manip_planner.errors import InvalidParameterError, check_positive, finite_vector
from manip_planner.query.goals import PoseGoal

#: Orientation modes of a Cartesian path.
ORIENTATION_MODES = ("hold", "slerp")
#: Metres of path length per radian of rotation.
DEFAULT_ROTATION_SCALE = 0.1
#: Keys of :func:`parse_delta`: translations (m) and rotations about the axes (rad).
DELTA_KEYS = ("dx", "dy", "dz", "rx", "ry", "rz")


def _rotation(value: object, what: str) -> np.ndarray:
    R = np.asarray(value, dtype=float)
    if R.shape != (3, 3) or not np.all(np.isfinite(R)):
        raise InvalidParameterError(f"{what} must be a finite 3x3 rotation matrix, got shape {R.shape}")
    if not np.allclose(R.T @ R, np.eye(3), atol=1e-6) or np.linalg.det(R) < 0:
        raise InvalidParameterError(f"{what} is not a rotation matrix (R^T R != I or det < 0)")
    return R


@dataclass(frozen=True)
class CartesianPath:
    """Poses joined by straight segments.

    Attributes:
        positions: ``(K, 3)`` m, world frame; ``K >= 2``.
        rotations: ``(K, 3, 3)`` rotation matrices (with ``"hold"`` every one is the first).
        orientation: ``"hold"`` or ``"slerp"``.
        rotation_scale: m of path length per rad of rotation.

    Raises:
        InvalidParameterError: fewer than two poses, non-finite values, a matrix that is not a
            rotation, an unknown orientation mode, or a path of zero length.
    """

    positions: np.ndarray
    rotations: np.ndarray
    orientation: str = "hold"
    rotation_scale: float = DEFAULT_ROTATION_SCALE

    def __post_init__(self) -> None:
        if self.orientation not in ORIENTATION_MODES:
            raise InvalidParameterError(
                f"orientation must be one of {', '.join(ORIENTATION_MODES)}, got {self.orientation!r}"
            )
        check_positive("rotation_scale", self.rotation_scale)
        P = np.asarray(self.positions, dtype=float)
        if P.ndim != 2 or P.shape[1] != 3 or len(P) < 2 or not np.all(np.isfinite(P)):
            raise InvalidParameterError(f"positions must be a finite (K >= 2, 3) array, got shape {P.shape}")
        Rs = np.asarray(self.rotations, dtype=float)
        if Rs.shape != (len(P), 3, 3):
            raise InvalidParameterError(f"rotations must be ({len(P)}, 3, 3), got shape {Rs.shape}")
        Rs = np.stack([_rotation(R, f"rotation {i}") for i, R in enumerate(Rs)])
        if self.orientation == "hold":
            Rs = np.broadcast_to(Rs[0], Rs.shape).copy()
        axes = np.stack([pin.log3(Rs[i].T @ Rs[i + 1]) for i in range(len(P) - 1)])
        seg = np.linalg.norm(np.diff(P, axis=0), axis=1) + self.rotation_scale * np.linalg.norm(axes, axis=1)
        if float(seg.sum()) <= 1e-9:
            raise InvalidParameterError("a Cartesian path must move: every pose is the same")
        for name, v in (
            ("positions", P),
            ("rotations", Rs),
            ("_axes", axes),
            ("_cum", np.concatenate([[0.0], np.cumsum(seg)])),
        ):
            v.setflags(write=False)
            object.__setattr__(self, name, v)

    # ------------------------------------------------------------ construction
    @classmethod
    def line(
        cls,
        position: Sequence[float] | np.ndarray,
        rotation: np.ndarray,
        translation: Sequence[float] | np.ndarray,
        rotation_vector: Sequence[float] | np.ndarray = (0.0, 0.0, 0.0),
        *,
        orientation: str | None = None,
        rotation_scale: float = DEFAULT_ROTATION_SCALE,
    ) -> CartesianPath:
        """One straight move from a pose by ``translation`` (m, world) and ``rotation_vector`` (rad,
        world axes, about the frame's origin; its angle below pi). ``orientation`` defaults to ``"hold"`` without a
        rotation and ``"slerp"`` with one."""
        p0 = np.asarray(finite_vector("position", position, 3))
        dp = np.asarray(finite_vector("translation", translation, 3))
        w = np.asarray(finite_vector("rotation vector", rotation_vector, 3))
        R0 = _rotation(rotation, "rotation")
        if float(np.linalg.norm(w)) >= math.pi - 1e-6:
            raise InvalidParameterError(
                f"a rotation of {float(np.linalg.norm(w)):.3f} rad is not below pi: the "
                "orientation would turn the short way; give intermediate poses instead"
            )
        mode = orientation or ("slerp" if np.any(w) else "hold")
        if mode == "hold" and np.any(w):
            raise InvalidParameterError("orientation 'hold' cannot rotate the frame; use 'slerp' with a rotation")
        R1 = pin.exp3(w) @ R0
        return cls(np.stack([p0, p0 + dp]), np.stack([R0, R1]), mode, rotation_scale)

    @classmethod
    def through(
        cls,
        position: Sequence[float] | np.ndarray,
        rotation: np.ndarray,
        poses: Sequence[object],
        *,
        orientation: str = "slerp",
        rotation_scale: float = DEFAULT_ROTATION_SCALE,
    ) -> CartesianPath:
        """From a pose through ``poses`` (:class:`PoseGoal` objects or ``(position, quaternion w,x,y,z)`` pairs)."""
        if not isinstance(poses, (list, tuple)) or not poses:
            raise InvalidParameterError(f"poses must be a non-empty list of poses, got {poses!r}")
        P, Rs = [np.asarray(finite_vector("position", position, 3))], [_rotation(rotation, "rotation")]
        for i, pose in enumerate(poses):
            if not isinstance(pose, PoseGoal):
                try:
                    pos, quat = pose
                except (TypeError, ValueError):
                    raise InvalidParameterError(
                        f"pose {i} must be a PoseGoal or (position, quaternion), got {pose!r}"
                    ) from None
                pose = PoseGoal(tuple(pos), tuple(quat))
            P.append(np.asarray(pose.position))
            Rs.append(pose.rotation)
        return cls(np.stack(P), np.stack(Rs), orientation, rotation_scale)

    # ------------------------------------------------------------ evaluation
    @property
    def length(self) -> float:
        """Total length, m (translation plus ``rotation_scale`` x rotation)."""
        return float(self._cum[-1])  # type: ignore[attr-defined]

    @property
    def breaks(self) -> np.ndarray:
        """Path length at each pose, ``(K,)`` m."""
        return self._cum  # type: ignore[attr-defined]

    def pose_at(self, s: float) -> tuple[np.ndarray, np.ndarray]:
        """Position (m) and rotation matrix at path length ``s`` (clamped to ``[0, length]``)."""
        cum = self._cum  # type: ignore[attr-defined]
        s = min(max(float(s), 0.0), float(cum[-1]))
        i = 0 if len(cum) == 2 else min(int(np.searchsorted(cum, s, side="right")) - 1, len(cum) - 2)
        span = float(cum[i + 1] - cum[i])
        u = 0.0 if span <= 0 else (s - float(cum[i])) / span
        p = self.positions[i] + u * (self.positions[i + 1] - self.positions[i])
        if self.orientation == "hold":
            return p, self.rotations[0]
        return p, self.rotations[i] @ pin.exp3(u * self._axes[i])  # type: ignore[attr-defined]

    def sample(self, spacing: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Path lengths ``(M,)`` at most ``spacing`` m apart (every pose included), with their positions
        ``(M, 3)`` and rotations ``(M, 3, 3)``."""
        check_positive("spacing", spacing)
        cum = self._cum  # type: ignore[attr-defined]
        ss = [
            np.linspace(cum[i], cum[i + 1], max(2, int(math.ceil((cum[i + 1] - cum[i]) / spacing)) + 1))[:-1]
            for i in range(len(cum) - 1)
        ]
        s = np.concatenate([*ss, cum[-1:]])
        poses = [self.pose_at(x) for x in s]
        return s, np.stack([p for p, _ in poses]), np.stack([R for _, R in poses])

    def deviation(self, positions: np.ndarray, rotations: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """How far poses are from the path: per pose, the distance (m) of its position from the nearest segment
        (closed form) and the angle (rad) between its rotation and the path's rotation at that point of the
        segment (a pure rotation segment: at the point of its turn nearest the pose's rotation); over segments,
        the one with the least ``distance^2 + (rotation_scale * angle)^2``."""
        P = np.asarray(positions, dtype=float).reshape(-1, 3)
        Rs = np.asarray(rotations, dtype=float).reshape(-1, 3, 3)
        best = np.full(len(P), np.inf)
        pos_err = np.zeros(len(P))
        rot_err = np.zeros(len(P))
        for i in range(len(self.positions) - 1):
            a, d = self.positions[i], self.positions[i + 1] - self.positions[i]
            w = self._axes[i]  # type: ignore[attr-defined]
            dd, ww = float(d @ d), float(w @ w)
            if dd > 1e-18:
                u = np.clip(((P - a) @ d) / dd, 0.0, 1.0)
            elif ww > 0:  # a turn in place: u of the rotation nearest each pose's, about the turn's axis
                rel = np.stack([pin.log3(self.rotations[i].T @ R) for R in Rs])
                u = np.clip((rel @ w) / ww, 0.0, 1.0)
            else:
                u = np.zeros(len(P))
            pe = np.linalg.norm(P - (a + u[:, None] * d), axis=1)
            if self.orientation == "hold" or ww == 0:
                ref = np.broadcast_to(self.rotations[i], Rs.shape)
            else:
                ref = np.stack([self.rotations[i] @ pin.exp3(x * w) for x in u])
            c = (np.einsum("nij,nij->n", ref, Rs) - 1.0) / 2.0  # trace(ref^T R)
            oe = np.arccos(np.clip(c, -1.0, 1.0))
            score = pe**2 + (self.rotation_scale * oe) ** 2
            better = score < best
            best[better], pos_err[better], rot_err[better] = score[better], pe[better], oe[better]
        return pos_err, rot_err


def parse_delta(text: str) -> tuple[np.ndarray, np.ndarray]:
    """A relative move ``"dz=-0.1"``, ``"dx=0.05, dy=0.02, rz=0.3"``: the translation (m) and the rotation
    vector (rad) along and about the axes (``dx dy dz rx ry rz``); keys not given are 0.

    Raises:
        InvalidParameterError: an empty text, an unknown or repeated key (valid keys listed), a value
            that is not a finite number, or a move of zero.
    """
    if not isinstance(text, str) or not text.strip():
        raise InvalidParameterError(
            f"a Cartesian move must be 'key=value' pairs ({', '.join(DELTA_KEYS)}), got {text!r}"
        )
    values: dict[str, float] = {}
    for part in (p.strip() for p in text.replace(";", ",").split(",")):
        if not part:
            continue
        key, eq, val = part.partition("=")
        key = key.strip().lower()
        if not eq or key not in DELTA_KEYS:
            raise InvalidParameterError(
                f"Cartesian move {text!r}: {part!r} is not key=value with a key among "
                f"{', '.join(DELTA_KEYS)} (dx, dy, dz in m; rx, ry, rz in rad)"
            )
        if key in values:
            raise InvalidParameterError(f"Cartesian move {text!r}: {key} is given twice")
        try:
            v = float(val)
        except ValueError:
            raise InvalidParameterError(
                f"Cartesian move {text!r}: {key} must be a number, got {val.strip()!r}"
            ) from None
        if not math.isfinite(v):
            raise InvalidParameterError(f"Cartesian move {text!r}: {key} must be finite, got {val.strip()!r}")
        values[key] = v
    dp = np.array([values.get(k, 0.0) for k in DELTA_KEYS[:3]])
    w = np.array([values.get(k, 0.0) for k in DELTA_KEYS[3:]])
    if not dp.any() and not w.any():
        raise InvalidParameterError(f"Cartesian move {text!r} moves nothing")
    return dp, w


__all__ = ["DEFAULT_ROTATION_SCALE", "DELTA_KEYS", "ORIENTATION_MODES", "CartesianPath", "parse_delta"]
