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


def _col(vals: Sequence[float]) -> np.ndarray:
    return np.array([[float(v)] for v in vals])


class Stacked:
    """Same-kind candidates' kernels at points, their parameters as (K, 1) columns made once
    (`prepare`): the refinement calls it ~10 times with 9 points each."""

    def __init__(self, specs: Sequence, kind: str, mode: str | None) -> None:
        self.kind, self.mode = kind, mode
        col = _col
        self.cx = col([s.anchor.center[0] for s in specs])
        self.cy = col([s.anchor.center[1] for s in specs])
        self.d0 = col([s.params["d0"] for s in specs])
        self.inv2s2 = col([-0.5 / (float(s.params["sigma_m"]) * float(s.params["sigma_m"])) for s in specs])
        if mode != "center":
            self.c = col([math.cos(s.anchor.yaw) for s in specs])
            self.s = col([math.sin(s.anchor.yaw) for s in specs])
        if kind == "dirmetric":
            self.ux = col([s.frame.direction[0] for s in specs])
            self.uy = col([s.frame.direction[1] for s in specs])
            self.kappa = col([s.params["kappa"] for s in specs])
            if mode != "center":
                self.gx = col([2.0 / max(float(s.anchor.size[0]), _EPS) for s in specs])
                self.gy = col([2.0 / max(float(s.anchor.size[1]), _EPS) for s in specs])
        elif mode != "center":
            self.hx = col([0.5 * float(s.anchor.size[0]) for s in specs])
            self.hy = col([0.5 * float(s.anchor.size[1]) for s in specs])

    def _local(self, dx: np.ndarray, dy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """box_geom.local_xy per row: c dx + s dy, -s dx + c dy (c, s of each anchor's yaw)."""
        c, s_ = self.c, self.s
        return c * dx + s_ * dy, -s_ * dx + c * dy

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
        mode = self.mode
        dx = x[None, :] - self.cx
        dy = y[None, :] - self.cy
        if self.kind == "dirmetric":  # kernels.vmf_xy, then the metric on r or the distance along the ray
            r = dx * dx + dy * dy
            np.sqrt(r, out=r)
            dot = self.ux * dx + self.uy * dy
            dot /= np.maximum(r, _EPS)
            dot -= 1.0
            dot *= self.kappa
            if mode == "center":
                d = r
            else:  # box_geom.beyond_along_ray
                lx, ly = self._local(dx, dy)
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
        if mode == "center":  # box_geom.radial_distance from the center
            d = np.sqrt(dx * dx + dy * dy)
        else:  # box_geom.box_surface_distance
            lx, ly = self._local(dx, dy)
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
