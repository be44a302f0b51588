"""What one depth-camera exposure could see: the negative evidence of object fusion.

    view = CameraView(K, depth_m, T_depth_det, max_range_m=10.0)
    view(centers_det, sizes)   # (N,) bool: each box center was in view, in range, large enough, unoccluded

A detector that reports a box somewhere once or twice and never again while the camera looks
straight at that place saw something that is not there (a false positive, or two of them that
happened to associate). Object fusion counts, per track, the exposures in which its center
projects into the image (with a margin), lies within range, spans at least `min_extent_px`
pixels (smaller and farther objects are missed by any detector) and is not hidden: the depth
image at its pixel (the median of a 3x3 window, in the depth camera's frame) reaches at least
the box's near side, `margin_m` allowed. Pixels without depth are unknown and never count.
Pure: no I/O, no clock.
"""

from __future__ import annotations

import numpy as np


class CameraView:
    """Visibility of box centers in one exposure (see the module docstring); points in the detection frame."""

    def __init__(self, K: np.ndarray, depth_m: np.ndarray, T_depth_det: np.ndarray, max_range_m: float,
                 min_extent_px: float = 8.0, margin_m: float = 0.15, border: float = 0.05):
        self.K, self.depth = np.asarray(K, float), np.asarray(depth_m, np.float32)
        self.T = np.asarray(T_depth_det, float)
        self.max_range_m, self.min_extent_px, self.margin_m, self.border = max_range_m, min_extent_px, margin_m, border

    def __call__(self, centers_det: np.ndarray, sizes: np.ndarray) -> np.ndarray:
        c = np.asarray(centers_det, float).reshape(-1, 3) @ self.T[:3, :3].T + self.T[:3, 3]
        size = np.asarray(sizes, float).reshape(-1, 3)
        H, W = self.depth.shape
        z = c[:, 2]
        out = (z > 0.2) & (np.linalg.norm(c, axis=1) <= self.max_range_m)
        zs = np.where(out, z, 1.0)
        u = self.K[0, 0] * c[:, 0] / zs + self.K[0, 2]
        v = self.K[1, 1] * c[:, 1] / zs + self.K[1, 2]
        bu, bv = self.border * W, self.border * H
        out &= (u >= bu) & (u < W - bu) & (v >= bv) & (v < H - bv)
        out &= self.K[0, 0] * size.min(axis=1) / zs >= self.min_extent_px
        for i in np.flatnonzero(out):
            r, col = int(v[i]), int(u[i])
            win = self.depth[max(r - 1, 0):r + 2, max(col - 1, 0):col + 2]
            win = win[np.isfinite(win)]
            near_side = z[i] - 0.5 * float(np.hypot(size[i, 0], size[i, 1]))
            out[i] = win.size > 0 and float(np.median(win)) >= near_side - self.margin_m
        return out
