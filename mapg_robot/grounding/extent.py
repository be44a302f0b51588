"""Whether a clause's distance can be met inside the map at all (never clip a distance silently).

"Go 50 m to the left of the bed" in a 12 m flat has its density peak at the map's edge, 8 m from
the bed; answering with that spot would drive somewhere the command did not say. A metric clause
(directional or `at_distance`) whose every anchor candidate puts its target point outside the map's
extent by more than the kernel's own spread (3 sigma) is refused with what the map allows.
Pure geometry on the kernel specs; no I/O.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from mapg_robot.grounding.kernels import KernelSpec

SLACK_SIGMAS = 3.0


def _ray_exit(c: np.ndarray, u: np.ndarray, x0: float, x1: float, y0: float, y1: float) -> float:
    """Distance (m) from c along unit u (2,) to where it leaves the box [x0, x1] x [y0, y1] (0 if outside)."""
    t = math.inf
    for ci, ui, lo, hi in ((c[0], u[0], x0, x1), (c[1], u[1], y0, y1)):
        if abs(ui) > 1e-12:
            t = min(t, ((hi if ui > 0 else lo) - ci) / ui)
    return max(0.0, t)


def _box_exit(a, u: np.ndarray) -> float:
    """Distance from the anchor's centre along u to its box's boundary (its own axes, yaw)."""
    cy, sy = math.cos(a.yaw), math.sin(a.yaw)
    local = np.array([cy * u[0] + sy * u[1], -sy * u[0] + cy * u[1]])
    half = 0.5 * np.asarray(a.size[:2], float)
    with np.errstate(divide="ignore"):
        t = np.where(np.abs(local) > 1e-12, half / np.abs(local), np.inf)
    return float(t.min())


def reach_m(spec: KernelSpec, bounds: Sequence[float]) -> float | None:
    """How far (m, the clause's own measure) the map reaches from the anchor for this kernel; None if the
    kernel has no requested distance to check."""
    p = spec.params
    if spec.kind not in ("dirmetric", "ring") or "d0" not in p or p.get("default_offset"):
        return None
    x0, x1, y0, y1 = (float(v) for v in bounds)
    a, surface = spec.anchor, p.get("distance_from") == "surface"
    c = np.asarray(a.center[:2], float)
    if spec.kind == "dirmetric":
        u = np.asarray(spec.frame.direction[:2], float)
        n = float(np.hypot(*u))
        if n < 1e-9:
            return None
        u = u / n
        return _ray_exit(c, u, x0, x1, y0, y1) - (_box_exit(a, u) if surface else 0.0)
    corners = np.array([[x0, y0], [x0, y1], [x1, y0], [x1, y1]])
    far = float(np.hypot(*(corners - c).T).max())
    return far - (0.5 * float(np.hypot(*a.size[:2])) if surface else 0.0)


def outside_map(specs: Sequence[KernelSpec], bounds: Sequence[float]) -> tuple[float, float, KernelSpec] | None:
    """(requested d0, the farthest the map reaches, the candidate reaching farthest) when no candidate of
    one clause can meet its distance inside `bounds` (xmin, xmax, ymin, ymax); else None."""
    best: tuple[float, float, KernelSpec] | None = None
    for s in specs:
        r = reach_m(s, bounds)
        if r is None:
            return None
        d0, sigma = float(s.params["d0"]), float(s.params.get("sigma_m", 0.0))
        if d0 <= r + SLACK_SIGMAS * sigma:
            return None
        if best is None or r > best[1]:
            best = (d0, r, s)
    return best
