"""Wheel odometry: the true body velocity with per-run scale errors, a yaw-rate bias and white
noise, integrated from the start pose (odom = base_link at t = 0), so it drifts like a real
base. A base at rest measures exactly zero (wheels that do not turn report nothing).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mapg_robot.config.sim import NoiseConfig
from mapg_robot.sim.motion import Trajectory


@dataclass(frozen=True)
class OdometryTrack:
    """Samples at the trajectory times: pose (N, 3) x, y, yaw (unwrapped) of base_link in odom and
    measured body velocity (N, 3) vx, vy, wz."""

    t: np.ndarray
    pose: np.ndarray
    velocity: np.ndarray

    def at(self, t: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
        tt = np.atleast_1d(np.asarray(t, dtype=float))
        pose = np.stack([np.interp(tt, self.t, self.pose[:, k]) for k in range(3)], axis=1)
        vel = np.stack([np.interp(tt, self.t, self.velocity[:, k]) for k in range(3)], axis=1)
        return pose, vel


def integrate_odometry(traj: Trajectory, noise: NoiseConfig, rng: np.random.Generator) -> OdometryTrack:
    """Dead-reckon the measured body velocity (midpoint rule) at the trajectory's sample rate."""
    v_true = traj.body_velocity()
    n = len(traj.t)
    scale = 1.0 + noise.odom_scale_std * rng.standard_normal()
    yaw_scale = 1.0 + noise.odom_yaw_scale_std * rng.standard_normal()
    bias = noise.odom_yaw_bias_std * rng.standard_normal()
    white = rng.standard_normal((n, 3)) * (noise.odom_vel_std, noise.odom_vel_std, noise.odom_yaw_rate_std)
    if not noise.enabled:
        scale, yaw_scale, bias, white = 1.0, 1.0, 0.0, np.zeros((n, 3))
    moving = (np.hypot(v_true[:, 0], v_true[:, 1]) > 1e-3) | (np.abs(v_true[:, 2]) > 1e-3)
    meas = np.stack([v_true[:, 0] * scale, v_true[:, 1] * scale, v_true[:, 2] * yaw_scale + bias], axis=1) + white
    meas[~moving] = 0.0
    dt = np.diff(traj.t)
    v_mid = 0.5 * (meas[:-1] + meas[1:])
    yaw = np.concatenate([[0.0], np.cumsum(v_mid[:, 2] * dt)])
    yaw_mid = 0.5 * (yaw[:-1] + yaw[1:])
    c, s = np.cos(yaw_mid), np.sin(yaw_mid)
    dx = (c * v_mid[:, 0] - s * v_mid[:, 1]) * dt
    dy = (s * v_mid[:, 0] + c * v_mid[:, 1]) * dt
    pose = np.stack([np.concatenate([[0.0], np.cumsum(dx)]), np.concatenate([[0.0], np.cumsum(dy)]), yaw], axis=1)
    return OdometryTrack(traj.t, pose, meas)
