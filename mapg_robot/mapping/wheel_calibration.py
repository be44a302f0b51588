"""Online calibration of a wheel odometry's systematic errors against the scan matcher.

    cal = WheelCalibration(window_s=120.0)
    T_cal = cal.apply(stamp_ns, T_odom_base_raw)   # every /odom sample: the calibrated pose, same stamp
    cal.note_step(stamp_ns, T_odom_base_fe, ok)    # every front-end step: healthy intervals refit the model
    cal.estimate                                   # WheelErrorModel(yaw_bias_rad_s, yaw_scale, ...)

Why: the 2D front end registers each scan from the wheel motion since the last one (KISS-ICP's
motion prior, the per-beam deskew) and the pose graph holds a wheel factor per keyframe. Wheel
odometry's errors are mostly systematic (Borenstein's UMBmark: unequal wheel diameters turn the
robot per metre driven, a wrong wheelbase scales every turn, a gyro fused into /odom adds a yaw
rate; a tyre radius scales distance). Registration started from a biased prior does not take
all of the bias out on sparse scans (fr-clinic's 180 beams at 1.4 Hz keep ~20 % of a 0.5 deg/s
yaw bias, so the map spins), and the wheel factors pull the graph by their share of it.

Model, per increment of the raw /odom (dx, dy, dyaw) in the previous pose's frame over dt s:
    dyaw' = (1 + k) dyaw + b dt + c dx            (k: turn scale, b: yaw rate bias, c: yaw per metre)
    (dx', dy') = (1 + s) R((dyaw' - dyaw) / 2) (dx, dy)         (s: distance scale; midpoint rule)
integrated from the first sample, so the calibrated /odom is a pose stream like the raw one.

Fit: every interval between two registered scans with no fallback step (at least `min_interval_s`
apart) is one observation of the front end's motion against the raw wheel motion over the same
stamps: yaw residual fe_dyaw - dyaw = k dyaw + b dt + c dx, distance residual (fe along the wheel
direction) - d = s d. Weighted least squares with exponential forgetting (time constant
`window_s` of log time, so a changed floor or payload is followed), a Huber weight on each residual
(a bad registration counts little) and a ridge towards zero (no motion of a kind = no estimate of
it). The fit is applied shrunk by a positive-part James-Stein factor on its Mahalanobis norm (the
residuals' own scale): nothing below 3 sigma, so good odometry is left as it is; a clear error
nearly in full; within plausible physical bounds. Nothing here is tuned on a log: the bounds are
physical, the noise scales are the registration's own (mm, mrad).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mapg_robot.mapping.planar_odom import PlanarOdomBuffer
from mapg_robot.msgs.geometry import se2_matrix

_SIGMA_YAW = 0.004  # rad: a registered interval's yaw noise (two scans' fits)
_SIGMA_D = 0.01  # m: its distance noise
_HUBER = 3.0  # residuals beyond this many sigmas get weight HUBER / |r / sigma|
# ridge (prior sigma around zero) and clamp of b (rad/s), k (-), c (rad/m), then s (-)
_RIDGE = np.array([0.02, 0.05, 0.02])
_RIDGE_S = 0.05
_BOUND = np.array([math.radians(6.0), 0.3, 0.2])
_BOUND_S = 0.3
_MAX_INTERVAL_S = 5.0  # steps further apart than this (a gap in the scans) are no observation
_MAX_STEP_M = 1.0  # a raw /odom increment longer than this is a jump, not motion (passed through)


@dataclass(frozen=True)
class WheelErrorModel:
    yaw_bias_rad_s: float = 0.0
    yaw_scale: float = 0.0  # k: added turn per radian turned
    yaw_per_m: float = 0.0  # c: added turn per metre driven forward (rad/m)
    distance_scale: float = 0.0  # s

    def as_dict(self) -> dict[str, float]:
        return {"yaw_bias_deg_s": round(math.degrees(self.yaw_bias_rad_s), 4), "yaw_scale": round(self.yaw_scale, 4),
                "yaw_per_m_deg": round(math.degrees(self.yaw_per_m), 4), "distance_scale": round(self.distance_scale, 4)}


def _xy_yaw(T: np.ndarray) -> tuple[float, float, float]:
    return float(T[0, 3]), float(T[1, 3]), math.atan2(T[1, 0], T[0, 0])


class WheelCalibration:
    """The model above: `apply` calibrates /odom as it arrives, `observe` refits from the front end."""

    def __init__(self, window_s: float = 120.0, min_interval_s: float = 1.0, enabled: bool = True):
        self.window_s = window_s
        self.min_interval_s = min_interval_s
        self.enabled = enabled
        self.estimate = WheelErrorModel()
        self.observations = 0
        self.raw = PlanarOdomBuffer(max_extrapolation_s=0.2)  # the raw /odom, for observations
        self._prev: tuple[float, float, float] | None = None  # raw x, y, yaw of the last sample
        self._prev_ns: int | None = None  # its stamp (None after a clock reset)
        self._out = (0.0, 0.0, 0.0)  # calibrated x, y, yaw of the last sample
        self._anchor: tuple[int, np.ndarray] | None = None  # (stamp, front-end pose) opening an interval
        self._H = np.zeros((3, 3))  # forgotten information of (b, k, c)
        self._g = np.zeros(3)
        self._hs = 0.0  # same for s
        self._gs = 0.0
        self._chi = 1.0  # forgotten mean squared normalised yaw residual
        self._fit = np.zeros(3)  # the least-squares (b, k, c) before shrinking, and s
        self._fit_s = 0.0

    def reset_stream(self) -> None:
        """A clock reset: stamps start again. The raw poses carry on, so the increment across the reset
        is calibrated without a time term; the open interval is dropped."""
        self.raw = PlanarOdomBuffer(self.raw.max_extrapolation_ns * 1e-9, self.raw.keep_ns * 1e-9)
        self._anchor = None
        self._prev_ns = None

    def apply(self, stamp_ns: int, T_odom_base: np.ndarray) -> np.ndarray:
        """The calibrated pose of a raw /odom sample (stamps in increasing order; the caller drops others).
        Disabled: the raw pose (the model is still fitted, for the summary)."""
        self.raw.add(stamp_ns, T_odom_base)
        if not self.enabled:
            return T_odom_base
        cur = _xy_yaw(T_odom_base)
        if self._prev is None:
            self._out = cur
        else:
            dt = 0.0 if self._prev_ns is None else max(0.0, (stamp_ns - self._prev_ns) * 1e-9)
            self._out = self._step(self._out, self._prev, cur, dt, self.estimate)
        self._prev, self._prev_ns = cur, stamp_ns
        return se2_matrix(*self._out)

    def note_step(self, stamp_ns: int, T_odom_base: np.ndarray, ok: bool) -> None:
        """Every front-end step: intervals of registered steps at least `min_interval_s` long are observed;
        a fallback step (the prior itself, no information) ends the interval."""
        if not ok:
            self._anchor = None
            return
        if self._anchor is not None:
            span = (stamp_ns - self._anchor[0]) * 1e-9
            if span > _MAX_INTERVAL_S:  # a gap in the scans: the registration after it is the least sure
                self._anchor = None
            elif span >= self.min_interval_s:
                self.observe(self._anchor[0], stamp_ns, np.linalg.inv(self._anchor[1]) @ T_odom_base)
                self._anchor = None
        if self._anchor is None:
            self._anchor = (stamp_ns, np.asarray(T_odom_base, dtype=float))

    @staticmethod
    def _step(out, prev, cur, dt: float, m: WheelErrorModel) -> tuple[float, float, float]:
        x0, y0, yaw0 = prev
        c0, s0 = math.cos(yaw0), math.sin(yaw0)
        ddx, ddy = cur[0] - x0, cur[1] - y0
        dx, dy = c0 * ddx + s0 * ddy, -s0 * ddx + c0 * ddy  # in the previous raw pose's frame
        dyaw = (cur[2] - yaw0 + math.pi) % (2 * math.pi) - math.pi
        if math.hypot(dx, dy) > _MAX_STEP_M:  # an odometry reset or teleport: no model of that, pass it through
            m = WheelErrorModel()
        e = m.yaw_scale * dyaw + m.yaw_bias_rad_s * dt + m.yaw_per_m * dx
        ce, se = math.cos(e / 2), math.sin(e / 2)
        k = 1.0 + m.distance_scale
        dx2, dy2 = k * (ce * dx - se * dy), k * (se * dx + ce * dy)
        ox, oy, oyaw = out
        co, so = math.cos(oyaw), math.sin(oyaw)
        return ox + co * dx2 - so * dy2, oy + so * dx2 + co * dy2, oyaw + dyaw + e

    def observe(self, t0_ns: int, t1_ns: int, T_fe_0_1: np.ndarray) -> bool:
        """One healthy registered interval (the front end's relative motion between two scan stamps).
        Returns whether it was used (both ends covered by the raw /odom)."""
        dt = (t1_ns - t0_ns) * 1e-9
        W0, W1 = self.raw.at(t0_ns), self.raw.at(t1_ns)
        if dt <= 0 or W0 is None or W1 is None:
            return False
        dx, dy, dyaw = _xy_yaw(np.linalg.inv(W0) @ W1)
        fx, fy, fyaw = _xy_yaw(T_fe_0_1)
        forget = math.exp(-dt / self.window_s)
        x = np.array([dt, dyaw, dx])
        r = (fyaw - dyaw + math.pi) % (2 * math.pi) - math.pi
        e = r - float(x @ self._fit)  # against the least-squares fit (not the shrunk estimate)
        w = self._huber(e, _SIGMA_YAW) / _SIGMA_YAW**2
        self._H = forget * self._H + w * np.outer(x, x)
        self._g = forget * self._g + w * r * x
        d = math.hypot(dx, dy)
        self._hs, self._gs = forget * self._hs, forget * self._gs
        if d > 0.05:  # distance along the wheel's direction of travel
            rd = (fx * dx + fy * dy) / d - d
            ws = self._huber(rd - self._fit_s * d, _SIGMA_D) / _SIGMA_D**2
            self._hs += ws * d * d
            self._gs += ws * rd * d
        self.observations += 1
        # the residuals' own scale (forgotten mean of e^2 / sigma^2, at least 1): sloppier registrations
        # than _SIGMA_YAW widen the estimate's uncertainty
        self._chi = forget * self._chi + (1 - forget) * min(e * e / _SIGMA_YAW**2, 100.0)
        k = max(1.0, self._chi)
        info = self._H + np.diag(1.0 / _RIDGE**2)
        self._fit = np.linalg.solve(info, self._g)
        theta = np.clip(self._fit * _shrink(float(self._fit @ info @ self._fit) / k), -_BOUND, _BOUND)
        hs = self._hs + 1.0 / _RIDGE_S**2
        self._fit_s = self._gs / hs
        s = float(np.clip(self._fit_s * _shrink(self._fit_s**2 * hs / k), -_BOUND_S, _BOUND_S))
        self.estimate = WheelErrorModel(float(theta[0]), float(theta[1]), float(theta[2]), s)
        return True

    def yaw_sigma(self, dt: float, dyaw: float, dx: float) -> float:
        """1-sigma (rad) of the yaw the applied model adds to a raw increment (dt s, dyaw rad, dx m): the
        fit's covariance (its information, scaled by the residuals' own scale) along x = (dt, dyaw, dx),
        plus the part the shrink and the bounds left out. Over a gap in the scans (dt large, the robot
        standing) this is what the calibrated wheels really know about the turn."""
        if not self.enabled:
            return 0.0
        x = np.array([dt, dyaw, dx])
        info = self._H + np.diag(1.0 / _RIDGE**2)
        cov = max(1.0, self._chi) * np.linalg.inv(info)
        applied = np.array([self.estimate.yaw_bias_rad_s, self.estimate.yaw_scale, self.estimate.yaw_per_m])
        return math.hypot(math.sqrt(max(float(x @ cov @ x), 0.0)), float(x @ (self._fit - applied)))

    @staticmethod
    def _huber(r: float, sigma: float) -> float:
        z = abs(r) / sigma
        return 1.0 if z <= _HUBER else _HUBER / z


def _shrink(m2: float) -> float:
    """Positive-part James-Stein factor for a fit whose squared Mahalanobis norm is m2: 0 below 3 sigma
    (good odometry stays as it is: noise is not applied), towards 1 for a clear error (at 10 sigma 0.91)."""
    return max(0.0, 1.0 - 9.0 / m2) if m2 > 0 else 0.0
