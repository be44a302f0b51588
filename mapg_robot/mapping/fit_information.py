"""The covariance of a 2D scan registration, from the fit itself (point-to-line Hessian).

A between-factor from scan matching is only as certain as the geometry allows: in a long
corridor the walls fix the sideways offset and the yaw, but not the position along it. A
constant isotropic sigma claims that certainty anyway, and the pose graph then trusts it over
the wheels — corridors shrink or bend. Here the information matrix comes from the registered
clouds (Censi 2007's ICP covariance, in its usual Gauss-Newton approximation):

- source points (frame j), moved by T_i_j, are paired with their nearest target point (frame i)
  within `max_corr_m`; the target's local line normal n (PCA of its neighbours, thinned to one per
  `decorrelation_m` / 2 so that beam noise does not tilt it) gives the
  point-to-line residual r = n . (T_i_j p - q);
- the residual's Jacobian for a right perturbation T_i_j Exp(d), d = (dx, dy, dyaw) in j's
  frame (GTSAM's Pose2 convention, the tangent a BetweenFactorPose2 is whitened in), is
  J = n^T R_ij [1 0 -p_y; 0 1 p_x];
- H = sum J^T J, sigma_r^2 = the residuals' mean square (at least `sensor_sigma_m`^2), and
  cov = sigma_r^2 H^-1.

Scan points are not independent (one wall is one measurement, however many beams hit it), so the
source is thinned to one point per `decorrelation_m` cell before H is summed. A direction the
geometry does not constrain gets a huge variance (capped at `max_sigma_m` / `max_sigma_rad`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class FitInformation:
    cov: np.ndarray  # (3, 3) x, y, yaw in j's frame
    rms_m: float  # point-to-line residual RMS of the pairs used
    pairs: int  # source points (after thinning) that found a partner
    overlap: float  # share of thinned source points that found one

    @property
    def sigmas(self) -> np.ndarray:
        return np.sqrt(np.diag(self.cov))


def registration_information(src_j: np.ndarray, tgt_i: np.ndarray, T_i_j: np.ndarray, max_corr_m: float = 0.2,
                             sensor_sigma_m: float = 0.01, decorrelation_m: float = 0.2, neighbours: int = 6,
                             max_sigma_m: float = 1.0, max_sigma_rad: float = 0.5) -> FitInformation | None:
    """The fit's covariance of T_i_j (see module doc); None with fewer than 10 paired points."""
    from scipy.spatial import cKDTree

    src = np.asarray(src_j, dtype=float)[:, :2]
    tgt = np.asarray(tgt_i, dtype=float)[:, :2]
    if len(src) < 10 or len(tgt) < neighbours + 1:
        return None
    src = _thin(src, decorrelation_m)
    T = np.asarray(T_i_j, dtype=float)
    if T.shape == (4, 4):
        R, t = T[:2, :2], T[:2, 3]
    else:
        R, t = T[:2, :2], T[:2, 2]
    moved = src @ R.T + t
    tree = cKDTree(tgt)
    d, idx = tree.query(moved, distance_upper_bound=max_corr_m)
    ok = np.isfinite(d)
    if ok.sum() < 10:
        return None
    p, m, q_idx = src[ok], moved[ok], idx[ok]
    # normals over ~neighbours x decorrelation_m / 2 of wall, not over the nearest few beams (noise)
    coarse = _thin(tgt, decorrelation_m / 2)
    if len(coarse) < neighbours:
        return None
    _, nn = cKDTree(coarse).query(tgt[q_idx], k=neighbours)
    nb = coarse[nn] - coarse[nn].mean(axis=1, keepdims=True)
    C = np.einsum("nki,nkj->nij", nb, nb)
    w, v = np.linalg.eigh(C)
    normal = v[:, :, 0]  # the direction of least spread: the line's normal
    linear = w[:, 0] <= 0.1 * np.maximum(w[:, 1], 1e-12)
    r = np.einsum("ni,ni->n", normal, m - tgt[q_idx])
    nR = normal @ R  # n^T R in rows
    J = np.column_stack([nR[:, 0], nR[:, 1], -nR[:, 0] * p[:, 1] + nR[:, 1] * p[:, 0]])
    # corners and clutter (no clear line) constrain both directions: point-to-point rows for them
    pts = ~linear
    if pts.any():
        Rp = np.column_stack([-p[pts, 1], p[pts, 0]])  # d(R p)/dyaw in j's frame, before R
        rows = []
        for axis in range(2):
            e = np.zeros(2)
            e[axis] = 1.0
            eR = e @ R
            rows.append(np.column_stack([np.full(pts.sum(), eR[0]), np.full(pts.sum(), eR[1]), Rp @ eR]))
        J = np.vstack([J[linear], *rows])
        r_pt = (m[pts] - tgt[q_idx[pts]])
        r = np.concatenate([r[linear], r_pt[:, 0], r_pt[:, 1]])
    H = J.T @ J
    rms = float(math.sqrt(np.mean(r**2))) if len(r) else 0.0
    s2 = max(sensor_sigma_m, rms) ** 2
    cov = _safe_inverse(H / s2, max_sigma_m, max_sigma_rad)
    return FitInformation(cov=cov, rms_m=rms, pairs=int(ok.sum()), overlap=float(ok.mean()))


def refine_registration(src_j: np.ndarray, tgt_i: np.ndarray, T_i_j: np.ndarray, max_corr_m: float = 0.2,
                        line_cell_m: float = 0.1, neighbours: int = 6, huber_m: float = 0.03, iterations: int = 15,
                        max_step_m: float = 0.1, max_step_rad: float = 0.035, faces: bool = True) -> np.ndarray | None:
    """T_i_j (4x4, planar) re-estimated by point-to-line Gauss-Newton on the clouds' xy projection; None
    when too few points pair or the fit runs further than `max_step_m` / `max_step_rad` from the start.

    The target's lines are fitted once (PCA of `neighbours` points of the target thinned to
    `line_cell_m`, through their centroid, so the target's own beam noise averages out); every source
    point pairs with its nearest line within `max_corr_m`, residuals are Huber-weighted (`huber_m`).
    Points of a 3D cloud at any height project onto the same wall line, which is what makes this more
    precise than point-to-point ICP on a few sparse rings (KISS-ICP, Open3D).

    With `faces` a source point pairs only with a line its own sensor could have seen it on: the
    target's line normals are turned toward the target's sensor (its frame's origin), and the source's
    sensor (its frame's origin, moved by T_i_j) must lie in front of the line, not behind it.
    Otherwise the two faces of one wall, seen from its two sides, pair: on a revisit through a doorway
    of the simulated apartment a 9 cm wall held a closure 10 cm off that way."""
    from scipy.spatial import cKDTree

    src = np.asarray(src_j, dtype=float)[:, :2]
    tgt = _thin(np.asarray(tgt_i, dtype=float)[:, :2], line_cell_m)
    if len(src) < 10 or len(tgt) < neighbours + 1:
        return None
    tree = cKDTree(tgt)
    centre, normal, linear = _lines(tgt, tree, neighbours)
    T0 = np.asarray(T_i_j, dtype=float)
    x, y, th = T0[0, 3], T0[1, 3], math.atan2(T0[1, 0], T0[0, 0])
    x0, y0, th0 = x, y, th
    for _ in range(iterations):
        c, s_ = math.cos(th), math.sin(th)
        R = np.array([[c, -s_], [s_, c]])
        moved = src @ R.T + (x, y)
        d, idx = tree.query(moved, distance_upper_bound=max_corr_m)
        ok = np.isfinite(d)
        ok[ok] = linear[idx[ok]]
        if faces:  # the source's sensor (its frame's origin, at (x, y)) in front of the line the point pairs with
            ok[ok] = np.einsum("ni,ni->n", normal[idx[ok]], (x, y) - moved[ok]) >= 0.0
        if ok.sum() < 10:
            return None
        p, n = src[ok], normal[idx[ok]]
        r = np.einsum("ni,ni->n", n, moved[ok] - centre[idx[ok]])
        nR = n @ R
        J = np.column_stack([nR[:, 0], nR[:, 1], -nR[:, 0] * p[:, 1] + nR[:, 1] * p[:, 0]])
        wt = np.minimum(1.0, huber_m / np.maximum(np.abs(r), 1e-12))
        H = J.T @ (J * wt[:, None])
        if np.linalg.cond(H) > 1e12:
            return None
        dx = np.linalg.solve(H, -J.T @ (wt * r))
        x, y = x + c * dx[0] - s_ * dx[1], y + s_ * dx[0] + c * dx[1]  # right perturbation, in j's frame
        th += dx[2]
        if np.hypot(dx[0], dx[1]) < 1e-5 and abs(dx[2]) < 1e-6:
            break
    if math.hypot(x - x0, y - y0) > max_step_m or abs(th - th0) > max_step_rad:
        return None
    T = np.eye(4)
    T[:2, :2] = [[math.cos(th), -math.sin(th)], [math.sin(th), math.cos(th)]]
    T[0, 3], T[1, 3], T[2, 3] = x, y, T0[2, 3]
    return T


def facing_share(src_j: np.ndarray, tgt_i: np.ndarray, T_i_j: np.ndarray, max_corr_m: float = 0.1,
                 line_cell_m: float = 0.1, neighbours: int = 6) -> float:
    """The share of source points, moved by T_i_j, within `max_corr_m` of a target surface their sensor
    faces (refine_registration's `faces`; a target point with no clear line counts from either side):
    ICP's inlier fraction without the pairs that are two faces of one wall."""
    from scipy.spatial import cKDTree

    src = np.asarray(src_j, dtype=float)[:, :2]
    tgt = _thin(np.asarray(tgt_i, dtype=float)[:, :2], line_cell_m)
    if len(src) == 0 or len(tgt) < neighbours + 1:
        return 0.0
    tree = cKDTree(tgt)
    centre, normal, linear = _lines(tgt, tree, neighbours)
    T = np.asarray(T_i_j, dtype=float)
    moved = src @ T[:2, :2].T + T[:2, 3]
    d, idx = tree.query(moved, distance_upper_bound=max_corr_m + line_cell_m)
    ok = np.isfinite(d)
    idx, moved = idx[ok], moved[ok]
    off = moved - centre[idx]
    along = np.abs(np.einsum("ni,ni->n", normal[idx], off))
    front = np.einsum("ni,ni->n", normal[idx], T[:2, 3] - moved) >= 0.0
    near = np.where(linear[idx], along, d[ok]) <= max_corr_m
    return float(np.count_nonzero(near & (front | ~linear[idx])) / len(src))


def _lines(xy: np.ndarray, tree, neighbours: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per point: the centroid and unit normal of its `neighbours` nearest points' line, the normal turned
    toward the origin (the sensor that saw them), and whether they form a line at all."""
    _, nn = tree.query(xy, k=neighbours)
    nb = xy[nn]
    centre = nb.mean(axis=1)
    w, v = np.linalg.eigh(np.einsum("nki,nkj->nij", nb - centre[:, None], nb - centre[:, None]))
    normal = v[:, :, 0]
    normal *= np.where(np.einsum("ni,ni->n", normal, centre) > 0, -1.0, 1.0)[:, None]  # toward the origin
    return centre, normal, w[:, 0] <= 0.1 * np.maximum(w[:, 1], 1e-12)


def _thin(xy: np.ndarray, cell: float) -> np.ndarray:
    if cell <= 0:
        return xy
    _, first = np.unique(np.floor(xy / cell).astype(np.int64), axis=0, return_index=True)
    return xy[np.sort(first)]


def _safe_inverse(H: np.ndarray, max_sigma_m: float, max_sigma_rad: float) -> np.ndarray:
    """H^-1 with the unconstrained directions capped: eigenvalues floored so that no direction's
    variance exceeds the caps (scaled per axis: metres for x, y and radians for yaw)."""
    S = np.diag([1.0 / max_sigma_m, 1.0 / max_sigma_m, 1.0 / max_sigma_rad])  # unit-free coordinates
    Hs = np.linalg.inv(S) @ H @ np.linalg.inv(S)
    w, v = np.linalg.eigh((Hs + Hs.T) / 2)
    w = np.maximum(w, 1.0)  # variance <= 1 in capped units = the caps
    cov_s = (v / w) @ v.T
    return np.linalg.inv(S) @ cov_s @ np.linalg.inv(S)
