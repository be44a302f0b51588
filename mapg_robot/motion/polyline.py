"""Planar polylines of (x, y, yaw) poses: Douglas-Peucker reduction and point-to-polyline distance (map metres)."""

from __future__ import annotations

import math

import numpy as np

from mapg_robot.scenegraph.geometry import segment_distance_xy


def simplify_polyline(path: np.ndarray, tol_xy: float, tol_yaw: float) -> np.ndarray:
    """Indices of the (N, 3) path's points kept by Douglas-Peucker in xy and yaw (first and last always).

    A dropped point lies within `tol_xy` of the chord between its kept neighbours and its
    yaw within `tol_yaw` of the yaw interpolated along that chord; the reduced polyline
    then also lies within `tol_xy` of the input one (both ways).
    """
    keep = np.zeros(len(path), dtype=bool)
    keep[[0, -1]] = True
    stack = [(0, len(path) - 1)]
    while stack:
        i, j = stack.pop()
        if j - i < 2:
            continue
        mid = path[i + 1:j]
        a, b = path[i], path[j]
        ab = b[:2] - a[:2]
        denom = float(ab @ ab)
        t = np.clip((mid[:, :2] - a[:2]) @ ab / denom, 0.0, 1.0) if denom > 0 else np.full(len(mid), 0.5)
        d_xy = np.hypot(*(mid[:, :2] - a[:2] - t[:, None] * ab).T)
        d_yaw = np.abs(mid[:, 2] - (a[2] + t * (b[2] - a[2])))
        err = np.maximum(d_xy / max(tol_xy, 1e-12), d_yaw / tol_yaw if math.isfinite(tol_yaw) else 0.0)
        k = int(np.argmax(err))
        if err[k] > 1.0:
            keep[i + 1 + k] = True
            stack += [(i, i + 1 + k), (i + 1 + k, j)]
    return np.flatnonzero(keep)


def distance_to_polyline(points_xy: np.ndarray, poly_xy: np.ndarray) -> np.ndarray:
    """(M,) distance (m) from each point to the polyline (K, 2)."""
    if len(poly_xy) == 1:
        return np.hypot(*(np.asarray(points_xy)[:, :2] - poly_xy[0]).T)
    d = np.full(len(points_xy), np.inf)
    for a, b in zip(poly_xy[:-1], poly_xy[1:]):
        d = np.minimum(d, segment_distance_xy(points_xy, a, b))
    return d
