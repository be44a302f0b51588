"""Object-map quality: a mapped scene graph's objects against the simulator's ground-truth objects.

A mapped object and a ground-truth object form a candidate pair when

- their labels are the same or synonyms: the mapped label (argmax of the vote distribution) is
  the ground-truth label or one of its synonyms, or both share a synonym group of the grounding
  lexicon (`mapg_robot.grounding.lexical`: tiers exact, lemma/plural, synonym; "chair" vs
  "office chair" or two confusable classes do not count), and
- their box centers are within `max_center_dist_m` (0.3 m) in 3D (`use_z=False`: in the floor
  plane) after the map has been put in the ground-truth frame with `T_gt_map`.

One-to-one matching is optimal (Hungarian, `scipy.optimize.linear_sum_assignment`): the most
pairs, then the smallest total center distance. From it: precision = matched / mapped,
recall = matched / ground truth, F1, median center error and median front-direction error
(degrees, pairs where both objects have a front). Label accuracy is measured separately on a
geometry-only matching (centers within the same distance, any label): the share of those
pairs whose labels are compatible, i.e. how often an object that is in the right place is also
called the right thing.

No I/O: callers pass ObjectNode sequences (`SceneGraph.objects.values()`,
`scenegraph.groundtruth.from_groundtruth(...)`) and the alignment (`alignment_to_reference`
fits it with evo from the two trajectories, as the aligned ATE does).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass

import numpy as np

from mapg_robot.errors import MapgError
from mapg_robot.scenegraph.model import ObjectNode

#: lexical tiers that count as "the same label or a synonym"
SAME_OR_SYNONYM = ("exact", "lemma", "synonym")
_INFEASIBLE = 1e9


@dataclass(frozen=True)
class ObjectMatch:
    """One matched pair; the error is in the ground-truth frame (m, deg)."""

    mapped_id: str
    gt_id: str
    mapped_label: str
    gt_label: str
    center_error_m: float
    front_error_deg: float | None  # None unless both objects have a front


@dataclass(frozen=True)
class ObjectMapQuality:
    """Precision/recall of the object map (see the module docstring for the matching rules)."""

    n_mapped: int
    n_gt: int
    n_matched: int
    precision: float | None  # None when nothing was mapped
    recall: float | None  # None when the ground truth has no objects
    f1: float | None
    median_center_error_m: float | None
    median_front_error_deg: float | None
    n_front_pairs: int
    label_accuracy: float | None  # over the geometry-only pairs
    n_geometric_pairs: int
    max_center_dist_m: float
    distance: str  # "xyz" (3D) or "xy"
    matches: tuple[ObjectMatch, ...] = ()

    def summary(self) -> dict:
        """The numbers without the per-pair list (JSON-ready)."""
        d = asdict(self)
        d.pop("matches")
        return d


def labels_compatible(mapped_label: str, gt_label: str, gt_synonyms: Sequence[str] = ()) -> bool:
    """Same label or a synonym (grounding lexicon tiers exact / lemma / synonym), either way round."""
    from mapg_robot.grounding.lexical import label_match

    if label_match(mapped_label, gt_label, tuple(gt_synonyms)).tier in SAME_OR_SYNONYM:
        return True
    return label_match(gt_label, mapped_label).tier in SAME_OR_SYNONYM


def _yaw_of(T: np.ndarray) -> float:
    return math.atan2(T[1, 0], T[0, 0])


def _angle_deg(a: float, b: float) -> float:
    """Unsigned difference of two headings in [0, 180] degrees."""
    return abs(math.degrees(math.atan2(math.sin(a - b), math.cos(a - b))))


def _assign(cost: np.ndarray) -> list[tuple[int, int]]:
    """Feasible (row, col) pairs of the optimal assignment; infeasible entries are _INFEASIBLE."""
    from scipy.optimize import linear_sum_assignment

    if cost.size == 0:
        return []
    rows, cols = linear_sum_assignment(cost)
    return [(int(r), int(c)) for r, c in zip(rows, cols) if cost[r, c] < _INFEASIBLE]


def _ratio(num: int, den: int) -> float | None:
    return num / den if den else None


def object_map_quality(mapped: Sequence[ObjectNode], gt: Sequence[ObjectNode], T_gt_map: np.ndarray | None = None,
                       max_center_dist_m: float = 0.3, use_z: bool = True) -> ObjectMapQuality:
    """Match `mapped` objects (in their map frame) to `gt` objects (ground-truth frame).

    `T_gt_map` (4, 4) takes map-frame points to the ground-truth frame (None = identity); its
    rotation about z is added to mapped yaws. `use_z` False measures center distance in x, y only."""
    if not max_center_dist_m > 0:
        raise MapgError(f"max_center_dist_m must be positive, got {max_center_dist_m}")
    T = np.eye(4) if T_gt_map is None else np.asarray(T_gt_map, dtype=float)
    if T.shape != (4, 4) or not np.all(np.isfinite(T)):
        raise MapgError("T_gt_map must be a finite 4x4 homogeneous transform")
    mapped, gt = list(mapped), list(gt)
    dims = 3 if use_z else 2
    c_map = np.array([T[:3, :3] @ o.center + T[:3, 3] for o in mapped]).reshape(-1, 3)
    c_gt = np.array([o.center for o in gt]).reshape(-1, 3)
    dist = np.linalg.norm(c_map[:, None, :dims] - c_gt[None, :, :dims], axis=2)  # (M, G)
    close = dist <= max_center_dist_m
    compat = np.zeros_like(close)
    for i, j in zip(*np.nonzero(close)):  # the lexicon only for pairs that are close enough
        compat[i, j] = labels_compatible(mapped[i].label, gt[j].label, gt[j].synonyms)

    yaw_off = _yaw_of(T)
    matches = []
    for i, j in _assign(np.where(close & compat, dist, _INFEASIBLE)):
        m, g = mapped[i], gt[j]
        front = _angle_deg(m.yaw + yaw_off, g.yaw) if (m.has_front and g.has_front) else None
        matches.append(ObjectMatch(m.id, g.id, m.label, g.label, float(dist[i, j]), front))
    geometric = _assign(np.where(close, dist, _INFEASIBLE))
    n = len(matches)
    p, r = _ratio(n, len(mapped)), _ratio(n, len(gt))
    f1 = 2 * p * r / (p + r) if p and r else (0.0 if p is not None and r is not None else None)
    fronts = [m.front_error_deg for m in matches if m.front_error_deg is not None]
    return ObjectMapQuality(
        n_mapped=len(mapped), n_gt=len(gt), n_matched=n, precision=p, recall=r, f1=f1,
        median_center_error_m=float(np.median([m.center_error_m for m in matches])) if matches else None,
        median_front_error_deg=float(np.median(fronts)) if fronts else None, n_front_pairs=len(fronts),
        label_accuracy=_ratio(sum(bool(compat[i, j]) for i, j in geometric), len(geometric)),
        n_geometric_pairs=len(geometric), max_center_dist_m=max_center_dist_m, distance="xyz" if use_z else "xy",
        matches=tuple(matches))


def alignment_to_reference(est_tum: np.ndarray, ref_tum: np.ndarray, max_dt_s: float = 0.05) -> np.ndarray:
    """(4, 4) T_ref_est: the SE(3) Umeyama fit (no scale, evo) of the estimated positions to the
    reference ones, associated by stamp within `max_dt_s` — the alignment of the aligned ATE.
    Rows are TUM (N, 8) `t x y z qx qy qz qw`."""
    from evo.core import sync

    from mapg_robot.eval.trajectory import _evo_traj

    try:
        ref, est = sync.associate_trajectories(_evo_traj(np.asarray(ref_tum, float)), _evo_traj(np.asarray(est_tum, float)),
                                               max_diff=max_dt_s)
    except Exception as exc:  # evo's SyncException carries its own text
        raise MapgError(f"the trajectories share no stamps within {max_dt_s} s ({exc})") from None
    if est.num_poses < 3:
        raise MapgError(f"only {est.num_poses} poses match in time; cannot align the map to the ground truth")
    r, t, _ = est.align(ref)
    out = np.eye(4)
    out[:3, :3], out[:3, 3] = r, t
    return out


def aligned_object_quality(mapped: Sequence[ObjectNode], est_tum: np.ndarray, gt: Sequence[ObjectNode],
                           ref_tum: np.ndarray, max_dt_s: float = 0.05, **kw) -> ObjectMapQuality:
    """`object_map_quality` after aligning the map with its trajectory `est_tum` to the reference
    trajectory `ref_tum` (the aligned ATE's transform); `kw` go to `object_map_quality`."""
    return object_map_quality(mapped, gt, alignment_to_reference(est_tum, ref_tum, max_dt_s), **kw)
