"""Correlative scan matching of two 2D scans (SE(2)): exact branch and bound, with an ambiguity measure.

The geometric check of place recognition (place_recognition.py: a Scan Context place and its yaw
in, T_i_j with a score and an ambiguity out; its module doc gives the recommended use and
thresholds). Needs only the two point sets, not the pose estimates.

`correlative_match(src_xy, tgt_xy, yaw0)`: correlative scan matching (Olson, ICRA
2009; Cartographer's real-time / fast correlative matchers) of src (frame j) against a likelihood
field of tgt (frame i), giving T_i_j:
- Field: L(x) = exp(-d(x)^2 / 2 sigma^2), d = distance from the centre of cell x to the nearest
  tgt point (tgt voxel means at `resolution_m`), truncated at 3 sigma, splatted point by point
  (separable Gaussian, max-combined; no distance transform over the whole grid).
- Window: yaw in yaw0 +- search_yaw_rad in `yaw_step_rad` steps; translation on the grid in
  +- search_xy_m around a CENTRE, by default ZERO relative translation: two scans that Scan
  Context calls the same place were taken within a metre or two of each other, and zero does
  not depend on what each scan happened to see (a scan's centroid moves with its visible part,
  by metres in corridors and open halls). `center_xy="centroid"` centres on the translation
  aligning the centroids after rotating src by yaw0; any (x, y) can be given too.
- Score of a pose: mean of L over the src points (voxel means at `src_voxel_m`, which evens out
  the density: near walls a 2D scan is many times denser than far ones), looked up at the
  nearest cell, in [0, 1].
- Search: branch and bound over a max-pyramid of the field (Cartographer's fast correlative
  matcher): level h holds, per cell, the max of L over the 2^h x 2^h cells from it, so scoring a
  node of 2^h x 2^h translations with it bounds all of them. Top nodes (32 x 32 cells) are scored
  for all yaws, a few greedy descents give a good pose (a lower bound), then the tree is
  expanded breadth-first, vectorised per level, keeping only nodes whose bound reaches
  tau = ambiguity_floor * max(that lower bound, min_score). The result is EXACT w.r.t. the brute
  force over the same grid (best pose, and the runner-up when >= tau); `n_evaluated` counts the
  node scores computed (each = n_points lookups).
- Ambiguity: `second_score` = the best score of a pose at least `ambiguity_sep_m` or
  `ambiguity_sep_rad` away from the best pose; `ambiguity` = second_score / score (1 = another,
  distinct pose fits as well: a featureless corridor, a symmetric room). `ambiguity_exact` is
  set when it is >= `ambiguity_floor`; below it the true ratio is only known to lie in
  [ambiguity, ambiguity_floor), all a rejection threshold above the floor needs (pass
  ambiguity_floor=0 for the exact ratio, at a much higher cost). If score < min_score, the result
  only says that no pose reaches min_score.
- Refinement (`refine=True`): a few damped Gauss-Newton steps on the bilinearly interpolated
  field (Hector SLAM's matcher, points weighted by L), kept within one grid step / yaw step of the
  best grid pose and only while the interpolated score improves; `score` stays the grid score.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mapg_robot.mapping.place_recognition import _xy

_LEVELS = 5  # branch-and-bound pyramid levels: top nodes span 2^5 = 32 grid steps per axis
_GREEDY = 6  # greedy descents from the best top nodes, for the initial lower bound
_GATHER = 1 << 15  # field lookups per vectorised chunk (cache-sized buffers, allocated once per call)
_TOL = 1e-5  # score comparisons (float32 field and sums)


@dataclass(frozen=True)
class MatchResult:
    """Result of `correlative_match`: T_i_j maps src (frame j) points into tgt's frame i."""

    T_i_j: np.ndarray  # (3, 3) SE(2)
    x: float
    y: float
    yaw: float
    score: float  # mean likelihood of the src points at the best pose, [0, 1]
    second_score: float  # best score of a pose >= ambiguity_sep away (module doc)
    ambiguity: float  # second_score / score; 1 = ambiguous
    ambiguity_exact: bool  # False: the true ratio is in [ambiguity, ambiguity_floor), or score < min_score
    n_points: int  # src points scored (after voxel downsampling)
    n_evaluated: int = 0  # branch-and-bound node scores computed, each n_points lookups (diagnostic)

    def matrix4(self) -> np.ndarray:
        """T_i_j as a 4x4 (z, roll, pitch = 0), as loop_closure.py uses."""
        T = np.eye(4)
        T[:2, :2] = self.T_i_j[:2, :2]
        T[:2, 3] = self.T_i_j[:2, 2]
        return T


def _se2(x: float, y: float, yaw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, x], [s, c, y], [0.0, 0.0, 1.0]])


def _voxel_mean(xy: np.ndarray, voxel: float) -> np.ndarray:
    """Mean of the points in each voxel (voxel > 0)."""
    if len(xy) == 0:
        return xy
    k = np.floor(xy / voxel).astype(np.int64)
    k -= k.min(axis=0)
    flat = k[:, 0] * (int(k[:, 1].max()) + 1) + k[:, 1]
    _, inv, cnt = np.unique(flat, return_inverse=True, return_counts=True)
    out = np.empty((len(cnt), 2))
    out[:, 0] = np.bincount(inv, xy[:, 0]) / cnt
    out[:, 1] = np.bincount(inv, xy[:, 1]) / cnt
    return out


def _bilinear(field: np.ndarray, origin: np.ndarray, res: float, q: np.ndarray):
    """Bilinear value (N,) and gradient (N, 2) per metre of a grid (cell centres origin + i * res)."""
    f = (q - origin) / res
    i0 = np.floor(f).astype(np.int64)
    a = f - i0
    ix = np.clip(i0[:, 0], 0, field.shape[1] - 2)
    iy = np.clip(i0[:, 1], 0, field.shape[0] - 2)
    f00, f01 = field[iy, ix], field[iy, ix + 1]
    f10, f11 = field[iy + 1, ix], field[iy + 1, ix + 1]
    ax, ay = a[:, 0], a[:, 1]
    v = (1 - ay) * ((1 - ax) * f00 + ax * f01) + ay * ((1 - ax) * f10 + ax * f11)
    gx = ((1 - ay) * (f01 - f00) + ay * (f11 - f10)) / res
    gy = ((1 - ax) * (f10 - f00) + ax * (f11 - f01)) / res
    return v, np.stack([gx, gy], axis=1)


def _refine_gauss_newton(src: np.ndarray, field: np.ndarray, origin: np.ndarray, res: float,
                         pose: tuple[float, float, float], max_dt: float, max_dyaw: float,
                         iterations: int = 10) -> tuple[float, float, float]:
    """Sub-cell refinement of (x, y, yaw): Gauss-Newton on sum L (1 - L(T p))^2 with L interpolated
    bilinearly (Hector SLAM's matcher, weighted by L so that unmatched points do not pull), damped,
    kept within max_dt / max_dyaw of the grid pose, with backtracking so that the interpolated
    score only increases."""
    x0, y0, t0 = pose

    def score_and_terms(x, y, t):
        c, s = math.cos(t), math.sin(t)
        q = np.stack([c * src[:, 0] - s * src[:, 1] + x, s * src[:, 0] + c * src[:, 1] + y], axis=1)
        v, g = _bilinear(field, origin, res, q)
        dq_dt = np.stack([-s * src[:, 0] - c * src[:, 1], c * src[:, 0] - s * src[:, 1]], axis=1)
        J = np.stack([g[:, 0], g[:, 1], (g * dq_dt).sum(axis=1)], axis=1)  # d L / d (x, y, yaw)
        return float(v.mean()), J, 1.0 - v

    best = (x0, y0, t0)
    sc, J, r = score_and_terms(x0, y0, t0)
    for _ in range(iterations):
        w = 1.0 - r  # = L: points far from any tgt point (unmatched) carry no weight
        Jw = J * w[:, None]
        H = Jw.T @ J
        H += np.eye(3) * (1e-3 * np.trace(H) / 3 + 1e-12)  # damping: unconstrained directions stay put
        step = np.linalg.solve(H, Jw.T @ r)  # residual 1 - L decreases along +J
        for frac in (1.0, 0.5, 0.25):  # backtracking
            x = float(np.clip(best[0] + frac * step[0], x0 - max_dt, x0 + max_dt))
            y = float(np.clip(best[1] + frac * step[1], y0 - max_dt, y0 + max_dt))
            t = float(np.clip(best[2] + frac * step[2], t0 - max_dyaw, t0 + max_dyaw))
            sc_new, J_new, r_new = score_and_terms(x, y, t)
            if sc_new > sc + 1e-9:
                break
        else:
            break
        best, sc, J, r = (x, y, t), sc_new, J_new, r_new
        if abs(step[0]) + abs(step[1]) < 1e-4 and abs(step[2]) < 1e-5:
            break
    return best


def correlative_match(src_xy: np.ndarray, tgt_xy: np.ndarray, yaw0: float = 0.0, search_xy_m: float = 3.0,
                      search_yaw_rad: float = 0.1, resolution_m: float = 0.05, *, yaw_step_rad: float = 0.01,
                      sigma_m: float = 0.1, center_xy: tuple[float, float] | np.ndarray | str | None = None,
                      src_voxel_m: float | None = 0.1, ambiguity_sep_m: float = 0.5,
                      ambiguity_sep_rad: float = math.radians(5.0), ambiguity_floor: float = 0.7,
                      min_score: float = 0.0, refine: bool = True) -> MatchResult:
    """Correlative scan matching of src (N, 2+, frame j) onto tgt (M, 2+, frame i) -> T_i_j (module doc).

    The window is yaw0 +- search_yaw_rad (steps of yaw_step_rad) x centre +- search_xy_m (steps
    of resolution_m); centre = zero translation by default, "centroid" or an explicit (x, y).
    Empty src or tgt: score 0, ambiguity 1 at the window centre.
    """
    res = float(resolution_m)
    src, tgt = _xy(src_xy), _xy(tgt_xy)
    if src_voxel_m and len(src):
        src = _voxel_mean(src, float(src_voxel_m))
    n = len(src)
    R0 = np.array([[math.cos(yaw0), -math.sin(yaw0)], [math.sin(yaw0), math.cos(yaw0)]])
    if center_xy is None:
        center = np.zeros(2)
    elif isinstance(center_xy, str):
        if center_xy != "centroid":
            raise ValueError(f"center_xy must be None, 'centroid' or (x, y), got {center_xy!r}")
        center = (tgt.mean(axis=0) - R0 @ src.mean(axis=0)) if n and len(tgt) else np.zeros(2)
    else:
        center = np.asarray(center_xy, dtype=float).reshape(2)
    if n == 0 or len(tgt) == 0:
        return MatchResult(_se2(center[0], center[1], yaw0), float(center[0]), float(center[1]), float(yaw0),
                           0.0, 0.0, 1.0, True, n)

    ny = int(math.floor(search_yaw_rad / yaw_step_rad + 1e-9)) if search_yaw_rad > 0 else 0
    yaws = yaw0 + yaw_step_rad * np.arange(-ny, ny + 1)
    W = max(int(round(search_xy_m / res)), 0)  # fine offsets k in [-W, W] (cells) per axis
    D = min(_LEVELS, int(math.log2(2 * W + 1)))  # pyramid levels above the fine grid
    top = 1 << D
    nb = -(-(2 * W + 1) // top)  # top-level nodes per axis
    rk = max(int(math.ceil(3.0 * sigma_m / res - 1e-9)), 1)  # kernel radius (cells)

    # -- likelihood field of tgt: F[iy, ix] at cell centre origin + (ix, iy) * res --------------
    tgt_c = _voxel_mean(tgt, res)
    lo, hi = tgt_c.min(axis=0), tgt_c.max(axis=0)
    pad = rk + top + 2 * W + 2  # lookups of points that can reach the field stay within 2W of it
    nx, nyy = (np.ceil((hi - lo) / res).astype(int) + 2 * pad + 1).tolist()
    origin = lo - pad * res
    ci = np.rint((tgt_c - origin) / res).astype(np.int64)  # (M, 2) x, y
    off = np.arange(-rk, rk + 1)
    ix, iy = ci[:, :1] + off, ci[:, 1:] + off  # (M, K)
    gx = np.exp(-((origin[0] + ix * res - tgt_c[:, :1]) ** 2) / (2.0 * sigma_m**2)).astype(np.float32)
    gy = np.exp(-((origin[1] + iy * res - tgt_c[:, 1:]) ** 2) / (2.0 * sigma_m**2)).astype(np.float32)
    val = gy[:, :, None] * gx[:, None, :]  # separable Gaussian, (M, K, K)
    val[val < math.exp(-4.5)] = 0.0  # truncate at 3 sigma
    grids = np.zeros((D + 1, nyy, nx), dtype=np.float32)
    np.maximum.at(grids[0].reshape(-1), (iy[:, :, None] * nx + ix[:, None, :]).ravel(), val.ravel())
    # pyramid: grids[h][u] = max of grids[0] over the 2^h x 2^h cells from u (bounds every offset
    # of a node of level h), computed on the window holding all non-zero cells of every level
    y0, y1 = int(ci[:, 1].min()) - rk - top, int(ci[:, 1].max()) + rk + 1
    x0, x1 = int(ci[:, 0].min()) - rk - top, int(ci[:, 0].max()) + rk + 1
    for h in range(1, D + 1):
        s = 1 << (h - 1)
        sub = grids[h - 1, y0:y1 + s, x0:x1 + s]
        a = np.maximum(sub[:-s], sub[s:])
        np.maximum(a[:, :-s], a[:, s:], out=grids[h, y0:y1, x0:x1])
    grids = grids.reshape(D + 1, -1)

    # -- src points per yaw: fine cell at offset k = 0 (the centre translation) ------------------
    cs, sn = np.cos(yaws)[:, None], np.sin(yaws)[:, None]
    cxp = np.rint((cs * src[:, 0] - sn * src[:, 1] + center[0] - origin[0]) / res).astype(np.int64)  # (Y, n)
    cyp = np.rint((sn * src[:, 0] + cs * src[:, 1] + center[1] - origin[1]) / res).astype(np.int64)
    # a point that cannot reach a non-zero cell from any offset scores 0 throughout: park it
    # where every offset reads zero, so that no lookup leaves the grid
    reach = (cxp >= x0 - W) & (cxp < x1 + W) & (cyp >= y0 - W) & (cyp < y1 + W)
    cflat = np.where(reach, cyp * nx + cxp, W * nx + W)

    step = max(1, _GATHER // n)  # nodes per chunk; the chunk buffers are allocated once
    idx_buf = np.empty((step, n), dtype=np.int64)
    val_buf = np.empty((step, n), dtype=np.float32)

    def evaluate(level: int, yi: np.ndarray, kx: np.ndarray, ky: np.ndarray) -> np.ndarray:
        """Mean over the src points of grids[level] at the nodes' offsets (the node scores/bounds)."""
        g = grids[level]
        out = np.empty(len(yi))
        koff = ky * nx + kx
        for a0 in range(0, len(yi), step):
            m = min(step, len(yi) - a0)
            idx, val = idx_buf[:m], val_buf[:m]
            np.take(cflat, yi[a0:a0 + m], axis=0, out=idx)
            idx += koff[a0:a0 + m, None]
            np.take(g, idx, out=val)
            out[a0:a0 + m] = val.sum(axis=1)
        return out / n

    def children(level: int, yi, kx, ky):
        s = 1 << (level - 1)
        dx, dy = np.array([0, s, 0, s]), np.array([0, 0, s, s])
        cx_, cy_ = (kx[:, None] + dx).ravel(), (ky[:, None] + dy).ravel()
        ok = (cx_ <= W) & (cy_ <= W)
        return np.repeat(yi, 4)[ok], cx_[ok], cy_[ok]

    # -- branch and bound ------------------------------------------------------------------------
    Ky, Kx = np.divmod(np.arange(nb * nb), nb)
    yi = np.repeat(np.arange(len(yaws)), nb * nb)
    kx, ky = np.tile(-W + top * Kx, len(yaws)), np.tile(-W + top * Ky, len(yaws))
    bound = evaluate(D, yi, kx, ky)
    n_eval = len(yi)
    # a lower bound on the best score: greedy descents (best child first) from the best top nodes
    g_y, g_kx, g_ky, g_s = [], [], [], []
    for t in np.argsort(-bound, kind="stable")[:_GREEDY]:
        ny_, nkx, nky, v = yi[t:t + 1], kx[t:t + 1], ky[t:t + 1], bound[t:t + 1]
        for h in range(D, 0, -1):
            ny_, nkx, nky = children(h, ny_, nkx, nky)
            v = evaluate(h - 1, ny_, nkx, nky)
            n_eval += len(v)
            c = int(np.argmax(v))
            ny_, nkx, nky, v = ny_[c:c + 1], nkx[c:c + 1], nky[c:c + 1], v[c:c + 1]
        g_y.append(ny_), g_kx.append(nkx), g_ky.append(nky), g_s.append(v)
    g_y, g_kx, g_ky, g_s = (np.concatenate(x) for x in (g_y, g_kx, g_ky, g_s))
    lb = float(g_s.max())
    # every leaf that can be the best or the runner-up (when the best reaches min_score) scores >= tau
    tau = min(ambiguity_floor, 1.0) * max(lb, min_score) - _TOL
    keep = bound >= tau
    yi, kx, ky, score = yi[keep], kx[keep], ky[keep], bound[keep]
    for h in range(D, 0, -1):
        yi, kx, ky = children(h, yi, kx, ky)
        score = evaluate(h - 1, yi, kx, ky)
        n_eval += len(score)
        keep = score >= tau
        yi, kx, ky, score = yi[keep], kx[keep], ky[keep], score[keep]
    # the greedy leaves too (the result when nothing reaches tau, i.e. the best < min_score)
    yi, kx, ky, score = (np.concatenate(x) for x in ((yi, g_y), (kx, g_kx), (ky, g_ky), (score, g_s)))
    b = int(np.argmax(score))
    best = float(score[b])
    far = ((((kx - kx[b]) ** 2 + (ky - ky[b]) ** 2) * res * res >= ambiguity_sep_m**2)
           | (np.abs(yaws[yi] - yaws[yi[b]]) >= ambiguity_sep_rad - 1e-12))
    second = float(score[far].max()) if far.any() else 0.0
    best_i = (int(yi[b]), int(ky[b]), int(kx[b]))

    # -- result (optionally refined between grid steps) -----------------------------------------
    yb, kyb, kxb = best_i
    yaw, tx, ty = float(yaws[yb]), center[0] + kxb * res, center[1] + kyb * res
    if refine and best > 0:
        tx, ty, yaw = _refine_gauss_newton(src, grids[0].reshape(nyy, nx), origin, res, (tx, ty, yaw), res,
                                           yaw_step_rad)
    best = max(best, 0.0)
    second = max(second, 0.0)
    amb = second / best if best > 0 else 1.0
    exact = best >= min_score and amb >= ambiguity_floor - 1e-9
    return MatchResult(_se2(tx, ty, yaw), float(tx), float(ty), float(yaw), best, second, float(amb), bool(exact),
                       n, n_eval)
