"""Polygon rasterisation in numpy: the cells of a grid whose centres lie inside a polygon.

`polygon_cells(r, c, shape)` returns what `skimage.draw.polygon(r, c, shape)` returns (the same
crossing test at integer pixel coordinates over the polygon's bounding box, in the same
row-major order; `tests/test_grounding_raster.py` checks it against skimage), without importing
skimage, which pulls in scipy: ≈ 30-50 ms of every cold `mapg ground`.
"""

from __future__ import annotations

import math

import numpy as np

#: Vertex tolerance of the test (skimage's).
EPS = 1e-12


def polygon_cells(r: np.ndarray, c: np.ndarray, shape: tuple[int, ...] | None = None
                  ) -> tuple[np.ndarray, np.ndarray]:
    """(rows, cols) of the integer points inside the polygon with vertex rows `r` and columns `c`."""
    r = np.asarray(r, dtype=np.float64).ravel()
    c = np.asarray(c, dtype=np.float64).ravel()
    empty = (np.zeros(0, np.intp), np.zeros(0, np.intp))
    if r.size == 0:
        return empty
    minr, maxr = int(max(0.0, r.min())), int(math.ceil(r.max()))
    minc, maxc = int(max(0.0, c.min())), int(math.ceil(c.max()))
    if shape is not None:
        maxr, maxc = min(shape[0] - 1, maxr), min(shape[1] - 1, maxc)
    if maxr < minr or maxc < minc:
        return empty
    y = np.arange(minr, maxr + 1, dtype=np.float64)[:, None]
    x = np.arange(minc, maxc + 1, dtype=np.float64)[None, :]
    # O'Rourke's test (Computational Geometry in C, ch. 7), as skimage has it: a point within 1e-12
    # of a vertex, or on an edge (left and right crossings of different parity), counts as inside
    vertex = np.zeros((y.shape[0], x.shape[1]), bool)
    r_odd, l_odd = vertex.copy(), vertex.copy()
    x1, y1 = c[-1] - x, r[-1] - y
    with np.errstate(divide="ignore", invalid="ignore"):
        for i in range(r.size):
            x0, y0 = c[i] - x, r[i] - y
            vertex |= (-EPS < x0) & (x0 < EPS) & (-EPS < y0) & (y0 < EPS)
            t = (x0 * y1 - x1 * y0) / (y1 - y0)
            r_odd ^= ((y0 > 0) != (y1 > 0)) & (t > 0)
            l_odd ^= ((y0 < 0) != (y1 < 0)) & (t < 0)
            x1, y1 = x0, y0
    inside = vertex | r_odd | l_odd
    rr, cc = np.nonzero(inside)
    return (rr + minr).astype(np.intp), (cc + minc).astype(np.intp)
