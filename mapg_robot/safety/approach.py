"""Nav2's `approach` behaviour: project the footprint along the commanded twist, find the first contact.

The base moves with the constant body twist (vx, vy, wz) for `horizon_s`; at every step of
`step_s` the obstacle points are expressed in the future base frame and tested against the shape
(the footprint, usually padded). The time to collision is the last collision-free step before the
first step with `min_points` points inside. A point already inside the shape now counts only
once the motion brings it `inside_tolerance_m` closer to base_link than it is now, so the base can
always drive away from or along an obstacle that is already close (Nav2 would stop for good).
"""

from __future__ import annotations

import math

import numpy as np

from mapg_robot.safety.shapes import Shape

COARSE_POSES = 9  # poses along the horizon that bound the swept path (candidate points)


def future_poses(twist: tuple[float, float, float], times_s: np.ndarray) -> np.ndarray:
    """(K, 3) x, y, yaw of the base at `times_s` (K,) after now, moving with the body `twist` (exact SE(2))."""
    vx, vy, wz = (float(v) for v in twist)
    t = np.asarray(times_s, dtype=np.float64)
    th = wz * t
    if abs(wz) < 1e-9:
        return np.stack([vx * t, vy * t, th], axis=1)
    s, c = np.sin(th), np.cos(th)
    return np.stack([(vx * s + vy * (c - 1.0)) / wz, (vx * (1.0 - c) + vy * s) / wz, th], axis=1)


def in_future_frames(points_xy: np.ndarray, poses: np.ndarray) -> np.ndarray:
    """(K, N, 2): the points (N, 2) of the current base frame seen from each future pose (K, 3)."""
    c, s = np.cos(poses[:, 2])[:, None], np.sin(poses[:, 2])[:, None]
    dx = points_xy[None, :, 0] - poses[:, 0, None]
    dy = points_xy[None, :, 1] - poses[:, 1, None]
    return np.stack([c * dx + s * dy, -s * dx + c * dy], axis=2)


def carry(points_xy: np.ndarray, twist: tuple[float, float, float], dt_s: float) -> np.ndarray:
    """Points of the base frame `dt_s` ago, in the base frame now (the base moved with `twist`)."""
    if dt_s <= 0.0 or not any(twist):
        return points_xy
    return in_future_frames(points_xy, future_poses(twist, np.array([dt_s])))[0]


def circle_contact_times(points_xy: np.ndarray, twist: tuple[float, float, float], radii: np.ndarray) -> np.ndarray:
    """(N,) time (s) until a circle of radius `radii` (N,) about base_link, moving with the constant body
    `twist`, first covers each point (N, 2) that it does not cover now; inf = never. Exact: the circle's
    centre moves on a straight line (wz = 0) or on an arc about the instantaneous centre of rotation."""
    vx, vy, wz = (float(v) for v in twist)
    x, y = points_xy[:, 0], points_xy[:, 1]
    r2 = radii * radii
    out = np.full(len(x), np.inf)
    speed2 = vx * vx + vy * vy
    if speed2 < 1e-18:
        return out  # a circle about the rotation axis covers nothing new
    if abs(wz) < 1e-9:
        pv = x * vx + y * vy
        disc = pv * pv - speed2 * (x * x + y * y - r2)
        t = (pv - np.sqrt(np.maximum(disc, 0.0))) / speed2
        ok = (disc > 0) & (t >= 0)
        out[ok] = t[ok]
        return out
    cx, cy = -vy / wz, vx / wz  # instantaneous centre of rotation; base_link circles it at radius rho
    rho = math.hypot(cx, cy)
    qx, qy = x - cx, y - cy
    rq = np.hypot(qx, qy)
    with np.errstate(divide="ignore", invalid="ignore"):
        kappa = (rq * rq + rho * rho - r2) / (2.0 * rq * rho)
    ok = np.isfinite(kappa) & (kappa < 1.0)
    alpha = np.arccos(np.clip(kappa, -1.0, 1.0))
    delta0 = np.remainder(math.atan2(-cy, -cx) - np.arctan2(qy, qx) + math.pi, 2 * math.pi) - math.pi
    travel = np.remainder(-alpha - delta0, 2 * math.pi) if wz > 0 else np.remainder(delta0 - alpha, 2 * math.pi)
    out[ok] = travel[ok] / abs(wz)
    return out


def time_to_collision(points_xy: np.ndarray, twist: tuple[float, float, float], shape: Shape, horizon_s: float,
                      step_s: float, min_points: int = 1, inside_tolerance_m: float = 0.005
                      ) -> tuple[float, int | None]:
    """(seconds to the first contact, index of a point that makes it) within `horizon_s`; (inf, None)
    without one. A circle is solved exactly; a polygon is tested every `step_s` (the time returned is
    then the last step before contact: 0.0 = in contact within the first step)."""
    pts = np.asarray(points_xy, dtype=np.float64).reshape(-1, 2)
    speed = math.hypot(twist[0], twist[1])
    if len(pts) < min_points or (speed == 0.0 and twist[2] == 0.0):
        return math.inf, None
    d_all = np.hypot(pts[:, 0], pts[:, 1])
    idx = np.flatnonzero(d_all <= shape.max_radius + speed * horizon_s + 1e-9)
    if len(idx) < min_points:
        return math.inf, None
    if shape.radius is not None:
        d = d_all[idx]
        radii = np.where(d < shape.radius, d - inside_tolerance_m, shape.radius)  # inside now: only closer counts
        t = circle_contact_times(pts[idx], twist, np.maximum(radii, 0.0))
        if np.count_nonzero(t <= horizon_s) < min_points:
            return math.inf, None
        j = np.argpartition(t, min_points - 1)[min_points - 1]
        return float(t[j]), int(idx[j])
    return discrete_time_to_collision(pts[idx], twist, shape, horizon_s, step_s, min_points, inside_tolerance_m,
                                      idx)


def discrete_time_to_collision(pts: np.ndarray, twist: tuple[float, float, float], shape: Shape, horizon_s: float,
                               step_s: float, min_points: int = 1, inside_tolerance_m: float = 0.005,
                               index: np.ndarray | None = None) -> tuple[float, int | None]:
    """`time_to_collision` by testing the shape every `step_s` (any shape; `index` maps `pts` to the caller's)."""
    idx = np.arange(len(pts)) if index is None else np.asarray(index)
    speed = math.hypot(twist[0], twist[1])
    if len(idx) >= min_points:  # only points near the swept path: within reach of one of a few coarse poses
        coarse = future_poses(twist, np.linspace(0.0, horizon_s, COARSE_POSES))
        reach = shape.max_radius + 0.5 * speed * horizon_s / (COARSE_POSES - 1) + 1e-9
        gx = pts[:, 0][None, :] - coarse[:, 0, None]
        gy = pts[:, 1][None, :] - coarse[:, 1, None]
        keep = np.min(gx * gx + gy * gy, axis=0) <= reach * reach
        pts, idx = pts[keep], idx[keep]
    if len(idx) < min_points:
        return math.inf, None
    near = pts
    steps = max(1, int(math.ceil(horizon_s / step_s - 1e-9)))
    poses = future_poses(twist, step_s * np.arange(1, steps + 1))
    c, s = np.cos(poses[:, 2])[:, None], np.sin(poses[:, 2])[:, None]
    dx = near[None, :, 0] - poses[:, 0, None]
    dy = near[None, :, 1] - poses[:, 1, None]
    fx, fy = c * dx + s * dy, c * dy - s * dx  # (K, N): the points seen from each future pose
    if shape.radius is not None:
        d2 = fx * fx + fy * fy
        hit = d2 < shape.radius * shape.radius
    else:
        d2 = None
        hit = shape.contains(np.stack([fx, fy], axis=2))
    inside_now = shape.contains(near)
    if inside_now.any():
        d2 = fx * fx + fy * fy if d2 is None else d2
        d_now = np.maximum(np.hypot(near[:, 0], near[:, 1]) - inside_tolerance_m, 0.0)
        hit &= ~inside_now[None, :] | (d2 < (d_now * d_now)[None, :])
    counts = np.count_nonzero(hit, axis=1)
    k = np.flatnonzero(counts >= min_points)
    if len(k) == 0:
        return math.inf, None
    k0 = int(k[0])
    return float(k0 * step_s), int(idx[np.flatnonzero(hit[k0])[0]])
