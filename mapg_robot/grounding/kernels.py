"""The Spatial Agent's analytic kernels: pure log-likelihood functions of points.

Points are given as coordinate arrays `x, y` (and `z` where it matters) that broadcast
against each other: (N,) arrays for point sets, or `x = xs[None, :]`, `y = ys[:, None]`
for a grid (the result is then (H, W)). Every kernel returns an unnormalised
log-likelihood, 0 at its best point (farthest_from: growing with distance); normalisation
happens on the grid, in density.py. `KernelSpec` / `build_spec` turn one clause and one
anchor candidate into these kernels with their parameters (κ, θ0, φ0, d0, σm).

MAPG (paper, Methodology 3): the directional kernel is a von Mises-Fisher density
  P_dir(x) ∝ exp(κ (R_o m(θ0, φ0))ᵀ (x − t_o)/‖x − t_o‖)
and the metric kernel a radial Gaussian ℓ_met(x) = −(‖x − t_o‖ − d0)² / (2σm²).
Here `vmf` returns κ (cos − 1) (the same up to a constant) and `metric` ℓ_met.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from mapg_robot.config.spatial import SpatialConfig
from mapg_robot.gridops import distance_to_nearest
from mapg_robot.grounding import frames as F
from mapg_robot.grounding.anchor_fields import FIELDS
from mapg_robot.grounding.box_geom import (beyond_along_ray, box_inside, box_surface_distance,  # noqa: F401  (re-exported)
                                           maximum_const, radial_distance)
from mapg_robot.grounding.frames import AnchorGeom, FrameChoice  # noqa: F401  (re-exported)
from mapg_robot.grounding.raster import polygon_cells
from mapg_robot.scenegraph import geometry as geo

NEG_INF = -np.inf
_EPS = 1e-9


# ---------------------------------------------------------------- the paper's two kernels
def vmf(x: np.ndarray, y: np.ndarray, z: np.ndarray | float, origin: np.ndarray, mean_dir: np.ndarray,
        kappa: float) -> np.ndarray:
    """vMF directional log-likelihood κ (μᵀ (x − t)/‖x − t‖ − 1); μ = R_o m(θ0, φ0) in map (3,).

    Points at the origin itself (no direction) get the mean value −κ."""
    dx, dy = x - float(origin[0]), y - float(origin[1])
    dz = z - float(origin[2]) if np.ndim(z) else float(z) - float(origin[2])
    r = np.sqrt(dx * dx + dy * dy + dz * dz)
    dot = float(mean_dir[0]) * dx + float(mean_dir[1]) * dy + float(mean_dir[2]) * dz
    return float(kappa) * (dot / np.maximum(r, _EPS) - 1.0)  # dot = 0 where r = 0


def vmf_xy(x: np.ndarray, y: np.ndarray, origin_xy: np.ndarray, mean_dir_xy: np.ndarray,
           kappa: float) -> tuple[np.ndarray, np.ndarray]:
    """Horizontal vMF (the 3D kernel at the anchor's height); returns (log-likelihood, distance r)."""
    dx, dy = x - float(origin_xy[0]), y - float(origin_xy[1])
    r = dx * dx + dy * dy
    np.sqrt(r, out=r)
    dot = float(mean_dir_xy[0]) * dx + float(mean_dir_xy[1]) * dy
    dot /= maximum_const(r, _EPS)
    dot -= 1.0
    dot *= float(kappa)
    return dot, r


def metric(dist: np.ndarray, d0: float, sigma: float) -> np.ndarray:
    """Radial Gaussian metric log-likelihood −(dist − d0)² / (2σ²)."""
    e = dist - float(d0)
    e *= e
    e *= -0.5 / (float(sigma) * float(sigma))
    return e


def sigma_for(d0: float, sigma_min: float, sigma_frac: float, hedged: bool = False, hedge_factor: float = 2.0) -> float:
    """σm grows with the offset: max(σ_min, c·d0), widened when the command hedges ("about")."""
    s = max(sigma_min, sigma_frac * abs(d0))
    return s * hedge_factor if hedged else s


# ---------------------------------------------------------------- further predicates
def near(x: np.ndarray, y: np.ndarray, a: AnchorGeom, gap: float, sigma: float,
         band: tuple[float, float] | None = None, pull_sigma: float = 1.0) -> np.ndarray:
    """near, in the surface distance s beyond the box: without `band`, a ring `gap` metres out
    (Gaussian, sigma); with band = (lo, hi), flat for lo <= s <= hi with Gaussian flanks (sigma)
    plus a weak pull toward `gap` (pull_sigma): alone it peaks at the gap, and a clause that fixes
    the point elsewhere in the band ("1.5 m right of the chair, near the sink") is not dragged
    toward a ring it already satisfies."""
    s = surface_distance(x, y, a)
    if band is None:
        return metric(s, gap, sigma)
    lo, hi = band
    out = maximum_const(np.maximum(lo - s, s - hi), 0.0)
    out *= out
    out *= -0.5 / (sigma * sigma)
    return out + metric(s, gap, pull_sigma)


def surface_distance(x: np.ndarray, y: np.ndarray, a: AnchorGeom) -> np.ndarray:
    """`box_surface_distance`, an object box's grid kept across commands (anchor_fields.py; read-only)."""
    return FIELDS.grid("surface", a, x, y, lambda gx, gy: box_surface_distance(gx, gy, a))


def near_gap(a: AnchorGeom, gap_min: float = 0.5, gap_max: float = 1.0, frac: float = 0.5) -> float:
    """Default 'near' gap beyond the box: frac x the larger footprint side, within [gap_min, gap_max]."""
    return float(np.clip(frac * float(max(a.size[0], a.size[1])), gap_min, gap_max))


def between(x: np.ndarray, y: np.ndarray, p: np.ndarray, q: np.ndarray, sigma_across: float, sigma_along: float,
            s0: float | None = None) -> np.ndarray:
    """between p and q: Gaussian across the segment, Gaussian along it about s0 (default the midpoint)."""
    d = np.asarray(q[:2], float) - np.asarray(p[:2], float)
    length = float(np.hypot(d[0], d[1]))
    dx, dy = x - float(p[0]), y - float(p[1])
    if length < _EPS:
        return (-0.5 / sigma_across ** 2) * (dx * dx + dy * dy)
    ux, uy = float(d[0] / length), float(d[1] / length)
    along = ux * dx + uy * dy
    across = -uy * dx + ux * dy
    mid = 0.5 * length if s0 is None else float(s0)
    return (-0.5 / sigma_across ** 2) * (across * across) + (-0.5 / sigma_along ** 2) * (along - mid) ** 2


def on_top(x: np.ndarray, y: np.ndarray, a: AnchorGeom, sigma_center: float, inset: float = 0.0) -> np.ndarray:
    """on: the anchor's top surface (−inf off its footprint) with a weak pull to its center."""
    dx, dy = x - float(a.center[0]), y - float(a.center[1])
    ll = (-0.5 / sigma_center ** 2) * (dx * dx + dy * dy)
    return np.where(box_inside(x, y, a, inset), ll, NEG_INF)


def region(dist_outside: np.ndarray, sigma: float) -> np.ndarray:
    """in: 0 inside a region, Gaussian fall-off with the distance outside it."""
    return (-0.5 / sigma ** 2) * (dist_outside * dist_outside)


def centering(x: np.ndarray, y: np.ndarray, center_xy: np.ndarray, sigma: float) -> np.ndarray:
    """A weak isotropic pull toward a point (tie-break for regions)."""
    dx, dy = x - float(center_xy[0]), y - float(center_xy[1])
    return (-0.5 / sigma ** 2) * (dx * dx + dy * dy)


def extremal(x: np.ndarray, y: np.ndarray, a: AnchorGeom, scale: float, closest: bool = True) -> np.ndarray:
    """closest_to: −d/scale; farthest_from: +d/scale (d = distance to the box surface)."""
    d = surface_distance(x, y, a)
    return -d / scale if closest else d / scale


def default_directional_offset(a: AnchorGeom, u_xy: np.ndarray, offset: float, distance_from: str) -> float:
    """d0 when no distance is given: `offset` beyond the box along u (center convention: + ray exit)."""
    return offset if distance_from == "surface" else a.ray_exit(u_xy) + offset


def polygon_outside_distance_grid(polygon: np.ndarray, x0: float, y0: float, shape: tuple[int, int],
                                  res: float) -> np.ndarray:
    """(H, W) distance (m) from cell centers to a polygon on a grid whose cell (0, 0) starts at (x0, y0); 0 inside."""
    poly = np.asarray(polygon, float)
    rr, cc = polygon_cells((poly[:, 1] - y0) / res - 0.5, (poly[:, 0] - x0) / res - 0.5, shape)
    inside = np.zeros(shape, bool)
    inside[rr, cc] = True
    if not inside.any():
        return np.full(shape, np.inf)
    return distance_to_nearest(inside) * np.float32(res)


# ---------------------------------------------------------------- a clause's kernel for one anchor
#: Kinds whose peak has a definite direction from the anchor (no tie-break needed).
#: near: sigma (m) of the weak pull toward the size-scaled gap inside the flat band (see `near`).
NEAR_PULL_SIGMA_M = 2.0
DIRECTIONAL_KINDS = frozenset({"dirmetric", "vertical", "between", "on", "inside"})


@dataclass
class KernelSpec:
    """One clause's kernel for one anchor candidate (and anchor2), with everything the ledger reports.

    kind: dirmetric (vMF + metric), vertical (3D vMF + metric at z = t_z ± d0), on, inside,
    region (room), near, ring (at_distance), between, extremal."""

    kind: str
    predicate: str
    anchor: AnchorGeom
    anchor2: AnchorGeom | None
    weight: float
    frame: FrameChoice
    z: float  # goal height of this candidate
    zmode: str = "floor"  # "floor": floor-level free space; "3d": free at height z
    exempt: tuple[str, ...] = ()
    support: tuple[float, float, float, float] | None = None  # (xmin, xmax, ymin, ymax); None = unbounded
    params: dict = field(default_factory=dict)
    tiebreak: tuple | None = None

    @property
    def directional(self) -> bool:
        return self.kind in DIRECTIONAL_KINDS

    def evaluate(self, x: np.ndarray, y: np.ndarray, res: float | None = None,
                 surface_metric: np.ndarray | None = None) -> dict[str, np.ndarray]:
        """Component log-likelihoods at points (x, y broadcast); `res` set when (x, y) is a grid of that cell size.
        `surface_metric`: this spec's `surface_metric(x, y)`, already made (component_memo.py)."""
        p, a, k = self.params, self.anchor, self.kind
        out: dict[str, np.ndarray] = {}
        if k == "dirmetric":
            out["spatial"], r = vmf_xy(x, y, a.xy, self.frame.direction[:2], p["kappa"])
            if p["distance_from"] == "center":
                out["metric"] = metric(r, p["d0"], p["sigma_m"])
            else:
                out["metric"] = self.surface_metric(x, y) if surface_metric is None else surface_metric
        elif k == "vertical":
            o = np.asarray(p["origin"])
            out["spatial"] = vmf(x, y, self.z, o, self.frame.direction, p["kappa"])
            dx, dy, dz = x - o[0], y - o[1], self.z - o[2]
            out["metric"] = metric(np.sqrt(dx * dx + dy * dy + dz * dz), p["d0"], p["sigma_m"])
        elif k in ("on", "inside"):
            out["spatial"] = on_top(x, y, a, p["sigma_center"], inset=-0.5 * (res or 0.0))
        elif k == "region":
            if res is not None and np.ndim(x) == 2 and np.ndim(y) == 2:
                shape = (np.shape(y)[0], np.shape(x)[1])
                dist = polygon_outside_distance_grid(a.polygon, float(x.flat[0]) - 0.5 * res,
                                                     float(y.flat[0]) - 0.5 * res, shape, res)
            else:
                dist = box_surface_distance(x, y, a)
            out["spatial"] = region(dist, p["sigma_m"])
        elif k == "near":
            band = (p["band_min"], p["band_max"]) if "band_min" in p else None
            out["metric"] = near(x, y, a, p["gap"], p["sigma_m"], band, p.get("pull_sigma_m", 1.0))
        elif k == "ring":
            r = surface_distance(x, y, a) if p["distance_from"] == "surface" else radial_distance(x, y, a, "center")
            out["metric"] = metric(r, p["d0"], p["sigma_m"])
        elif k == "between":
            out["spatial"] = between(x, y, a.xy, self.anchor2.xy, p["sigma_across"], p["sigma_along"], p.get("s0"))
        elif k == "extremal":
            out["spatial"] = extremal(x, y, a, p["scale"], self.predicate == "closest_to")
        if self.tiebreak is not None:
            if self.tiebreak[0] == "vmf":
                out["tiebreak"] = vmf_xy(x, y, a.xy, self.tiebreak[1], self.tiebreak[2])[0]
            else:
                out["tiebreak"] = centering(x, y, self.tiebreak[1], self.tiebreak[2])
        return out

    def surface_metric(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """A directional kernel's metric term on the distance beyond the box along the ray (surface
        convention): the part of it that does not depend on the frame of reference."""
        a = self.anchor
        beyond = FIELDS.grid("beyond", a, x, y, lambda gx, gy: beyond_along_ray(gx, gy, a))
        return metric(beyond, self.params["d0"], self.params["sigma_m"])

    def metric_key(self) -> tuple | None:
        """What `surface_metric` reads (the anchor's box, d0, sigma), hashable; None for other kernels."""
        p, a = self.params, self.anchor
        if self.kind != "dirmetric" or p.get("distance_from") != "surface":
            return None
        return (a.id, a.kind, a.center.tobytes(), a.size.tobytes(), float(a.yaw), float(p["d0"]), float(p["sigma_m"]))

    def content_key(self) -> tuple:
        """Everything `evaluate` and a grid normaliser read (kernel, anchors, frame, weight), hashable:
        two specs with equal keys give the same grids."""
        def val(v):
            if isinstance(v, np.ndarray):
                return (v.dtype.str, v.shape, v.tobytes())
            if isinstance(v, (tuple, list)):
                return tuple(val(x) for x in v)
            return v.item() if isinstance(v, np.generic) else v

        def geom(a):
            return None if a is None else (a.id, a.kind, val(a.center), val(a.size), float(a.yaw), a.has_front,
                                           val(a.polygon))
        return (self.kind, self.predicate, geom(self.anchor), geom(self.anchor2), val(self.frame.direction),
                float(self.z), float(self.weight), tuple(sorted((k, val(v)) for k, v in self.params.items())),
                val(self.tiebreak))

    def set_tiebreak(self, viewer_xy: np.ndarray | None, cfg: SpatialConfig) -> None:
        """A weak preference that picks one point of a symmetric kernel (ring, region)."""
        a = self.anchor
        if self.kind == "region":
            self.tiebreak = ("center", a.xy.copy(), max(0.5, 0.5 * math.sqrt(abs(geo.polygon_area(a.polygon)))))
            return
        if cfg.tiebreak_kappa <= 0:
            return
        toward_viewer = None
        if viewer_xy is not None and np.hypot(*(viewer_xy[:2] - a.xy)) > F.MIN_SIGHT_M:
            toward_viewer = (viewer_xy[:2] - a.xy) / np.hypot(*(viewer_xy[:2] - a.xy))
        if a.has_front and (cfg.tiebreak == "front" or toward_viewer is None):
            self.tiebreak = ("vmf", a.front_dir, cfg.tiebreak_kappa)
        elif toward_viewer is not None:
            self.tiebreak = ("vmf", toward_viewer, cfg.tiebreak_kappa)

    def params_json(self) -> dict:
        p = {k: (round(float(v), 6) if isinstance(v, (float, np.floating)) else v) for k, v in self.params.items()
             if k != "origin"}
        d = {"anchor_id": self.anchor.id, "label": self.anchor.label, "weight": round(self.weight, 6),
             "anchor2_id": None if self.anchor2 is None else self.anchor2.id, "kind": self.kind,
             "goal_z": round(self.z, 4), **self.frame.to_json(), **p}
        if self.tiebreak is not None:
            d["tiebreak"] = {"type": self.tiebreak[0], "value": [round(float(v), 4) for v in self.tiebreak[1]],
                             "param": round(float(self.tiebreak[2]), 4)}
        return d


def _support_around(a: AnchorGeom, radius: float) -> tuple[float, float, float, float]:
    x0, x1, y0, y1 = a.bounds_xy()
    cx, cy = a.xy
    return (min(x0, cx - radius), max(x1, cx + radius), min(y0, cy - radius), max(y1, cy + radius))


def build_spec(c, a1: AnchorGeom, a2: AnchorGeom | None, weight: float, viewer_xy: np.ndarray | None,
               floor_z: float, cfg: SpatialConfig) -> KernelSpec:
    """The kernel of clause `c` (grounding.clauses.Clause) for anchor a1 (and a2) with belief weight."""
    pred, dist, mode, s = c.predicate, c.distance_m, cfg.distance_from, cfg.support_sigmas
    gz = float(a1.center[2]) if a1.kind == "object" else float(floor_z)
    half_diag = 0.5 * float(np.hypot(a1.size[0], a1.size[1]))
    sig = lambda d0: sigma_for(d0, cfg.sigma_min, cfg.sigma_frac, c.hedged, cfg.hedge_factor)  # noqa: E731
    none = F.FrameChoice(None, f"{pred} has no direction")
    if pred in F.HORIZONTAL + F.COMPASS + ("towards", "away_from"):
        fc = F.frame_for_clause(pred, c.frame, a1, viewer_xy, cfg, a2)
        if fc.frame is not None:
            u = fc.direction[:2]
            if dist is not None:
                d0 = float(dist)
            elif pred == "away_from" and a2 is None:
                d0 = float(np.hypot(*(viewer_xy[:2] - a1.xy))) + cfg.default_offset_m
            else:
                d0 = default_directional_offset(a1, u, cfg.default_offset_m, mode)
            kappa = cfg.kappa_compass if pred in F.COMPASS else (
                cfg.kappa_towards if pred in ("towards", "away_from") else cfg.kappa)
            sm = sig(d0)
            return KernelSpec("dirmetric", pred, a1, a2, weight, fc, gz,
                              support=_support_around(a1, d0 + s * sm + (half_diag if mode == "surface" else 0.0)),
                              params={"kappa": kappa, "d0": d0, "sigma_m": sm, "distance_from": mode,
                                      "default_offset": dist is None})
        pred_fallback = "near" if dist is None else "at_distance"
        none = F.FrameChoice(None, fc.reason + f"; read as {pred_fallback}")
        pred = pred_fallback
    if pred in F.VERTICAL:
        fc = F.vertical_choice(pred)
        up = 1.0 if pred == "above" else -1.0
        if mode == "surface":
            origin = np.array([a1.center[0], a1.center[1], a1.z_max if up > 0 else a1.z_min])
            d0 = float(dist) if dist is not None else cfg.vertical_gap_m
        else:
            origin = a1.center.copy()
            d0 = float(dist) if dist is not None else 0.5 * float(a1.size[2]) + cfg.vertical_gap_m
        zg = float(origin[2] + up * d0)
        if up < 0:
            zg = max(zg, float(floor_z))
        sm = sig(d0)
        return KernelSpec("vertical", pred, a1, None, weight, fc, zg, "3d", (a1.id,) if up < 0 else (),
                          _support_around(a1, d0 + s * sm + half_diag),
                          {"kappa": cfg.kappa_vertical, "d0": d0, "sigma_m": sm, "distance_from": mode,
                           "origin": origin, "default_offset": dist is None})
    if pred in ("on", "in") and a1.kind == "object":
        sc = cfg.on_center_sigma_frac * max(0.5 * float(max(a1.size[0], a1.size[1])), 0.05)
        z = a1.z_max if pred == "on" else gz
        return KernelSpec("on" if pred == "on" else "inside", pred, a1, None, weight, none, z, "3d", (a1.id,),
                          _support_around(a1, 0.1), {"sigma_center": sc})
    if pred in ("on", "in"):
        x0, x1, y0, y1 = a1.bounds_xy()
        m = s * cfg.region_sigma
        return KernelSpec("region", pred, a1, None, weight, none, float(floor_z),
                          support=(x0 - m, x1 + m, y0 - m, y1 + m), params={"sigma_m": cfg.region_sigma})
    if pred in ("near", "at_distance") and dist is None:
        gap = near_gap(a1, cfg.near_gap_min, cfg.near_gap_max, cfg.near_gap_frac)
        sm = max(cfg.sigma_min, cfg.near_sigma_frac * gap) * (cfg.hedge_factor if c.hedged else 1.0)
        band = {"band_min": min(cfg.near_gap_min, gap), "band_max": max(cfg.near_gap_max, gap),
                "pull_sigma_m": NEAR_PULL_SIGMA_M}  # design notes: near = 0.5-1.0 m beyond the box
        return KernelSpec("near", pred, a1, None, weight, none, gz,
                          support=_support_around(a1, half_diag + max(gap, band.get("band_max", gap)) + s * sm),
                          params={"gap": gap, "sigma_m": sm, "distance_from": "surface", "default_offset": True,
                                  **band})
    if pred in ("near", "at_distance"):
        d0 = float(dist)
        sm = sig(d0)
        return KernelSpec("ring", pred, a1, None, weight, none, gz,
                          support=_support_around(a1, d0 + s * sm + (half_diag if mode == "surface" else 0.0)),
                          params={"d0": d0, "sigma_m": sm, "distance_from": mode, "default_offset": False})
    if pred == "between":
        if a2 is None:
            raise ValueError("'between' needs a second referent")
        pq = a2.xy - a1.xy
        length = float(np.hypot(pq[0], pq[1]))
        sa = max(cfg.sigma_min, cfg.between_sigma_across * length) * (cfg.hedge_factor if c.hedged else 1.0)
        sl = max(cfg.sigma_min, cfg.between_sigma_along * length) * (cfg.hedge_factor if c.hedged else 1.0)
        s0 = None
        if dist is not None and length > 0:
            s0 = float(dist) + (a1.ray_exit(pq / length) if mode == "surface" else 0.0)
        elif mode == "surface" and length > 0:  # the middle of the gap between the facing sides
            e1, e2 = a1.ray_exit(pq / length), a2.ray_exit(-pq / length)
            if e1 + e2 < length:
                s0 = e1 + 0.5 * (length - e1 - e2)
        z2 = float(a2.center[2]) if a2.kind == "object" else float(floor_z)
        pad = s * max(sa, sl)
        lo, hi = np.minimum(a1.xy, a2.xy) - pad, np.maximum(a1.xy, a2.xy) + pad
        fc = F.FrameChoice(None, f"between {a1.label or a1.id} and {a2.label or a2.id}")
        return KernelSpec("between", pred, a1, a2, weight, fc, 0.5 * (gz + z2),
                          support=(float(lo[0]), float(hi[0]), float(lo[1]), float(hi[1])),
                          params={"sigma_across": sa, "sigma_along": sl, "length": length, "s0": s0})
    if pred in ("closest_to", "farthest_from"):
        return KernelSpec("extremal", pred, a1, None, weight, none, gz, params={"scale": cfg.extremal_scale_m})
    raise ValueError(f"unknown predicate {pred!r}")
