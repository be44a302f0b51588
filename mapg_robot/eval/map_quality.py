"""Map consistency without ground truth: do the places the robot saw twice line up with themselves?

    q = map_consistency(kf_T_map_base, points, points_offsets, kf_stamp_ns)   # arrays of pose_graph.npz
    q = quality_from_map_dir("maps/intel")                                    # the same from a map folder
    q.mean_m, q.median_m, q.p90_m, q.reobserved_fraction

Definition (revisit consistency). Every keyframe's points are put into the map frame with the
keyframe's optimised pose.
- Wall points: a point's normal is the smallest principal axis of its neighbours in its own scan
  (within `normal_radius_m` = 0.3 m, at most 12); the point is a wall point when it has at least 3
  and the smallest eigenvalue is below 0.05 times the next one (walls in 2D, planes in 3D; corners,
  clutter and sparse far returns are not scored). The normal is turned towards the keyframe's
  position, so it also tells from which side the surface was seen.
- Other-time map of keyframe k: the wall points of every keyframe j whose stamp differs from k's
  by more than `window_s` (30 s). The recent past and near future are left out because consecutive
  scans agree by construction (the front end registered them against each other); what is left is
  the robot's view of the same place on another pass, after drift accumulated in between.
- Match of a wall point p of k: its nearest point q of k's other-time map in the distance
  D(p, q)² = ‖p − q‖² + (w ‖n_p − n_q‖)², w = `side_weight` × `cap_m` = 0.8 × 0.5 m. Surfaces
  facing more than 77° apart never match: the two faces of a thin wall seen from the two rooms it
  separates (opposite normals, D ≥ 0.8 m), or two faces of a box, are different surfaces, not a
  doubled wall (by position alone the simulated apartment, 1 cm ATE, scores 3.5 cm instead of 1.2).
- p is re-observed when D(p, q) ≤ `cap_m` (0.5 m); wall points without a match belong to places the
  other passes did not see and are left out.
- Its distance is point-to-wall, |n_q · (p − q)|: free of the sampling bias of point-to-point
  distances (a 5 cm voxel alone gives ≈ 1-2 cm) and blind to a shift along a wall, which a wall
  cannot show (the perpendicular walls show it).
Reported over the re-observed wall points of all keyframes (each point counts once): mean, median and
p90 of that distance (m), and the re-observed fraction (re-observed / all wall points). In a
consistent map the distances are the range noise (two noisy points: ≈ 1.13 σ; less where many passes
overlap and the nearest of many is taken); doubled walls add their separation, a bent corridor a
distance that grows along it. Read the numbers together: a map torn apart by more than the cap loses
re-observed points rather than gaining distance, so a mean that falls while the fraction falls too is
not an improvement. They depend on the sensor's noise and on the cap: compare maps of the same log
(or the same sensor), not across robots.

Crispness (`crisp_*`): the same with `window_s` = 0, every keyframe against all other keyframes;
dominated by the neighbouring scans, so it says how sharp the walls are overall rather than whether
loops line up.

Exact and fast. The `FIRST_K` nearest points of the whole map come first: the first allowed one
among them is the match, and when fewer than `FIRST_K` lie within the cap and none is allowed there
is none. For the rest the keyframes, in stamp order, are split into aligned power-of-two blocks of
consecutive keyframes (a segment tree): k's other-time map is a prefix [0, a_k) plus a suffix
[b_k, K) of that order, at most 2·log2(K) blocks, each a cKDTree queried once with the points of
every keyframe that needs it. The Intel log's 1,500 keyframes × 140 points take 2-4 s.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from scipy.spatial import cKDTree

from mapg_robot.errors import MapgError

WINDOW_S = 30.0
CAP_M = 0.5
SIDE_WEIGHT = 0.8
NORMAL_RADIUS_M = 0.3
NORMAL_K = 12
PLANARITY = 0.05
FIRST_K = 16


@dataclass
class Matches:
    """Per-point match in the other-time map (index -1 = none within the cap) and its distances."""

    index: np.ndarray      # (N,) int
    point_m: np.ndarray    # (N,) ‖p − q‖, inf without a match
    surface_m: np.ndarray  # (N,) |n_q · (p − q)|, inf without a match

    @property
    def reobserved(self) -> np.ndarray:
        return self.index >= 0


@dataclass
class MapQuality:
    """Revisit consistency (and crispness) of a keyframe map; distances in metres, None when undefined."""

    keyframes: int
    points: int                         # all finite points
    wall_points: int                    # those with a wall normal: the points scored
    dims: int
    window_s: float
    cap_m: float
    side_weight: float
    reobserved_fraction: float          # of the wall points
    reobserved_points: int
    keyframes_revisiting: int           # keyframes with at least one re-observed point
    mean_m: float | None
    median_m: float | None
    p90_m: float | None
    point_mean_m: float | None          # point-to-point mean of the same matches, for reference
    crisp_fraction: float
    crisp_mean_m: float | None
    crisp_median_m: float | None
    crisp_p90_m: float | None
    per_keyframe_mean_m: np.ndarray = field(repr=False, default_factory=lambda: np.zeros(0))  # NaN: no revisit

    def summary(self) -> dict[str, Any]:
        """JSON-ready numbers (no per-keyframe array)."""
        return {k: v for k, v in vars(self).items() if k != "per_keyframe_mean_m"}

    def worst_keyframes(self, n: int = 5) -> list[tuple[int, float]]:
        """(keyframe index in stamp order, mean distance) of the n least consistent keyframes."""
        m = self.per_keyframe_mean_m
        idx = [i for i in np.argsort(-np.nan_to_num(m, nan=-1.0), kind="stable") if np.isfinite(m[i])]
        return [(int(i), float(m[i])) for i in idx[:n]]


def map_frame_points(T_map_base: np.ndarray, points: np.ndarray, offsets: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(points in the map frame (N, 3), keyframe index of each point (N,)) from base-frame points."""
    T = np.asarray(T_map_base, dtype=float).reshape(-1, 4, 4)
    pts = np.asarray(points, dtype=float).reshape(-1, 3)
    offsets = np.asarray(offsets, dtype=np.int64).reshape(-1)
    if len(offsets) != len(T) + 1 or offsets[0] != 0 or offsets[-1] != len(pts) or np.any(np.diff(offsets) < 0):
        raise MapgError(f"points_offsets ({len(offsets)} entries ending at {offsets[-1] if len(offsets) else None}) "
                        f"do not match {len(T)} keyframes and {len(pts)} points")
    kf = np.repeat(np.arange(len(T)), np.diff(offsets))
    R, t = T[kf, :3, :3], T[kf, :3, 3]
    return np.einsum("nij,nj->ni", R, pts) + t, kf


def surface_normals(pts: np.ndarray, kf: np.ndarray, radius_m: float = NORMAL_RADIUS_M, k: int = NORMAL_K,
                    planarity: float = PLANARITY) -> tuple[np.ndarray, np.ndarray]:
    """(unit normals (N, d), valid (N,)): PCA of each point's neighbours within `radius_m` in its own scan.

    Valid when at least 3 neighbours (with itself) and the smallest covariance eigenvalue is below
    `planarity` times the next one (a wall in 2D, a plane in 3D; corners and lines are not)."""
    n, d = pts.shape
    if n == 0:
        return np.zeros((0, d)), np.zeros(0, dtype=bool)
    # one tree for all scans: a keyframe axis far beyond the radius keeps neighbours in their own scan
    sep = 10.0 * radius_m + 1.0
    aug = np.column_stack([pts, kf.astype(float) * sep])
    kk = min(k, n)
    dist, idx = cKDTree(aug).query(aug, k=kk, distance_upper_bound=radius_m)
    dist, idx = dist.reshape(n, kk), idx.reshape(n, kk)
    ok = np.isfinite(dist)
    cnt = ok.sum(1)
    nb = pts[np.where(ok, idx, 0)]                                  # (n, k, d); missing ones masked out
    w = ok[..., None].astype(float)
    mean = (nb * w).sum(1) / np.maximum(cnt, 1)[:, None]
    c = (nb - mean[:, None, :]) * w
    cov = np.einsum("nki,nkj->nij", c, c) / np.maximum(cnt, 1)[:, None, None]
    evals, evecs = np.linalg.eigh(cov)                               # ascending
    normals = evecs[:, :, 0]
    valid = (cnt >= 3) & (evals[:, 0] < planarity * evals[:, 1]) & (evals[:, 1] > 0)
    return normals, valid


def _blocks(lo: int, hi: int) -> list[tuple[int, int]]:
    """[lo, hi) as aligned power-of-two blocks (start, size)."""
    out = []
    while lo < hi:
        size = 1 << (hi - lo).bit_length()
        while size > hi - lo or (lo % size):
            size >>= 1
        out.append((lo, size))
        lo += size
    return out


def other_time_matches(search: np.ndarray, pts: np.ndarray, kf: np.ndarray, offsets: np.ndarray,
                       stamps_s: np.ndarray, window_s: float, cap_m: float, normals: np.ndarray,
                       tree: cKDTree | None = None, k_first: int = FIRST_K) -> Matches:
    """Each point's nearest point (in the `search` coordinates, within `cap_m`) among the keyframes more
    than `window_s` away in time, never its own keyframe; its distances measured in `pts` against the
    match's normal. Keyframes in stamp order, points grouped by keyframe (`offsets`). Exact (see the
    module docstring)."""
    n, n_kf = len(pts), len(stamps_s)
    best = np.full(n, np.inf)
    best_idx = np.full(n, -1, dtype=np.int64)
    if n:
        tree = cKDTree(search) if tree is None else tree
        kk = min(k_first, n)
        dist, idx = tree.query(search, k=kk, distance_upper_bound=cap_m)
        dist, idx = dist.reshape(n, kk), idx.reshape(n, kk)
        found = np.isfinite(dist)
        nb_kf = kf[np.where(found, idx, 0)]
        allowed = found & (nb_kf != kf[:, None]) & (np.abs(stamps_s[nb_kf] - stamps_s[kf][:, None]) > window_s)
        first = np.argmax(allowed, axis=1)
        rows = np.flatnonzero(allowed.any(1))
        best[rows], best_idx[rows] = dist[rows, first[rows]], idx[rows, first[rows]]
        todo = (best_idx < 0) & found[:, -1]  # all k nearest within the cap, and all temporal neighbours
        # allowed before k: stamps < t_k - w (prefix [0, a_k)); after k: stamps > t_k + w (suffix [b_k, K))
        a = np.minimum(np.searchsorted(stamps_s, stamps_s - window_s, side="left"), np.arange(n_kf))
        b = np.maximum(np.searchsorted(stamps_s, stamps_s + window_s, side="right"), np.arange(n_kf) + 1)
        m = search.shape[1]
        kf_lo, kf_hi = np.full((n_kf, m), np.inf), np.full((n_kf, m), -np.inf)  # keyframes' bounding boxes
        np.minimum.at(kf_lo, kf, search)
        np.maximum.at(kf_hi, kf, search)
        users: dict[tuple[int, int], list[int]] = {}
        for k in np.flatnonzero(np.bincount(kf[todo], minlength=n_kf)):
            for blk in _blocks(0, int(a[k])) + _blocks(int(b[k]), n_kf):
                users.setdefault(blk, []).append(int(k))
        for (lo, size), ks in users.items():
            p0, p1 = offsets[lo], offsets[lo + size]
            if p1 <= p0:
                continue
            block = search[p0:p1]
            lo_b, hi_b = block.min(0) - cap_m, block.max(0) + cap_m
            ks_arr = np.asarray(ks)
            near = np.all((kf_lo[ks_arr] <= hi_b) & (kf_hi[ks_arr] >= lo_b), axis=1)  # boxes that can reach it
            if not near.any():
                continue
            q_idx = np.concatenate([np.arange(offsets[k], offsets[k + 1]) for k in ks_arr[near]])
            q_idx = q_idx[todo[q_idx] & np.all((search[q_idx] >= lo_b) & (search[q_idx] <= hi_b), axis=1)]
            if len(q_idx) == 0:
                continue
            dq, i = cKDTree(block).query(search[q_idx], k=1, distance_upper_bound=cap_m)
            better = dq < best[q_idx]
            best[q_idx[better]] = dq[better]
            best_idx[q_idx[better]] = i[better] + p0
    hit = np.flatnonzero(best_idx >= 0)
    qi = best_idx[hit]
    point, surface = np.full(n, np.inf), np.full(n, np.inf)
    point[hit] = np.linalg.norm(pts[hit] - pts[qi], axis=1)
    surface[hit] = np.abs(np.einsum("ni,ni->n", normals[qi], pts[hit] - pts[qi]))
    return Matches(index=best_idx, point_m=point, surface_m=surface)


def _stats(x: np.ndarray) -> tuple[float | None, float | None, float | None]:
    if len(x) == 0:
        return None, None, None
    return float(np.mean(x)), float(np.median(x)), float(np.percentile(x, 90))


def map_consistency(T_map_base: np.ndarray, points: np.ndarray, offsets: np.ndarray, stamps_ns: np.ndarray, *,
                    window_s: float = WINDOW_S, cap_m: float = CAP_M, side_weight: float = SIDE_WEIGHT,
                    normal_radius_m: float = NORMAL_RADIUS_M, crisp: bool = True) -> MapQuality:
    """Revisit consistency of a keyframe map (see the module docstring): poses (K, 4, 4) map <- base,
    base-frame points (N, 3) grouped by keyframe with `offsets` (K + 1), stamps (K,) in ns.

    Keyframes are taken in stamp order; non-finite points and keyframes with non-finite poses are
    dropped. Planar data (all z equal in the map frame) is measured in 2D. `side_weight` (times
    `cap_m`) weighs the normals in the matching distance; 0 matches by position alone."""
    if not (window_s >= 0 and cap_m > 0 and side_weight >= 0):
        raise MapgError(f"window_s and side_weight must be >= 0 and cap_m > 0 (got {window_s}, {side_weight}, {cap_m})")
    T = np.asarray(T_map_base, dtype=float).reshape(-1, 4, 4)
    stamps = np.asarray(stamps_ns, dtype=np.int64).reshape(-1)
    if len(stamps) != len(T):
        raise MapgError(f"{len(stamps)} keyframe stamps for {len(T)} keyframe poses")
    world, kf = map_frame_points(T, points, offsets)
    # keyframes in stamp order, points grouped by keyframe, nothing non-finite
    order = np.argsort(stamps, kind="stable")
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    keep = np.isfinite(world).all(1) & np.isfinite(T).all(axis=(1, 2))[kf]
    world, kf = world[keep], rank[kf[keep]]
    srt = np.argsort(kf, kind="stable")
    world, kf = world[srt], kf[srt]
    n_kf, n_all = len(T), len(world)
    stamps_s = (stamps[order] - (stamps.min() if n_kf else 0)) * 1e-9
    dims = 2 if n_all == 0 or np.ptp(world[:, 2]) < 1e-6 else 3
    normals, valid = surface_normals(world[:, :dims], kf, radius_m=normal_radius_m)
    # the wall points, their normals turned towards the keyframe's position (the side they were seen from)
    pts, kf, normals = world[valid, :dims], kf[valid], normals[valid]
    origin = T[order][:, :dims, 3][kf]
    normals = normals * np.where(np.einsum("ni,ni->n", normals, origin - pts) < 0, -1.0, 1.0)[:, None]
    n = len(pts)
    offs = np.searchsorted(kf, np.arange(n_kf + 1), side="left").astype(np.int64)
    search = np.column_stack([pts, side_weight * cap_m * normals]) if side_weight > 0 else pts
    tree = cKDTree(search) if n else None
    rev = other_time_matches(search, pts, kf, offs, stamps_s, window_s, cap_m, normals, tree)
    ok = rev.reobserved
    mean, median, p90 = _stats(rev.surface_m[ok])
    per_kf = np.full(n_kf, np.nan)
    if ok.any():
        sums = np.bincount(kf[ok], weights=rev.surface_m[ok], minlength=n_kf)
        cnts = np.bincount(kf[ok], minlength=n_kf)
        per_kf = np.where(cnts > 0, sums / np.maximum(cnts, 1), np.nan)
    c_frac, c_mean, c_med, c_p90 = 0.0, None, None, None
    if crisp and n:
        cr = other_time_matches(search, pts, kf, offs, stamps_s, 0.0, cap_m, normals, tree)
        c_frac = float(cr.reobserved.mean())
        c_mean, c_med, c_p90 = _stats(cr.surface_m[cr.reobserved])
    return MapQuality(
        keyframes=n_kf, points=n_all, wall_points=n, dims=dims, window_s=float(window_s), cap_m=float(cap_m),
        side_weight=float(side_weight), reobserved_fraction=float(ok.mean()) if n else 0.0,
        reobserved_points=int(ok.sum()), keyframes_revisiting=int(np.isfinite(per_kf).sum()),
        mean_m=mean, median_m=median, p90_m=p90, point_mean_m=_stats(rev.point_m[ok])[0],
        crisp_fraction=c_frac, crisp_mean_m=c_mean, crisp_median_m=c_med, crisp_p90_m=c_p90,
        per_keyframe_mean_m=per_kf)


def quality_from_arrays(z: dict[str, np.ndarray], **kw: Any) -> MapQuality:
    """`map_consistency` of the arrays of a pose_graph.npz (kf_T_map_base, points, points_offsets, kf_stamp_ns)."""
    try:
        return map_consistency(z["kf_T_map_base"], z["points"], z["points_offsets"], z["kf_stamp_ns"], **kw)
    except KeyError as exc:
        raise MapgError(f"pose graph has no {exc.args[0]} array") from None


def quality_from_map_dir(map_dir: str | Path, **kw: Any) -> MapQuality:
    """`map_consistency` of a `mapg map` folder's pose_graph.npz (read with allow_pickle=False)."""
    path = Path(map_dir) / "pose_graph.npz"
    if not path.is_file():
        raise MapgError(f"{map_dir} has no pose_graph.npz (is it a mapg map folder?)")
    try:
        with np.load(path, allow_pickle=False) as npz:
            z = {k: npz[k] for k in ("kf_T_map_base", "points", "points_offsets", "kf_stamp_ns") if k in npz.files}
    except Exception as exc:  # not a zip, truncated: one sentence
        raise MapgError(f"{path} is not a readable pose graph ({exc.__class__.__name__})") from None
    return quality_from_arrays(z, **kw)
