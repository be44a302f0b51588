"""Which detection belongs to which object: label compatibility and 3D box overlap / Mahalanobis gating.

Labels: a small table of indoor classes, each a *group* of names that mean the same thing
("sofa", "couch", "settee"), plus groups a detector confuses ("chair" / "armchair") and
classes without a front. A name the table does not know is its own group, so any detector's
vocabulary works. Groups also relate by head noun: "office chair" is narrower than "chair",
"coffee table" than "table". Compatibility of two names:
  same group 1.0 (synonym_compat) > broader/narrower 0.7 > confusable 0.5 > unrelated 0.

Geometry: boxes are (center (3,), yaw, size (3,)) in `map`; IoU is the oriented footprint
overlap (convex clipping) times the height overlap.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping

import numpy as np
from scipy.optimize import linear_sum_assignment

from mapg_robot.config.mapping_maps import LabelTableConfig, ObjectFusionConfig
from mapg_robot.scenegraph.geometry import polygon_area, rect_corners_xy
from mapg_robot.scenegraph.validate import normalize_label

#: canonical -> names meaning the same object (indoor scenes; open-vocabulary detectors' usual words).
BUILTIN_SYNONYMS: dict[str, tuple[str, ...]] = {
    "sofa": ("couch", "settee", "3 seater sofa", "three seater sofa"),
    "l shaped sofa": ("sectional sofa", "corner sofa", "sectional"),
    "2 seater sofa": ("loveseat", "small sofa", "two seater sofa"),
    "armchair": ("easy chair", "lounge chair", "club chair", "recliner"),
    "chair": ("dining chair", "seat", "side chair"),
    "office chair": ("desk chair", "swivel chair", "computer chair"),
    "stool": ("footstool", "ottoman", "pouf"),
    "bar stool": ("counter stool", "high stool"),
    "table": ("side table", "end table"),
    "dining table": ("kitchen table", "dinner table"),
    "coffee table": ("low table", "cocktail table"),
    "desk": ("writing desk", "computer desk", "work desk", "office desk"),
    "bed": ("double bed", "queen bed", "king bed", "single bed"),
    "nightstand": ("bedside table", "night table", "bedside cabinet"),
    "wardrobe": ("closet", "armoire"),
    "dresser": ("chest of drawers", "drawers", "chest"),
    "cabinet": ("cupboard", "storage cabinet", "sideboard", "kitchen cabinet"),
    "bookshelf": ("bookcase", "book shelf"),
    "shelf": ("shelving unit", "open shelf", "rack", "shelves"),
    "fridge": ("refrigerator", "freezer", "fridge freezer"),
    "oven": ("stove", "cooker", "range", "cooktop"),
    "microwave": ("microwave oven",),
    "dishwasher": ("dish washer",),
    "washing machine": ("washer", "laundry machine", "clothes washer"),
    "sink": ("basin", "washbasin", "wash basin", "kitchen sink"),
    "counter": ("kitchen counter", "countertop", "worktop"),
    "kitchen island": ("island", "island counter"),
    "toilet": ("wc", "loo", "commode"),
    "bathtub": ("bath", "tub", "bath tub"),
    "shower": ("shower stall", "shower cabin"),
    "mirror": ("standing mirror", "looking glass", "wall mirror"),
    "tv": ("television", "tv screen", "flat screen", "tv monitor"),
    "monitor": ("computer monitor", "screen", "display"),
    "tv stand": ("tv cabinet", "media console", "tv bench", "tv unit"),
    "lamp": ("floor lamp", "standing lamp", "light"),
    "table lamp": ("bedside lamp", "desk lamp"),
    "plant": ("potted plant", "houseplant", "flower pot", "plant pot"),
    "trash can": ("bin", "garbage can", "waste basket", "trash bin", "wastebasket", "dustbin"),
    "bicycle": ("bike", "cycle"),
    "door": ("doorway", "door leaf"),
    "piano": ("upright piano", "keyboard"),
    "shoe rack": ("shoe cabinet", "shoe shelf"),
    "coat rack": ("coat stand", "hat stand"),
    "window": (),
    "picture": ("painting", "poster", "frame"),
}

BUILTIN_CONFUSABLE: tuple[tuple[str, ...], ...] = (
    ("sofa", "armchair", "2 seater sofa", "l shaped sofa", "bed"),
    ("chair", "armchair", "stool", "office chair", "bar stool"),
    ("table", "dining table", "coffee table", "desk", "kitchen island", "counter"),
    ("cabinet", "wardrobe", "dresser", "bookshelf", "shelf", "nightstand", "tv stand", "shoe rack"),
    ("fridge", "cabinet", "wardrobe"),
    ("oven", "dishwasher", "microwave", "washing machine"),
    ("sink", "toilet", "bathtub", "counter"),
    ("tv", "monitor", "mirror", "picture"),
    ("mirror", "door"),
    ("lamp", "table lamp", "coat rack", "plant", "vase"),
    ("plant", "trash can"),
    ("bicycle", "scooter"),
    ("piano", "cabinet", "dresser"),
)

#: Classes without a meaningful front: the fused yaw is only a box axis (design.md section 2).
BUILTIN_FRONTLESS: tuple[str, ...] = (
    "table", "dining table", "coffee table", "kitchen island", "stool", "bar stool", "plant", "lamp",
    "table lamp", "trash can", "coat rack", "vase", "ball", "bottle", "box", "bucket",
)


def head_noun(name: str) -> str:
    """Last word of a normalised name ("office chair" -> "chair")."""
    return name.rsplit(" ", 1)[-1]


class LabelTable:
    """Name -> group, group relations and compatibility. Names are normalised (lower case, single spaces)."""

    def __init__(self, cfg: LabelTableConfig | None = None):
        cfg = cfg or LabelTableConfig()
        syn: dict[str, set[str]] = {}
        conf: list[tuple[str, ...]] = []
        frontless: set[str] = set()
        if cfg.use_builtin:
            for k, v in BUILTIN_SYNONYMS.items():
                syn.setdefault(k, set()).update(v)
            conf += list(BUILTIN_CONFUSABLE)
            frontless |= set(BUILTIN_FRONTLESS)
        for k, v in cfg.synonyms.items():
            syn.setdefault(normalize_label(k), set()).update(normalize_label(n) for n in v)
        conf += [tuple(g) for g in cfg.confusable]
        frontless |= {normalize_label(n) for n in cfg.frontless}
        self._group: dict[str, str] = {}
        self.members: dict[str, list[str]] = {}
        for canon in syn:  # canonical names first, so a canonical name is never another group's synonym
            self._group[canon] = canon
        for canon, names in syn.items():
            self.members[canon] = [canon] + sorted(n for n in names if self._group.setdefault(n, canon) == canon
                                                   and n != canon)
        self._confusable: set[tuple[str, str]] = set()
        for g in conf:
            keys = [self.group(n) for n in g]
            self._confusable |= {(a, b) for a in keys for b in keys if a != b}
        self._frontless = {self.group(n) for n in frontless}
        self._broader: dict[str, set[str]] = {}

    def group(self, name: str) -> str:
        """The group (canonical name) of a label; an unknown label is its own group."""
        g = self._group.get(name)
        if g is None:
            n = normalize_label(name)
            g = self._group.get(n, n)
        return g

    def names(self, group: str) -> list[str]:
        """All names of a group, canonical first."""
        return list(self.members.get(group, [group]))

    def broader(self, group: str) -> set[str]:
        """Groups that name a broader class ("chair" for "office chair"): head nouns of the group's
        names that are a group's canonical name. A head noun that is only another group's synonym
        is no broader class: "dish washer" is no kind of "washer" (= washing machine)."""
        out = self._broader.get(group)
        if out is None:
            heads = {head_noun(n) for n in self.names(group) if " " in n}
            out = self._broader[group] = {h for h in heads if h != group and h in self.members}
        return out

    def frontless(self, group: str) -> bool:
        return group in self._frontless

    def compat(self, a: str, b: str, cfg: ObjectFusionConfig) -> float:
        """Compatibility in [0, 1] of two groups (see the module docstring)."""
        if a == b:
            return cfg.synonym_compat
        if b in self.broader(a) or a in self.broader(b):
            return cfg.broader_compat
        if (a, b) in self._confusable:
            return cfg.confusable_compat
        return 0.0


def label_compat(hyps: Iterable[tuple[str, float]], track_votes: Mapping[str, float], table: LabelTable,
                 cfg: ObjectFusionConfig) -> float:
    """Best compatibility of a detection's hypotheses with a track's strong label groups.

    A hypothesis counts with its score relative to the best one; a track group counts when it
    holds at least 20 % of the track's strongest vote."""
    hyps = [(table.group(h), s) for h, s in hyps]
    if not hyps or not track_votes:
        return 0.0
    top_s = max(s for _, s in hyps) or 1.0
    top_v = max(track_votes.values()) or 1.0
    best = 0.0
    for g, s in hyps:
        for tg, v in track_votes.items():
            if v >= 0.2 * top_v:
                best = max(best, table.compat(g, tg, cfg) * min(1.0, s / top_s + 0.25))
    return min(best, 1.0)


# ---------------------------------------------------------------- geometry
def _clip(subject: np.ndarray, clip: np.ndarray) -> np.ndarray:
    """Sutherland-Hodgman: the part of convex polygon `subject` inside convex CCW polygon `clip`.

    In plain floats (a handful of vertices: numpy's per-call cost would dominate); the same
    arithmetic, operation for operation, as on arrays."""
    out = [(float(x), float(y)) for x, y in np.asarray(subject, dtype=float).tolist()]
    poly = [(float(x), float(y)) for x, y in np.asarray(clip, dtype=float).tolist()]
    for i in range(len(poly)):
        if not out:
            break
        (ax, ay), (bx, by) = poly[i], poly[(i + 1) % len(poly)]
        ex, ey = bx - ax, by - ay
        side = [ex * (py - ay) - ey * (px - ax) for px, py in out]  # >= 0 inside (left of a->b)
        pts = []
        m = len(out)
        for j in range(m):
            (px, py), (qx, qy), sp, sq = out[j], out[(j + 1) % m], side[j], side[(j + 1) % m]
            if sp >= 0:
                pts.append((px, py))
            if (sp >= 0) != (sq >= 0):
                f = sp / (sp - sq)
                pts.append((px + (qx - px) * f, py + (qy - py) * f))
        out = pts
    return np.array(out, dtype=float) if out else np.zeros((0, 2))


def footprint_iou(c_a: np.ndarray, yaw_a: float, s_a: np.ndarray, c_b: np.ndarray, yaw_b: float,
                  s_b: np.ndarray) -> tuple[float, float]:
    """(intersection area m^2, IoU) of two oriented footprints."""
    A = rect_corners_xy(c_a[0], c_a[1], yaw_a, s_a[0], s_a[1])
    B = rect_corners_xy(c_b[0], c_b[1], yaw_b, s_b[0], s_b[1])
    inter_poly = _clip(A, B)
    inter = abs(polygon_area(inter_poly)) if len(inter_poly) >= 3 else 0.0
    union = s_a[0] * s_a[1] + s_b[0] * s_b[1] - inter
    return inter, (inter / union if union > 0 else 0.0)


def box_iou_3d(c_a: np.ndarray, yaw_a: float, s_a: np.ndarray, c_b: np.ndarray, yaw_b: float,
               s_b: np.ndarray) -> float:
    """IoU of two boxes that turn about +z only (footprint intersection x height overlap)."""
    r = 0.5 * (math.hypot(s_a[0], s_a[1]) + math.hypot(s_b[0], s_b[1]))
    if math.hypot(c_a[0] - c_b[0], c_a[1] - c_b[1]) >= r:
        return 0.0
    dz = min(c_a[2] + s_a[2] / 2, c_b[2] + s_b[2] / 2) - max(c_a[2] - s_a[2] / 2, c_b[2] - s_b[2] / 2)
    if dz <= 0:
        return 0.0
    inter_xy, _ = footprint_iou(c_a, yaw_a, s_a, c_b, yaw_b, s_b)
    inter = inter_xy * dz
    union = float(np.prod(s_a) + np.prod(s_b)) - inter
    return inter / union if union > 0 else 0.0


def upright_box(R_map_box: np.ndarray, size_xyz: np.ndarray) -> tuple[float, np.ndarray]:
    """(yaw, size) of a box stood upright in `map`, whatever the detector's axis convention.

    The box axis closest to map +z becomes z (its extent the height); the first remaining
    axis becomes x (the front when the detector knows one), its heading projected on the floor."""
    R = np.asarray(R_map_box, dtype=float)
    up = int(np.argmax(np.abs(R[2, :])))
    x_ax, y_ax = (a for a in range(3) if a != up)
    yaw = math.atan2(R[1, x_ax], R[0, x_ax])
    return yaw, np.asarray(size_xyz, dtype=float)[[x_ax, y_ax, up]]


def mahalanobis2(d: np.ndarray, cov: np.ndarray) -> float:
    """d^T cov^-1 d for a (3,) difference and a (3, 3) covariance."""
    try:
        return float(d @ np.linalg.solve(cov, d))
    except np.linalg.LinAlgError:
        return math.inf


def assign(cost: np.ndarray, gated: np.ndarray) -> list[tuple[int, int]]:
    """Optimal (row, col) pairs among allowed entries (`gated` True) of a (N, M) cost matrix."""
    if cost.size == 0 or not gated.any():
        return []
    big = 1e9
    rows, cols = linear_sum_assignment(np.where(gated, cost, big))
    return [(int(r), int(c)) for r, c in zip(rows, cols) if gated[r, c]]
