"""The one rotation convention of the package, on :class:`scipy.spatial.transform.Rotation`.

Quaternions are ``(w, x, y, z)`` (MuJoCo's and the scene files' order) unless a name says ``xyzw``
(scipy's and rerun's order). Matrices are ``3 x 3`` and rotate vectors of the child frame into the parent
frame. URDF roll-pitch-yaw are rotations about the fixed axes x, then y, then z (scipy's extrinsic ``"xyz"``).
Angles are rad. The numba kernels keep their own small Rodrigues routine (they cannot call scipy).
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt
from scipy.spatial.transform import Rotation


def wxyz_to_xyzw(q: npt.ArrayLike) -> np.ndarray:
    """``(w, x, y, z)`` -> ``(x, y, z, w)`` (the last axis of an array of quaternions)."""
    a = np.asarray(q, dtype=float)
    return np.concatenate([a[..., 1:], a[..., :1]], axis=-1)


def quat_to_matrix(wxyz: npt.ArrayLike) -> np.ndarray:
    """Rotation matrix of a quaternion ``(w, x, y, z)`` (normalised first)."""
    return Rotation.from_quat(wxyz_to_xyzw(wxyz)).as_matrix()


def matrix_to_quat(R: np.ndarray) -> tuple[float, float, float, float]:
    """Unit quaternion ``(w, x, y, z)`` with ``w >= 0`` of a rotation matrix."""
    x, y, z, w = Rotation.from_matrix(np.asarray(R, dtype=float)).as_quat(canonical=True)
    return float(w), float(x), float(y), float(z)


def matrices_to_quats_xyzw(rotations: np.ndarray) -> np.ndarray:
    """``(..., 4)`` unit quaternions ``(x, y, z, w)`` of ``(..., 3, 3)`` rotation matrices."""
    R = np.asarray(rotations, dtype=float)
    return Rotation.from_matrix(R.reshape(-1, 3, 3)).as_quat().reshape(*R.shape[:-2], 4)


def quat_multiply(a: npt.ArrayLike, b: npt.ArrayLike) -> np.ndarray:
    """The product ``a * b`` of two ``(w, x, y, z)`` quaternions (``b`` applied first), as ``(w, x, y, z)``."""
    xyzw = (Rotation.from_quat(wxyz_to_xyzw(a)) * Rotation.from_quat(wxyz_to_xyzw(b))).as_quat()
    return np.array([xyzw[3], xyzw[0], xyzw[1], xyzw[2]])


def rpy_to_matrix(rpy: npt.ArrayLike) -> np.ndarray:
    """URDF roll-pitch-yaw (rad, fixed axes x, y, z) as a rotation matrix."""
    return Rotation.from_euler("xyz", np.asarray(rpy, dtype=float)).as_matrix()


def matrix_to_rpy(R: np.ndarray) -> np.ndarray:
    """URDF roll-pitch-yaw (rad) of a rotation matrix (inverse of :func:`rpy_to_matrix`; at gimbal lock, the
    roll is 0 and the rest is in the yaw)."""
    R = np.asarray(R, dtype=float)
    pitch = math.atan2(-R[2, 0], math.hypot(R[0, 0], R[1, 0]))
    if abs(math.cos(pitch)) < 1e-9:
        return np.array([0.0, pitch, math.atan2(-R[0, 1], R[1, 1])])
    return np.array([math.atan2(R[2, 1], R[2, 2]), pitch, math.atan2(R[1, 0], R[0, 0])])


def axis_angle_matrix(axis: npt.ArrayLike, angle: float) -> np.ndarray:
    """Rotation of ``angle`` rad about ``axis`` (normalised first)."""
    a = np.asarray(axis, dtype=float)
    return Rotation.from_rotvec(a / np.linalg.norm(a) * float(angle)).as_matrix()


def rotation_angle(R_a: np.ndarray, R_b: np.ndarray) -> float:
    """Angle (rad, in [0, pi]) of the rotation from ``R_b`` to ``R_a``."""
    c = (float(np.trace(np.asarray(R_b).T @ np.asarray(R_a))) - 1.0) / 2.0
    return float(math.acos(min(1.0, max(-1.0, c))))


__all__ = [
    "axis_angle_matrix",
    "matrices_to_quats_xyzw",
    "matrix_to_quat",
    "matrix_to_rpy",
    "quat_multiply",
    "quat_to_matrix",
    "rotation_angle",
    "rpy_to_matrix",
    "wxyz_to_xyzw",
]
