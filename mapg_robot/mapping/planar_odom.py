"""Planar wheel odometry for per-beam work: an SE(2) sample buffer and the wheel deskew of a frame.

    wheel = PlanarOdomBuffer(max_extrapolation_s=0.2)
    wheel.add(stamp_ns, T_odom_base)          # /odom as it arrives (stamp order)
    wheel.xy_yaw(stamps_ns)                   # (K, 3) x, y, yaw, linear between samples
    wheel.at(stamp_ns)                        # 4x4 T_odom_base (planar)
    points = deskew_wheel(frame, wheel)       # frame's points at its reference time

`deskew_wheel` moves every beam of a SensorFrame to the frame's reference time (its latest beam)
with the wheel-odometry motion during the sweep: SE(2) knots every 20 ms, linear in x, y, yaw
between them.
"""

from __future__ import annotations

import math

import numpy as np

from mapg_robot.mapping.types import SensorFrame

_KNOT_S = 0.02  # s between the wheel knots of a deskew


def _xy_yaw(T: np.ndarray) -> tuple[float, float, float]:
    return float(T[0, 3]), float(T[1, 3]), float(math.atan2(T[1, 0], T[0, 0]))


class PlanarOdomBuffer:
    """Wheel odometry as SE(2) samples (x, y, unwrapped yaw) with vectorised linear interpolation.

    The 2D front end's fast path: `tf_buffer.PoseBuffer` interpolates one full SE(3) pose per
    call (SLERP), ~0.6 ms each, too slow for per-beam deskew. Roll/pitch of /odom are ignored
    (a planar base). Out-of-order samples are dropped and counted.
    """

    def __init__(self, max_extrapolation_s: float = 0.2, keep_s: float = 120.0):
        self._t = np.zeros(1024, dtype=np.int64)
        self._v = np.zeros((1024, 3))
        self._n = 0
        self.max_extrapolation_ns = int(max_extrapolation_s * 1e9)
        self.keep_ns = int(keep_s * 1e9)
        self.dropped_out_of_order = 0

    def __len__(self) -> int:
        return self._n

    @property
    def last_ns(self) -> int | None:
        return int(self._t[self._n - 1]) if self._n else None

    def add(self, stamp_ns: int, T_odom_base: np.ndarray) -> bool:
        if self._n and stamp_ns <= self._t[self._n - 1]:
            self.dropped_out_of_order += 1
            return False
        x, y, yaw = _xy_yaw(T_odom_base)
        if self._n:
            prev = self._v[self._n - 1, 2]
            yaw = prev + (yaw - prev + math.pi) % (2 * math.pi) - math.pi
        if self._n == len(self._t):
            old = self._t[: self._n] >= stamp_ns - self.keep_ns
            k = int(np.argmax(old)) if old.any() else self._n
            k = max(0, k - 1)
            self._t[: self._n - k], self._v[: self._n - k] = self._t[k: self._n].copy(), self._v[k: self._n].copy()
            self._n -= k
            if self._n > len(self._t) // 2:
                self._t = np.concatenate([self._t, np.zeros_like(self._t)])
                self._v = np.concatenate([self._v, np.zeros_like(self._v)])
        self._t[self._n] = stamp_ns
        self._v[self._n] = (x, y, yaw)
        self._n += 1
        return True

    def xy_yaw(self, stamps_ns: np.ndarray) -> np.ndarray | None:
        """(K, 3) x, y, yaw at the stamps; None if any lies outside the samples (+ extrapolation tolerance)."""
        if self._n == 0:
            return None
        t = self._t[: self._n]
        q = np.asarray(stamps_ns, dtype=np.int64)
        if q.min() < t[0] - self.max_extrapolation_ns or q.max() > t[-1] + self.max_extrapolation_ns:
            return None
        # only the samples around the queries (the buffer holds minutes); same reference t[0], so the
        # interpolation is the whole buffer's, bit for bit
        lo = max(int(np.searchsorted(t, q.min(), side="right")) - 1, 0)
        hi = min(int(np.searchsorted(t, q.max(), side="left")) + 1, self._n)
        tf = (t[lo:hi] - t[0]).astype(np.float64)
        qf = (q - t[0]).astype(np.float64)
        v = self._v[lo:hi]
        return np.stack([np.interp(qf, tf, v[:, k]) for k in range(3)], axis=1)

    def _one(self, stamp_ns: int) -> np.ndarray | None:
        """xy_yaw of a single stamp without the array machinery: np.interp's arithmetic for one query
        (left / right clamp, the exact sample, slope * (x - x_j) + y_j), so the same values bit for bit."""
        n, t = self._n, self._t
        if n == 0 or not t[0] - self.max_extrapolation_ns <= stamp_ns <= t[n - 1] + self.max_extrapolation_ns:
            return None
        j = int(np.searchsorted(t[:n], stamp_ns, side="right")) - 1
        if j < 0:
            return self._v[0].copy()
        if j >= n - 1:
            return self._v[n - 1].copy()
        t0 = int(t[0])
        x, x0, x1 = float(int(stamp_ns) - t0), float(int(t[j]) - t0), float(int(t[j + 1]) - t0)
        if x == x0:
            return self._v[j].copy()
        y0, y1 = self._v[j], self._v[j + 1]
        return np.array([(float(y1[k]) - float(y0[k])) / (x1 - x0) * (x - x0) + float(y0[k]) for k in range(3)])

    def at(self, stamp_ns: int) -> np.ndarray | None:
        """4x4 T_odom_base at `stamp_ns` (planar), or None."""
        v = self._one(int(stamp_ns))
        if v is None:
            return None
        v = v[None, :]
        T = np.eye(4)
        c, s = math.cos(v[0, 2]), math.sin(v[0, 2])
        T[:2, :2] = [[c, -s], [s, c]]
        T[:2, 3] = v[0, :2]
        return T


def deskew_wheel(frame: SensorFrame, wheel: PlanarOdomBuffer) -> np.ndarray | None:
    """Points of `frame` moved to its reference time with the wheel motion during the sweep; None without odometry."""
    if frame.time_s is None or len(frame.points_base) == 0 or np.ptp(frame.time_s) <= 0:
        return frame.points_base
    t0 = float(frame.time_s.min())
    n = max(2, int(math.ceil(-t0 / _KNOT_S)) + 1)
    knots = np.linspace(t0, 0.0, n)
    v = wheel.xy_yaw(frame.stamp_ns + np.round(knots * 1e9).astype(np.int64))
    if v is None:
        return None
    # knot poses relative to the reference (last knot): T_ref^-1 T_k in SE(2)
    dx, dy = v[:, 0] - v[-1, 0], v[:, 1] - v[-1, 1]
    c0, s0 = math.cos(v[-1, 2]), math.sin(v[-1, 2])
    rx, ry, rth = c0 * dx + s0 * dy, -s0 * dx + c0 * dy, v[:, 2] - v[-1, 2]
    x = np.interp(frame.time_s, knots, rx)
    y = np.interp(frame.time_s, knots, ry)
    th = np.interp(frame.time_s, knots, rth)
    c, s = np.cos(th), np.sin(th)
    p = frame.points_base
    out = p.copy()
    out[:, 0] = c * p[:, 0] - s * p[:, 1] + x
    out[:, 1] = s * p[:, 0] + c * p[:, 1] + y
    return out
