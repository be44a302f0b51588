"""Place recognition over the whole map for 2D laser keyframes: Scan Context retrieval (SE(2)).

Why: loop_closure.py only considers keyframes near the CURRENT estimate (a search radius that
grows with the path). After a long excursion the estimate can be off by more than that radius
(7 m after 17 min on a real building) and the revisit is never proposed. Everything here is
independent of the pose estimates: descriptors are computed from `points_base` alone (base_link,
z ignored), so they never need updating after a pose-graph optimisation, and the geometric check
only needs the two point sets.

Descriptor: 2D Scan Context (Kim & Kim, IROS 2018), `scan_context`.
- The plane around the base is cut into `rings` rings x `sectors` sectors out to `max_range_m`
  (ring = floor(r / max_range * rings), sector = floor((atan2(y, x) + pi) / 2pi * sectors), the
  same binning as `ring_key`; points at r >= max_range are dropped).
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

Retrieval: `PlaceIndex` holds, per keyframe id, the ring key (`ring_key`: per-ring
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

Verification: each place returned is checked geometrically by `correlative_match.correlative_match`
(branch-and-bound correlative scan matching with a score and an ambiguity; that module's doc).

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

import numpy as np

_RING_KEY_SECTORS = 60  # ring_key's binning (60 directions)
_KEY_BLOCK = 1024  # ring-key rows per matrix product in PlaceIndex.query


# -- ring key (rotation-invariant, loop_closure.py uses it too) ----------------------------------
def ring_key(points_base: np.ndarray, rings: int = 20, max_range_m: float = 10.0) -> np.ndarray:
    """(rings,) unit-normalised rotation-invariant place descriptor: per ring out to `max_range_m`, the share
    of 60 directions holding a point (loop_closure.py, candidate rule 3)."""
    xy = np.asarray(points_base, dtype=float)[:, :2]
    r = np.hypot(xy[:, 0], xy[:, 1])
    keep = r < max_range_m
    if not keep.any():
        return np.zeros(rings)
    ring = np.minimum((r[keep] / max_range_m * rings).astype(int), rings - 1)
    sector = ((np.arctan2(xy[keep, 1], xy[keep, 0]) + math.pi) / (2 * math.pi) * _RING_KEY_SECTORS).astype(int) % _RING_KEY_SECTORS
    occ = np.zeros((rings, _RING_KEY_SECTORS), dtype=bool)
    occ[ring, sector] = True
    key = occ.mean(axis=1)
    n = np.linalg.norm(key)
    return key / n if n > 0 else key


def sector_coverage(points_base: np.ndarray, sectors: int = _RING_KEY_SECTORS) -> float:
    """Share of the `sectors` directions around the base in which the scan has a point (1 = all round)."""
    xy = np.asarray(points_base, dtype=float)[:, :2]
    if len(xy) == 0:
        return 0.0
    s = ((np.arctan2(xy[:, 1], xy[:, 0]) + math.pi) / (2 * math.pi) * sectors).astype(int) % sectors
    return float(np.unique(s).size) / sectors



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
