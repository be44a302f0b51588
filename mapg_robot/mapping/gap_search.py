"""A motion prior whose turn is unsure, searched correlatively before the front end registers from it.

    T = search_prior(prior, sigma_yaw, inv(T_odom_prev), kiss.local_map_points(), points_base, scan2d_cfg)
    # None: no clear match (keep the wheel prior); else the corrected prior (previous base -> this base)

Why: the 2D front end registers each frame with KISS-ICP from the wheel motion since the last one.
Point-to-point ICP only corrects a prior within its basin (a few degrees on a sparse 180-beam
scan) and, started further off, converges to a wrong minimum whose fit is as tight as a right one's
(fr-clinic with 0.5 deg/s of yaw bias: at a 198 s recording gap with the robot standing, the
calibrated wheels said -32 deg, the truth was -0.5 deg, the registration agreed with the wheels to
0.4 deg and its fit claimed 0.3 deg). How sure the prior's turn is, is known: the wheel calibration's
covariance along the interval's (dt, dyaw, dx) (`WheelCalibration.yaw_sigma`; 125 deg over that gap,
where yaw bias and yaw per metre were not yet told apart). When 3 sigma passes the front end's own
deviation gate, the frame is matched against KISS-ICP's local map by branch-and-bound correlative
matching (correlative_match.py) over yaw0 +- 3 sigma (at most a full turn) and the translation the
turn can move (the prior's distance times half the turn, plus its wheel noise), centred on the prior.
The match replaces the prior only when it is clear (at least half of the points on the local map's
walls, score >= 0.5; the second best distinct pose < 0.9 of it, place recognition's ambiguity test: a
corridor that fits in both directions keeps the wheels' guess) and it moves the turn further than
the front end's own deviation gate (`max_prior_deviation_rad`, 8.6 deg), the cases where the
registration would otherwise fail or follow a wrong prior; within that gate KISS-ICP corrects the
prior itself, as before. Measured on fr-clinic (docs/decisions.md, Mapping):
the clean log's map stays bit for bit the same. Two looser rules were tried and not taken: any
clear match (the clean map moved, 6.98 -> 7.26 cm) and any match more than two yaw steps (1.1 deg)
from the prior (clean 6.98 -> 7.10 cm: at the 198 s gap the match said -0.15 deg where KISS-ICP
from the wheels had -0.45 deg, and KISS-ICP from the match ended at +0.58 deg; a single sparse scan
against the local map is not more precise than that).
"""

from __future__ import annotations

import math

import numpy as np

from mapg_robot.mapping.correlative_match import correlative_match

MIN_SCORE = 0.5  # at least half of the points on the map's walls (the prior it replaces is known to be unsure)
MAX_AMBIGUITY = 0.9  # = pose_graph.place_max_ambiguity's default
_BASE_XY_M = 0.3  # translation window floor (m): a few grid cells around the prior's own


def search_prior(prior: np.ndarray, sigma_yaw: float, T_prev_odom: np.ndarray, local_map_odom: np.ndarray,
                 points_base: np.ndarray, cfg) -> np.ndarray | None:
    """The prior (4x4, previous base -> this base) corrected by a correlative match of `points_base` (this
    frame, base frame) against `local_map_odom` (KISS-ICP's map, odom frame; `T_prev_odom` takes it into
    the previous base frame), or None when the match is not clear (module doc). `cfg`: Scan2DConfig."""
    src = np.asarray(points_base, dtype=float)[:, :2]
    src = src[np.isfinite(src).all(axis=1)]
    loc = np.asarray(local_map_odom, dtype=float).reshape(-1, 3)
    if len(src) < cfg.min_points or len(loc) < cfg.min_points:
        return None
    tgt = loc @ T_prev_odom[:3, :3].T + T_prev_odom[:3, 3]
    d = float(np.hypot(prior[0, 3], prior[1, 3]))
    reach = float(np.max(np.hypot(src[:, 0], src[:, 1]))) + 1.0
    tgt = tgt[np.hypot(tgt[:, 0], tgt[:, 1]) <= reach + d]
    if len(tgt) < cfg.min_points:
        return None
    half_turn = min(3.0 * sigma_yaw, math.pi)
    search_xy = _BASE_XY_M + 3.0 * cfg.wheel_sigma_per_m * d + d * math.sin(half_turn / 2.0)
    yaw0 = math.atan2(prior[1, 0], prior[0, 0])
    m = correlative_match(src, tgt[:, :2], yaw0=yaw0, search_xy_m=search_xy, search_yaw_rad=half_turn,
                          center_xy=(float(prior[0, 3]), float(prior[1, 3])))
    if m.score < MIN_SCORE or m.ambiguity >= MAX_AMBIGUITY:
        return None
    dev = np.linalg.inv(prior) @ m.matrix4()
    if abs(math.atan2(dev[1, 0], dev[0, 0])) <= cfg.max_prior_deviation_rad:
        return None  # within the registration's own gate: KISS-ICP corrects the prior itself, as before
    return m.matrix4()
