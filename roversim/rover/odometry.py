"""Dead reckoning from the drive encoders, the steering set-points and (optionally) a gyro.

Each control step, wheel i's encoder increment d_theta_i (scaled by 1 + encoder scale error)
and its steering set-point delta_i give a displacement r * d_theta_i * (cos delta_i, sin delta_i)
of its centre in the base frame. A rigid planar motion (dx, dy, d_psi) of the base moves wheel i
by (dx - d_psi * y_i, dy + d_psi * x_i); the least-squares fit over the six wheels gives the
body displacement and the wheel-odometry heading change. With ``heading_source: gyro`` the
heading change is the true one plus bias * dt plus white rate noise (density N rad/s/sqrt(Hz),
so N * sqrt(dt) per step): an ideal, attitude-compensated yaw gyro with those two errors.
Roll and pitch come from an ideal inclinometer; the body displacement is rotated by the
believed attitude (midpoint heading), so odometry follows the terrain in z.

Pure numpy: testable without the physics.
"""

from __future__ import annotations

import math

import numpy as np

from roversim.geometry import pose, rot_rpy, rpy_from_matrix


class Odometry:
    """Wheel (or wheel + gyro) odometry of a six-wheeled steered rover."""

    def __init__(self, wheel_xy: np.ndarray, wheel_radius: float, cfg,  # noqa: ANN001
                 rng: np.random.Generator) -> None:
        self.wheel_xy = np.asarray(wheel_xy, float)[:, :2]
        self.r = float(wheel_radius)
        self.cfg = cfg
        self.rng = rng
        n = len(self.wheel_xy)
        A = np.zeros((2 * n, 3))
        A[0::2, 0] = 1.0
        A[0::2, 2] = -self.wheel_xy[:, 1]
        A[1::2, 1] = 1.0
        A[1::2, 2] = self.wheel_xy[:, 0]
        self._pinv = np.linalg.pinv(A)
        self.reset(np.eye(4))

    def reset(self, T: np.ndarray) -> None:
        """Start dead reckoning from pose ``T`` (the rover knows where it starts)."""

        self.x, self.y, self.z = (float(v) for v in T[:3, 3])
        self.roll, self.pitch, self.yaw = rpy_from_matrix(T[:3, :3])
        self.distance_m = 0.0

    def body_motion(self, d_theta: np.ndarray, steer: np.ndarray) -> np.ndarray:
        """(dx, dy, d_psi) of the base frame fitted to the wheel displacements."""
        d = self.r * (1.0 + self.cfg.encoder_scale_error) * np.asarray(d_theta, float)
        steer = np.asarray(steer, float)
        b = np.empty(2 * len(d))
        b[0::2] = d * np.cos(steer)
        b[1::2] = d * np.sin(steer)
        return self._pinv @ b

    def update(self, d_theta: np.ndarray, steer: np.ndarray, dyaw_true: float, roll: float,
               pitch: float, dt: float) -> None:
        """Integrate one control step (encoder increments in rad, steering set-points in rad)."""
        dx, dy, dpsi = self.body_motion(d_theta, steer)
        if self.cfg.heading_source == "gyro":
            dpsi = dyaw_true + self.cfg.gyro_bias_rad_s * dt
            if self.cfg.gyro_noise_rad_s_rthz > 0.0:
                dpsi += self.cfg.gyro_noise_rad_s_rthz * math.sqrt(dt) * float(self.rng.normal())
        R = rot_rpy(roll, pitch, self.yaw + 0.5 * dpsi)
        step = R @ np.array([dx, dy, 0.0])
        self.x += float(step[0])
        self.y += float(step[1])
        self.z += float(step[2])
        self.yaw = float((self.yaw + dpsi + math.pi) % (2.0 * math.pi) - math.pi)
        self.roll, self.pitch = float(roll), float(pitch)
        self.distance_m += math.hypot(dx, dy)

    def pose(self) -> np.ndarray:
        """Believed pose of the base frame (4x4)."""
        return pose(self.x, self.y, self.z, self.roll, self.pitch, self.yaw)


def keys_read(cfg) -> set[str]:  # noqa: ANN001
    """The ``odometry`` keys an ``OdometryConfig`` of its ``heading_source`` reads
    (``heading_source`` itself aside): the gyro's only with heading from the gyro."""
    gyro = {"gyro_bias_rad_s", "gyro_noise_rad_s_rthz"} if cfg.heading_source == "gyro" else set()
    return {"encoder_scale_error"} | gyro
