"""Pairwise consistency of loop closures (closure_consistency.py) and held wide-window closures
(global_closure.py, module doc 5) on a real PoseGraph2D's odometry factors."""

from __future__ import annotations

import math

import numpy as np

from mapg_robot.config.pose_graph import LoopClosureConfig
from mapg_robot.mapping.closure_consistency import (
    CHI2_3DOF_99,
    Closure,
    OdometryChain,
    largest_consistent_set,
)
from mapg_robot.mapping.global_closure import GlobalCloser
from mapg_robot.mapping.loop_closure import LoopCloser
from mapg_robot.mapping.pose_graph import PoseGraph2D
from mapg_robot.mapping.types import LoopClosure, OdometryStep
from mapg_robot.msgs.geometry import se2_matrix
from tests.test_pose_graph import T0, closure, honest_config, revisits, square_truth


def _noisy(truth, seed: int = 3, sigma_xy: float = 0.0005, sigma_yaw: float = 0.0005):
    """Odometry integrating the true motion with independent noise per 0.1 m step (below what the graph's
    honest_config models: the factors' covariances are honest)."""
    rng = np.random.default_rng(seed)
    out, T = [truth[0]], se2_matrix(*truth[0])
    for a, b in zip(truth[:-1], truth[1:]):
        rel = np.linalg.inv(se2_matrix(*a)) @ se2_matrix(*b)
        n = rng.normal(0.0, [sigma_xy, sigma_xy, sigma_yaw])
        T = T @ se2_matrix(rel[0, 3] + n[0], rel[1, 3] + n[1], math.atan2(rel[1, 0], rel[0, 0]) + n[2])
        out.append((T[0, 3], T[1, 3], math.atan2(T[1, 0], T[0, 0])))
    return out


def _graph():
    """Two laps of a 4 m square with noisy odometry, no closures yet; the graph's closer does no search
    of its own (the closures here are handed in)."""
    truth = square_truth(2)
    odo = _noisy(truth)
    closer = LoopCloser(LoopClosureConfig(enabled=False))
    g = PoseGraph2D(honest_config(), closer)
    kt = {}
    for k, (p, q) in enumerate(zip(odo, truth)):
        kf = g.add_step(OdometryStep(T0 + k * 100_000_000, se2_matrix(*p), np.zeros((0, 3)),
                                     T_odom_base_wheel=se2_matrix(*p), sigma_xyz_yaw=np.array([0.004, 0.004, 0.004, 0.002])))
        if kf is not None:
            kt[kf.id] = se2_matrix(*q)
    return g, closer, kt


def _as_closure(lc: LoopClosure) -> Closure:
    return Closure(lc.i, lc.j, lc.T_i_j, np.diag([0.02**2, 0.02**2, 0.01**2]))


def test_the_chain_covariance_is_the_propagated_step_noise():
    """n unit steps straight ahead, yaw noise sigma per step only: the end's lateral variance is
    sigma^2 * sum (k + 1)^2 about the start (the turn of step k swings the n - k - 1 m after it)."""
    n, sigma = 10, 0.01
    info = np.tile(np.diag([1e12, 1e12, 1.0 / sigma**2]), (n, 1, 1))
    weighted = np.einsum("kab,kb->ka", info, np.tile([1.0, 0.0, 0.0], (n, 1)))
    chain = OdometryChain.from_increments(info, weighted)
    assert np.allclose(chain.poses[n][:2, 2], [n, 0.0])
    S = chain.prefix_cov[n]  # left perturbation at the start's frame: (x, y, yaw)
    ks = np.arange(1, n + 1)
    assert math.isclose(S[2, 2], n * sigma**2, rel_tol=1e-6)
    assert math.isclose(S[1, 1], sigma**2 * float(np.sum(ks**2)), rel_tol=1e-6)
    assert math.isclose(S[1, 2], -sigma**2 * float(np.sum(ks)), rel_tol=1e-6)
    # two closures of the end onto the start: the same (consistent) or 10 lateral sigma apart (not)
    lateral_sd = math.sqrt(sigma**2 * float(np.sum((ks - 1) ** 2)))
    tiny = np.diag([1e-8, 1e-8, 1e-8])
    a = Closure(0, n, se2_matrix(n, 0.0, 0.0), tiny)
    b = Closure(1, n - 1, se2_matrix(n - 2, 0.0, 0.0), tiny)
    off = Closure(1, n - 1, se2_matrix(n - 2, 10.0 * lateral_sd, 0.0), tiny)
    assert chain.pair_distance(a, b) < 1e-6 < CHI2_3DOF_99 < chain.pair_distance(a, off)


def test_a_wrong_closure_among_right_ones_is_left_out_of_the_largest_consistent_set():
    g, _, kt = _graph()
    pairs = revisits(g, kt)
    right = [closure(kt, i, j) for i, j in pairs[:: len(pairs) // 4][:4]]
    i, j = pairs[len(pairs) // 2 + 2]
    wrong = closure(kt, i, j, offset_m=0.6)  # 0.6 m off along the robot: a corridor match one door further
    chain = g.odometry_chain()
    cs = [_as_closure(lc) for lc in right + [wrong]]
    assert all(chain.pair_distance(a, b) < CHI2_3DOF_99 for a in cs[:4] for b in cs[:4] if a is not b)
    assert all(chain.pair_distance(cs[-1], b) > CHI2_3DOF_99 for b in cs[:4])
    assert largest_consistent_set(cs, chain) == [0, 1, 2, 3]
    assert largest_consistent_set(cs, chain, must_include=4) == [4]


def test_a_held_closure_is_accepted_only_with_a_consistent_second_one():
    """GlobalCloser._hold on the graph's own odometry (PoseGraph2D gives its closer the chain): a right
    closure below the score floor waits, also with a second one of the same keyframe j; a wrong one
    waits and stays out when a right closure from elsewhere supports the first (and the set it agrees with)."""
    g, closer, kt = _graph()
    assert closer.odometry_chain is not None  # PoseGraph2D's hook
    gc = GlobalCloser(closer.config)
    pairs = revisits(g, kt)
    (ia, ja), (ib, jb) = pairs[2], pairs[len(pairs) - 3]
    first = closure(kt, ia, ja)
    first.reason = "place (prior window), match score 0.62"
    gc._hold(closer, first, 0.75)
    assert not first.accepted and "waits for a consistent second closure" in first.reason
    g.add_loop_closure(first)  # recorded as rejected, as LoopCloser.detect hands it over
    same_j = closure(kt, ia + 1, ja)  # right, but the same keyframe j: not a second look
    same_j.reason = "place, match score 0.57"
    gc._hold(closer, same_j, 0.75)
    assert not same_j.accepted and not first.accepted
    plausible = closure(kt, *pairs[len(pairs) // 2], offset_m=0.6)  # wrong: 0.6 m off
    plausible.reason = "place, match score 0.58"
    gc._hold(closer, plausible, 0.75)
    assert not plausible.accepted and gc.held == [first, same_j, plausible]
    second = closure(kt, ib, jb)
    second.reason = "place, match score 0.66"
    gc._hold(closer, second, 0.75)
    assert second.accepted and first.accepted and same_j.accepted and not plausible.accepted
    assert f"supported by consistent {ia + 1}-{ja}, {ib}-{jb}" in first.reason and gc._released == [first, same_j]
    assert gc.held == [plausible] and gc.supported == 3
    for lc in (second, first):  # as LoopCloser.detect hands them to the graph: the first is recorded once
        g.add_loop_closure(lc)
    assert sum(lc is first for lc in g.loop_closures) == 1 and first.accepted and second.accepted
    assert sum(f.kind == "loop" for f in g.factors) == 2
