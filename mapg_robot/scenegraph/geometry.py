"""Planar geometry of the scene graph: oriented boxes, polygons, convex overlap. Pure numpy.

All points are in `map` metres. Polygons are (K, 2) vertex arrays, counter-clockwise
preferred (every function here also accepts clockwise input). Oriented rectangles are
given by their center (cx, cy), yaw about +z and side lengths (sx, sy) along their own axes.
"""

from __future__ import annotations

import numpy as np

#: Tolerance (m) under which a point on a boundary counts as inside.
BOUNDARY_EPS_M = 1e-9


def wrap_angle(a: float) -> float:
    """The angle a in [-pi, pi)."""
    return float((a + np.pi) % (2.0 * np.pi) - np.pi)


def as_points_xy(points: np.ndarray) -> np.ndarray:
    """(N, 2) float array from (N, 2), (N, >=2) or a single (2,) point."""
    p = np.asarray(points, dtype=float)
    if p.ndim == 1:
        p = p[None, :]
    if p.ndim != 2 or p.shape[1] < 2:
        raise ValueError(f"expected points of shape (N, 2), got {p.shape}")
    return p[:, :2]


def rect_corners_xy(cx: float, cy: float, yaw: float, sx: float, sy: float) -> np.ndarray:
    """(4, 2) corners of an oriented rectangle, counter-clockwise from the local (-x, -y) corner."""
    local = 0.5 * np.array([[-sx, -sy], [sx, -sy], [sx, sy], [-sx, sy]])
    c, s = np.cos(yaw), np.sin(yaw)
    R = np.array([[c, -s], [s, c]])
    return local @ R.T + np.array([cx, cy])


def to_rect_frame_xy(points_xy: np.ndarray, cx: float, cy: float, yaw: float) -> np.ndarray:
    """(N, 2) points expressed in the rectangle's own frame."""
    d = as_points_xy(points_xy) - np.array([cx, cy])
    c, s = np.cos(yaw), np.sin(yaw)
    return np.stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]], axis=1)


def rect_distance_xy(points_xy: np.ndarray, cx: float, cy: float, yaw: float, sx: float, sy: float) -> np.ndarray:
    """(N,) distance from each point to an oriented rectangle: 0 inside or on it, else to its edge."""
    local = to_rect_frame_xy(points_xy, cx, cy, yaw)
    excess = np.abs(local) - 0.5 * np.array([sx, sy])
    return np.linalg.norm(np.maximum(excess, 0.0), axis=1)


def segment_distance_xy(points_xy: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(N,) distance from each point to the segment a-b."""
    p = as_points_xy(points_xy)
    ab = np.asarray(b, dtype=float) - np.asarray(a, dtype=float)
    denom = float(ab @ ab)
    ap = p - np.asarray(a, dtype=float)
    t = np.zeros(len(p)) if denom == 0.0 else np.clip(ap @ ab / denom, 0.0, 1.0)
    return np.linalg.norm(ap - t[:, None] * ab, axis=1)


def polygon_boundary_distance_xy(polygon_xy: np.ndarray, points_xy: np.ndarray) -> np.ndarray:
    """(N,) distance from each point to the polygon's boundary (unsigned)."""
    poly = np.asarray(polygon_xy, dtype=float)
    p = as_points_xy(points_xy)
    d = np.full(len(p), np.inf)
    for i in range(len(poly)):
        d = np.minimum(d, segment_distance_xy(p, poly[i], poly[(i + 1) % len(poly)]))
    return d


def polygon_contains_xy(polygon_xy: np.ndarray, points_xy: np.ndarray) -> np.ndarray:
    """(N,) True where a point is inside the (simple, possibly non-convex) polygon or on its boundary."""
    poly = np.asarray(polygon_xy, dtype=float)
    p = as_points_xy(points_xy)
    x, y = p[:, 0], p[:, 1]
    inside = np.zeros(len(p), dtype=bool)
    for i in range(len(poly)):
        x0, y0 = poly[i]
        x1, y1 = poly[(i + 1) % len(poly)]
        crosses = (y0 > y) != (y1 > y)
        with np.errstate(divide="ignore", invalid="ignore"):
            x_at = x0 + (y - y0) * (x1 - x0) / (y1 - y0)
        inside ^= crosses & (x < x_at)
    return inside | (polygon_boundary_distance_xy(poly, p) <= BOUNDARY_EPS_M)


def polygon_distance_xy(polygon_xy: np.ndarray, points_xy: np.ndarray) -> np.ndarray:
    """(N,) distance from each point to the polygon region: 0 inside or on it."""
    d = polygon_boundary_distance_xy(polygon_xy, points_xy)
    return np.where(polygon_contains_xy(polygon_xy, points_xy), 0.0, d)


def polygon_area(polygon_xy: np.ndarray) -> float:
    """Signed shoelace area (m^2): positive for counter-clockwise vertex order."""
    p = np.asarray(polygon_xy, dtype=float)
    x, y = p[:, 0], p[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y))


def _edge_normals(P: np.ndarray) -> np.ndarray:
    e = np.roll(P, -1, axis=0) - P
    n = np.stack([-e[:, 1], e[:, 0]], axis=1)
    norm = np.linalg.norm(n, axis=1, keepdims=True)
    return n[norm[:, 0] > 0] / norm[norm[:, 0] > 0]


def convex_penetration(P: np.ndarray, Q: np.ndarray) -> float:
    """Separating-axis overlap depth (m) of two convex polygons; <= 0 when they are apart or only touch."""
    P, Q = np.asarray(P, dtype=float), np.asarray(Q, dtype=float)
    axes = np.vstack([_edge_normals(P), _edge_normals(Q)])
    if len(axes) == 0:  # two degenerate (point) polygons: the axis joining them
        d = Q.mean(axis=0) - P.mean(axis=0)
        norm = float(np.linalg.norm(d))
        axes = (d / norm)[None, :] if norm > 0 else np.array([[1.0, 0.0]])
    depth = np.inf
    for n in axes:
        a, b = P @ n, Q @ n
        depth = min(depth, min(a.max(), b.max()) - max(a.min(), b.min()))
    return float(depth)


def convex_distance(P: np.ndarray, Q: np.ndarray) -> float:
    """Smallest distance (m) between two convex polygons: 0 when they overlap or touch."""
    if convex_penetration(P, Q) >= 0.0:
        return 0.0
    return float(min(polygon_boundary_distance_xy(Q, P).min(), polygon_boundary_distance_xy(P, Q).min()))


def rect_pairs_gap_xy(c_a: np.ndarray, yaw_a: np.ndarray, size_a: np.ndarray,
                      c_b: np.ndarray, yaw_b: np.ndarray, size_b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Gap and overlap of P pairs of oriented rectangles, vectorised.

    c_* (P, 2) centers, yaw_* (P,), size_* (P, 2) side lengths. Returns (gap (P,), penetration (P,)):
    gap is the smallest distance between the two rectangles (0 when they touch or overlap),
    penetration the separating-axis overlap depth (<= 0 when apart or only touching)."""
    h_a, h_b = 0.5 * np.asarray(size_a, float), 0.5 * np.asarray(size_b, float)
    ax_a = np.stack([np.stack([np.cos(yaw_a), np.sin(yaw_a)], -1), np.stack([-np.sin(yaw_a), np.cos(yaw_a)], -1)], 1)
    ax_b = np.stack([np.stack([np.cos(yaw_b), np.sin(yaw_b)], -1), np.stack([-np.sin(yaw_b), np.cos(yaw_b)], -1)], 1)
    d = np.asarray(c_b, float) - np.asarray(c_a, float)  # (P, 2)
    axes = np.concatenate([ax_a, ax_b], axis=1)  # (P, 4, 2)

    def radius(ax: np.ndarray, h: np.ndarray) -> np.ndarray:  # projection half-width on every axis
        return np.abs(np.einsum("pkc,pjc->pkj", axes, ax)) @ h[:, :, None]

    r_a, r_b = radius(ax_a, h_a)[..., 0], radius(ax_b, h_b)[..., 0]
    dn = np.einsum("pkc,pc->pk", axes, d)  # B's center on every axis, A's at 0
    penetration = (np.minimum(r_a, dn + r_b) - np.maximum(-r_a, dn - r_b)).min(axis=1)  # interval overlap
    signs = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]], dtype=float)

    def corner_gap(h_src, ax_src, offset, h_dst, ax_dst) -> np.ndarray:
        corners = offset[:, None, :] + np.einsum("kj,pj,pjc->pkc", signs, h_src, ax_src)  # in dst-centred map axes
        local = np.einsum("pkc,pjc->pkj", corners, ax_dst)
        return np.linalg.norm(np.maximum(np.abs(local) - h_dst[:, None, :], 0.0), axis=2).min(axis=1)

    gap = np.minimum(corner_gap(h_a, ax_a, -d, h_b, ax_b), corner_gap(h_b, ax_b, d, h_a, ax_a))
    return np.where(penetration >= 0.0, 0.0, gap), penetration


def convex_hull_xy(points_xy: np.ndarray, min_area_m2: float = 1e-6) -> np.ndarray | None:
    """(K, 2) counter-clockwise convex hull of the points, or None when they are fewer than 3 or collinear."""
    p = np.unique(as_points_xy(points_xy), axis=0)
    if len(p) < 3:
        return None
    from scipy.spatial import ConvexHull, QhullError

    try:
        hull = ConvexHull(p)
    except QhullError:
        return None
    poly = p[hull.vertices]  # scipy orders 2-D hull vertices counter-clockwise
    return poly if polygon_area(poly) > min_area_m2 else None


def square_xy(cx: float, cy: float, side_m: float) -> np.ndarray:
    """(4, 2) counter-clockwise axis-aligned square around (cx, cy)."""
    return rect_corners_xy(cx, cy, 0.0, side_m, side_m)
