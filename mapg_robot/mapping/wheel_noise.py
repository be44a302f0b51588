"""The wheel odometry's real noise, estimated from the data (see WheelNoiseEstimate)."""

from __future__ import annotations

import math
from collections import deque

import numpy as np


class WheelNoiseEstimate:
    """How much worse than the configured model this robot's wheel odometry is, from the data.

    Per keyframe with a healthy front end, the wheel's relative motion is compared with the
    front end's: r = |error| / model sigma, for translation and yaw. With Gaussian errors of the
    modelled size the median of r is 1.177 (2D norm) and 0.674 (|yaw|); the ratio of the observed
    median over the last `window` keyframes to that is the factor the wheel sigmas need. It only
    ever inflates them (>= 1): a worse encoder (Intel's) gets weaker wheel factors, a good one keeps
    the configured model. Needs 20 samples before it acts.

    The calibrated wheels' own yaw uncertainty (OdometryStep.wheel_cal_yaw_sigma: the wheel
    calibration's covariance along each step's (dt, dyaw, dx), summed over a keyframe interval: one
    model error, so the steps' errors add) is a floor the graph puts under the factor's yaw sigma,
    the larger of the two, not their root-sum-square: in normal driving this scale, measured on the
    calibrated wheels against the front end, already holds the calibration's residual (adding it
    again would count it twice, and would change every factor); across a recording gap with the
    robot standing the calibration's covariance is larger by orders (125 deg over fr-clinic's 198 s
    gap against ~2 deg) and is then the sigma whichever rule combines them. Such a factor's xy sigma
    is then at least its travel times that yaw sigma (at most the travel): the unsure turn rotates
    the travel after it (fr-clinic with 0.5 deg/s drift: the wheels' xy across its three gaps was
    0.19-0.31 m, 7-22 sigma, from the front end's).
    """

    def __init__(self, window: int = 200):
        self._r_xy: deque[float] = deque(maxlen=window)
        self._r_yaw: deque[float] = deque(maxlen=window)
        self.scale = (1.0, 1.0)

    def add(self, T_wheel: np.ndarray, T_frontend: np.ndarray, sigma_xy: float, sigma_yaw: float) -> None:
        e = np.linalg.inv(T_frontend) @ T_wheel
        self._r_xy.append(float(np.hypot(e[0, 3], e[1, 3])) / sigma_xy)
        self._r_yaw.append(abs(math.atan2(e[1, 0], e[0, 0])) / sigma_yaw)
        if len(self._r_xy) >= 20:
            self.scale = (max(1.0, float(np.median(self._r_xy)) / 1.1774), max(1.0, float(np.median(self._r_yaw)) / 0.6745))
