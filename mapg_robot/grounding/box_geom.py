"""Geometry of map points against an anchor's box, on broadcast coordinate arrays (kernels.py).

Points are coordinate arrays `x, y` that broadcast against each other ((N,) point sets, or
`xs[None, :]`, `ys[:, None]` for a grid); results have the broadcast shape. Distances are
horizontal, in metres: to the footprint's surface, along the ray from the box center (the
surface convention of design notes §3), or from the center (the MAPG paper's). Heavy on the
grounding hot path (each anchor candidate's kernel on a 30k-cell window), so the functions
work in place on the arrays they allocate themselves.
"""

from __future__ import annotations

import math

import numpy as np

from mapg_robot.grounding.frames import AnchorGeom
from mapg_robot.scenegraph import geometry as geo

_EPS = 1e-9
#: Arrays at least this large are clamped against a constant array (see `maximum_const`).
CONST_MIN_SIZE = 4096
_CONST: dict[tuple, np.ndarray] = {}


def maximum_const(a: np.ndarray, value: float, out: np.ndarray | None = None) -> np.ndarray:
    """np.maximum(a, value[, out]), the same values: a large array is compared with a (cached,
    read-only) constant array of its shape and dtype instead of the scalar, as numpy's maximum
    against a scalar takes a loop ≈ 5 x slower than against an array of the same shape (numpy 2.x;
    ≈ 17 vs 3.6 us on a 33 k-cell float32 window)."""
    if a.size < CONST_MIN_SIZE:
        return np.maximum(a, value, out=out)
    key = (a.shape, a.dtype.str, value)
    c = _CONST.get(key)
    if c is None:
        if len(_CONST) >= 32:  # window shapes change with every command: keep a few
            _CONST.clear()
        c = np.full(a.shape, value, dtype=a.dtype)
        c.setflags(write=False)
        _CONST[key] = c
    return np.maximum(a, c, out=out)


def _hypot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """np.hypot; float32 grids in float64 (x² + y² is exact there), rounded back: the same values
    as float32 hypot (checked on 20 M pairs, zeros and infinities included) in about half the time."""
    if a.dtype != np.float32 or b.dtype != np.float32:
        return np.hypot(a, b)
    a64, b64 = a.astype(np.float64), b.astype(np.float64)
    a64 *= a64
    b64 *= b64
    a64 += b64
    return np.sqrt(a64, out=a64).astype(np.float32)


def local_xy(x: np.ndarray, y: np.ndarray, cx: float, cy: float, yaw: float) -> tuple[np.ndarray, np.ndarray]:
    """Coordinates of map points in a frame at (cx, cy) turned by yaw."""
    c, s = math.cos(yaw), math.sin(yaw)
    dx, dy = x - float(cx), y - float(cy)
    return c * dx + s * dy, -s * dx + c * dy


def box_surface_distance(x: np.ndarray, y: np.ndarray, a: AnchorGeom) -> np.ndarray:
    """Horizontal distance (m) to the anchor's footprint; 0 inside (rooms: to the polygon)."""
    if a.kind == "room":
        x_b, y_b = np.broadcast_arrays(x, y)
        pts = np.column_stack([x_b.ravel(), y_b.ravel()])
        return geo.polygon_distance_xy(a.polygon, pts).reshape(x_b.shape)
    lx, ly = (np.asarray(v) for v in local_xy(x, y, a.center[0], a.center[1], a.yaw))
    ex = np.abs(lx, out=lx)  # in place: lx and ly are this function's own arrays
    ex -= 0.5 * float(a.size[0])
    maximum_const(ex, 0.0, out=ex)
    ey = np.abs(ly, out=ly)
    ey -= 0.5 * float(a.size[1])
    maximum_const(ey, 0.0, out=ey)
    ex *= ex
    ey *= ey
    out = ex + ey
    return np.sqrt(out, out=out)


def box_inside(x: np.ndarray, y: np.ndarray, a: AnchorGeom, inset: float = 0.0) -> np.ndarray:
    """True where points lie on the footprint shrunk by `inset` (m)."""
    lx, ly = local_xy(x, y, a.center[0], a.center[1], a.yaw)
    hx, hy = 0.5 * float(a.size[0]) - inset + 1e-9, 0.5 * float(a.size[1]) - inset + 1e-9
    return (np.abs(lx) <= hx) & (np.abs(ly) <= hy)


def beyond_along_ray(x: np.ndarray, y: np.ndarray, a: AnchorGeom) -> np.ndarray:
    """Distance (m) beyond the anchor's footprint along the ray from its center through each point
    (design notes §3: "d in front of X" is d beyond the box along the direction, not where the
    clearance to the box is d, which puts oblique goals farther out); negative inside. Rooms: their
    axis-aligned bounding box, like AnchorGeom.ray_exit."""
    lx, ly = (np.asarray(v) for v in local_xy(x, y, a.center[0], a.center[1], a.yaw))
    r = _hypot(lx, ly)
    # along the ray the boundary is where max(|lx| / hx, |ly| / hy) = 1: at r / m from the center
    # (in place: lx and ly are this function's own arrays)
    m = np.abs(lx, out=lx)
    m *= 2.0 / max(float(a.size[0]), _EPS)
    my = np.abs(ly, out=ly)
    my *= 2.0 / max(float(a.size[1]), _EPS)
    np.maximum(m, my, out=m)
    maximum_const(m, _EPS, out=m)
    np.divide(r, m, out=m)
    return np.subtract(r, m, out=m)


def radial_distance(x: np.ndarray, y: np.ndarray, a: AnchorGeom, distance_from: str = "center") -> np.ndarray:
    """Horizontal distance from the anchor's center (MAPG) or from its footprint surface."""
    if distance_from == "surface":
        return box_surface_distance(x, y, a)
    dx, dy = x - float(a.center[0]), y - float(a.center[1])
    return np.sqrt(dx * dx + dy * dy)
