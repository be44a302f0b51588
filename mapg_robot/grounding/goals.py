"""Goal selection from a goal density: peak, top-k waypoints, a reachable base pose, object ranking.

- peak: the arg-max cell, refined below the cell size by quadratic fits of the exact
  log-likelihood on shrinking stencils (kept when the refined point stays in a free cell).
- top_k: greedy non-maximum suppression, samples at least `separation` apart.
- nav_pose: the goal projected to the floor, moved to the nearest cell centre that keeps the
  clearance the planner requires (footprint + inflation + check margin, measured with the
  planner's clearance convention) and that is connected to the robot's cell, in line of sight
  of the goal;
  heading toward the goal (or toward the anchor when the pose is the goal itself).
- rank_objects: objects by the density mass of the cells they are the nearest object to (3D, within
  a margin), times the chance that they are not an anchor (object-to-object).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from mapg_robot.config.motion import PlannerConfig
from mapg_robot.grounding.density import GoalDensity
from mapg_robot.grounding.freespace import FreeSpace
from mapg_robot.grounding.kernels import AnchorGeom, box_surface_distance
from mapg_robot.grounding.sight import first_in_sight
from mapg_robot.gridops import label8
from mapg_robot.scenegraph.model import SceneGraph

#: Heading falls back to the anchor when the pose is closer than this to the goal (m).
SAME_POINT_M = 0.05
_STENCIL = np.array([(u, v) for v in (-1, 0, 1) for u in (-1, 0, 1)], dtype=float)
_DESIGN = np.column_stack([np.ones(9), _STENCIL[:, 0], _STENCIL[:, 1], _STENCIL[:, 0] ** 2, _STENCIL[:, 1] ** 2,
                           _STENCIL[:, 0] * _STENCIL[:, 1]])
_PINV = np.linalg.pinv(_DESIGN)


@dataclass
class Goal:
    xyz: np.ndarray  # (3,) map
    log_density: float  # log cell probability at the goal's cell
    score: float  # density relative to the peak, in (0, 1]
    mass: float  # probability mass around it (within the top-k separation) when picked
    cell: tuple[int, int]

    def as_list(self) -> list[float]:
        return [round(float(v), 4) for v in self.xyz] + [round(self.score, 6)]


@dataclass
class NavPose:
    x: float
    y: float
    yaw: float
    reachable: bool  # a free, connected cell with the footprint's clearance was found
    clearance: float  # m from the pose to the nearest non-free cell's edge (motion.costmap convention)
    distance_to_goal: float  # horizontal, m
    connected_to_robot: bool | None  # None without a robot pose
    note: str = ""

    def as_list(self) -> list[float]:
        return [round(self.x, 4), round(self.y, 4), round(self.yaw, 6)]


@dataclass
class ObjectScore:
    id: str
    label: str
    center: np.ndarray
    score: float  # share of the density's mass near the object
    peak_log: float  # best log-likelihood near the object

    def to_json(self) -> dict:
        return {"id": self.id, "label": self.label, "center": [round(float(v), 4) for v in self.center],
                "score": round(self.score, 6)}


def _quad_offset(vals: np.ndarray) -> np.ndarray | None:
    """Sub-cell offset (u, v) in cells of the maximum of a quadratic fitted to a 3x3 stencil."""
    a = _PINV @ vals
    a3, a4, a5 = a[3:6].tolist()
    H = np.array([[2 * a3, a5], [a5, 2 * a4]])
    if _det(H) <= 0 or H[0, 0] >= 0:
        return None
    return -_solve(H, a[1:3])  # H is not singular here (det > 0)


try:  # np.linalg.det / solve's own LAPACK gufuncs without their wrappers' checks (a 2x2 float64 H,
    # ~7 calls per refined peak, the wrappers were ~2/3 of their time): the very same routines and values
    from numpy.linalg import _umath_linalg

    def _det(h: np.ndarray) -> float:
        return _umath_linalg.det(h, signature="d->d")

    def _solve(h: np.ndarray, b: np.ndarray) -> np.ndarray:
        return _umath_linalg.solve1(h, b, signature="dd->d")
except (ImportError, AttributeError):  # another numpy layout: the public functions
    _det, _solve = np.linalg.det, np.linalg.solve


def _refine(d: GoalDensity, xy: np.ndarray) -> np.ndarray:
    """Sub-cell maximum near xy: quadratic fits of the exact log-likelihood on shrinking stencils."""
    memo = getattr(d.evaluate, "refined", None)  # the same start twice (peak, likelihood peak): once
    key = (float(xy[0]), float(xy[1]))
    if memo is not None and key in memo:
        return memo[key].copy()
    step = d.resolution
    near = getattr(d.evaluate, "near", None)  # the candidates that matter around xy (point_eval.py)
    evaluate = near(xy) if near is not None else d.evaluate
    for _ in range(10):
        vals = evaluate(xy + step * _STENCIL)
        off = _quad_offset(vals) if np.isfinite(vals).all() else None
        if off is None:
            break
        u, v = abs(float(off[0])), abs(float(off[1]))
        big = max(u, v) if u == u and v == v else math.nan  # np.max(np.abs(off)), in Python floats
        xy = xy + step * (off / big if big > 1.0 else off)  # at most one stencil step per fit
        if big <= 1.0:
            step *= 0.25
        if step < 1e-5:
            break
    if memo is not None:
        memo[key] = np.array(xy, float)
    return xy


def peak(d: GoalDensity, refine: bool = True) -> Goal | None:
    """The density's maximum; None when the density is empty (no free cell satisfies the clauses)."""
    if d.empty:
        return None
    idx = int(np.argmax(d.log_density))
    r, c = divmod(idx, d.shape[1])
    x, y = d.cell_center(r, c)
    h, w = d.shape
    if refine and d.evaluate is not None:  # exact log-likelihood on shrinking stencils
        xy = _refine(d, np.array([x, y]))
        rr, cc = d.cell_index(*xy)
        # keep it when it stays in a feasible cell next to the arg-max (a peak pressed against an
        # obstacle keeps the free cell's center)
        if 0 <= rr < h and 0 <= cc < w and d.feasible[rr, cc] and np.isfinite(d.log_density[rr, cc]) \
                and np.hypot(*(xy - (x, y))) <= 2.5 * d.resolution:
            x, y = float(xy[0]), float(xy[1])
    elif refine and 0 < r < h - 1 and 0 < c < w - 1:
        blk = d.log_density[r - 1:r + 2, c - 1:c + 2]
        off = _quad_offset(blk.ravel().astype(float)) if np.isfinite(blk).all() else None
        if off is not None and np.all(np.abs(off) <= 1.0):
            x, y = x + d.resolution * float(off[0]), y + d.resolution * float(off[1])
    return Goal(np.array([x, y, float(d.z[r, c])]), float(d.log_density[r, c]), 1.0, float("nan"), (r, c))


def likelihood_peak(d: GoalDensity) -> Goal | None:
    """The maximum of the composed likelihood before the free-space mask: the point a question
    describes ("what is 0.8 m left of the dishwasher" may lie inside the sink), refined like `peak`."""
    if not np.isfinite(d.log_likelihood).any():
        return None
    r, c = divmod(int(np.argmax(d.log_likelihood)), d.shape[1])
    xy = np.array(d.cell_center(r, c))
    if d.evaluate is not None:
        ref = _refine(d, xy)
        if np.hypot(*(ref - xy)) <= 2.5 * d.resolution:
            xy = ref
    return Goal(np.array([xy[0], xy[1], float(d.z[r, c])]), float(d.log_likelihood[r, c]), 1.0, float("nan"), (r, c))


def top_k(d: GoalDensity, k: int = 5, separation: float = 0.5, refine_first: bool = True) -> list[Goal]:
    """Up to k samples at least `separation` apart, best first: the (refined) peak, then greedy
    non-maximum suppression over cells (each pick clears a disc of that radius around itself)."""
    if d.empty or k <= 0:
        return []
    work = d.log_density.copy()
    best = float(np.max(work))
    prob = d.probability if d.probability is not None else np.exp(d.log_density)
    h, w = d.shape
    xs, ys = d.xs, d.ys
    n = int(math.ceil(separation / d.resolution)) + 1
    out: list[Goal] = []
    first = peak(d, refine=refine_first)
    for i in range(k):
        if i == 0 and first is not None:
            r, c = first.cell
            px, py = float(first.xyz[0]), float(first.xyz[1])
        else:
            idx = int(np.argmax(work))
            r, c = divmod(idx, w)
            if not math.isfinite(work[r, c]):
                break
            px, py = d.cell_center(r, c)
        r0, r1, c0, c1 = max(r - n, 0), min(r + n + 1, h), max(c - n, 0), min(c + n + 1, w)
        disk = (xs[None, c0:c1] - px) ** 2 + (ys[r0:r1, None] - py) ** 2 < separation ** 2
        disk[r - r0, c - c0] = True
        sub = work[r0:r1, c0:c1]
        mass = float(prob[r0:r1, c0:c1][disk & np.isfinite(sub)].sum())
        out.append(Goal(np.array([px, py, float(d.z[r, c])]), float(d.log_density[r, c]),
                        math.exp(float(d.log_density[r, c]) - best), mass, (r, c)))
        sub[disk] = -math.inf
    return out


def _seed_label(fs: FreeSpace, labels: np.ndarray, xy: np.ndarray, search_m: float) -> int:
    """Component label of the robot's cell; a robot slightly too close to an obstacle snaps to the
    nearest footprint-valid cell within `search_m` that is in the same free-space region."""
    r, c = fs.cell_of(*xy)
    if not fs.in_grid(r, c):
        return 0
    lab = fs.passable_costmap().label_of(float(xy[0]), float(xy[1]), search_m)  # the planner's own start label
    if lab > 0:
        return lab
    if "free_labels" not in fs._cache:
        fs._cache["free_labels"] = label8(fs.free if fs.passable is None else fs.passable)
    free_lab = fs._cache["free_labels"]
    if free_lab[r, c] == 0:
        return 0
    n = int(math.ceil(search_m / fs.resolution))
    r0, r1, c0, c1 = max(r - n, 0), min(r + n + 1, fs.shape[0]), max(c - n, 0), min(c + n + 1, fs.shape[1])
    blk = labels[r0:r1, c0:c1]
    ok = (blk > 0) & (free_lab[r0:r1, c0:c1] == free_lab[r, c])
    rr, cc = np.nonzero(ok)
    if rr.size == 0:
        return 0
    k = int(np.argmin((rr + r0 - r) ** 2 + (cc + c0 - c) ** 2))
    if (rr[k] + r0 - r) ** 2 + (cc[k] + c0 - c) ** 2 > n * n:
        return 0
    return int(blk[rr[k], cc[k]])


def narrow_gain_m(cfg: PlannerConfig, resolution: float) -> float:
    """How much nearer the goal (m) a nav pose at the narrow margin must be than the full margin's to be
    taken: more than standing closer to the same obstacle gives (twice the margins' difference + a cell)."""
    return 2.0 * max(0.0, cfg.inflation_m - cfg.narrow_inflation_m) + resolution


def nav_pose(goal_xyz: Sequence[float], fs: FreeSpace, radius: float = 0.44,
             robot_pose: Sequence[float] | None = None, face_xy: Sequence[float] | None = None,
             max_candidates: int = 256, planner_cfg: PlannerConfig | None = None) -> NavPose:
    """A pose for the base near the goal (see module docstring); reachable=False when none exists.

    `radius` is the base footprint radius (m); the pose keeps the clearance the planner requires
    (`motion.costmap.required_clearance_m`: footprint + `planner_cfg.inflation_m` + its check
    margin, default PlannerConfig), measured the planner's way, so it plans without snapping.
    Where that clearance finds no pose, or only one in another place, the planner's narrow-passage
    margin (`PlannerConfig.narrowed`) is asked too: its pose is taken when it is reachable and nearer
    the goal by more than `narrow_gain_m`, i.e. when a narrow passage leads there and the wide ways do not."""
    cfg = planner_cfg or PlannerConfig()
    wide = _nav_pose_at(goal_xyz, fs, radius, robot_pose, face_xy, max_candidates, cfg)
    tight_cfg, gain = cfg.narrowed(), narrow_gain_m(cfg, fs.resolution)
    if tight_cfg is None or (wide.reachable and wide.distance_to_goal <= gain):
        return wide
    tight = _nav_pose_at(goal_xyz, fs, radius, robot_pose, face_xy, max_candidates, tight_cfg)
    if tight.reachable and (not wide.reachable or wide.distance_to_goal - tight.distance_to_goal > gain):
        lead = f"through a narrow passage (footprint + {tight_cfg.inflation_m:.2f} m)"
        tight.note = f"{lead}; {tight.note}" if tight.note else lead
        return tight
    return wide


def _nav_pose_at(goal_xyz: Sequence[float], fs: FreeSpace, radius: float, robot_pose: Sequence[float] | None,
                 face_xy: Sequence[float] | None, max_candidates: int, planner_cfg: PlannerConfig) -> NavPose:
    """`nav_pose` with the clearance of this one planner config."""
    g = np.asarray(goal_xyz[:2], dtype=float)
    face = None if face_xy is None else np.asarray(face_xy[:2], dtype=float)
    need = fs.required_clearance(radius, planner_cfg)
    labels, _ = fs.components(radius, planner_cfg)
    cm = fs.costmap()
    connected: bool | None = None
    if robot_pose is not None:
        lab = _seed_label(fs, labels, np.asarray(robot_pose[:2], float), need)
        allowed_key = ("allowed", round(need, 9), lab)
        connected = lab > 0
    else:
        allowed_key = ("allowed", round(need, 9), -1)
    if allowed_key not in fs._cache:
        mask = (labels == allowed_key[2]) if allowed_key[2] > 0 else (labels > 0 if allowed_key[2] < 0 else None)
        # reachable through passable space, and standing clear of the object boxes too
        fs._cache[allowed_key] = None if mask is None else np.nonzero(mask & (cm.clearance_grid >= need))
    cells = fs._cache[allowed_key]

    def heading(px: float, py: float) -> float:
        for target in (g, face):
            if target is not None and np.hypot(target[0] - px, target[1] - py) > SAME_POINT_M:
                return math.atan2(target[1] - py, target[0] - px)
        return float(robot_pose[2]) if robot_pose is not None and len(robot_pose) > 2 else 0.0

    if cells is None or cells[0].size == 0:
        why = "the robot's cell is not in free space" if robot_pose is not None else "no cell fits the footprint"
        return NavPose(float(g[0]), float(g[1]), heading(*g), False, 0.0, 0.0, connected, why)
    cl = float(cm.clearance(g[None, :])[0])
    lab_g = fs.passable_costmap().label_of(float(g[0]), float(g[1]), need) if cl >= need else 0
    if lab_g > 0 and (allowed_key[2] < 0 or lab_g == allowed_key[2]):
        return NavPose(float(g[0]), float(g[1]), heading(*g), True, cl, 0.0, connected)
    rows, cols = cells
    centers_key = (*allowed_key, "centers")  # the allowed cells' centers, kept with them
    if centers_key not in fs._cache:
        fs._cache[centers_key] = (fs.origin[0] + (cols + 0.5) * fs.resolution,
                                  fs.origin[1] + (rows + 0.5) * fs.resolution)
    xs, ys = fs._cache[centers_key]
    d2 = (xs - g[0]) ** 2 + (ys - g[1]) ** 2
    m = min(max_candidates, d2.size)
    near = np.argpartition(d2, m - 1)[:m] if d2.size > m else np.arange(d2.size)
    near = near[np.argsort(d2[near])]
    pick, note = int(near[0]), "no line of sight from any candidate; nearest used"
    seen = first_in_sight(fs, np.column_stack([xs[near], ys[near]]), g)
    if seen is not None:
        pick, note = int(near[seen]), ""
    px, py = float(xs[pick]), float(ys[pick])
    return NavPose(px, py, heading(px, py), True, float(fs.clearance()[rows[pick], cols[pick]]),
                   float(math.sqrt(d2[pick])), connected, note)


def anchor_posteriors(d: GoalDensity) -> dict[str, float]:
    """Per object: the largest posterior with which it is an anchor (or second referent) of a clause."""
    out: dict[str, float] = {}
    for rep in d.clauses:
        for c in rep.candidates:
            p = float(c.get("posterior", 1.0))
            for key in ("anchor_id", "anchor2_id"):
                if c.get(key):
                    out[c[key]] = max(out.get(c[key], 0.0), p)
    for aid in d.anchors:  # an anchor the report does not list (it always does) is taken as certain
        out.setdefault(aid, 1.0)
    return out


def rank_objects(d: GoalDensity, graph: SceneGraph, margin: float = 0.25, exclude: Iterable[str] | None = None,
                 candidates: Iterable[str] | None = None, top: int = 2,
                 weights: Mapping[str, float] | None = None) -> list[ObjectScore]:
    """Objects ranked by P(the described point is at the object) (object-to-object queries).

    Each window cell x, at its goal height z(x), belongs to the object whose box is nearest to
    (x, z) in 3D, within `margin` metres (ties share the cell); an object's score is the
    (unmasked) density mass of its cells times the probability that it is not one of the
    clauses' anchors (1 - its anchor posterior): "what is 2 m left of the closet" is not the
    closet, nor a toilet that the belief over "closet" gave 6 %. Mass, not footprint area,
    decides: a large bed next to the peak does not take the cells nearer to a small chair.
    The object whose cells hold the likelihood peak comes first (the object at the most likely
    point, unless it is more likely an anchor than not), the others follow by score. `exclude`
    drops objects outright; `candidates` restricts the objects (and the competition for cells) to
    these ids plus the anchors; `weights` (id -> p, e.g. the belief over "which chair") multiply
    the scores."""
    hard = set(exclude or ())
    anchor_p = anchor_posteriors(d)
    ids = list(graph.objects) if candidates is None else \
        list(dict.fromkeys([i for i in candidates if i in graph.objects] + [i for i in anchor_p if i in graph.objects]))
    prob = np.exp(d.log_likelihood)
    xs, ys = d.xs, d.ys
    wx0, wx1, wy0, wy1 = d.extent
    best = np.full(d.shape, np.inf)
    blocks = []
    for oid in ids:
        if oid in hard:
            continue
        a = AnchorGeom.from_object(graph.objects[oid])
        x0, x1, y0, y1 = a.bounds_xy()
        if x1 + margin < wx0 or x0 - margin > wx1 or y1 + margin < wy0 or y0 - margin > wy1:
            continue
        c0, c1 = np.searchsorted(xs, [x0 - margin, x1 + margin])
        r0, r1 = np.searchsorted(ys, [y0 - margin, y1 + margin])
        if c1 <= c0 or r1 <= r0:
            continue
        z = d.z[r0:r1, c0:c1]
        dz = np.maximum(np.maximum(a.z_min - z, z - a.z_max), 0.0)
        dist = np.hypot(box_surface_distance(xs[None, c0:c1], ys[r0:r1, None], a), dz)
        dist[dist > margin] = np.inf
        if not np.isfinite(dist).any():
            continue
        view = best[r0:r1, c0:c1]
        np.minimum(view, dist, out=view)
        blocks.append((oid, a, (slice(r0, r1), slice(c0, c1)), dist))
    owners = np.zeros(d.shape, np.int32)
    mine = [(b, np.isfinite(b[3]) & (b[3] <= best[b[2]] + 1e-9)) for b in blocks]
    for (_, _, sl, _), own in mine:
        owners[sl] += own
    out: list[ObjectScore] = []
    for (oid, a, sl, _), own in mine:
        keep = (1.0 - anchor_p.get(oid, 0.0)) * (1.0 if weights is None else float(weights.get(oid, 0.0)))
        mass = float((prob[sl][own] / owners[sl][own]).sum()) * keep
        if mass <= 0:
            continue
        out.append(ObjectScore(oid, a.label, a.center.copy(), mass, float(d.log_likelihood[sl][own].max())))
    out.sort(key=lambda o: -o.score)
    # the answer is the object at the most likely point when one is there (and is no sure anchor):
    # with a wide density (kappa 8 spreads "3 m left of" over +-1 m) a large object along the arc can
    # hold more mass than the small one at the peak; the others follow by mass
    top_log = float(np.max(d.log_likelihood))
    at_peak = [o for o in out if o.peak_log >= top_log - 1e-6 and anchor_p.get(o.id, 0.0) < 0.5]
    if at_peak:
        first = max(at_peak, key=lambda o: o.score)
        out = [first] + [o for o in out if o is not first]
    return out[:top] if top else out


@dataclass
class GoalSelection:
    goal: Goal | None  # the refined peak (None: empty density)
    waypoints: list[Goal]  # top-k, the peak first
    nav: NavPose | None  # None without a goal


def select_goals(d: GoalDensity, fs: FreeSpace | None, k: int = 5, separation: float = 0.5,
                 radius: float = 0.44, robot_pose: Sequence[float] | None = None,
                 planner_cfg: PlannerConfig | None = None) -> GoalSelection:
    """Peak, top-k waypoints and the base pose, facing the goal (or the primary anchor)."""
    ks = top_k(d, k, separation)
    if not ks:
        return GoalSelection(None, [], None)
    goal = ks[0]
    face = d.anchors[d.primary_anchor].xy if d.primary_anchor in d.anchors else None
    if fs is None:
        yaw = math.atan2(face[1] - goal.xyz[1], face[0] - goal.xyz[0]) if face is not None else 0.0
        nav = NavPose(float(goal.xyz[0]), float(goal.xyz[1]), yaw, False, 0.0, 0.0, None, "no free-space map")
    else:
        nav = nav_pose(goal.xyz, fs, radius, robot_pose, face, planner_cfg=planner_cfg)
    return GoalSelection(goal, ks, nav)
