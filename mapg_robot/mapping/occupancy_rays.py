"""One scan as the occupancy grid casts it (mapping/occupancy.py): from a sensor origin and its
returns to the cells its rays clear and the cells its returns hit.

3D points are sorted into height bands: below floor + obstacle_min_height they are floor (their
ray clears space, no hit), up to floor + obstacle_max_height obstacles, above ignored; returns
beyond max_range_m are cut back to it and clear space only. Rays are traced once per cell along
their major axis (Bresenham-like); a hit marks the cell half a cell beyond its return (`raycast`).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from mapg_robot.config.mapping_maps import OccupancyConfig
from mapg_robot.mapping.depth_layer import ray_samples
from mapg_robot.mapping.grid_view import OccupancyError


def as_origin(origin: Any) -> np.ndarray:
    """A sensor origin as an (x, y, z) point: from a 4x4 pose, or an (x, y[, z]) point."""
    o = np.asarray(origin, dtype=float)
    if o.shape == (4, 4):
        return o[:3, 3].copy()
    o = o.reshape(-1)
    if o.size == 2:
        return np.array([o[0], o[1], 0.0])
    if o.size == 3:
        return o.copy()
    raise OccupancyError(f"a sensor origin must be a 4x4 pose or an (x, y[, z]) point, got shape {np.shape(origin)}")


def scan_rays(origin: Any, points_map: np.ndarray,
              cfg: OccupancyConfig) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """(origin (3,), planar ray ends (N, 2), hit (N,)) of one scan as the grid casts it; None without points."""
    o = as_origin(origin)
    p = np.asarray(points_map, dtype=float)
    if p.ndim != 2 or p.shape[1] not in (2, 3):
        raise OccupancyError(f"scan points must have shape (N, 2) or (N, 3), got {p.shape}")
    p = p[np.all(np.isfinite(p), axis=1)]
    if not np.all(np.isfinite(o)):
        raise OccupancyError("the sensor origin of a scan is not finite")
    if len(p) == 0:
        return None
    if p.shape[1] == 3:
        z = p[:, 2] - cfg.floor_z
        hit = (z >= cfg.obstacle_min_height_m) & (z <= cfg.obstacle_max_height_m)
        keep = hit | (z < cfg.obstacle_min_height_m)
        p, hit = p[keep, :2], hit[keep]
    else:
        hit = np.ones(len(p), dtype=bool)
    d = p - o[:2]
    rng = np.hypot(d[:, 0], d[:, 1])
    far = rng > cfg.max_range_m
    if np.any(far):
        p[far] = o[:2] + d[far] * (cfg.max_range_m / rng[far])[:, None]
        hit = hit & ~far
    return o, p, hit


def raycast(o_xy: np.ndarray, ends_xy: np.ndarray, hit: np.ndarray, origin_xy: tuple[float, float],
            resolution: float, shape: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """Flat indices of the cells rays cross (free, each once) and of the hit cells, on a grid of
    `shape` with cell (0, 0)'s corner at `origin_xy`; disjoint.

    A ray is sampled once per cell along its major axis (as Bresenham's line), from the
    origin up to, not including, its end; a return that is not a hit clears its cell too.
    A hit marks the cell half a cell beyond the return along the ray: the cell whose centre
    lies behind the surface, as a map drawn from the geometry marks the cells whose centre is
    inside an obstacle. The cell holding the return itself is occupied only when the surface
    crosses its near half; otherwise obstacles came out half a cell (2.5 cm on 5 cm cells) fatter on
    average than they are, and doorways and goals near walls that much tighter than the world's."""
    res, (H, W) = resolution, shape
    o = (o_xy - origin_xy) / res  # in cell units
    e = (ends_xy - origin_xy) / res
    flat, _, _ = ray_samples(o, e, H, W, include_end=True)
    d = e - o[None, :]
    n = np.hypot(d[:, 0], d[:, 1])
    ec = np.floor(e + 0.5 * d / np.maximum(n, 1e-9)[:, None]).astype(np.int64)
    end_ok = (ec[:, 0] >= 0) & (ec[:, 0] < W) & (ec[:, 1] >= 0) & (ec[:, 1] < H)
    end_flat = ec[:, 1] * W + ec[:, 0]
    hits = end_flat[hit & end_ok]
    state = np.zeros(H * W, dtype=np.uint8)  # 1 hit, 2 crossed (and no hit)
    state[hits] = 1
    state[flat[state[flat] == 0]] = 2
    return np.flatnonzero(state == 2), hits
