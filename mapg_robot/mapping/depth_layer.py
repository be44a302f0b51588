"""The depth camera's obstacle layer of the occupancy grid: what the 2D lidar's plane misses.

A 2D lidar sees one horizontal slice; a tall base also hits what lies above or below it (a
bicycle's handlebar at 1 m, a table top, a lamp shade, a low shoe rack). At each keyframe the
head depth image (`depth_points_base`: strided pixels, range-limited, the robot's own body
dropped) is put into a second log-odds layer next to the lidar's (`DepthLayer`), and the grid
marks a cell occupied when either layer does. Only obstacles live in this layer: free space
stays the lidar's, so depth rays never erase what the lidar sees.

Height matters for clearing. A depth ray projected onto the floor crosses cells it passes high
over or low under, and those crossings say nothing about an obstacle at another height (a
camera at 1.3 m sees the floor behind a shoe rack over it; the lidar sees the wall under a
handlebar). So each marked cell keeps the span of heights seen in it, and a ray clears it only
where it crosses the cell within `clear_tolerance_m` of that span: it then went through where
the obstacle was, and the obstacle has moved (a person, a chair) or was noise.

Pure numpy on arrays the caller owns (OccupancyGridMap keeps them aligned with its grid).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mapg_robot.config.mapping_maps import DepthObstaclesConfig


@dataclass
class DepthLayer:
    """(H, W) float32 arrays on the lidar grid's cells: `L` log-odds of a depth-seen obstacle (>= 0,
    0 = none), `z_lo` / `z_hi` the lowest / highest obstacle height above the floor seen in a
    marked cell (NaN where unmarked)."""

    L: np.ndarray
    z_lo: np.ndarray
    z_hi: np.ndarray

    @classmethod
    def empty(cls, shape: tuple[int, int]) -> "DepthLayer":
        return cls(np.zeros(shape, np.float32), np.full(shape, np.nan, np.float32), np.full(shape, np.nan, np.float32))

    def padded(self, pads: tuple[tuple[int, int], tuple[int, int]]) -> "DepthLayer":
        return DepthLayer(np.pad(self.L, pads), np.pad(self.z_lo, pads, constant_values=np.nan),
                          np.pad(self.z_hi, pads, constant_values=np.nan))

    def occupied(self, occupied_log_odds: float) -> np.ndarray:
        """(H, W) bool: cells this layer calls occupied."""
        return self.L >= occupied_log_odds


def depth_points_base(depth_m: np.ndarray, K: np.ndarray, T_base_camera: np.ndarray, cfg: DepthObstaclesConfig,
                      footprint_radius: float) -> tuple[np.ndarray, np.ndarray]:
    """(camera origin (3,), points (N, 3)) in base_link from a z-depth image (H, W) in metres (NaN
    invalid): about `cfg.target_points` pixels on a regular stride, depth within the configured
    range, points over the base's own footprint (its arms, the gripper in view) dropped."""
    from mapg_robot.mapping.rgbd import backproject

    H, W = depth_m.shape
    stride = max(1, int(round(math.sqrt(H * W / cfg.target_points))))
    p_cam, _, _ = backproject(depth_m, K, stride, cfg.min_range_m, cfg.max_range_m)
    T = np.asarray(T_base_camera, dtype=float)
    pts = p_cam @ T[:3, :3].T + T[:3, 3]
    body = np.hypot(pts[:, 0], pts[:, 1]) <= footprint_radius + cfg.self_filter_m
    return T[:3, 3].copy(), pts[~body]


def insert_depth(layer: DepthLayer, origin_xy: tuple[float, float], resolution: float, origin_map: np.ndarray,
                 points_map: np.ndarray, cfg: DepthObstaclesConfig, floor_z: float, max_height_m: float,
                 clamp_max: float) -> None:
    """Integrate one depth image (points (N, 3) in map, rays from `origin_map` (3,)) into `layer`,
    whose cell (r, c) covers [origin_xy + (c, r) * resolution, ...); points must lie on the grid.

    Points between floor_z + `cfg.min_height_m` and floor_z + `max_height_m` mark the cell half a
    cell beyond them along the ray's horizontal direction, the cell whose centre lies behind the
    surface, as the lidar's hits do (occupancy_rays.raycast; marking a face's own cell made the depth
    layer's obstacles a cell fatter than the world in 15 % of its cells on the default log, 9 % now)
    (once per image, widening its height span); every ray clears the marked cells it crosses
    within the tolerance of their span (cells marked by this same image excepted)."""
    p = np.asarray(points_map, dtype=float)
    p = p[np.all(np.isfinite(p), axis=1)]
    if len(p) == 0:
        return
    H, W = layer.L.shape
    o = np.asarray(origin_map, dtype=float)
    z_end, z0 = p[:, 2] - floor_z, float(o[2] - floor_z)
    hit = (z_end >= cfg.min_height_m) & (z_end <= max_height_m)
    oc = (o[:2] - origin_xy) / resolution
    e = (p[:, :2] - origin_xy) / resolution
    d = e - oc
    end_rc = np.floor(e + 0.5 * d / np.maximum(np.hypot(d[:, 0], d[:, 1]), 1e-9)[:, None]).astype(np.int64)
    inside = (end_rc[:, 0] >= 0) & (end_rc[:, 0] < W) & (end_rc[:, 1] >= 0) & (end_rc[:, 1] < H)
    hit_flat = np.unique(end_rc[hit & inside, 1] * W + end_rc[hit & inside, 0])

    # clearing: sample each ray once per cell along its major axis, up to (not including) its end
    flat, ray, t = ray_samples(oc, e, H, W)
    L, lo, hi = layer.L.reshape(-1), layer.z_lo.reshape(-1), layer.z_hi.reshape(-1)
    marked = np.flatnonzero(L[flat] > 0)  # only marked cells can be cleared: heights for those samples only
    flat, ray, t = flat[marked], ray[marked], t[marked]
    z_ray = z0 + t * (z_end[ray] - z0)
    tol = cfg.clear_tolerance_m
    through = (z_ray >= lo[flat] - tol) & (z_ray <= hi[flat] + tol)
    cleared = np.setdiff1d(np.unique(flat[through]), hit_flat, assume_unique=True)
    L[cleared] = np.maximum(L[cleared] + cfg.miss_log_odds, 0.0)
    gone = cleared[L[cleared] <= 0.0]
    lo[gone] = hi[gone] = np.nan

    # marking: once per cell, the span widened by every height seen in it
    sel = hit & inside
    f, z = end_rc[sel, 1] * W + end_rc[sel, 0], z_end[sel].astype(np.float32)
    L[hit_flat] = np.minimum(L[hit_flat] + cfg.hit_log_odds, clamp_max)
    np.fmin.at(lo, f, z)  # NaN (unmarked) gives way to the first height
    np.fmax.at(hi, f, z)


def ray_samples(o: np.ndarray, ends: np.ndarray, H: int, W: int,
                include_end: bool = False) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(flat cell index, ray index, t in [0, 1]) of the samples of rays from `o` (2,) to `ends` (N, 2),
    both in cell units (x = column, y = row) of an (H, W) grid: each ray sampled once per cell along its
    major axis (n = ceil(major extent) + 1 samples with the end point, t = k / max(n - 1, 1)), the end
    point (k = n - 1) only with `include_end`, samples outside the grid dropped. Ray-major order."""
    d = ends - o
    n = np.ceil(np.abs(d).max(axis=1)).astype(np.int64) + 1  # samples per ray incl. the end point
    m = n if include_end else n - 1  # samples kept per ray
    total = int(m.sum())
    if total == 0:
        return np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros(0)
    ray = np.repeat(np.arange(len(n)), m)
    k = np.arange(total) - np.repeat(np.cumsum(m) - m, m)
    t = k / np.maximum(n - 1, 1)[ray]
    x = np.ascontiguousarray(d[:, 0])[ray]  # x = floor(o_x + d_x * t), in place
    x *= t
    x += o[0]
    np.floor(x, out=x)
    y = np.ascontiguousarray(d[:, 1])[ray]
    y *= t
    y += o[1]
    np.floor(y, out=y)
    # every sample lies between its ray's ends: with those a cell inside the grid, none can leave it
    inside = (min(float(o[0]), float(ends[:, 0].min())) >= 1 and min(float(o[1]), float(ends[:, 1].min())) >= 1
              and max(float(o[0]), float(ends[:, 0].max())) < W - 1 and max(float(o[1]), float(ends[:, 1].max())) < H - 1)
    if not inside:
        ok = (x >= 0) & (x < W) & (y >= 0) & (y < H)
        x, y, ray, t = x[ok], y[ok], ray[ok], t[ok]
    y *= W
    y += x
    return y.astype(np.int64), ray, t
