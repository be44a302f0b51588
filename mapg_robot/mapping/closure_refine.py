"""A loop closure re-registered point-to-line both ways, its two answers' disagreement in its covariance.

Open3D's point-to-point ICP (loop_closure.py) on a 16-ring lidar's sparse rings leaves a verified
closure 5-17 mm off (seeds 1, 2, 3, 7 of the simulated apartment against ground truth; the
consecutive-keyframe factors of `noise.frontend_refine`, registered point-to-line on the xy
projection, are 2-3 mm off). Each accepted closure is therefore registered again with the same
point-to-line fit (fit_information.refine_registration), from ICP's answer, twice:

- forward: j's points onto i's lines, giving T_i_j;
- reverse: i's points onto j's lines, giving T_j_i, inverted.

With the views overlapping well both land within a few millimetres of each other and of the
truth. Where the views share only part of what they see (a revisit from the doorway of a room,
fitness 0.55-0.65) the unmatched part of each cloud pulls its own way and the two answers differ
by centimetres — on seed 2 a closure 49 mm off after ICP (71 mm forward) had them 36 mm apart,
while the fit's Hessian, summed over thousands of points, claimed 2 mm. The measurement becomes
the two answers' mean and the covariance gains d d^T (d = their difference, in j's frame): the
registration's own estimate of how far it can be off, so such a closure weighs little against
the keyframe chain and GNC tests it on the right scale. Neither direction converging: ICP's
answer stays; only one: the other is started again from its answer (ICP's can be out of the
fit's reach: pairing the two faces of a wall seen from its two sides held one 10 cm off on seed
5), and if it still fails the one, with no extra term. Both fits pair a point only with a surface
its own sensor faces (refine_registration's `faces`).
"""

from __future__ import annotations

import math

import numpy as np

from mapg_robot.mapping.fit_information import refine_registration


def _xyt(T: np.ndarray) -> np.ndarray:
    return np.array([T[0, 3], T[1, 3], math.atan2(T[1, 0], T[0, 0])])


def _matrix(x: float, y: float, yaw: float, z: float) -> np.ndarray:
    T = np.eye(4)
    c, s = math.cos(yaw), math.sin(yaw)
    T[:2, :2] = [[c, -s], [s, c]]
    T[0, 3], T[1, 3], T[2, 3] = x, y, z
    return T


def two_way_refine(src_j: np.ndarray, tgt_i: np.ndarray, T_i_j: np.ndarray,
                   max_corr_m: float = 0.2) -> tuple[np.ndarray, np.ndarray] | None:
    """(T_i_j 4x4, extra covariance 3x3 in j's frame) from the forward and reverse point-to-line fits
    started at `T_i_j` (module doc); None when neither converges (keep the caller's T_i_j)."""
    T0 = np.asarray(T_i_j, dtype=float)
    fwd = refine_registration(src_j, tgt_i, T0, max_corr_m=max_corr_m)
    rev = refine_registration(tgt_i, src_j, np.linalg.inv(T0), max_corr_m=max_corr_m)
    if fwd is None and rev is not None:  # a second chance from the other's answer: ICP's may be out of reach
        fwd = refine_registration(src_j, tgt_i, np.linalg.inv(rev), max_corr_m=max_corr_m)
    elif rev is None and fwd is not None:
        rev = refine_registration(tgt_i, src_j, np.linalg.inv(fwd), max_corr_m=max_corr_m)
    if fwd is None and rev is None:
        return None
    if fwd is None or rev is None:
        return (fwd if fwd is not None else np.linalg.inv(rev)), np.zeros((3, 3))
    a, b = _xyt(fwd), _xyt(np.linalg.inv(rev))
    dyaw = math.atan2(math.sin(a[2] - b[2]), math.cos(a[2] - b[2]))
    mid = np.array([(a[0] + b[0]) / 2, (a[1] + b[1]) / 2, a[2] - dyaw / 2])
    c, s = math.cos(mid[2]), math.sin(mid[2])
    dx, dy = a[0] - b[0], a[1] - b[1]
    d = np.array([c * dx + s * dy, -s * dx + c * dy, dyaw])  # the difference in j's frame (GTSAM's tangent)
    return _matrix(*mid, z=float(T0[2, 3])), np.outer(d, d)
