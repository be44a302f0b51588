"""2D occupancy grid for the base: log-odds ray casting, ROS OccupancyGrid output.

Grid convention (nav_msgs/OccupancyGrid): array (H, W), row 0 = lowest y; cell (r, c) covers
[origin + (c, r) * res, origin + (c + 1, r + 1) * res) in `map`. Values: 0 free, 100 occupied,
-1 unknown. Each insert casts rays from the sensor origin to its returns: cells a ray crosses
get a miss, the return's cell a hit (per insert a cell is updated at most once, hits win).
How one scan becomes rays and cells (height bands, range cut, Bresenham-like tracing) is in
mapping/occupancy_rays.py.
The base's own swept footprint (`add_footprint`: a path in a keyframe's frame and a radius) is
free evidence too: the robot stood there, so nothing did (FOOTPRINT_LOG_ODDS per keyframe, as
strong as two misses, so repeated hits of a real obstacle still win).
Depth camera points (`add_depth`) go to a second, obstacle-only layer (mapping/depth_layer.py);
`grid()` is occupied where either layer is, `grid(depth=False)` is the lidar's alone.

The grid values with their geometry (GridView, OccupancyError) are in mapping/grid_view.py,
the Nav2 map_server PGM + YAML files (save_map, load_map, PGM_*) in mapping/occupancy_files.py;
both are imported here, where callers import them from.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from mapg_robot.config.mapping_maps import OccupancyConfig
from mapg_robot.mapping.depth_layer import DepthLayer, insert_depth
from mapg_robot.mapping.grid_view import GridView, OccupancyError
from mapg_robot.mapping.occupancy_files import (
    NAV2_FREE_THRESH,
    NAV2_OCCUPIED_THRESH,
    PGM_FREE,
    PGM_OCCUPIED,
    PGM_UNKNOWN,
    load_map,
    save_map,
)
from mapg_robot.mapping.occupancy_rays import as_origin, raycast, scan_rays

FOOTPRINT_LOG_ODDS = -0.8  # free evidence of one keyframe's swept base footprint

__all__ = ["FOOTPRINT_LOG_ODDS", "NAV2_FREE_THRESH", "NAV2_OCCUPIED_THRESH", "PGM_FREE", "PGM_OCCUPIED", "PGM_UNKNOWN",
           "GridView", "OccupancyError", "OccupancyGridMap", "load_map", "save_map"]


@dataclass
class _Scan:
    origin_kf: np.ndarray  # (3,)
    points_kf: np.ndarray  # (N, 2|3)
    fill: bool = False  # a look (mapping/new_space.py): it only fills cells nothing had observed yet


class OccupancyGridMap:
    """A growing log-odds grid. `insert` integrates one scan; `grid()` is the ROS int8 array."""

    def __init__(self, resolution: float | None = None, config: OccupancyConfig | None = None,
                 origin_xy: tuple[float, float] | None = None, shape: tuple[int, int] | None = None):
        self.cfg = config or OccupancyConfig()
        self.resolution = float(resolution if resolution is not None else self.cfg.resolution)
        if not self.resolution > 0:
            raise OccupancyError(f"occupancy resolution must be positive, got {self.resolution}")
        self.fixed = shape is not None
        if (origin_xy is None) != (shape is None):
            raise OccupancyError("give both origin_xy and shape for a fixed grid, or neither for a growing one")
        self._origin_xy = (float(origin_xy[0]), float(origin_xy[1])) if origin_xy is not None else (0.0, 0.0)
        self._L = np.zeros(tuple(shape) if shape is not None else (0, 0), dtype=np.float32)
        self._keyframes: dict[int, tuple[np.ndarray, list[_Scan]]] = {}
        self._footprints: dict[int, tuple[np.ndarray, float]] = {}  # keyframe -> (path (M, 2) in its frame, radius m)
        self._dlayer = DepthLayer.empty(self._L.shape)  # obstacles the depth camera sees (mapping/depth_layer.py)
        self._depth_scans: dict[int, list[_Scan]] = {}  # keyframe -> depth images (points in its frame)
        self._inserts = 0
        # Keyframe data (add_keyframe / add_depth / add_footprint) is integrated lazily, in order, when
        # the grid is next read: a rebuild redoes it all anyway (mapg map rebuilds once at the end).
        # `_geom` is the (origin, shape) the grid will have once they are in, so growth errors raise
        # at the call that causes them, as if integrated at once.
        self._pending: list[tuple] = []
        self._geom = (self._origin_xy, self._L.shape)

    # ---------------------------------------------------------------- geometry
    @property
    def shape(self) -> tuple[int, int]:
        self._flush()
        return self._L.shape  # type: ignore[return-value]

    @property
    def origin_xy(self) -> tuple[float, float]:
        """Map xy of cell (0, 0)'s corner."""
        self._flush()
        return self._origin_xy

    @property
    def inserts(self) -> int:
        self._flush()
        return self._inserts

    @property
    def _depth(self) -> DepthLayer:
        self._flush()
        return self._dlayer

    def _grown(self, origin: tuple[float, float], shape: tuple[int, int], lo_xy: np.ndarray, hi_xy: np.ndarray):
        """(origin, shape, pads ((bottom, top), (left, right)) or None for a new grid) of a grid of
        `origin`, `shape` grown to cover [lo, hi]; None when it already does (or is fixed)."""
        if self.fixed:
            return None
        res, m = self.resolution, self.cfg.grow_margin_m
        if shape[0] * shape[1] == 0:
            ox, oy = (np.floor((lo_xy - m) / res) * res).tolist()
            w, h = (np.ceil((hi_xy + m - (ox, oy)) / res)).astype(int).tolist()
            self._check_size(h, w)
            return (round(ox, 9), round(oy, 9)), (h, w), None
        H, W = shape
        ox, oy = origin
        pad_l = int(math.ceil((ox - lo_xy[0] + m) / res)) if lo_xy[0] < ox else 0
        pad_b = int(math.ceil((oy - lo_xy[1] + m) / res)) if lo_xy[1] < oy else 0
        pad_r = int(math.ceil((hi_xy[0] + m - (ox + W * res)) / res)) if hi_xy[0] >= ox + W * res else 0
        pad_t = int(math.ceil((hi_xy[1] + m - (oy + H * res)) / res)) if hi_xy[1] >= oy + H * res else 0
        if pad_l or pad_b or pad_r or pad_t:
            self._check_size(H + pad_b + pad_t, W + pad_l + pad_r)
            return ((round(ox - pad_l * res, 9), round(oy - pad_b * res, 9)), (H + pad_b + pad_t, W + pad_l + pad_r),
                    ((pad_b, pad_t), (pad_l, pad_r)))
        return None

    def _ensure(self, lo_xy: np.ndarray, hi_xy: np.ndarray) -> None:
        """Grow the grid (zero log-odds) so it covers [lo, hi]; fixed grids never grow."""
        g = self._grown(self._origin_xy, self._L.shape, lo_xy, hi_xy)
        if g is None:
            return
        origin, (h, w), pads = g
        if pads is None:
            self._origin_xy, self._L = origin, np.zeros((h, w), dtype=np.float32)
            self._dlayer = DepthLayer.empty((h, w))
        else:
            self._L = np.pad(self._L, pads)
            self._dlayer = self._dlayer.padded(pads)
            self._origin_xy = origin

    def _plan(self, lo_xy: np.ndarray, hi_xy: np.ndarray) -> None:
        """Grow `_geom` as `_ensure` will grow the grid (OccupancyError now if it would be too big)."""
        g = self._grown(*self._geom, lo_xy, hi_xy)
        if g is not None:
            self._geom = (g[0], g[1])

    def _flush(self) -> None:
        """Integrate the deferred keyframe data, in the order it came."""
        if not self._pending:
            return
        ops, self._pending = self._pending, []
        for kind, T, *args in ops:
            if kind == "scan":
                self._insert_scan(T, *args)
            elif kind == "depth":
                self._insert_depth(T, *args)
            else:
                self._insert_footprint(T, *args)

    def _check_size(self, h: int, w: int) -> None:
        if h * w > self.cfg.max_cells:
            raise OccupancyError(f"the occupancy grid would grow to {w} x {h} cells ({w * self.resolution:.0f} x "
                                 f"{h * self.resolution:.0f} m), more than max_cells; a pose or point is probably wrong")

    # ---------------------------------------------------------------- integration
    def insert(self, origin: Any, points_map: np.ndarray) -> None:
        """Integrate one scan: `origin` = T_map_sensor (4x4) or the sensor's map (x, y[, z]);
        `points_map` (N, 2) planar returns (all obstacles) or (N, 3) points sorted into height bands."""
        self._flush()
        self._insert(origin, points_map)
        self._geom = (self._origin_xy, self._L.shape)

    def _insert(self, origin: Any, points_map: np.ndarray, fill: bool = False) -> None:
        prep = scan_rays(origin, points_map, self.cfg)
        self._inserts += 1
        if prep is None:
            return
        o, p, hit = prep
        half = 0.5 * self.resolution  # a hit marks the cell up to half a cell beyond its return (raycast)
        self._ensure(np.minimum(p.min(axis=0) - half, o[:2]), np.maximum(p.max(axis=0) + half, o[:2]))
        free_idx, hit_idx = raycast(o[:2], p, hit, self._origin_xy, self.resolution, self._L.shape)
        L = self._L.reshape(-1)
        if fill:
            free_idx, hit_idx = free_idx[L[free_idx] == 0], hit_idx[L[hit_idx] == 0]
            L[free_idx] = self.look_miss_log_odds
            L[hit_idx] = self.cfg.hit_log_odds
            return
        L[free_idx] = np.maximum(L[free_idx] + self.cfg.miss_log_odds, self.cfg.clamp_min)
        L[hit_idx] = np.minimum(L[hit_idx] + self.cfg.hit_log_odds, self.cfg.clamp_max)

    # ---------------------------------------------------------------- keyframes
    def add_keyframe(self, keyframe_id: int, T_map_keyframe: np.ndarray, points_keyframe: np.ndarray,
                     origin_keyframe: Any = (0.0, 0.0, 0.0), fill_unknown: bool = False) -> None:
        """Integrate a scan given in a keyframe's frame (rays from `origin_keyframe`, e.g. the lidar's
        position in base_link) and keep it, so `rebuild` can redo the map after re-optimisation.
        Several scans may share a keyframe (left and right lidar). `fill_unknown` (a look taken between
        keyframes): the scan updates only cells with no evidence yet, its misses just past the free
        threshold (`look_miss_log_odds`), so it never wears down what keyframes saw (grazing rays along
        a wall) and any later keyframe's hit outweighs it."""
        T = np.asarray(T_map_keyframe, dtype=float)
        scan = _Scan(as_origin(origin_keyframe), np.array(points_keyframe, dtype=float), bool(fill_unknown))
        entry = self._keyframes.setdefault(int(keyframe_id), (T, []))
        self._keyframes[int(keyframe_id)] = (T, entry[1] + [scan])
        prep = scan_rays(*self._scan_in_map(T, scan), self.cfg)  # bad input raises here, as when integrated at once
        if prep is not None:
            o, p, _ = prep
            half = 0.5 * self.resolution
            self._plan(np.minimum(p.min(axis=0) - half, o[:2]), np.maximum(p.max(axis=0) + half, o[:2]))
        self._pending.append(("scan", T.copy(), scan))

    @staticmethod
    def _scan_in_map(T_map_kf: np.ndarray, scan: _Scan) -> tuple[np.ndarray, np.ndarray]:
        p = scan.points_kf
        p3 = np.column_stack([p, np.zeros(len(p))]) if p.ndim == 2 and p.shape[1] == 2 else p
        pm = p3 @ T_map_kf[:3, :3].T + T_map_kf[:3, 3]
        o = T_map_kf[:3, :3] @ scan.origin_kf + T_map_kf[:3, 3]
        return o, (pm[:, :2] if p.shape[1] == 2 else pm)

    def _insert_scan(self, T_map_kf: np.ndarray, scan: _Scan) -> None:
        self._insert(*self._scan_in_map(T_map_kf, scan), fill=scan.fill)

    @property
    def look_miss_log_odds(self) -> float:
        """A look's miss on an unobserved cell: just free (1.2 x the free threshold), so a later hit wins."""
        return max(1.2 * self.cfg.free_log_odds, self.cfg.clamp_min)

    def add_depth(self, keyframe_id: int, T_map_keyframe: np.ndarray, points_keyframe: np.ndarray,
                  origin_keyframe: Any) -> None:
        """Integrate a depth image's points (N, 3) in an already added keyframe's frame (rays from
        the camera's `origin_keyframe`) into the depth obstacle layer; kept for `rebuild`."""
        k = int(keyframe_id)
        if k not in self._keyframes:
            raise OccupancyError(f"keyframe {k} has no scan in the occupancy grid; add the keyframe first")
        p = np.asarray(points_keyframe, dtype=float)
        if p.ndim != 2 or p.shape[1] != 3:
            raise OccupancyError(f"depth points must have shape (N, 3), got {p.shape}")
        scan = _Scan(as_origin(origin_keyframe), p[np.all(np.isfinite(p), axis=1)])
        self._depth_scans.setdefault(k, []).append(scan)
        T = self._keyframes[k][0]
        if len(scan.points_kf):
            pm, o = self._depth_in_map(T, scan)
            half = 0.5 * self.resolution  # a point marks the cell up to half a cell beyond it (insert_depth)
            self._plan(np.minimum(pm[:, :2].min(axis=0) - half, o[:2]), np.maximum(pm[:, :2].max(axis=0) + half, o[:2]))
        self._pending.append(("depth", T.copy(), scan))

    def depth_scans(self) -> dict[int, list[tuple[np.ndarray, np.ndarray]]]:
        """keyframe -> [(camera origin (3,), points (N, 3))] in its frame: the depth layer's inputs."""
        return {k: [(s.origin_kf, s.points_kf) for s in lst] for k, lst in self._depth_scans.items()}

    @staticmethod
    def _depth_in_map(T_map_kf: np.ndarray, scan: _Scan) -> tuple[np.ndarray, np.ndarray]:
        pm = scan.points_kf @ T_map_kf[:3, :3].T + T_map_kf[:3, 3]
        o = T_map_kf[:3, :3] @ scan.origin_kf + T_map_kf[:3, 3]
        return pm, o

    def _insert_depth(self, T_map_kf: np.ndarray, scan: _Scan) -> None:
        if len(scan.points_kf) == 0:
            return
        pm, o = self._depth_in_map(T_map_kf, scan)
        half = 0.5 * self.resolution
        self._ensure(np.minimum(pm[:, :2].min(axis=0) - half, o[:2]), np.maximum(pm[:, :2].max(axis=0) + half, o[:2]))
        c = self.cfg
        insert_depth(self._dlayer, self._origin_xy, self.resolution, o, pm, c.depth, c.floor_z,
                     c.obstacle_max_height_m, c.clamp_max)

    def add_footprint(self, keyframe_id: int, path_keyframe_xy: np.ndarray, radius_m: float) -> None:
        """Mark the cells within `radius_m` of the base's path (M, 2), given in the frame of an
        already added keyframe, as free evidence; kept, so `rebuild` redoes it at the new pose."""
        k = int(keyframe_id)
        if k not in self._keyframes:
            raise OccupancyError(f"keyframe {k} has no scan in the occupancy grid; add the keyframe first")
        path = np.asarray(path_keyframe_xy, dtype=float).reshape(-1, 2)
        path = path[np.all(np.isfinite(path), axis=1)]
        if len(path) == 0 or not radius_m > 0:
            return
        self._footprints[k] = (path, float(radius_m))
        T = self._keyframes[k][0]
        p = path @ T[:2, :2].T + T[:2, 3]
        self._plan(p.min(axis=0) - float(radius_m), p.max(axis=0) + float(radius_m))
        self._pending.append(("footprint", T.copy(), path, float(radius_m)))

    def _insert_footprint(self, T_map_kf: np.ndarray, path_kf: np.ndarray, radius: float) -> None:
        from scipy import ndimage

        p = path_kf @ T_map_kf[:2, :2].T + T_map_kf[:2, 3]
        self._ensure(p.min(axis=0) - radius, p.max(axis=0) + radius)
        res, (H, W) = self.resolution, self._L.shape
        n = int(math.ceil(radius / res)) + 1
        cols = np.floor((p[:, 0] - self._origin_xy[0]) / res).astype(np.int64)
        rows = np.floor((p[:, 1] - self._origin_xy[1]) / res).astype(np.int64)
        r0, r1 = max(int(rows.min()) - n, 0), min(int(rows.max()) + n + 1, H)
        c0, c1 = max(int(cols.min()) - n, 0), min(int(cols.max()) + n + 1, W)
        if r1 <= r0 or c1 <= c0:
            return
        seed = np.ones((r1 - r0, c1 - c0), dtype=bool)
        ok = (rows >= r0) & (rows < r1) & (cols >= c0) & (cols < c1)
        seed[rows[ok] - r0, cols[ok] - c0] = False
        inside = ndimage.distance_transform_edt(seed) * res <= radius - 0.5 * res  # cell within the footprint
        blk = self._L[r0:r1, c0:c1]
        blk[inside] = np.maximum(blk[inside] + FOOTPRINT_LOG_ODDS, self.cfg.clamp_min)

    def rebuild(self, T_map_keyframe: Mapping[int, np.ndarray]) -> None:
        """Clear and re-integrate every stored keyframe scan at its new pose (keyframes missing
        from the mapping keep their last pose). Growing grids start over from the new extent."""
        for k, T in T_map_keyframe.items():
            if int(k) in self._keyframes:
                self._keyframes[int(k)] = (np.asarray(T, dtype=float), self._keyframes[int(k)][1])
        self.clear(keep_keyframes=True)  # what is still deferred is redone here too
        for k in sorted(self._keyframes):
            T, scans = self._keyframes[k]
            for s in scans:
                if not s.fill:
                    self._insert_scan(T, s)
            if k in self._footprints:
                self._insert_footprint(T, *self._footprints[k])
            for s in self._depth_scans.get(k, []):
                self._insert_depth(T, s)
            for s in scans:  # looks came after their keyframe's scans, depth and footprint: they fill what is left
                if s.fill:
                    self._insert_scan(T, s)
        self._geom = (self._origin_xy, self._L.shape)

    def clear(self, keep_keyframes: bool = False) -> None:
        self._pending = []
        self._L = np.zeros(self._L.shape if self.fixed else (0, 0), dtype=np.float32)
        self._dlayer = DepthLayer.empty(self._L.shape)
        self._inserts = 0
        self._geom = (self._origin_xy, self._L.shape)
        if not keep_keyframes:
            self._keyframes.clear()
            self._footprints.clear()
            self._depth_scans.clear()

    # ---------------------------------------------------------------- output
    @property
    def log_odds(self) -> np.ndarray:
        """(H, W) float32 log-odds (a view; 0 = never observed or undecided)."""
        self._flush()
        return self._L

    def grid(self, depth: bool = True) -> np.ndarray:
        """(H, W) int8: 0 free, 100 occupied, -1 unknown; row 0 = lowest y. `depth=False` leaves out
        the depth camera's obstacles (the lidar's structure: what rooms are segmented on)."""
        self._flush()
        g = np.full(self._L.shape, -1, dtype=np.int8)
        g[self._L <= self.cfg.free_log_odds] = 0
        g[self._L >= self.cfg.occupied_log_odds] = 100
        if depth:
            g[self._dlayer.occupied(self.cfg.occupied_log_odds)] = 100
        return g

    def view(self, depth: bool = True) -> GridView:
        g = self.grid(depth)
        return GridView(g, self.resolution, self._origin_xy)

    def to_msg(self, stamp_ns: int, frame_id: str = "map") -> Any:
        """nav_msgs/OccupancyGrid of the current grid."""
        return self.view().to_msg(stamp_ns, frame_id)

    def save(self, path: str | Path) -> tuple[Path, Path]:
        """Nav2 map_server files NAME.pgm + NAME.yaml (path: NAME, NAME.yaml or NAME.pgm); atomic."""
        return save_map(self.view(), path)
