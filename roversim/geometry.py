"""Small pose helpers: 4x4 homogeneous matrices (float64), z up, angles in radians."""

from __future__ import annotations

import numpy as np


def rot_z(yaw: float) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rot_rpy(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """R = Rz(yaw) Ry(pitch) Rx(roll), the ROS / PyBullet convention."""
    cr, sr = np.cos(roll), np.sin(roll)
    cp, sp = np.cos(pitch), np.sin(pitch)
    cy, sy = np.cos(yaw), np.sin(yaw)
    return np.array([
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr],
    ])


def rpy_from_matrix(R: np.ndarray) -> tuple[float, float, float]:
    """Inverse of :func:`rot_rpy` (roll, pitch, yaw)."""
    pitch = float(np.arcsin(np.clip(-R[2, 0], -1.0, 1.0)))
    roll = float(np.arctan2(R[2, 1], R[2, 2]))
    yaw = float(np.arctan2(R[1, 0], R[0, 0]))
    return roll, pitch, yaw


def pose(x: float = 0.0, y: float = 0.0, z: float = 0.0,
         roll: float = 0.0, pitch: float = 0.0, yaw: float = 0.0) -> np.ndarray:
    """A 4x4 pose from position and roll/pitch/yaw."""
    T = np.eye(4)
    T[:3, :3] = rot_rpy(roll, pitch, yaw)
    T[:3, 3] = (x, y, z)
    return T


def se2(x: float, y: float, yaw: float) -> np.ndarray:
    """A planar pose as a 4x4 matrix (z = 0, rotation about z)."""
    return pose(x, y, 0.0, 0.0, 0.0, yaw)


RIGID_TOL = 1e-6  # how far from orthonormal a rotation may be (float rounding of products)


def rigid_pose(T: object, name: str = "pose") -> np.ndarray:
    """``T`` as a float (4, 4) rigid transform, or a ValueError naming ``name``: finite, a
    rotation (orthonormal, determinant +1: no reflection or scale) and a last row 0 0 0 1.
    Why: a NaN or scaled pose handed to the physics, a camera or a registration gives no error
    there, only a wrong answer (a NaN base teleported into PyBullet corrupts its world)."""
    A = np.asarray(T, dtype=float)
    if A.shape != (4, 4):
        raise ValueError(f"{name} must be a 4x4 transform, got shape {A.shape}")
    if not np.all(np.isfinite(A)):
        raise ValueError(f"{name} has a non-finite entry")
    R = A[:3, :3]
    if (np.abs(R.T @ R - np.eye(3)).max() > RIGID_TOL or np.linalg.det(R) < 0
            or np.abs(A[3] - (0.0, 0.0, 0.0, 1.0)).max() > 0):
        raise ValueError(f"{name} must be rigid: an orthonormal rotation with determinant +1 "
                         "and a last row 0 0 0 1")
    return A


def invert(T: np.ndarray) -> np.ndarray:
    """Inverse of a rigid 4x4 transform."""
    Ti = np.eye(4)
    R = T[:3, :3]
    Ti[:3, :3] = R.T
    Ti[:3, 3] = -R.T @ T[:3, 3]
    return Ti


def transform_points(T: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """Apply a 4x4 transform to an (N, 3) array of points."""
    return pts @ T[:3, :3].T + T[:3, 3]


def yaw_of(T: np.ndarray) -> float:
    """Heading (rotation about z) of a 4x4 pose."""
    return float(np.arctan2(T[1, 0], T[0, 0]))


def wrap_angle(a: float | np.ndarray) -> float | np.ndarray:
    """Wrap an angle to [-pi, pi)."""
    return (np.asarray(a) + np.pi) % (2.0 * np.pi) - np.pi


def rectangle_distance(x: np.ndarray, y: np.ndarray, half_x: float, half_y: float) -> np.ndarray:
    """Signed distance (m) from points ``(x, y)`` to the ``2 half_x`` x ``2 half_y`` rectangle
    centred at the origin along the axes: the gap outside, minus the depth inside."""
    lx = np.abs(x) - half_x
    ly = np.abs(y) - half_y
    return np.hypot(np.maximum(lx, 0.0), np.maximum(ly, 0.0)) + np.minimum(np.maximum(lx, ly), 0.0)
