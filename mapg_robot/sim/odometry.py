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


@dataclass(frozen=True)
class OdometryErrors:
    """The per-run wheel odometry errors: scale of vx, vy, scale of wz and a yaw-rate bias (rad/s)."""

    scale: float = 1.0
    yaw_scale: float = 1.0
    yaw_bias: float = 0.0

    @staticmethod
    def draw(noise: NoiseConfig, rng: np.random.Generator) -> "OdometryErrors":
        """Three draws from `rng` (always, so the stream stays aligned); exact when noise is off."""
        scale = 1.0 + noise.odom_scale_std * rng.standard_normal()
        yaw_scale = 1.0 + noise.odom_yaw_scale_std * rng.standard_normal()
        bias = noise.odom_yaw_bias_std * rng.standard_normal()
        return OdometryErrors(scale, yaw_scale, bias) if noise.enabled else OdometryErrors()

    def measure(self, v_true: np.ndarray, white: np.ndarray) -> np.ndarray:
        """(N, 3) measured vx, vy, wz from the true body velocity (N, 3) plus white noise (N, 3);
        exactly zero where the base is at rest."""
        moving = (np.hypot(v_true[:, 0], v_true[:, 1]) > 1e-3) | (np.abs(v_true[:, 2]) > 1e-3)
        meas = np.stack([v_true[:, 0] * self.scale, v_true[:, 1] * self.scale,
                         v_true[:, 2] * self.yaw_scale + self.yaw_bias], axis=1) + white
        meas[~moving] = 0.0
        return meas


def white_noise(noise: NoiseConfig, rng: np.random.Generator, n: int) -> np.ndarray:
    """(n, 3) white noise on measured vx, vy, wz (drawn even when noise is off; then zeros)."""
    white = rng.standard_normal((n, 3)) * (noise.odom_vel_std, noise.odom_vel_std, noise.odom_yaw_rate_std)
    return white if noise.enabled else np.zeros((n, 3))


def integrate_odometry(traj: Trajectory, noise: NoiseConfig, rng: np.random.Generator) -> OdometryTrack:
    """Dead-reckon the measured body velocity (midpoint rule) at the trajectory's sample rate."""
    errors = OdometryErrors.draw(noise, rng)
    meas = errors.measure(traj.body_velocity(), white_noise(noise, rng, len(traj.t)))
    dt = np.diff(traj.t)
    v_mid = 0.5 * (meas[:-1] + meas[1:])
    yaw = np.concatenate([[0.0], np.cumsum(v_mid[:, 2] * dt)])
    yaw_mid = 0.5 * (yaw[:-1] + yaw[1:])
    c, s = np.cos(yaw_mid), np.sin(yaw_mid)
    dx = (c * v_mid[:, 0] - s * v_mid[:, 1]) * dt
    dy = (s * v_mid[:, 0] + c * v_mid[:, 1]) * dt
    pose = np.stack([np.concatenate([[0.0], np.cumsum(dx)]), np.concatenate([[0.0], np.cumsum(dy)]), yaw], axis=1)
    return OdometryTrack(traj.t, pose, meas)


class WheelOdometry:
    """The same odometry model, step by step for a live base: `update(v_true, dt)` after each
    physics step; `pose` (3,) x, y, yaw (unwrapped) of base_link in odom, `velocity` (3,) measured."""

    def __init__(self, noise: NoiseConfig, rng: np.random.Generator):
        self.noise, self.rng = noise, rng
        self.errors = OdometryErrors.draw(noise, rng)
        self.pose = np.zeros(3)
        self.velocity = np.zeros(3)

    def update(self, v_true_body: np.ndarray, dt: float) -> np.ndarray:
        """Measure the true body velocity (3,) at the end of a step of `dt` s and integrate
        the step with the midpoint of the previous and the new measurement; returns the measurement."""
        meas = self.errors.measure(np.asarray(v_true_body, dtype=float).reshape(1, 3),
                                   white_noise(self.noise, self.rng, 1))[0]
        v_mid = 0.5 * (self.velocity + meas)
        yaw_mid = self.pose[2] + 0.5 * v_mid[2] * dt
        c, s = np.cos(yaw_mid), np.sin(yaw_mid)
        self.pose = self.pose + np.array([c * v_mid[0] - s * v_mid[1], s * v_mid[0] + c * v_mid[1], v_mid[2]]) * dt
        self.velocity = meas
        return meas
