"""Place recognition over the whole map for 2D laser keyframes, verified geometrically (SE(2)).

Why: loop_closure.py only considers keyframes near the CURRENT estimate (a search radius that
grows with the path). After a long excursion the estimate can be off by more than that radius
(7 m after 17 min on a real building) and the revisit is never proposed. Everything here is
independent of the pose estimates: descriptors are computed from `points_base` alone (base_link,
z ignored), so they never need updating after a pose-graph optimisation, and the geometric check
only needs the two point sets.

Descriptor: 2D Scan Context (Kim & Kim, IROS 2018), `scan_context`.
- The plane around the base is cut into `rings` rings x `sectors` sectors out to `max_range_m`
  (ring = floor(r / max_range * rings), sector = floor((atan2(y, x) + pi) / 2pi * sectors), the
  same binning as `loop_closure.ring_key`; points at r >= max_range are dropped).
- Bin value: BINARY occupancy (1 if any point falls in the bin). The paper stores the max point
  height, which carries nothing for a z~0 scan; the other usual 2D choice, the max range in the
  bin, is almost constant across a ring (it only re-weights rings by radius), so occupancy keeps
  the same information and does not favour far rings.
- Rotating the base by yaw shifts the columns circularly; translating it changes the bins (see
  the query augmentation below).

Distance: `sc_distance(a, b)`, the paper's column-shift-invariant cosine distance: for every
circular column shift k of b, the mean of 1 - cos(a[:, c], b[:, c - k]) over the columns occupied in
either descriptor (a column occupied in one only counts 1; the authors' implementation skips
columns empty in either, which their dense 3D scans allow but which lets a sparse 180-degree 2D
scan match anything at a shift where one column overlaps); the minimum over k.
0 = identical, 1 = nothing in common (also returned when no column is occupied in both).
The best shift gives the yaw of T_a_b (rotates b's frame onto a's): yaw = 2pi k / sectors,
wrapped to (-pi, pi]; its resolution is one sector (6 deg at 60 sectors).

Retrieval: `PlaceIndex` holds, per keyframe id, the ring key (`loop_closure.ring_key`: per-ring
fraction of occupied sectors, unit-normalised, rotation-invariant) and the scan context. A query
ranks ALL stored keyframes by ring-key Euclidean distance (one vectorised pass), keeps those
within `max_ring_key_distance`, computes the scan-context distance (all shifts at once by FFT
along the sector axis) for the best `n_candidates` of them, and returns the `top_k` as
(keyframe_id, sc_distance, yaw of T_keyframe_query), best first.
- Query augmentation (as Scan Context++ does for lateral offsets): binary Scan Context with
  0.5 m rings is translation-sensitive (a revisit 0.5 m off the keyframe's spot typically moves
  the distance from ~0.05 to ~0.55, as far as another room), so the query is also described from
  virtual viewpoints: its points re-centred on 8 points on each circle of `augment_radii_m`
  (default 0.5 and 1.0 m: 17 views). Ring-key and Scan Context distances are the minimum over
  the views; the keyframe side stores one descriptor. Occlusions are not re-simulated.

Verification: `correlative_match(src_xy, tgt_xy, yaw0)`, correlative scan matching (Olson, ICRA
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

Recommended use and thresholds (synthetic 2D rooms with 1 cm range noise, revisits 0-1 m from the
keyframe at any heading, tests/test_place_recognition.py; checked on the Intel log's keyframes with
its optimised map as reference, every 7th keyframe's top 2 places: of 74 that pass, 69 are the place
the map says; the default config of global_closure.py uses these):
    index = PlaceIndex()                                       # 20 rings x 60 sectors, 10 m
    index.add(kf.id, kf.points_base)                           # every keyframe, once
    for kf_id, d, yaw in index.query(points_j, exclude_ids=recent_ids):
        if d > 0.4: break                                      # SC_ACCEPT (0 same .. 1)
        m = correlative_match(points_j[:, :2], points_i[:, :2], yaw0=yaw,
                              search_yaw_rad=0.2, min_score=0.75)
        if m.score >= 0.75 and m.ambiguity <= 0.9:             # MIN_SCORE, MAX_AMBIGUITY
            ...  # a candidate closure T_i_j = m.matrix4(): refine with ICP, gate as usual
- The Scan Context yaw is quantised to sectors (6 deg) and a revisit's offset adds error (up to
  ~9 deg seen), hence search_yaw_rad = 0.2 rather than 0.1.
- A corridor gives ambiguity ~0.97-1.0; rooms 0.5-0.85 (a 0.5 m shift keeps the points on the
  walls parallel to it matched, so ~0.5 is the floor for a rectangular room).
- Bare rooms of similar size are genuinely alike: a wrong room can score up to ~0.78, so an
  accepted match is a candidate for the usual ICP + consistency gates, not a certainty.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from mapg_robot.mapping.loop_closure import ring_key

_RING_KEY_SECTORS = 60  # loop_closure.ring_key's binning
_KEY_BLOCK = 1024  # ring-key rows per matrix product in PlaceIndex.query
_LEVELS = 5  # branch-and-bound pyramid levels: top nodes span 2^5 = 32 grid steps per axis
_GREEDY = 6  # greedy descents from the best top nodes, for the initial lower bound
_GATHER = 1 << 15  # field lookups per vectorised chunk (cache-sized buffers, allocated once per call)
_TOL = 1e-5  # score comparisons (float32 field and sums)


# -- Scan Context ---------------------------------------------------------------------------------
def _xy(points: np.ndarray) -> np.ndarray:
    xy = np.asarray(points, dtype=float)
    xy = xy.reshape(-1, xy.shape[-1])[:, :2] if xy.size else np.zeros((0, 2))
    return xy[np.isfinite(xy).all(axis=1)]


def scan_context(points_base: np.ndarray, rings: int = 20, sectors: int = 60, max_range_m: float = 10.0) -> np.ndarray:
    """(rings, sectors) binary-occupancy Scan Context of a scan (N, 2 or 3) in base_link (module doc)."""
    xy = _xy(points_base)
    sc = np.zeros((rings, sectors))
    r = np.hypot(xy[:, 0], xy[:, 1])
    keep = r < max_range_m
    if not keep.any():
        return sc
    ring = np.minimum((r[keep] / max_range_m * rings).astype(int), rings - 1)
    sector = ((np.arctan2(xy[keep, 1], xy[keep, 0]) + math.pi) / (2 * math.pi) * sectors).astype(int) % sectors
    sc[ring, sector] = 1.0
    return sc


def _view_contexts(xy: np.ndarray, views: np.ndarray, rings: int, sectors: int, max_range_m: float) -> np.ndarray:
    """(A, rings, sectors) `scan_context` of the scan seen from each virtual origin views[a] (same axes)."""
    A = len(views)
    sc = np.zeros((A, rings, sectors))
    if len(xy) == 0:
        return sc
    d = xy[None, :, :] - views[:, None, :]  # (A, N, 2)
    r = np.hypot(d[..., 0], d[..., 1])
    a_i, p_i = np.nonzero(r < max_range_m)
    rr, dd = r[a_i, p_i], d[a_i, p_i]
    ring = np.minimum((rr / max_range_m * rings).astype(int), rings - 1)
    sector = ((np.arctan2(dd[:, 1], dd[:, 0]) + math.pi) / (2 * math.pi) * sectors).astype(int) % sectors
    sc.reshape(-1)[(a_i * rings + ring) * sectors + sector] = 1.0
    return sc


def _unit_columns(sc: np.ndarray) -> np.ndarray:
    """Columns scaled to unit norm (empty columns stay zero); float64, same shape."""
    sc = np.asarray(sc, dtype=float)
    n = np.linalg.norm(sc, axis=-2, keepdims=True)
    return np.divide(sc, n, out=np.zeros_like(sc), where=n > 0)


def _sc_table(q_unit: np.ndarray, c_unit: np.ndarray) -> np.ndarray:
    """(A, C, S) distances of queries (A, R, S) against candidates (C, R, S) for every shift k.

    Unit columns in. sim[a, c, k] = sum_j q_a[:, j] . c[:, j - k] and count[a, c, k] = #j with
    both columns non-empty are circular cross-correlations along the sector axis, computed by
    FFT for all k at once; distance = 1 - sim / count (1 where count = 0).
    """
    S = q_unit.shape[-1]
    fq = np.fft.rfft(q_unit, axis=-1)  # (A, R, F)
    fc = np.conj(np.fft.rfft(c_unit, axis=-1))  # (C, R, F)
    prod = np.matmul(fq.transpose(2, 0, 1), fc.transpose(2, 1, 0))  # (F, A, C): sum over rings
    sim = np.fft.irfft(prod.transpose(1, 2, 0), n=S, axis=-1)
    vq = (np.abs(q_unit).sum(axis=-2) > 0).astype(float)  # (A, S)
    vc = (np.abs(c_unit).sum(axis=-2) > 0).astype(float)  # (C, S)
    cnt = np.rint(np.fft.irfft(np.fft.rfft(vq)[:, None] * np.conj(np.fft.rfft(vc))[None], n=S, axis=-1))
    # over the columns occupied in EITHER (not only in both, as the paper's dense 3D scans allow): a
    # sparse 2D scan (180 deg, ~100 points) otherwise matches anything at a shift where a column or two
    # overlap, distance 0
    union = vq.sum(axis=-1)[:, None, None] + vc.sum(axis=-1)[None, :, None] - cnt
    dist = np.where(cnt > 0, 1.0 - sim / np.maximum(union, 1.0), 1.0)
    return np.clip(dist, 0.0, 1.0)


def _sc_distances(q_unit: np.ndarray, c_unit: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(C,) best distances and (C,) best shifts of one query (R, S) against candidates (C, R, S)."""
    d = _sc_table(q_unit[None], c_unit)[0]
    shift = np.argmin(d, axis=-1)
    return d[np.arange(len(d)), shift], shift


def _shift_yaw(shift: int, sectors: int) -> float:
    yaw = 2 * math.pi * shift / sectors
    return float(yaw - 2 * math.pi) if yaw > math.pi else float(yaw)


def sc_distance(a: np.ndarray, b: np.ndarray) -> tuple[float, int, float]:
    """(distance in [0, 1], best column shift k, yaw of T_a_b in rad) between two Scan Contexts.

    a[:, c] best matches b[:, c - k]; yaw = 2pi k / sectors wrapped to (-pi, pi] is the rotation
    taking scan b's frame onto scan a's (module doc).
    """
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    if a.shape != b.shape or a.ndim != 2:
        raise ValueError(f"scan contexts must have the same (rings, sectors) shape, got {a.shape} and {b.shape}")
    d, k = _sc_distances(_unit_columns(a), _unit_columns(b)[None])
    return float(d[0]), int(k[0]), _shift_yaw(int(k[0]), a.shape[1])


# -- retrieval -------------------------------------------------------------------------------------
def view_offsets(radii_m: Iterable[float] = (0.5, 1.0)) -> np.ndarray:
    """(A, 2) virtual viewpoints of the query augmentation: the origin plus 8 per radius (every
    45 deg, odd rings turned by 22.5 deg so that consecutive rings interleave)."""
    out = [np.zeros((1, 2))]
    for i, r in enumerate(radii_m):
        a = np.arange(8) * math.pi / 4 + (math.pi / 8 if i % 2 else 0.0)
        out.append(float(r) * np.stack([np.cos(a), np.sin(a)], axis=1))
    return np.concatenate(out)


class PlaceIndex:
    """Ring-key + Scan Context index of keyframes over the whole map (module doc).

    Descriptors depend on `points_base` only, so nothing changes when poses are optimised.
    Adding an id that is already stored replaces its descriptors. `augment_radii_m`: the query is
    also described from virtual viewpoints on these circles around it (`view_offsets`); () = off.
    """

    def __init__(self, rings: int = 20, sectors: int = 60, max_range_m: float = 10.0, n_candidates: int = 20,
                 augment_radii_m: Iterable[float] = (0.5, 1.0)):
        self.rings, self.sectors, self.max_range_m = int(rings), int(sectors), float(max_range_m)
        self.n_candidates = int(n_candidates)
        self.views = view_offsets(tuple(augment_radii_m))
        self._ids: list[int] = []
        self._row: dict[int, int] = {}
        self._keys = np.zeros((0, self.rings))
        self._key_sq = np.zeros(0)  # squared norms of the keys (1, or 0 for an empty scan)
        self._scs = np.zeros((0, self.rings, self.sectors), dtype=np.float32)  # unit columns
        self._n = 0

    def __len__(self) -> int:
        return self._n

    @property
    def ids(self) -> list[int]:
        return list(self._ids)

    def describe(self, points_base: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(ring key (rings,), scan context (rings, sectors)) of a scan with this index's settings."""
        xy = _xy(points_base)
        return (ring_key(xy, self.rings, self.max_range_m),
                scan_context(xy, self.rings, self.sectors, self.max_range_m))

    def add(self, keyframe_id: int, points_base: np.ndarray) -> None:
        """Describe and store a keyframe's scan (N, 2 or 3, base_link)."""
        self.add_descriptors(keyframe_id, *self.describe(points_base))

    def add_descriptors(self, keyframe_id: int, key: np.ndarray, sc: np.ndarray) -> None:
        """Store precomputed descriptors (from `describe`), e.g. when restoring a saved map."""
        key = np.asarray(key, dtype=float).reshape(self.rings)
        sc_u = _unit_columns(np.asarray(sc, dtype=float).reshape(self.rings, self.sectors)).astype(np.float32)
        keyframe_id = int(keyframe_id)
        row = self._row.get(keyframe_id)
        if row is None:
            row = self._n
            if row == len(self._keys):  # grow by doubling
                cap = max(64, 2 * len(self._keys))
                keys, key_sq = np.zeros((cap, self.rings)), np.zeros(cap)
                scs = np.zeros((cap, self.rings, self.sectors), dtype=np.float32)
                keys[:row], key_sq[:row], scs[:row] = self._keys[:row], self._key_sq[:row], self._scs[:row]
                self._keys, self._key_sq, self._scs = keys, key_sq, scs
            self._ids.append(keyframe_id)
            self._row[keyframe_id] = row
            self._n += 1
        self._keys[row] = key
        self._key_sq[row] = float(key @ key)
        self._scs[row] = sc_u

    def query(self, points_base: np.ndarray, exclude_ids: Iterable[int] = (), max_ring_key_distance: float = 0.6,
              top_k: int = 5, max_sc_distance: float | None = None) -> list[tuple[int, float, float]]:
        """[(keyframe_id, sc distance, yaw of T_keyframe_query)] best first (module doc).

        Distances are the minimum over the query's virtual viewpoints. `exclude_ids`: keyframes
        never returned (e.g. the recent ones); `max_sc_distance`: optionally drop worse matches
        (None keeps the top_k whatever their distance).
        """
        n = self._n
        if n == 0 or top_k <= 0:
            return []
        xy = _xy(points_base)
        occ = _view_contexts(xy, self.views, self.rings, self.sectors, self.max_range_m)  # (A, R, S)
        if self.sectors == _RING_KEY_SECTORS:  # ring_key's own binning: its key is the row mean
            keys = occ.mean(axis=2)
            norm = np.linalg.norm(keys, axis=1, keepdims=True)
            keys = np.divide(keys, norm, out=np.zeros_like(keys), where=norm > 0)
        else:
            keys = np.array([ring_key(xy - o, self.rings, self.max_range_m) for o in self.views])
        # ||k_i - q_a||^2 = |k_i|^2 + |q_a|^2 - 2 k_i.q_a, the products in row blocks small enough
        # to stay single-threaded in BLAS (its threads cost milliseconds on a busy 2-core machine)
        kq = np.empty((n, len(keys)))
        for i0 in range(0, n, _KEY_BLOCK):
            np.matmul(self._keys[i0:min(n, i0 + _KEY_BLOCK)], keys.T, out=kq[i0:i0 + _KEY_BLOCK])
        d2 = self._key_sq[:n, None] + (keys * keys).sum(axis=1)[None] - 2.0 * kq  # (n, A)
        d = np.sqrt(np.maximum(d2.min(axis=1), 0.0))
        ok = d <= max_ring_key_distance
        excl = [self._row[i] for i in {int(e) for e in exclude_ids} if i in self._row]
        ok[excl] = False
        rows = np.flatnonzero(ok)
        if rows.size == 0:
            return []
        m = min(self.n_candidates, rows.size)
        if rows.size > m:
            rows = rows[np.argpartition(d[rows], m - 1)[:m]]
        rows = rows[np.argsort(d[rows], kind="stable")]
        table = _sc_table(_unit_columns(occ), self._scs[rows].astype(float))  # (A, C, S)
        table = table.transpose(1, 0, 2).reshape(len(rows), -1)  # (C, A * S)
        best = np.argmin(table, axis=1)
        dist = table[np.arange(len(rows)), best]
        shift = (-(best % self.sectors)) % self.sectors  # table rows are T_query_keyframe shifts
        out = []
        for o in np.argsort(dist, kind="stable")[:top_k]:
            if max_sc_distance is not None and dist[o] > max_sc_distance:
                break
            out.append((self._ids[rows[o]], float(dist[o]), _shift_yaw(int(shift[o]), self.sectors)))
        return out


# -- correlative scan matching ---------------------------------------------------------------------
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
