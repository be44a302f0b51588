"""2D occupancy of the simulated world: oriented-box footprints rasterised onto a grid.

Grid convention (nav_msgs/OccupancyGrid): row 0 is the lowest y, cell (i, j) covers
[origin + (j, i) * res, origin + (j + 1, i + 1) * res). A cell is occupied when its square
overlaps an obstacle polygon (conservative). The PGM follows Nav2 map_server trinary
semantics: 254 free, 0 occupied, 205 unknown, first PGM row = highest y.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

PGM_FREE, PGM_OCCUPIED, PGM_UNKNOWN = 254, 0, 205


@dataclass(frozen=True)
class GridSpec:
    origin: tuple[float, float]  # map xy of the lower-left corner of cell (0, 0)
    resolution: float
    shape: tuple[int, int]  # (rows = y, cols = x)

    @staticmethod
    def covering(bounds: tuple[float, float, float, float], resolution: float, pad: float) -> "GridSpec":
        x0, y0, x1, y1 = bounds
        ox = np.floor((x0 - pad) / resolution) * resolution
        oy = np.floor((y0 - pad) / resolution) * resolution
        cols = int(np.ceil((x1 + pad - ox) / resolution))
        rows = int(np.ceil((y1 + pad - oy) / resolution))
        return GridSpec((float(np.round(ox, 6)), float(np.round(oy, 6))), resolution, (rows, cols))

    def cell_of(self, xy: np.ndarray) -> np.ndarray:
        """(N, 2) int (row, col) of map points (N, 2); may be out of range."""
        p = np.atleast_2d(np.asarray(xy, dtype=float))
        col = np.floor((p[:, 0] - self.origin[0]) / self.resolution).astype(np.int64)
        row = np.floor((p[:, 1] - self.origin[1]) / self.resolution).astype(np.int64)
        return np.stack([row, col], axis=1)

    def center_of(self, rc: np.ndarray) -> np.ndarray:
        """(N, 2) map xy of cell centers for (N, 2) (row, col)."""
        rc = np.atleast_2d(rc)
        return np.stack([self.origin[0] + (rc[:, 1] + 0.5) * self.resolution,
                         self.origin[1] + (rc[:, 0] + 0.5) * self.resolution], axis=1)


def obb_corners(cx: float, cy: float, yaw: float, sx: float, sy: float) -> np.ndarray:
    """(4, 2) corners, counter-clockwise, of a box of size sx x sy turned by yaw about its center."""
    c, s = np.cos(yaw), np.sin(yaw)
    local = np.array([[-sx, -sy], [sx, -sy], [sx, sy], [-sx, sy]]) / 2
    return local @ np.array([[c, s], [-s, c]]) + (cx, cy)


def convex_overlap(P: np.ndarray, Q: np.ndarray, margin: float = 0.0) -> bool:
    """True if convex polygons P (N, 2) and Q (M, 2) overlap or come closer than `margin` (SAT)."""
    for poly in (P, Q):
        edges = np.roll(poly, -1, axis=0) - poly
        normals = np.stack([edges[:, 1], -edges[:, 0]], axis=1)
        normals /= np.linalg.norm(normals, axis=1, keepdims=True) + 1e-12
        pa, qa = P @ normals.T, Q @ normals.T
        if np.any((pa.min(0) > qa.max(0) + margin) | (qa.min(0) > pa.max(0) + margin)):
            return False
    return True


def rasterize(grid: GridSpec, polygons: list[np.ndarray], out: np.ndarray | None = None) -> np.ndarray:
    """(rows, cols) bool: cells whose square overlaps any convex polygon (K, 2)."""
    occ = np.zeros(grid.shape, dtype=bool) if out is None else out
    res, (ox, oy) = grid.resolution, grid.origin
    for poly in polygons:
        poly = np.asarray(poly, dtype=float)
        lo = np.floor((poly.min(0) - (ox, oy)) / res).astype(int)
        hi = np.floor((poly.max(0) - (ox, oy)) / res).astype(int)
        c0, r0 = np.maximum(lo, 0)
        c1, r1 = np.minimum(hi, (grid.shape[1] - 1, grid.shape[0] - 1))
        if c1 < c0 or r1 < r0:
            continue
        xs = ox + (np.arange(c0, c1 + 1) + 0.5) * res
        ys = oy + (np.arange(r0, r1 + 1) + 0.5) * res
        X, Y = np.meshgrid(xs, ys)
        inside = np.ones(X.shape, dtype=bool)
        e0, e1 = poly[1] - poly[0], poly[2] - poly[1]
        ccw = 1.0 if e0[0] * e1[1] - e0[1] * e1[0] >= 0 else -1.0
        for a, b in zip(poly, np.roll(poly, -1, axis=0)):
            e = b - a
            n = ccw * np.array([e[1], -e[0]]) / (np.linalg.norm(e) + 1e-12)  # outward normal
            reach = 0.5 * res * (abs(n[0]) + abs(n[1]))
            inside &= (X - a[0]) * n[0] + (Y - a[1]) * n[1] <= reach + 1e-9
        occ[r0:r1 + 1, c0:c1 + 1] |= inside
    return occ


def clearance_m(occupied: np.ndarray, resolution: float) -> np.ndarray:
    """(rows, cols) distance (m) from each cell center to the nearest occupied cell center."""
    return ndimage.distance_transform_edt(~occupied) * resolution


def connected_to(mask: np.ndarray, seeds_rc: np.ndarray) -> tuple[bool, np.ndarray]:
    """(all seeds in one 8-connected component of `mask`, that component as a bool array)."""
    labels, _ = ndimage.label(mask, structure=np.ones((3, 3), dtype=int))
    rc = np.atleast_2d(seeds_rc)
    ok = (rc[:, 0] >= 0) & (rc[:, 0] < mask.shape[0]) & (rc[:, 1] >= 0) & (rc[:, 1] < mask.shape[1])
    if not np.all(ok):
        return False, np.zeros_like(mask)
    ids = labels[rc[:, 0], rc[:, 1]]
    if ids[0] == 0 or np.any(ids != ids[0]):
        return False, labels == ids[0]
    return True, labels == ids[0]


def pgm_bytes(occupied: np.ndarray, known: np.ndarray) -> bytes:
    """Binary PGM (P5) in map_server trinary values; first row = highest y."""
    img = np.full(occupied.shape, PGM_UNKNOWN, dtype=np.uint8)
    img[known] = PGM_FREE
    img[occupied] = PGM_OCCUPIED
    img = img[::-1]
    head = f"P5\n# mapg-sim ground truth occupancy\n{img.shape[1]} {img.shape[0]}\n255\n".encode()
    return head + img.tobytes()


def read_pgm(data: bytes) -> np.ndarray:
    """(rows, cols) uint8 of a binary PGM with row 0 = lowest y (flipped back)."""
    from mapg_robot.pgm import read_pgm as read_image

    return read_image(data, "the ground-truth occupancy image")[::-1].copy()
