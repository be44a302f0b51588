"""Per-segment limits and corner speeds of a planar base: the budget arithmetic behind `trajectory`.

Pure functions of the robot's limits (SI units). `rest_to_rest_time` is the time-optimal
jerk-limited 1-D duration (the same number ruckig computes); `segment_limits` splits the
linear budget between translation and rotation for a segment that turns while driving,
so that the base_link command stays within the limits (see `trajectory`'s docstring);
`corner_speeds` picks the speed through each corner from its angle, the cross-track
acceleration and jerk, and a deviation budget, then makes consecutive corner speeds
reachable along each segment.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from mapg_robot.config.robot import BaseConfig

CROSS_SHARE = 0.35  # share (sine of the box angle) of the acc/jerk budget given to the cross-track axis at corners
CORNER_SPEED_CAP = 0.9  # corners pass at most at this fraction of the segment speed limit
TINY = 1e-6  # relative limit of an axis that does not move in a segment (ruckig needs limits > 0)
_V_FRACTIONS = (1.0, 0.7, 0.5, 0.35, 0.25, 0.17, 0.12, 0.08, 0.05)
_F_FRACTIONS = (0.9, 0.75, 0.5, 0.3, 0.15)


@dataclass(frozen=True)
class SegmentLimits:
    """Box-diagonal translational limits (m/s, m/s^2, m/s^3) and yaw limits (rad/s, ...) of one segment."""

    v: float
    a: float
    j: float
    w: float
    dw: float
    ddw: float


# --------------------------------------------------------------------------- limits


def rest_to_rest_time(d: float, v, a, j):
    """Time-optimal duration (s) of a jerk-limited 1-D motion over distance d from rest to rest.

    v, a, j may be arrays (broadcast); the result then is an array of durations.
    """
    d = abs(float(d))
    v, a, j = np.broadcast_arrays(*(np.asarray(x, dtype=np.float64) for x in (v, a, j)))
    if d == 0.0:
        return np.zeros(v.shape)[()]

    def t_acc(vp):  # time from rest to vp with zero acceleration at both ends
        return np.where(vp >= a * a / j, vp / a + a / j, 2.0 * np.sqrt(vp / j))

    cruise = v * t_acc(v) <= d
    vp = 0.5 * a * (-a / j + np.sqrt((a / j) ** 2 + 4.0 * d / a))  # peak speed without cruising
    vp = np.where(vp < a * a / j, (0.5 * d * np.sqrt(j)) ** (2.0 / 3.0), vp)
    return np.where(cruise, 2.0 * t_acc(v) + (d - v * t_acc(v)) / v, 2.0 * t_acc(vp))[()]


@lru_cache(maxsize=16)
def _coupled_candidates(lin: tuple[float, float, float], ang: tuple[float, float, float]) -> np.ndarray:
    """(C, 6) candidate limits (v, a, j, w, dw, ddw) for a segment that drives and turns at once.

    With f of the linear acceleration/jerk budget left to the translation and speed <= v,
    the rotation may use w <= (1-f) A / v (so |a| + w |v| <= A), and w, dw with
    2 w f A + w^2 v + dw v <= (1-f) J (half of it for w), so the base_link jerk stays <= J.
    """
    V, A, J = lin
    W, DW, DDW = ang
    rows = []
    for fv in _V_FRACTIONS:
        v = fv * V
        for f in _F_FRACTIONS:
            w_jerk = (-f * A + math.sqrt((f * A) ** 2 + v * (1.0 - f) * J / 2.0)) / v
            w = min(W, (1.0 - f) * A / v, w_jerk)
            dw = min(DW, ((1.0 - f) * J - 2.0 * w * f * A - w * w * v) / v)
            rows.append((v, f * A, f * J, w, dw, DDW))
    return np.array(rows)


def segment_limits(length: float, dyaw: float, base: BaseConfig, coupled: bool) -> SegmentLimits:
    """Limits of a segment of `length` (m) that turns by `dyaw` (rad): the fastest coupled split, or the full
    budgets when it only drives, only turns, or `coupled` is off (limits in the map frame only)."""
    lin, ang = base.linear, base.angular
    if not coupled or length <= 1e-9 or abs(dyaw) <= 1e-9:
        return SegmentLimits(lin.velocity, lin.acceleration, lin.jerk, ang.velocity, ang.acceleration, ang.jerk)
    c = _coupled_candidates((lin.velocity, lin.acceleration, lin.jerk), (ang.velocity, ang.acceleration, ang.jerk))
    t = np.maximum(rest_to_rest_time(length, c[:, 0], c[:, 1], c[:, 2]),
                   rest_to_rest_time(dyaw, c[:, 3], c[:, 4], c[:, 5]))
    return SegmentLimits(*(float(x) for x in c[int(np.argmin(t))]))


# --------------------------------------------------------------------------- corners


def stop_speed_within(d: float, a: float, j: float) -> float:
    """Largest speed (m/s) a jerk-limited axis at zero acceleration can brake to rest within distance d."""
    u = (d * d * j) ** (1.0 / 3.0)  # triangular acceleration profile: d = u^1.5 / sqrt(j)
    if u <= a * a / j:
        return u
    c = a * a / (2.0 * j)  # trapezoidal: d = u^2 / (2a) + u a / (2j)
    return -c + math.sqrt(c * c + 2.0 * a * d)


def speed_change_distance(v0: float, v1: float, a: float, j: float) -> float:
    """Distance (m) of a time-optimal jerk-limited speed change v0 -> v1 (zero acceleration at both ends)."""
    dv = abs(v1 - v0)
    t = dv / a + a / j if dv >= a * a / j else 2.0 * math.sqrt(dv / j)
    return 0.5 * (v0 + v1) * t  # the velocity curve is point-symmetric: mean speed (v0 + v1) / 2


def reachable_speed(v0: float, length: float, a: float, j: float) -> float:
    """Largest v1 >= v0 reachable from v0 within `length` (bisection on a monotone distance)."""
    lo, hi = v0, v0 + math.sqrt(2.0 * a * length) + 1e-9
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if speed_change_distance(v0, mid, a, j) <= length else (lo, mid)
    return lo


def corner_speeds(wp: np.ndarray, lims: list[SegmentLimits], budget: float) -> tuple[np.ndarray, np.ndarray]:
    """(speed (K,), unit direction (K, 2)) at each corner; zero at both ends and where a segment has no length."""
    K = len(wp)
    d = np.diff(wp[:, :2], axis=0)
    length = np.hypot(d[:, 0], d[:, 1])
    unit = d / np.maximum(length, 1e-12)[:, None]
    speed, direc, cos_h = np.zeros(K), np.zeros((K, 2)), np.ones(K)
    for k in range(1, K - 1):
        if length[k - 1] <= 1e-9 or length[k] <= 1e-9:
            continue
        b = unit[k - 1] + unit[k]
        nb = float(np.hypot(*b))
        if nb < 1e-3:  # the path turns back on itself
            continue
        direc[k] = b / nb
        cos_h[k] = float(np.clip(direc[k] @ unit[k], 0.0, 1.0))
        sin_h = math.sqrt(max(0.0, 1.0 - cos_h[k] ** 2))
        a_n = CROSS_SHARE * min(lims[k - 1].a, lims[k].a)
        j_n = CROSS_SHARE * min(lims[k - 1].j, lims[k].j)
        cap = CORNER_SPEED_CAP * min(lims[k - 1].v, lims[k].v)
        speed[k] = cap if sin_h < 1e-9 else min(cap, stop_speed_within(budget, a_n, j_n) / sin_h)
    along = speed * cos_h
    s_share = math.sqrt(1.0 - CROSS_SHARE ** 2)
    for order in (range(1, K), range(K - 2, -1, -1)):  # forward, then backward reachability along each segment
        for k in order:
            m = k - 1 if order.step == 1 else k + 1
            seg = min(k, m)
            reach = reachable_speed(along[m], length[seg], s_share * lims[seg].a, s_share * lims[seg].j)
            if along[k] > reach:
                along[k] = reach
                speed[k] = reach / cos_h[k]
    return speed, direc
