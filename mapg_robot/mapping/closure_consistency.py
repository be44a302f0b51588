"""Pairwise consistency of loop closures (PCM, Mangelson et al. 2018) against the odometry between them.

    chain = OdometryChain.of(graph.factors, len(graph.keyframes))
    d2 = chain.pair_distance(a, b)          # squared Mahalanobis distance of the loop a, b and the odometry form
    keep = largest_consistent_set([a, b, c], chain, CHI2_3DOF_99)   # indices into the list

Two closures a = (i_a, j_a, Z_a) and b = (i_b, j_b, Z_b) form a loop with the odometry between their
ends: i_a -Z_a-> j_a -odometry-> j_b -inv(Z_b)-> i_b -odometry-> i_a. If both are right, the loop is
the identity up to the noise of the two closures and of the odometry in it. Each closure is
compared with the chain of odometry G (keyframe poses composed from the between-factors): its
correction D_a = G(i_a) Z_a G(j_a)^-1 (global frame) is the chain's accumulated error between i_a and
j_a, exp(eta(i_a) - eta(j_a)) to first order, eta(k) = the sum of the odometry increments' errors
before k carried into the global frame (Ad(G(k+1)) xi_k). So

    e = Log(D_a^-1 D_b),  cov(e) = Ad(D_a^-1) [sum of the increments' global-frame covariances over the
        symmetric difference of [i_a, j_a) and [i_b, j_b)  +  Ad(G(i_a) Z_a) C_a Ad(G(i_a) Z_a)^T  +  the
        same of b] Ad(D_a^-1)^T

and e^T cov^-1 e <= a chi-square bound (3 dof) means the two agree. The increments' covariances are
summed once, as prefix sums S(k), so a pair costs O(1). The odometry between consecutive keyframes is
the front-end and wheel factors fused in information form (what the graph itself would make of them
without closures); an interval without a between-factor (a new session's prior) counts as unknown.

The increments are independent here (a random walk): a systematic drift (a yaw bias) grows faster than
that over long stretches, so two right closures whose loop holds a long stretch of odometry can be
found inconsistent (support is then missed, never invented); a closure alone against the odometry
would be judged the same way, which is why that is left to the travel-sized correction gates
(loop_closure.py).

The largest consistent set is the maximum clique of the graph whose edges are the consistent pairs
(exact search: the sets held here are small).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

CHI2_3DOF_99 = 11.345  # chi-square(3 dof) at 0.99
_UNKNOWN_VAR = 1e6  # variance of an interval with no odometry between its keyframes (m^2, rad^2)


def _se2(x: float, y: float, yaw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, x], [s, c, y], [0.0, 0.0, 1.0]])


def _log(T: np.ndarray) -> np.ndarray:
    """SE(2) logarithm (x, y, yaw) of a 3x3 matrix (the translation part through V(yaw)^-1)."""
    th = math.atan2(T[1, 0], T[0, 0])
    if abs(th) < 1e-9:
        return np.array([T[0, 2], T[1, 2], th])
    a = math.sin(th) / th
    b = (1.0 - math.cos(th)) / th
    Vinv = np.array([[a, b], [-b, a]]) / (a * a + b * b)
    return np.array([*(Vinv @ T[:2, 2]), th])


def _adjoint(T: np.ndarray) -> np.ndarray:
    """Ad(T) of SE(2) for (x, y, yaw) tangent vectors: T exp(xi) T^-1 = exp(Ad(T) xi)."""
    A = np.eye(3)
    A[:2, :2] = T[:2, :2]
    A[0, 2], A[1, 2] = T[1, 2], -T[0, 2]
    return A


@dataclass
class Closure:
    """What the check needs of a closure: keyframe indices i < j, the measured T_i_j (3x3 or 4x4) and its
    covariance (3x3, in j's frame as the graph's between-factor has it)."""

    i: int
    j: int
    T_i_j: np.ndarray
    cov: np.ndarray

    def matrix(self) -> np.ndarray:
        T = np.asarray(self.T_i_j, dtype=float)
        if T.shape == (3, 3):
            return T
        return _se2(T[0, 3], T[1, 3], math.atan2(T[1, 0], T[0, 0]))


class OdometryChain:
    """Keyframe poses composed from the odometry between-factors and the prefix sums of their global-frame
    covariances (module doc)."""

    def __init__(self, poses: np.ndarray, prefix_cov: np.ndarray):
        self.poses = poses  # (n, 3, 3) G(k)
        self.prefix_cov = prefix_cov  # (n, 3, 3) S(k) = sum of the increments before k, global frame

    @classmethod
    def of(cls, factors: Sequence, n: int) -> "OdometryChain":
        """From pose_graph Factors (kind 'frontend' / 'wheel' between k and k + 1; others are ignored)."""
        info = np.zeros((max(n - 1, 0), 3, 3))
        vec = np.zeros((max(n - 1, 0), 3))
        for f in factors:
            if f.kind not in ("frontend", "wheel") or f.j != f.i + 1 or not 0 <= f.i < n - 1:
                continue
            cov = np.asarray(f.cov, dtype=float) if f.cov is not None else np.diag(np.square(np.asarray(f.sigmas, dtype=float)))
            W = np.linalg.inv(cov)
            info[f.i] += W
            vec[f.i] += W @ np.asarray(f.xy_yaw, dtype=float)
        return cls.from_increments(info, vec)

    @classmethod
    def from_increments(cls, info: np.ndarray, weighted: np.ndarray) -> "OdometryChain":
        """`info` (n-1, 3, 3): the summed information of the measurements of each increment, `weighted`
        (n-1, 3): the information-weighted sum of their (x, y, yaw); an all-zero `info` = unknown."""
        m = len(info)
        poses = np.empty((m + 1, 3, 3))
        poses[0] = np.eye(3)
        S = np.zeros((m + 1, 3, 3))
        for k in range(m):
            if np.abs(info[k]).sum() == 0:
                mean, cov = np.zeros(3), np.eye(3) * _UNKNOWN_VAR
            else:
                cov = np.linalg.inv(info[k])
                mean = cov @ weighted[k]
            poses[k + 1] = poses[k] @ _se2(*mean)
            A = _adjoint(poses[k + 1])
            S[k + 1] = S[k] + A @ cov @ A.T
        return cls(poses, S)

    def _span(self, a: int, b: int) -> np.ndarray:
        lo, hi = min(a, b), max(a, b)
        return self.prefix_cov[hi] - self.prefix_cov[lo]

    def correction(self, c: Closure) -> tuple[np.ndarray, np.ndarray]:
        """(D, closure covariance in the global frame): D = G(i) Z G(j)^-1."""
        D = self.poses[c.i] @ c.matrix() @ np.linalg.inv(self.poses[c.j])
        A = _adjoint(self.poses[c.i] @ c.matrix())
        return D, A @ np.asarray(c.cov, dtype=float) @ A.T

    def pair_distance(self, a: Closure, b: Closure) -> float:
        """Squared Mahalanobis distance of the loop a and b form with the odometry (module doc)."""
        Da, Ca = self.correction(a)
        Db, Cb = self.correction(b)
        e = _log(np.linalg.inv(Da) @ Db)
        e[2] = math.remainder(e[2], 2 * math.pi)
        # symmetric difference of [i_a, j_a) and [i_b, j_b): both spans minus twice their overlap
        cov = self._span(a.i, a.j) + self._span(b.i, b.j) + Ca + Cb
        lo, hi = max(a.i, b.i), min(a.j, b.j)
        if lo < hi:
            cov = cov - 2.0 * self._span(lo, hi)
        A = _adjoint(np.linalg.inv(Da))  # D_a^-1 exp(d) D_b = exp(Ad(D_a^-1) d) D_a^-1 D_b: e's frame
        return float(e @ np.linalg.solve(A @ cov @ A.T, e))


def consistency_matrix(closures: Sequence[Closure], chain: OdometryChain, chi2: float = CHI2_3DOF_99) -> np.ndarray:
    """(n, n) bool: pair k, l agrees (the diagonal is True)."""
    n = len(closures)
    ok = np.eye(n, dtype=bool)
    for k in range(n):
        for m in range(k + 1, n):
            ok[k, m] = ok[m, k] = chain.pair_distance(closures[k], closures[m]) <= chi2
    return ok


def largest_consistent_set(closures: Sequence[Closure], chain: OdometryChain, chi2: float = CHI2_3DOF_99,
                           must_include: int | None = None) -> list[int]:
    """Indices of the largest set of pairwise consistent closures (maximum clique; ties: the earliest);
    with `must_include` the largest one holding that closure."""
    ok = consistency_matrix(closures, chain, chi2)
    n = len(closures)
    best: list[int] = []

    def grow(clique: list[int], cand: list[int]) -> None:
        nonlocal best
        if len(clique) > len(best):
            best = list(clique)
        for pos, v in enumerate(cand):
            if len(clique) + len(cand) - pos <= len(best):
                return
            grow(clique + [v], [w for w in cand[pos + 1:] if ok[v, w]])

    if must_include is None:
        grow([], list(range(n)))
    else:
        grow([must_include], [w for w in range(n) if w != must_include and ok[must_include, w]])
    return sorted(best)
