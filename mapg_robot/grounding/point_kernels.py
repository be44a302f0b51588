"""Several anchor candidates' kernels at a few points in one numpy round (goal refinement).

Refining a peak evaluates each clause's candidates at 9 stencil points ~10 times; at that size
numpy's per-call overhead is the cost, once per candidate. `stacked(specs, x, y)` evaluates
same-kind candidates as rows of (K, N) arrays with the very operations of `KernelSpec.evaluate`
(`kernels.vmf_xy`, `box_geom.beyond_along_ray` / `box_surface_distance`, `kernels.metric`, in the
same order on the same float64 values), so each row is bit for bit that candidate's
spatial + metric sum (tests/test_grounding_point_eval.py). Kinds without a stacked form, room
anchors and tie-broken kernels return None: the caller evaluates them one by one.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

_EPS = 1e-9


class Stacked:
    """Same-kind candidates' kernels at points, their parameters as (K, 1) columns made once
    (`prepare`): the refinement calls it ~10 times with 9 points each."""

    def __init__(self, specs: Sequence, kind: str, mode: str | None) -> None:
        self.kind, self.mode = kind, mode
        names = ["cx", "cy", "d0", "inv2s2"]
        if mode != "center":
            names += ["c", "s", "ns"]
        if kind == "dirmetric":
            names += ["ux", "uy", "kappa"] + (["gx", "gy"] if mode != "center" else [])
        elif mode != "center":
            names += ["hx", "hy"]
        table = np.array([params(s, names) for s in specs])  # (K, P), one array
        for j, name in enumerate(names):  # (K, 1) columns, the same float64 values as one list each
            setattr(self, name, table[:, j:j + 1])

    def local(self, dx: np.ndarray, dy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """box_geom.local_xy per row: c dx + s dy, -s dx + c dy (c, s of each anchor's yaw)."""
        return self.c * dx + self.s * dy, self.ns * dx + self.c * dy

    def _metric(self, d: np.ndarray) -> np.ndarray:
        """kernels.metric per row: -(d - d0)^2 / (2 sigma^2)."""
        e = d - self.d0
        e *= e
        e *= self.inv2s2
        return e

    def __call__(self, x: np.ndarray, y: np.ndarray) -> np.ndarray | None:
        """(K, N) summed log-likelihoods at points (x, y: (N,) float64), or None for other dtypes."""
        if x.dtype != np.float64 or y.dtype != np.float64:
            return None
        dx = x[None, :] - self.cx
        dy = y[None, :] - self.cy
        lx, ly = (None, None) if self.mode == "center" else self.local(dx, dy)
        return self.rows(dx, dy, lx, ly)

    def rows(self, dx: np.ndarray, dy: np.ndarray, lx: np.ndarray | None, ly: np.ndarray | None) -> np.ndarray:
        """The (K, N) sums from the offsets to each anchor's center (dx, dy) and, in its own frame,
        (lx, ly) (surface distances; changed in place), as `__call__` makes them."""
        if self.kind == "dirmetric":  # kernels.vmf_xy, then the metric on r or the distance along the ray
            r = dx * dx + dy * dy
            np.sqrt(r, out=r)
            dot = self.ux * dx + self.uy * dy
            dot /= np.maximum(r, _EPS)
            dot -= 1.0
            dot *= self.kappa
            if self.mode == "center":
                d = r
            else:  # box_geom.beyond_along_ray
                rr = np.hypot(lx, ly)
                m = np.abs(lx, out=lx)
                m *= self.gx
                my = np.abs(ly, out=ly)
                my *= self.gy
                np.maximum(m, my, out=m)
                np.maximum(m, _EPS, out=m)
                np.divide(rr, m, out=m)
                d = np.subtract(rr, m, out=m)
            out = 0 + dot
            return out + self._metric(d)
        if self.mode == "center":  # box_geom.radial_distance from the center
            d = np.sqrt(dx * dx + dy * dy)
        else:  # box_geom.box_surface_distance
            ex = np.abs(lx, out=lx)
            ex -= self.hx
            np.maximum(ex, 0.0, out=ex)
            ey = np.abs(ly, out=ly)
            ey -= self.hy
            np.maximum(ey, 0.0, out=ey)
            ex *= ex
            ey *= ey
            d = ex + ey
            np.sqrt(d, out=d)
        return 0 + self._metric(d)


def params(s, names: Sequence[str]) -> list[float]:
    """One candidate's kernel parameters (float), in the order of `names` (see Stacked): anchor
    center (cx, cy), cos / sin / -sin of its yaw (c, s, ns), d0, -1 / (2 sigma^2) (inv2s2), the
    direction (ux, uy) and kappa (directional kernels), 2 / side (gx, gy) and half sides (hx, hy)."""
    a, p = s.anchor, s.params
    sigma, yaw = float(p["sigma_m"]), float(a.yaw)
    sx, sy = float(a.size[0]), float(a.size[1])
    val = {"cx": float(a.center[0]), "cy": float(a.center[1]), "d0": float(p["d0"]), "inv2s2": -0.5 / (sigma * sigma),
           "c": math.cos(yaw), "s": math.sin(yaw), "ns": -math.sin(yaw), "gx": 2.0 / max(sx, _EPS),
           "gy": 2.0 / max(sy, _EPS), "hx": 0.5 * sx, "hy": 0.5 * sy}
    if s.kind == "dirmetric":
        val.update(ux=float(s.frame.direction[0]), uy=float(s.frame.direction[1]), kappa=float(p["kappa"]))
    return [val[n] for n in names]


def stackable(s) -> bool:
    """Whether a candidate's kernel has a stacked form (directional + metric or ring on an object's box)."""
    return s.kind in ("dirmetric", "ring") and s.tiebreak is None and s.anchor.kind == "object" \
        and s.params.get("distance_from") in ("surface", "center")


def prepare(specs: Sequence) -> Stacked | None:
    """The stacked form of these specs' kernels, or None (kinds without one, room anchors, tie-breaks)."""
    kind = specs[0].kind
    mode = specs[0].params.get("distance_from")
    if kind not in ("dirmetric", "ring") or any(
            s.kind != kind or s.tiebreak is not None or s.anchor.kind != "object"
            or s.params.get("distance_from") != mode for s in specs):
        return None
    return Stacked(specs, kind, mode)


def stacked(specs: Sequence, x: np.ndarray, y: np.ndarray) -> np.ndarray | None:
    """(K, N) summed log-likelihoods of the specs at points (x, y: (N,) float64), or None."""
    st = prepare(specs)
    return None if st is None else st(x, y)
