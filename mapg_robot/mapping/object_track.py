"""One fused object track: its observations and fused state (Obs, Track), and the per-track statistics
ObjectFusion (mapping/objects.py) fuses them with: a Huber-weighted center, box axes modulo 90 degrees
with weighted-median aligned sizes and front votes, label and colour vote sums (see objects.py's docstring)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

HALF_PI = 0.5 * math.pi


@dataclass
class Obs:
    keyframe_id: int
    T_kf_box: np.ndarray  # (4, 4) box pose in the keyframe frame
    size: np.ndarray  # (3,) along the box axes
    hyps: list[tuple[str, str, float]]  # (group, normalised name, score), best first
    cov_kf: np.ndarray  # (3, 3) center covariance in the keyframe frame
    stamp_ns: int
    colour: str | None = None  # colour name seen in the camera image (colour.py), if any
    view_kf: np.ndarray | None = None  # (3,) where the camera was, in the keyframe frame (the room it was seen from)
    # T_map_box at keyframe pose version `_ver` (ObjectFusion._kf_ver): fusion reuses it until the keyframe moves
    _T_map: np.ndarray | None = field(default=None, repr=False, compare=False)
    _ver: int = field(default=-1, repr=False, compare=False)
    # its scene-graph ObservationRef for (object yaw, keyframe pose version): snapshots reuse it until either changes
    _ref: tuple | None = field(default=None, repr=False, compare=False)

    @property
    def score(self) -> float:
        return self.hyps[0][2]


@dataclass(eq=False)
class Track:
    obs: list[Obs] = field(default_factory=list)
    seen: int = 0  # observations ever fused (obs keeps at most max_observations_per_object of them)
    misses: int = 0  # exposures that should have seen it and did not (camera_view.CameraView)
    first_ns: int = 2 ** 63 - 1
    last_ns: int = 0
    node_id: str | None = None
    stamps: set[int] = field(default_factory=set)
    # fused state in `map`, from ObjectFusion._fuse
    center: np.ndarray = field(default_factory=lambda: np.zeros(3))
    cov: np.ndarray = field(default_factory=lambda: np.eye(3))
    axis_yaw: float = 0.0  # box axis, modulo 90 degrees
    size: np.ndarray = field(default_factory=lambda: np.ones(3))  # along axis_yaw, axis_yaw + 90 deg, z
    bins: np.ndarray = field(default_factory=lambda: np.zeros(4))  # detector front votes per quarter turn
    votes: dict[str, float] = field(default_factory=dict)  # group -> summed score
    names: dict[str, dict[str, float]] = field(default_factory=dict)  # group -> name -> summed score
    colours: dict[str, float] = field(default_factory=dict)  # colour name -> summed score
    # ObjectFusion._fuse's per-observation rows (map box, covariance and its inverse, score, size) of the
    # observations `_c_obs` at keyframe pose versions `_c_ver`, extended while obs only grows
    _c_obs: list[Obs] = field(default_factory=list, repr=False)
    _c_ver: list[int] = field(default_factory=list, repr=False)
    _c_rows: tuple[np.ndarray, ...] | None = field(default=None, repr=False)
    _c_voted: list[Obs] = field(default_factory=list, repr=False)  # the observations in votes/names/colours


def wrap(a: np.ndarray | float) -> np.ndarray | float:
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


def wmedian_columns(x: np.ndarray, w: np.ndarray) -> np.ndarray:
    """(m,) weighted median of each column of x (n, m) with weights w (n,) >= 0, in one pass: the
    first value, in sorted order, at which the cumulative weight reaches half the total."""
    o = np.argsort(x, axis=0)
    c = np.cumsum(w[o], axis=0)
    i = np.count_nonzero(c < 0.5 * c[-1], axis=0)  # searchsorted (left) in each non-decreasing column
    return x[o[i, np.arange(x.shape[1])], np.arange(x.shape[1])]


def fuse_center(c: np.ndarray, covs: np.ndarray, icovs: np.ndarray, s: np.ndarray, huber_k: float,
                sigma_floor_m: float) -> tuple[np.ndarray, np.ndarray]:
    """(center (3,), covariance (3, 3)) of observed centers c (n, 3) with covariances covs, their
    inverses icovs and scores s: Huber IRLS on score / sigma^2 weights, covariance floored."""
    w0 = s / np.maximum(np.trace(covs, axis1=1, axis2=2) / 3.0, 1e-8)
    w = w0.copy()
    center = (w[:, None] * c).sum(0) / w.sum()
    for _ in range(3):
        dc = c - center
        r = np.sqrt(np.einsum("ni,nij,nj->n", dc, icovs, dc))
        w = w0 * np.minimum(1.0, huber_k / np.maximum(r, 1e-9))
        center = (w[:, None] * c).sum(0) / w.sum()
    info = (s[:, None, None] * icovs).sum(0) / max(s.mean(), 1e-9)
    return center, np.linalg.inv(info) + np.eye(3) * sigma_floor_m ** 2


def fuse_axes(yaw: np.ndarray, s: np.ndarray, sizes: np.ndarray,
              yaw_outlier_deg: float) -> tuple[float, np.ndarray, np.ndarray]:
    """(axis_yaw, size (3,), front votes per quarter turn (4,)) of observed box yaws (n,), scores
    and sizes (n, 3): box axes modulo 90 degrees, quarter turns, aligned sizes."""
    axis = math.atan2((s * np.sin(4 * yaw)).sum(), (s * np.cos(4 * yaw)).sum()) / 4.0
    k = np.round(wrap(yaw - axis) / HALF_PI).astype(int)
    resid = np.abs(wrap(yaw - axis - k * HALF_PI))
    wy = s * np.where(resid <= math.radians(yaw_outlier_deg), 1.0, 0.1)
    axis += float(np.sum(wy * wrap(yaw - axis - k * HALF_PI)) / wy.sum())  # refine on inliers
    k = np.round(wrap(yaw - axis) / HALF_PI).astype(int) % 4
    aligned = np.where((k % 2 == 1)[:, None], sizes[:, [1, 0, 2]], sizes)
    return float(wrap(axis)), wmedian_columns(aligned, s), np.bincount(k, weights=wy, minlength=4)


def tally_votes(tr: Track) -> None:
    """Label and colour score sums of a track, in observation order; while obs only grows the sums
    go on from the last ones."""
    n = len(tr._c_voted)
    if n <= len(tr.obs) and all(a is b for a, b in zip(tr._c_voted, tr.obs)):
        new, votes, colours = tr.obs[n:], dict(tr.votes), dict(tr.colours)
        names = {g: dict(v) for g, v in tr.names.items()}
    else:
        new, votes, names, colours = tr.obs, {}, {}, {}
    for o in new:
        if o.colour is not None:
            colours[o.colour] = colours.get(o.colour, 0.0) + o.score
        for g, name, score in o.hyps:
            votes[g] = votes.get(g, 0.0) + score
            names.setdefault(g, {})[name] = names.get(g, {}).get(name, 0.0) + score
    tr.votes, tr.names, tr.colours = votes, names, colours
    tr._c_voted = list(tr.obs)
