"""Graduated non-convexity over a PoseGraph2D: the closures the whole graph disagrees with are taken out.

    n = reject_inconsistent(graph)   # PoseGraph2D.reject_inconsistent_closures calls this

GTSAM's GncLMOptimizer (truncated least squares) over every factor: odometry and priors are known
inliers, every loop closure is a candidate. A closure the solution gives a weight below 0.5
disagrees with the rest of the graph beyond its chi-square bound (`gnc_inlier_probability`, 3 dof)
and is taken out (its LoopClosure is marked rejected, reason "gnc: ..."). Pairwise consistency of
closures that could not stand alone is closure_consistency.py's.
"""

from __future__ import annotations

import gtsam
import numpy as np


def reject_inconsistent(graph) -> int:
    """Take GNC's outlier closures out of `graph` (a PoseGraph2D); how many."""
    loops = [k for k, f in enumerate(graph.factors) if f.kind == "loop"]
    if not loops:
        return 0
    g = graph._graph_of(graph.factors, robust=False)
    params = gtsam.GncLMParams(gtsam.LevenbergMarquardtParams())
    params.setLossType(gtsam.GncLossType.TLS)
    params.setKnownInliers([k for k, f in enumerate(graph.factors) if f.kind != "loop"])
    try:
        opt = gtsam.GncLMOptimizer(g, graph._current_values(), params)
        opt.setInlierCostThresholdsAtProbability(graph.config.loop_closure.gnc_inlier_probability)
        opt.optimize()
        weights = np.asarray(opt.getWeights(), dtype=float)
    except RuntimeError:
        return 0  # the graph as it is (Huber-robust closures) still stands
    out = {k for k in loops if weights[k] < 0.5}
    if not out:
        return 0
    by_pair = {(lc.i, lc.j): lc for lc in graph.loop_closures if lc.accepted}
    for k in out:
        f = graph.factors[k]
        lc = by_pair.get((f.i, f.j))
        if lc is not None:
            lc.accepted = False
            lc.reason = f"gnc: inconsistent with the rest of the graph (was {lc.reason})"
    graph.factors = [f for k, f in enumerate(graph.factors) if k not in out]
    graph.gnc_rejected += len(out)
    return len(out)
