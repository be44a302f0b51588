"""Time parameterisation of a route: the ground-truth trajectory of base_link in `map`.

Each stretch starts with an in-place turn (trapezoidal yaw-rate profile) onto the path's
direction, then drives with the heading along the direction of travel; the speed respects
the top speed, the acceleration, the lateral acceleration and the yaw-rate limit, and
comes to rest at the stretch's end, where the robot dwells. Samples are uniform in time.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.ndimage import uniform_filter1d

from mapg_robot.config.sim import MotionConfig
from mapg_robot.msgs.geometry import se2_matrix
from mapg_robot.sim.route import Route

KINK_RAD = np.radians(20.0)  # a sharper bend of the path between two samples ...
KINK_SPEED = 0.03  # ... is driven through at this speed (m/s)


@dataclass(frozen=True)
class Trajectory:
    """Uniform samples: t (N,) s from the start, xy (N, 2) m, yaw (N,) rad (unwrapped) of base_link in map."""

    t: np.ndarray
    xy: np.ndarray
    yaw: np.ndarray

    @property
    def duration(self) -> float:
        return float(self.t[-1])

    def pose_at(self, t: np.ndarray | float) -> np.ndarray:
        """(N, 3) x, y, yaw at times t (clamped to the trajectory: the robot rests after the end)."""
        tt = np.atleast_1d(np.asarray(t, dtype=float))
        return np.stack([np.interp(tt, self.t, self.xy[:, 0]), np.interp(tt, self.t, self.xy[:, 1]),
                         np.interp(tt, self.t, self.yaw)], axis=1)

    def T_map_base(self, t: float) -> np.ndarray:
        x, y, yaw = self.pose_at(t)[0]
        return se2_matrix(x, y, yaw)

    def body_velocity(self) -> np.ndarray:
        """(N, 3) vx, vy (m/s, base_link axes) and wz (rad/s) at the samples."""
        v = np.gradient(self.xy, self.t, axis=0)
        wz = np.gradient(self.yaw, self.t)
        c, s = np.cos(self.yaw), np.sin(self.yaw)
        return np.stack([c * v[:, 0] + s * v[:, 1], -s * v[:, 0] + c * v[:, 1], wz], axis=1)


def _turn(yaw0: float, dyaw: float, w_max: float, a_max: float, dt: float = 0.01) -> tuple[np.ndarray, np.ndarray]:
    """(t (K,), yaw (K,)) of an in-place turn by dyaw with a trapezoidal (or triangular) rate profile."""
    d = abs(dyaw)
    if d < 1e-6:
        return np.zeros(1), np.array([yaw0])
    w = min(w_max, np.sqrt(d * a_max))
    t_acc = w / a_max
    t_tot = d / w + t_acc
    t = np.linspace(0.0, t_tot, max(2, int(np.ceil(t_tot / dt)) + 1))
    ang = np.where(t < t_acc, 0.5 * a_max * t ** 2,
                   np.where(t < t_tot - t_acc, 0.5 * a_max * t_acc ** 2 + w * (t - t_acc),
                            d - 0.5 * a_max * (t_tot - t) ** 2))
    return t, yaw0 + np.sign(dyaw) * ang


def _drive(pts: np.ndarray, yaw0: float, m: MotionConfig, dt: float = 0.01) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(t (K,), xy (K, 2), yaw (K,)) every `dt` along a polyline (N, 2), from rest to rest."""
    ds = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(ds)])
    d = np.diff(pts, axis=0)
    head = np.unwrap(np.arctan2(d[:, 1], d[:, 0]))
    head = np.concatenate([head, head[-1:]])
    head = uniform_filter1d(head, size=9, mode="nearest")
    head += np.round((yaw0 - head[0]) / (2 * np.pi)) * 2 * np.pi
    k_seg = np.abs(np.diff(head)) / np.maximum(ds, 1e-9)  # per segment, so the limit holds inside it
    kappa = np.maximum(np.concatenate([k_seg[:1], k_seg]), np.concatenate([k_seg, k_seg[-1:]]))
    with np.errstate(divide="ignore"):
        v = np.minimum.reduce([np.full_like(s, m.speed_mps), np.sqrt(m.lateral_accel_mps2 / kappa),
                               0.9 * m.yaw_rate_max / kappa])
    turn = np.abs(np.diff(np.unwrap(np.arctan2(d[:, 1], d[:, 0]))))
    v[1:-1][turn > KINK_RAD] = np.minimum(v[1:-1][turn > KINK_RAD], KINK_SPEED)  # crawl through a kink
    v[0] = v[-1] = 0.0
    for i in range(1, len(v)):  # acceleration limit
        v[i] = min(v[i], np.sqrt(v[i - 1] ** 2 + 2 * m.accel_mps2 * ds[i - 1]))
    for i in range(len(v) - 2, -1, -1):  # deceleration limit
        v[i] = min(v[i], np.sqrt(v[i + 1] ** 2 + 2 * m.accel_mps2 * ds[i]))
    vsum = v[:-1] + v[1:]
    rest = vsum < 1e-6  # a segment between two rests (a stretch of one sample): creep through it
    seg_t = np.where(rest, 2 * np.sqrt(ds / m.accel_mps2), 2 * ds / np.maximum(vsum, 1e-6))
    seg_a = np.where(rest, 0.0, (v[1:] ** 2 - v[:-1] ** 2) / np.maximum(2 * ds, 1e-12))
    v0 = np.where(rest, ds / seg_t, v[:-1])
    t_knots = np.concatenate([[0.0], np.cumsum(seg_t)])
    # exact constant-acceleration law between the knots, sampled every `dt`
    t = np.append(np.arange(0.0, t_knots[-1], dt), t_knots[-1])
    i = np.clip(np.searchsorted(t_knots, t, side="right") - 1, 0, len(ds) - 1)
    tau = t - t_knots[i]
    s_t = np.minimum(s[i] + v0[i] * tau + 0.5 * seg_a[i] * tau ** 2, s[-1])
    xy = np.stack([np.interp(s_t, s, pts[:, 0]), np.interp(s_t, s, pts[:, 1])], axis=1)
    return t, xy, np.interp(s_t, s, head)


def build_trajectory(route: Route, start_yaw: float, m: MotionConfig, hold_s: float = 1.0) -> Trajectory:
    """The ground-truth trajectory of `route` sampled at `m.rate_hz`, resting `hold_s` at both ends."""
    ts, xys, yaws = [np.array([0.0, hold_s])], [np.repeat(route.stretches[0].points[:1], 2, axis=0)], [np.full(2, start_yaw)]
    t_now, yaw = hold_s, start_yaw
    for st in route.stretches:
        p = st.points
        k = min(len(p) - 1, 8)
        look = p[k] - p[0]
        target = np.arctan2(look[1], look[0]) if np.linalg.norm(look) > 1e-6 else yaw
        dyaw = (target - yaw + np.pi) % (2 * np.pi) - np.pi
        tt, yy = _turn(yaw, dyaw, m.yaw_rate_max, m.yaw_accel_max)
        ts.append(t_now + tt[1:]); xys.append(np.repeat(p[:1], len(tt) - 1, axis=0)); yaws.append(yy[1:])
        t_now, yaw = t_now + tt[-1], yy[-1]
        if len(p) >= 2:
            tt, xy, hh = _drive(p, yaw, m)
            tt2, yy2 = _turn(yaw, hh[0] - yaw, m.yaw_rate_max, m.yaw_accel_max)  # residual, usually ~0
            if len(tt2) > 1:
                ts.append(t_now + tt2[1:]); xys.append(np.repeat(p[:1], len(tt2) - 1, axis=0)); yaws.append(yy2[1:])
                t_now = t_now + tt2[-1]
            ts.append(t_now + tt[1:]); xys.append(xy[1:]); yaws.append(hh[1:])
            t_now, yaw = t_now + tt[-1], hh[-1]
        hold = m.dwell_s if st.dwell else 0.0
        if hold > 0:
            ts.append(np.array([t_now + hold])); xys.append(p[-1:]); yaws.append(np.array([yaw]))
            t_now += hold
    ts.append(np.array([t_now + hold_s])); xys.append(xys[-1][-1:]); yaws.append(np.array([yaw]))
    t_all, xy_all, yaw_all = np.concatenate(ts), np.vstack(xys), np.concatenate(yaws)
    dt = 1.0 / m.rate_hz
    t_u = np.arange(0.0, t_all[-1] + 0.5 * dt, dt)
    xy_u = np.stack([np.interp(t_u, t_all, xy_all[:, 0]), np.interp(t_u, t_all, xy_all[:, 1])], axis=1)
    return Trajectory(t_u, xy_u, np.interp(t_u, t_all, yaw_all))
