"""Obstacle points in base_link from the sensors the monitor listens to (decoded messages, arrays)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class SourcePoints:
    """The latest obstacle points of one source: `points_base` (N, 2) x, y in base_link (m), taken at
    `stamp_s` (on the clock the monitor is given as `now_s`)."""

    points_base: np.ndarray
    stamp_s: float


def scan_points_base(ranges, angle_min: float, angle_increment: float, range_min: float, range_max: float,
                     T_base_laser: np.ndarray) -> np.ndarray:
    """(N, 2) base_link x, y of the valid returns of a LaserScan (range_min <= r <= range_max, finite)."""
    r = np.asarray(ranges, dtype=np.float64).reshape(-1)
    a = angle_min + angle_increment * np.arange(len(r))
    ok = np.isfinite(r) & (r >= range_min) & (r <= range_max) & (r > 0)
    p_laser = np.stack([r[ok] * np.cos(a[ok]), r[ok] * np.sin(a[ok]), np.zeros(int(ok.sum()))], axis=1)
    T = np.asarray(T_base_laser, dtype=np.float64)
    return (p_laser @ T[:3, :3].T + T[:3, 3])[:, :2]


def depth_points_base(depth_m: np.ndarray, K: np.ndarray, T_base_cam: np.ndarray, target_points: int,
                      min_height_m: float, max_height_m: float, max_range_m: float,
                      floor_z_m: float = 0.0) -> np.ndarray:
    """(N, 2) base_link x, y of a z-depth image (H, W) in metres (NaN = invalid), strided to about
    `target_points` pixels; only points between floor + `min_height_m` and `max_height_m` above the
    floor and within `max_range_m` of the camera (the floor and what is above the robot are no obstacle)."""
    h, w = depth_m.shape
    stride = max(1, int(round(np.sqrt(h * w / max(1, target_points)))))
    v, u = np.mgrid[0:h:stride, 0:w:stride]
    z = depth_m[v, u].astype(np.float64)
    ok = np.isfinite(z) & (z > 0) & (z <= max_range_m)
    v, u, z = v[ok], u[ok], z[ok]
    p_cam = np.stack([(u - K[0, 2]) / K[0, 0] * z, (v - K[1, 2]) / K[1, 1] * z, z], axis=1)
    T = np.asarray(T_base_cam, dtype=np.float64)
    p = p_cam @ T[:3, :3].T + T[:3, 3]
    keep = (p[:, 2] >= floor_z_m + min_height_m) & (p[:, 2] <= floor_z_m + max_height_m)
    return p[keep, :2]
