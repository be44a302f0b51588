"""Planar shapes of the collision monitor: a polygon (corners) or a circle about the frame's origin."""

from __future__ import annotations

import math

import numpy as np


class Shape:
    """A simple polygon (`points` (M, 2), either winding) or a circle of `radius` about (0, 0); metres."""

    def __init__(self, points=None, radius: float | None = None):
        if (points is None) == (radius is None):
            raise ValueError("a shape is either a polygon (points) or a circle (radius)")
        self.radius = None if radius is None else float(radius)
        self.points = None if points is None else np.asarray(points, dtype=np.float64).reshape(-1, 2)
        if self.points is not None:
            if len(self.points) < 3 or not np.all(np.isfinite(self.points)):
                raise ValueError("a polygon needs at least 3 finite corners")
            a, b = self.points, np.roll(self.points, -1, axis=0)
            self._x0, self._y0 = a[:, 0], a[:, 1]
            dy = b[:, 1] - a[:, 1]
            self._dy = dy
            self._slope = np.where(dy != 0.0, (b[:, 0] - a[:, 0]) / np.where(dy != 0.0, dy, 1.0), 0.0)
            self.max_radius = float(np.hypot(a[:, 0], a[:, 1]).max())
        else:
            if not (math.isfinite(self.radius) and self.radius > 0):
                raise ValueError("a circle needs a positive finite radius")
            self.max_radius = self.radius

    @classmethod
    def of(cls, cfg) -> "Shape":
        """From a config with `points` or `radius` (config/collision.py CollisionPolygonConfig)."""
        return cls(points=cfg.points, radius=cfg.radius)

    def contains(self, xy: np.ndarray) -> np.ndarray:
        """(...) bool: the points (..., 2) strictly inside (a polygon: even-odd rule)."""
        xy = np.asarray(xy, dtype=np.float64)
        x, y = xy[..., 0], xy[..., 1]
        if self.radius is not None:
            return x * x + y * y < self.radius * self.radius
        xe, ye = x[..., None], y[..., None]
        crosses = (self._y0 > ye) != (self._y0 + self._dy > ye)
        x_int = self._x0 + (ye - self._y0) * self._slope
        return (np.count_nonzero(crosses & (xe < x_int), axis=-1) % 2) == 1


def rotate(xy: np.ndarray, angle: float) -> np.ndarray:
    """(..., 2) points turned by `angle` (rad, counter-clockwise) about the origin."""
    c, s = math.cos(angle), math.sin(angle)
    out = np.empty_like(xy)
    out[..., 0] = c * xy[..., 0] - s * xy[..., 1]
    out[..., 1] = s * xy[..., 0] + c * xy[..., 1]
    return out
