"""An occupancy grid's ROS values with its geometry (GridView), and the error of a grid that cannot be built, written or read.

Grid convention (nav_msgs/OccupancyGrid): array (H, W), row 0 = lowest y; cell (r, c) covers
[origin + (c, r) * res, origin + (c + 1, r + 1) * res) in `map`. Values: 0 free, 100 occupied,
-1 unknown. Import these from mapping/occupancy.py, which builds the grids.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from mapg_robot.errors import MapgError


class OccupancyError(MapgError):
    """An occupancy grid that cannot be built, written or read."""


@dataclass(frozen=True)
class GridView:
    """An (H, W) int8 grid in ROS semantics with its resolution (m) and origin (map xy of cell (0, 0)'s corner)."""

    grid: np.ndarray
    resolution: float
    origin_xy: tuple[float, float]

    @property
    def shape(self) -> tuple[int, int]:
        return self.grid.shape  # type: ignore[return-value]

    def cells_of(self, points_xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(rows, cols) int arrays of map points (N, 2); may be out of range."""
        p = np.atleast_2d(np.asarray(points_xy, dtype=float))
        col = np.floor((p[:, 0] - self.origin_xy[0]) / self.resolution).astype(np.int64)
        row = np.floor((p[:, 1] - self.origin_xy[1]) / self.resolution).astype(np.int64)
        return row, col

    def values_at(self, points_xy: np.ndarray) -> np.ndarray:
        """(N,) int8 grid values at map points; -1 outside the grid."""
        r, c = self.cells_of(points_xy)
        ok = (r >= 0) & (r < self.shape[0]) & (c >= 0) & (c < self.shape[1])
        out = np.full(len(r), -1, dtype=np.int8)
        out[ok] = self.grid[r[ok], c[ok]]
        return out

    def cell_centers_xy(self) -> tuple[np.ndarray, np.ndarray]:
        """(W,) x and (H,) y of the cell centres."""
        x = self.origin_xy[0] + (np.arange(self.shape[1]) + 0.5) * self.resolution
        y = self.origin_xy[1] + (np.arange(self.shape[0]) + 0.5) * self.resolution
        return x, y

    def free_cells_beside_box(self, center: np.ndarray, axis_yaw: float, size: np.ndarray, gap_m: float,
                              depth_m: float) -> np.ndarray:
        """(4,) free cells whose centres lie in the strip in front of side k of an oriented box
        (outward normal at axis_yaw + k * 90 deg; size along axis_yaw, axis_yaw + 90 deg): from
        gap_m to gap_m + depth_m off the side, as wide as the side."""
        res = self.resolution
        reach = 0.5 * math.hypot(size[0], size[1]) + gap_m + depth_m
        (r0,), (c0,) = self.cells_of(np.asarray(center)[None, :2] - reach)
        (r1,), (c1,) = self.cells_of(np.asarray(center)[None, :2] + reach)
        r0, c0, r1, c1 = max(int(r0), 0), max(int(c0), 0), min(int(r1) + 1, self.shape[0]), min(int(c1) + 1, self.shape[1])
        out = np.zeros(4)
        if r1 <= r0 or c1 <= c0:
            return out
        X, Y = np.meshgrid(self.origin_xy[0] + (np.arange(c0, c1) + 0.5) * res - center[0],
                           self.origin_xy[1] + (np.arange(r0, r1) + 0.5) * res - center[1])
        free = self.grid[r0:r1, c0:c1] == 0
        for k in range(4):
            a = axis_yaw + k * 0.5 * math.pi
            along, across = X * math.cos(a) + Y * math.sin(a), -X * math.sin(a) + Y * math.cos(a)
            d, w = (size[0], size[1]) if k % 2 == 0 else (size[1], size[0])
            strip = (along >= 0.5 * d + gap_m) & (along < 0.5 * d + gap_m + depth_m) & (np.abs(across) <= 0.5 * w)
            out[k] = np.count_nonzero(strip & free)
        return out

    def to_msg(self, stamp_ns: int, frame_id: str = "map") -> Any:
        from mapg_robot.msgs.nav import occupancy_grid_msg

        return occupancy_grid_msg(self.grid, self.resolution, self.origin_xy, stamp_ns, frame_id)
