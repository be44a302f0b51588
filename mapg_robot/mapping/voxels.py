"""3D voxel map for heights: a numpy voxel hash (integer keys -> point counts), Open3D for export.

Voxel (i, j, k) covers [i, i + 1) x [j, j + 1) x [k, k + 1) times `voxel_size_m` in `map`.
Queries: occupied(xyz), max_height_at(xy) (top of the highest occupied voxel of the column,
NaN where the column is empty), a 2D height image on any grid, export as an Open3D
VoxelGrid (.ply of voxel centres, written atomically). Keyframe-anchored like the occupancy
grid: `add_keyframe` keeps points in the keyframe's frame so `rebuild` follows re-optimisation.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from mapg_robot.config.mapping_maps import VoxelConfig
from mapg_robot.errors import MapgError

_OFF = 1 << 20  # voxel index offset so keys pack into one int64 (21 bits per axis)
_MASK = (1 << 21) - 1


class VoxelError(MapgError):
    """A voxel map that cannot be built or written."""


def _pack(ijk: np.ndarray) -> np.ndarray:
    u = ijk.astype(np.int64) + _OFF
    return (u[:, 0] << 42) | (u[:, 1] << 21) | u[:, 2]


def _unpack(keys: np.ndarray) -> np.ndarray:
    k = np.asarray(keys, dtype=np.int64)
    return np.stack([(k >> 42) & _MASK, (k >> 21) & _MASK, k & _MASK], axis=1) - _OFF


class VoxelMap:
    """Occupied voxels with point counts; column tops for max-height queries."""

    def __init__(self, voxel_size_m: float | None = None, config: VoxelConfig | None = None):
        self.cfg = config or VoxelConfig()
        self.voxel_size = float(voxel_size_m if voxel_size_m is not None else self.cfg.voxel_size_m)
        if not self.voxel_size > 0:
            raise VoxelError(f"voxel size must be positive, got {self.voxel_size}")
        self._keys = np.zeros(0, dtype=np.int64)  # sorted unique
        self._counts = np.zeros(0, dtype=np.int64)
        self._keyframes: dict[int, tuple[np.ndarray, list[np.ndarray]]] = {}
        self._columns: dict[tuple[int, int], int] | None = None

    def __len__(self) -> int:
        return int(np.count_nonzero(self._counts >= self.cfg.min_points))

    def _ijk(self, points: np.ndarray) -> np.ndarray:
        return np.floor(np.asarray(points, dtype=float) / self.voxel_size).astype(np.int64)

    def insert(self, points_map: np.ndarray) -> None:
        """Add (N, 3) points in `map` (non-finite rows are skipped)."""
        p = np.asarray(points_map, dtype=float)
        if p.ndim != 2 or p.shape[1] != 3:
            raise VoxelError(f"voxel points must have shape (N, 3), got {p.shape}")
        p = p[np.all(np.isfinite(p), axis=1)]
        if len(p) == 0:
            return
        ijk = self._ijk(p)
        if np.abs(ijk).max() >= _OFF:
            raise VoxelError("points lie too far from the map origin for the voxel hash")
        keys, counts = np.unique(_pack(ijk), return_counts=True)
        pos = np.searchsorted(self._keys, keys)
        known = pos < len(self._keys)
        known[known] = self._keys[pos[known]] == keys[known]
        np.add.at(self._counts, pos[known], counts[known])
        self._keys = np.insert(self._keys, pos[~known], keys[~known])  # stays sorted
        self._counts = np.insert(self._counts, pos[~known], counts[~known])
        self._columns = None

    def add_keyframe(self, keyframe_id: int, T_map_keyframe: np.ndarray, points_keyframe: np.ndarray) -> None:
        """Insert (N, 3) points given in a keyframe's frame and keep them for `rebuild`."""
        T = np.asarray(T_map_keyframe, dtype=float)
        p = np.asarray(points_keyframe, dtype=float)
        old = self._keyframes.get(int(keyframe_id), (T, []))[1]
        self._keyframes[int(keyframe_id)] = (T, old + [p])
        self.insert(p @ T[:3, :3].T + T[:3, 3])

    def rebuild(self, T_map_keyframe: Mapping[int, np.ndarray]) -> None:
        """Clear and re-insert every stored keyframe's points at its new pose."""
        for k, T in T_map_keyframe.items():
            if int(k) in self._keyframes:
                self._keyframes[int(k)] = (np.asarray(T, dtype=float), self._keyframes[int(k)][1])
        self._keys, self._counts, self._columns = np.zeros(0, np.int64), np.zeros(0, np.int64), None
        for k in sorted(self._keyframes):
            T, chunks = self._keyframes[k]
            for p in chunks:
                self.insert(p @ T[:3, :3].T + T[:3, 3])

    # ---------------------------------------------------------------- queries
    def _occupied_keys(self) -> np.ndarray:
        return self._keys[self._counts >= self.cfg.min_points]

    def occupied_ijk(self) -> np.ndarray:
        """(M, 3) integer indices of the occupied voxels."""
        return _unpack(self._occupied_keys())

    def centers(self) -> np.ndarray:
        """(M, 3) map coordinates of the occupied voxel centres."""
        return (self.occupied_ijk() + 0.5) * self.voxel_size

    def occupied(self, points_map: np.ndarray) -> np.ndarray:
        """(N,) True where a map point (N, 3) falls in an occupied voxel."""
        keys = _pack(self._ijk(np.atleast_2d(points_map)))
        occ = self._occupied_keys()
        idx = np.clip(np.searchsorted(occ, keys), 0, max(len(occ) - 1, 0))
        return (occ[idx] == keys) if len(occ) else np.zeros(len(keys), dtype=bool)

    @staticmethod
    def _tops(ijk: np.ndarray) -> dict[tuple[int, int], int]:
        """{(i, j): highest k} of a set of voxel indices."""
        if len(ijk) == 0:
            return {}
        s = ijk[np.lexsort((ijk[:, 2], ijk[:, 1], ijk[:, 0]))]
        last = np.r_[np.any(s[1:, :2] != s[:-1, :2], axis=1), True]
        return {(int(a), int(b)): int(c) for a, b, c in s[last]}

    def max_height_at(self, points_xy: np.ndarray, z_min: float = -np.inf, z_max: float = np.inf) -> np.ndarray:
        """(N,) top (m, map z) of the highest occupied voxel in each point's column; NaN where empty.

        With z_min / z_max only voxels whose centre lies in that band count (e.g. below the ceiling)."""
        p = np.atleast_2d(np.asarray(points_xy, dtype=float))[:, :2]
        ij = np.floor(p / self.voxel_size).astype(np.int64)
        if np.isinf(z_min) and np.isinf(z_max):
            if self._columns is None:
                self._columns = self._tops(self.occupied_ijk())
            tops = self._columns
        else:
            ijk = self.occupied_ijk()
            zc = (ijk[:, 2] + 0.5) * self.voxel_size
            tops = self._tops(ijk[(zc >= z_min) & (zc <= z_max)])
        k = np.array([tops.get((i, j), np.nan) for i, j in ij.tolist()], dtype=float)
        return (k + 1) * self.voxel_size

    def height_image(self, resolution: float, origin_xy: tuple[float, float], shape: tuple[int, int]) -> np.ndarray:
        """(H, W) max height per 2D cell (row 0 = lowest y, like the occupancy grid); NaN where empty."""
        img = np.full(shape, -np.inf)
        c = self.centers()
        if len(c):
            col = np.floor((c[:, 0] - origin_xy[0]) / resolution).astype(np.int64)
            row = np.floor((c[:, 1] - origin_xy[1]) / resolution).astype(np.int64)
            ok = (row >= 0) & (row < shape[0]) & (col >= 0) & (col < shape[1])
            np.maximum.at(img, (row[ok], col[ok]), c[ok, 2] + 0.5 * self.voxel_size)
        img[np.isinf(img)] = np.nan
        return img

    # ---------------------------------------------------------------- export
    def to_open3d(self) -> Any:
        """open3d.geometry.VoxelGrid of the occupied voxels (its origin is the lowest voxel corner)."""
        import open3d as o3d

        ijk = self.occupied_ijk()
        if len(ijk) == 0:
            grid = o3d.geometry.VoxelGrid()
            grid.voxel_size = self.voxel_size
            return grid
        vs = self.voxel_size
        pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector((ijk + 0.5) * vs))
        lo, hi = ijk.min(axis=0) * vs, (ijk.max(axis=0) + 1) * vs  # bounds on voxel boundaries
        return o3d.geometry.VoxelGrid.create_from_point_cloud_within_bounds(pcd, vs, lo, hi)

    def save(self, path: str | Path) -> Path:
        """Write the voxel grid as .ply (Open3D write_voxel_grid) atomically; returns the path."""
        import open3d as o3d

        p = Path(path)
        if not p.parent.is_dir():
            raise VoxelError(f"cannot write {p}: directory {p.parent} does not exist")
        try:
            fd, tmp = tempfile.mkstemp(prefix=f".{p.stem}.", suffix=".ply", dir=p.parent)
        except OSError as e:
            raise VoxelError(f"cannot write voxel map {p}: {e.strerror or e}") from e
        os.close(fd)
        try:
            if not o3d.io.write_voxel_grid(tmp, self.to_open3d(), write_ascii=False):
                raise VoxelError(f"cannot write voxel map {p}")
            with open(tmp, "rb+") as f:
                os.fsync(f.fileno())
            os.replace(tmp, p)
        finally:
            with contextlib.suppress(OSError):
                os.unlink(tmp)
        return p
