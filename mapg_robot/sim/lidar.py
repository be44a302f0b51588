"""Simulated lidars: planar 2D scanners and a rotating multi-ring 3D lidar.

Both cast every beam from the sensor pose at that beam's own capture time, so motion
distortion is real: a 2D beam i is taken at stamp + i * time_increment, a 3D column j at
stamp + j / (columns * rate). Returns are expressed in the sensor frame at capture time,
as drivers do. 2D beams that would hit the robot's own column (a disc of `body_radius`
about base_link) or land inside the footprint report no return (inf).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from mapg_robot.sim.scene import Scene

PoseFn = Callable[[np.ndarray], np.ndarray]  # times (N,) s -> (N, 3) x, y, yaw of base_link in map


@dataclass(frozen=True)
class ScanGeometry:
    angle_min: float
    angle_increment: float
    count: int
    scan_time: float  # one revolution (1 / rate)

    @property
    def angles(self) -> np.ndarray:
        return self.angle_min + self.angle_increment * np.arange(self.count)

    @property
    def time_increment(self) -> float:
        """Seconds between beams of a rotating head (a full turn takes `scan_time`)."""
        return self.scan_time * self.angle_increment / (2 * np.pi)

    @staticmethod
    def from_fov(fov_deg: float, beams: int, rate_hz: float) -> "ScanGeometry":
        fov = np.radians(fov_deg)
        return ScanGeometry(-fov / 2, fov / max(beams - 1, 1), beams, 1.0 / rate_hz)


def _planar_poses(pose_fn: PoseFn, times: np.ndarray, T_base_sensor: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(R_map_sensor (N, 3, 3), p_map_sensor (N, 3)) for a planar base at `times`."""
    p = pose_fn(times)
    c, s = np.cos(p[:, 2]), np.sin(p[:, 2])
    R_mb = np.zeros((len(times), 3, 3))
    R_mb[:, 0, 0], R_mb[:, 0, 1], R_mb[:, 1, 0], R_mb[:, 1, 1], R_mb[:, 2, 2] = c, -s, s, c, 1.0
    t_mb = np.stack([p[:, 0], p[:, 1], np.zeros(len(times))], axis=1)
    R = R_mb @ T_base_sensor[:3, :3]
    o = np.einsum("nij,j->ni", R_mb, T_base_sensor[:3, 3]) + t_mb
    return R, o


def cast_scan(scene: Scene, pose_fn: PoseFn, t0: float, T_base_lidar: np.ndarray, geom: ScanGeometry,
              range_min: float, range_max: float, body_radius: float = 0.0,
              footprint_radius: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """True ranges (N,) (inf = no return) and geometry ids (N,) of one 2D scan starting at t0."""
    a = geom.angles
    times = t0 + geom.time_increment * np.arange(geom.count)
    R, o = _planar_poses(pose_fn, times, T_base_lidar)
    d_sensor = np.stack([np.cos(a), np.sin(a), np.zeros_like(a)], axis=1)
    d_map = np.einsum("nij,nj->ni", R, d_sensor)
    t, gid, _ = scene.cast(o, d_map)
    r = t.astype(np.float64)
    if body_radius > 0 or footprint_radius > 0:
        o_b = T_base_lidar[:2, 3]
        d_b = (T_base_lidar[:3, :3] @ d_sensor.T).T[:, :2]
        d_b /= np.linalg.norm(d_b, axis=1, keepdims=True)
        if body_radius > 0:
            od = d_b @ o_b
            disc = od ** 2 - (o_b @ o_b - body_radius ** 2)
            t_body = -od - np.sqrt(np.maximum(disc, 0.0))
            r[(disc > 0) & (t_body > 0) & (t_body < r)] = np.inf
        if footprint_radius > 0:
            hit_b = o_b + d_b * np.where(np.isfinite(r), r, 0.0)[:, None]
            r[np.isfinite(r) & (np.linalg.norm(hit_b, axis=1) < footprint_radius)] = np.inf
    r[(r > range_max) | (r < range_min)] = np.inf
    gid[~np.isfinite(r)] = scene.miss
    return r, gid


def measure_ranges(r_true: np.ndarray, std: float, quantum: float, rng: np.random.Generator) -> np.ndarray:
    """Gaussian range noise (drawn for every beam, so streams stay aligned) and quantisation."""
    noise = rng.standard_normal(r_true.shape) * std
    r = np.where(np.isfinite(r_true), r_true + noise, np.inf)
    if quantum > 0:
        r = np.where(np.isfinite(r), np.round(r / quantum) * quantum, r)
    return np.maximum(r, 0.0).astype(np.float32)


@dataclass(frozen=True)
class SweepGeometry:
    elevations: np.ndarray  # (rings,) rad, lowest first
    columns: int
    period: float  # s per revolution

    @staticmethod
    def make(rings: int, fov_deg: tuple[float, float], columns: int, rate_hz: float) -> "SweepGeometry":
        return SweepGeometry(np.radians(np.linspace(fov_deg[0], fov_deg[1], rings)), columns, 1.0 / rate_hz)


def cast_sweep(scene: Scene, pose_fn: PoseFn, t0: float, T_base_lidar: np.ndarray, geom: SweepGeometry,
               range_min: float, range_max: float, std: float, quantum: float,
               rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """One revolution from t0: points_lidar (M, 3) in the sensor frame at each point's capture time,
    intensity (M,), time_s (M,) relative to t0, ring (M,). Column-major (all rings of a column)."""
    C, Rn = geom.columns, len(geom.elevations)
    tau = geom.period * np.arange(C) / C
    az = 2 * np.pi * np.arange(C) / C
    R, o = _planar_poses(pose_fn, t0 + tau, T_base_lidar)
    ce, se = np.cos(geom.elevations), np.sin(geom.elevations)
    d_sensor = np.stack([np.cos(az)[:, None] * ce[None, :], np.sin(az)[:, None] * ce[None, :],
                         np.broadcast_to(se[None, :], (C, Rn))], axis=2)  # (C, rings, 3)
    d_map = np.einsum("cij,crj->cri", R, d_sensor)
    t, gid, normals = scene.cast(np.broadcast_to(o[:, None, :], (C, Rn, 3)), d_map)
    noise = rng.standard_normal(t.shape) * std
    r = t.astype(np.float64) + noise
    if quantum > 0:
        r = np.round(r / quantum) * quantum
    ok = np.isfinite(t) & (t >= range_min) & (t <= range_max)
    cos_inc = np.abs(np.sum(normals * d_map, axis=2))
    intensity = 255.0 * scene.reflectivity[gid] * (0.3 + 0.7 * cos_inc) / (1.0 + 0.02 * np.where(ok, t, 0.0))
    pts = d_sensor[ok] * r[ok][:, None]
    time_s = np.broadcast_to(tau[:, None], (C, Rn))
    ring = np.broadcast_to(np.arange(Rn)[None, :], (C, Rn))
    return pts, np.round(intensity[ok], 1), time_s[ok], ring[ok]
