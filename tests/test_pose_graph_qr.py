"""iSAM2's Cholesky calls a long closure-free chain "indeterminate" that LM solves: the graph falls back on QR.

The fixture is the graph at which the first version stopped with "the pose graph cannot be solved" and
wrote no map: fr-clinic's real scans with 0.5 deg/s of yaw bias added to its wheel odometry
(bench/slam_drift.py) and no wheel calibration, 2,246 keyframes, 4,491 front-end / wheel / prior factors.
"""

from pathlib import Path

import gtsam
import numpy as np
import pytest

from mapg_robot.mapping.pose_graph import Factor, Keyframe, PoseGraph2D, matrix_of

FIXTURE = Path(__file__).parent / "data" / "pose_graph" / "chain_indeterminate.npz"
KINDS = ("prior", "frontend", "wheel", "loop")


def _graph() -> PoseGraph2D:
    z = np.load(FIXTURE)
    g = PoseGraph2D()
    g.keyframes = [Keyframe(k, k, matrix_of(*xyt), matrix_of(*xyt), np.zeros((0, 3))) for k, xyt in enumerate(z["se2"])]
    g.factors = [Factor(KINDS[kind], int(i), int(j), xy, sig, cov=None if np.isnan(c).any() else c)
                 for kind, (i, j), xy, sig, c in zip(z["kind"], z["ij"], z["xy_yaw"], z["sigmas"], z["cov"])]
    return g


def test_the_fixture_is_indeterminate_to_cholesky():
    """Without this the QR test below proves nothing: a fresh Cholesky iSAM2 must fail on the graph."""
    g = _graph()
    with pytest.raises(RuntimeError, match="Indeterminant|Indeterminate"):
        gtsam.ISAM2().update(g._graph_of(g.factors), g._current_values())


def test_optimize_falls_back_on_qr_and_keeps_the_map():
    g = _graph()
    before = np.array([k.T_map_base[:2, 3] for k in g.keyframes])
    g.optimize()
    assert g.stats()["isam_factorization"] == "QR"
    after = np.array([k.T_map_base[:2, 3] for k in g.keyframes])
    assert np.isfinite(after).all()
    # LM from the current estimate of a chain without closures moves it little (the estimate was iSAM2's)
    assert np.max(np.linalg.norm(after - before, axis=1)) < 1.0
    # and the graph keeps working incrementally with QR: one more keyframe 1 m ahead
    last, new = g.keyframes[-1], len(g.keyframes)
    T_new = last.T_map_base @ matrix_of(1.0, 0.0, 0.0)
    g.keyframes.append(Keyframe(new, new, T_new, T_new, np.zeros((0, 3))))
    values = gtsam.Values()
    values.insert(new, gtsam.Pose2(T_new[0, 3], T_new[1, 3], float(np.arctan2(T_new[1, 0], T_new[0, 0]))))
    g._add_factors([Factor("frontend", last.id, new, np.array([1.0, 0.0, 0.0]), np.full(3, 0.01))], values)
    g._refresh()
    assert np.linalg.norm(g.keyframes[-1].T_map_base[:2, 3] - T_new[:2, 3]) < 0.05
