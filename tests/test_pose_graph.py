"""Pose graph (GTSAM iSAM2, SE(2)) and loop-closure verification."""

from __future__ import annotations

import math
import os

import numpy as np
import pytest

from mapg_robot.config.pose_graph import LoopClosureConfig, PoseGraphConfig
from mapg_robot.errors import MapgError
from mapg_robot.mapping.loop_closure import LoopCloser, ring_key
from mapg_robot.mapping.pose_graph import PoseGraph2D
from mapg_robot.mapping.types import LoopClosure, OdometryStep
from mapg_robot.msgs.geometry import se2_matrix
from tests.test_map_scan2d import room_scan

T0 = 1_700_000_000_000_000_000


def square_truth(laps: int, side: float = 4.0, step: float = 0.1) -> list[tuple[float, float, float]]:
    """x, y, yaw every 0.1 m around a side x side square, turning in place at the corners."""
    poses = [(0.0, 0.0, 0.0)]
    x = y = yaw = 0.0
    for _ in range(laps):
        for _ in range(4):
            for _ in range(int(round(side / step))):
                x, y = x + step * math.cos(yaw), y + step * math.sin(yaw)
                poses.append((x, y, yaw))
            for _ in range(6):
                yaw += math.pi / 12
                poses.append((x, y, yaw))
    return poses


def drifting(truth, scale: float = 0.005, yaw_per_m: float = math.radians(0.3), yaw_scale: float = 0.005):
    """Odometry that integrates the true motion with scale errors and a yaw bias."""
    out = [truth[0]]
    T = se2_matrix(*truth[0])
    for a, b in zip(truth[:-1], truth[1:]):
        rel = np.linalg.inv(se2_matrix(*a)) @ se2_matrix(*b)
        d = math.hypot(rel[0, 3], rel[1, 3])
        yaw = math.atan2(rel[1, 0], rel[0, 0]) * (1 + yaw_scale) + yaw_per_m * d
        T = T @ se2_matrix(rel[0, 3] * (1 + scale), rel[1, 3] * (1 + scale), yaw)
        out.append((T[0, 3], T[1, 3], math.atan2(T[1, 0], T[0, 0])))
    return out


def honest_config(huber_k: float = 1.345) -> PoseGraphConfig:
    """Noise that matches `drifting` (0.5 % scale, 0.3 deg/m): what 'honest' means for the test."""
    return PoseGraphConfig.model_validate({
        "noise": {"frontend_xy_per_m": 0.01, "frontend_yaw_per_m": 0.006, "use_wheel_factors": False},
        "loop_closure": {"huber_k": huber_k}})


def build(laps: int, config: PoseGraphConfig, points=None):
    truth = square_truth(laps)
    odo = drifting(truth)
    g = PoseGraph2D(config)
    kf_truth = {}
    for k, (p, q) in enumerate(zip(odo, truth)):
        pts = points(q) if points is not None else np.zeros((0, 3))
        step = OdometryStep(T0 + k * 100_000_000, se2_matrix(*p), pts, T_odom_base_wheel=se2_matrix(*p),
                            sigma_xyz_yaw=np.array([0.004, 0.004, 0.004, 0.002]))
        kf = g.add_step(step)
        if kf is not None:
            kf_truth[kf.id] = se2_matrix(*q)
    return g, kf_truth


def ate(g: PoseGraph2D, kf_truth) -> float:
    e = [np.linalg.norm(k.T_map_base[:2, 3] - kf_truth[k.id][:2, 3]) for k in g.keyframes]
    return float(np.sqrt(np.mean(np.square(e))))


def revisits(g: PoseGraph2D, kf_truth) -> list[tuple[int, int]]:
    """(i, j): a second-lap keyframe j and the first-lap keyframe i nearest to it in truth."""
    n = len(g.keyframes)
    out = []
    for j in range(n // 2 + 2, n):
        tj = kf_truth[j]
        i = min(range(n // 2 - 2), key=lambda i: np.linalg.norm(kf_truth[i][:2, 3] - tj[:2, 3])
                + abs(math.remainder(math.atan2(kf_truth[i][1, 0], kf_truth[i][0, 0]) - math.atan2(tj[1, 0], tj[0, 0]), 2 * math.pi)))
        out.append((i, j))
    return out


def closure(kf_truth, i: int, j: int, offset_m: float = 0.0) -> LoopClosure:
    T = np.linalg.inv(kf_truth[i]) @ kf_truth[j] @ se2_matrix(offset_m, 0.0, 0.0)
    return LoopClosure(i, j, T, 0.9, 0.02, True, "test")


def test_keyframes_by_distance_and_angle():
    g, _ = build(1, honest_config())
    # 16 m of edges at 0.5 m plus four 90-degree turns at 20 degrees per keyframe
    assert 40 <= len(g.keyframes) <= 60
    assert len([f for f in g.factors if f.kind == "frontend"]) == len(g.keyframes) - 1
    assert np.allclose(g.T_map_odom, np.eye(4))  # no closure yet: map = odom


def test_one_correct_closure_fixes_a_drifting_square():
    g, kt = build(1, honest_config())
    before = ate(g, kt)
    last = len(g.keyframes) - 1
    g.add_loop_closure(closure(kt, 0, last))
    after = ate(g, kt)
    assert before > 0.15
    assert after < 0.4 * before and after < 0.08
    assert not np.allclose(g.T_map_odom, np.eye(4))


def test_injected_wrong_closure_does_not_wreck_the_map():
    results = {}
    for k in (1.345, 1e9):  # Huber vs (practically) plain least squares
        g, kt = build(2, honest_config(k))
        no_closure = ate(g, kt)
        pairs = revisits(g, kt)
        for i, j in pairs[:: len(pairs) // 3][:3]:
            g.add_loop_closure(closure(kt, i, j))
        good = ate(g, kt)
        i, j = pairs[len(pairs) // 2 + 1]
        g.add_loop_closure(closure(kt, i, j, offset_m=3.0))  # 3 m off, injected past the gates
        results[k] = (no_closure, good, ate(g, kt))
    no_closure, good, with_wrong = results[1.345]
    assert good < 0.5 * no_closure
    assert with_wrong < 0.1 and with_wrong < 1.3 * good  # bounded: the wrong closure barely moves the map
    assert results[1e9][2] > 3 * with_wrong  # without the robust kernel it would


def test_save_load_round_trip(tmp_path):
    lc = LoopCloser(LoopClosureConfig())
    g, kt = build(1, honest_config(), points=lambda q: room_scan(q[0] - 2.0, q[1] - 2.0, q[2], n=180))
    g.loop_closer = lc
    g.add_loop_closure(closure(kt, 0, len(g.keyframes) - 1))
    g.add_loop_closure(LoopClosure(1, 20, np.eye(4), 0.1, float("inf"), False, "rejected for the record"))
    path = g.save(tmp_path / "map" / "pose_graph.npz")
    assert [p.name for p in path.parent.iterdir()] == ["pose_graph.npz"]  # no temp file left
    h = PoseGraph2D.load(path, loop_closer=lc)
    assert len(h.keyframes) == len(g.keyframes) and len(h.factors) == len(g.factors)
    for a, b in zip(g.keyframes, h.keyframes):
        assert a.stamp_ns == b.stamp_ns and np.allclose(a.T_map_base, b.T_map_base, atol=1e-4)
        assert np.allclose(a.points_base, b.points_base, atol=1e-5) and np.allclose(a.T_odom_base, b.T_odom_base)
        assert b.descriptor is not None
    assert [(c.i, c.j, c.accepted, c.reason) for c in h.loop_closures] == [(c.i, c.j, c.accepted, c.reason) for c in g.loop_closures]
    assert h.config == g.config
    # resume: a new session (new odom frame) continues the map
    h.begin_session(h.T_map_odom)
    kf = h.add_step(OdometryStep(T0 + 10**12, np.eye(4), np.zeros((0, 3))))
    assert kf is not None and kf.id == len(g.keyframes)
    assert np.allclose(kf.T_map_base, g.keyframes[-1].T_map_base @ np.linalg.inv(g.keyframes[-1].T_odom_base), atol=1e-6)


def test_load_rejects_other_files(tmp_path):
    bad = tmp_path / "x.npz"
    bad.write_bytes(b"not a zip")
    with pytest.raises(MapgError, match="not a readable"):
        PoseGraph2D.load(bad)
    with pytest.raises(MapgError, match="does not exist"):
        PoseGraph2D.load(tmp_path / "missing.npz")
    np.savez(tmp_path / "other.npz", meta=np.frombuffer(b'{"format": "other/9"}', dtype=np.uint8))
    with pytest.raises(MapgError, match="format 'other/9'"):
        PoseGraph2D.load(tmp_path / "other.npz")


def test_save_is_atomic_when_interrupted(tmp_path, monkeypatch):
    g, _ = build(1, honest_config())
    path = g.save(tmp_path / "pg.npz")
    old = path.read_bytes()

    def boom(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(os, "replace", boom)
    g.add_step(OdometryStep(T0 + 10**11, se2_matrix(9, 9, 0), np.zeros((0, 3))))
    with pytest.raises(KeyboardInterrupt):
        g.save(path)
    assert path.read_bytes() == old and sorted(p.name for p in tmp_path.iterdir()) == ["pg.npz"]


# -- loop-closure verification ------------------------------------------------------------------
def test_verification_accepts_right_and_rejects_wrong():
    lc = LoopCloser(LoopClosureConfig())
    target = room_scan(0.0, 0.0, 0.0, seed=1)
    true_T = se2_matrix(0.4, -0.2, math.radians(12))
    source = room_scan(0.4, -0.2, math.radians(12), seed=2)
    prior = true_T @ se2_matrix(0.08, -0.05, math.radians(2))  # a drifted estimate
    ok = lc.verify(source, target, prior, travel_m=20.0, ids=(3, 40))
    assert ok.accepted, ok.reason
    err = np.linalg.inv(true_T) @ ok.T_i_j
    assert np.linalg.norm(err[:2, 3]) < 0.02 and abs(math.degrees(math.atan2(err[1, 0], err[0, 0]))) < 0.5
    # another place that happens to be near in the estimate
    other = room_scan(0.5, -1.0, 0.3, seed=3, variant=1)
    bad = lc.verify(other, target, prior, travel_m=20.0, ids=(3, 41))
    assert not bad.accepted and ("fitness" in bad.reason or "rmse" in bad.reason)
    # the right place, but the correction is implausible for 2 m of travel (prior 3 m off)
    far = lc.verify(source, target, true_T @ se2_matrix(3.0, 0.0, 0.0), travel_m=2.0, ids=(3, 42))
    assert not far.accepted


def test_global_alignment_when_the_prior_is_poor():
    lc = LoopCloser(LoopClosureConfig())
    target = room_scan(0.0, 0.0, 0.0, seed=1)
    true_T = se2_matrix(0.6, 0.3, math.radians(40))
    source = room_scan(0.6, 0.3, math.radians(40), seed=2)
    prior = true_T @ se2_matrix(0.9, -0.6, math.radians(35))  # ICP from here cannot converge
    res = lc.verify(source, target, prior, travel_m=150.0, ids=(0, 99))
    assert res.accepted and res.reason.startswith("fpfh+ransac+icp"), res.reason
    err = np.linalg.inv(true_T) @ res.T_i_j
    assert np.linalg.norm(err[:2, 3]) < 0.02 and lc.global_alignments == 1


def test_ring_key_is_rotation_invariant_and_place_specific():
    a = ring_key(room_scan(0.2, 0.1, 0.0))
    b = ring_key(room_scan(0.2, 0.1, 2.0, seed=5))
    c = ring_key(room_scan(0.0, 0.0, 0.0, variant=1))
    assert np.linalg.norm(a - b) < 0.15 < np.linalg.norm(a - c)


def test_detection_in_a_graph_with_scans():
    cfg = honest_config()
    cfg.loop_closure.exclude_recent_s = 1.0
    g, kt = build(1, cfg, points=lambda q: room_scan(q[0] - 2.0, q[1] - 2.0, q[2], n=360, seed=int(q[0] * 100)))
    lc = LoopCloser(cfg.loop_closure)
    g.loop_closer = lc
    before = ate(g, kt)
    found = lc.detect(g.keyframes, g.path_m)
    for c in found:
        g.add_loop_closure(c)
    assert any(c.accepted for c in found)
    assert ate(g, kt) < before


def test_default_log_maps_within_target():
    """The whole 2D stack on logs/default.mcap: keyframe ATE (SE(2)-aligned) <= 3 cm with closures."""
    import json

    from mapg_robot.calibration import load_calibration
    from mapg_robot.mapping.scan2d import Scan2DFrontEnd
    from mapg_robot.mapping.tf_buffer import StaticTf
    from tests.conftest import REPO

    cfg = PoseGraphConfig()
    g = PoseGraph2D(cfg, LoopCloser(cfg.loop_closure))
    for step in Scan2DFrontEnd(static_tf=StaticTf(load_calibration("ai_worker"))).steps_from_log(REPO / "logs/default.mcap"):
        g.add_step(step)
    g.optimize()
    gt = np.asarray(json.loads((REPO / "logs/default.gt.json").read_text())["trajectory"])
    stamps, T = g.trajectory()
    t = stamps * 1e-9
    ref = np.stack([np.interp(t, gt[:, 0], gt[:, 1]), np.interp(t, gt[:, 0], gt[:, 2])], axis=1)
    est = T[:, :2, 3]
    # SE(2) alignment (Kabsch, no scale)
    mr, me = ref.mean(0), est.mean(0)
    U, _, Vt = np.linalg.svd((est - me).T @ (ref - mr))
    R = (U @ np.diag([1, np.sign(np.linalg.det(U @ Vt))]) @ Vt).T
    err = np.linalg.norm((est - me) @ R.T + mr - ref, axis=1)
    accepted = [c for c in g.loop_closures if c.accepted]
    assert len(accepted) >= 5 and all(c.fitness >= cfg.loop_closure.min_fitness for c in accepted)
    assert float(np.sqrt(np.mean(err**2))) < 0.03


def test_load_rejects_an_incomplete_graph(tmp_path):
    np.savez(tmp_path / "half.npz", meta=np.frombuffer(b'{"format": "mapg-pose-graph-2d/1", "config": {}}', dtype=np.uint8))
    with pytest.raises(MapgError, match="incomplete"):
        PoseGraph2D.load(tmp_path / "half.npz")


def test_gnc_takes_an_injected_wrong_closure_out_before_the_final_optimisation():
    g, kt = build(2, honest_config(1.345))
    pairs = revisits(g, kt)
    for i, j in pairs[:: len(pairs) // 3][:3]:
        g.add_loop_closure(closure(kt, i, j))
    g.optimize()
    good = ate(g, kt)
    assert g.gnc_rejected == 0  # three true closures stay
    i, j = pairs[len(pairs) // 2 + 1]
    g.add_loop_closure(closure(kt, i, j, offset_m=3.0))  # 3 m off, injected past the gates
    g.optimize()
    assert g.gnc_rejected == 1 and sum(f.kind == "loop" for f in g.factors) == 3
    wrong = [lc for lc in g.loop_closures if (lc.i, lc.j) == (i, j)][0]
    assert not wrong.accepted and wrong.reason.startswith("gnc:")
    assert ate(g, kt) < 1.05 * good + 1e-3


def test_a_place_closure_gnc_takes_out_at_once_does_not_tighten_the_drift_bounds():
    """A closure re-anchors the estimate, so the local search after it expects less drift
    (LoopCloser.effective_travel); one that GNC takes out at once re-anchored nothing."""
    g, kt = build(2, honest_config(1.345))
    pairs = revisits(g, kt)
    for i, j in pairs[: len(pairs) // 2][:: len(pairs) // 6][:3]:
        g.add_loop_closure(closure(kt, i, j))
    anchored = g._last_closure_path
    i, j = pairs[-1]
    wrong = closure(kt, i, j, offset_m=3.0)
    wrong.reason = "place: injected"  # place recognition's: GNC runs when it is added
    g.add_loop_closure(wrong)
    assert not wrong.accepted and wrong.reason.startswith("gnc:")
    assert anchored is not None and g._last_closure_path == anchored < g.path_m[j]
    right = closure(kt, i, j)
    right.reason = "place: right"
    g.add_loop_closure(right)
    assert right.accepted and g._last_closure_path == g.path_m[j]


def test_frontend_refine_replaces_a_front_end_motion_that_is_centimetres_off():
    """noise.frontend_refine: the factor between keyframes is the clouds registered directly, not the
    (here 3 cm / 0.6 deg wrong) front-end motion; off, the front end's motion is the factor."""
    truth = [(0.0, 0.0, 0.0), (0.6, 0.1, math.radians(5))]
    told = [(0.0, 0.0, 0.0), (0.63, 0.08, math.radians(5.6))]
    out, sig = {}, {}
    for refine in (False, True):
        cfg = PoseGraphConfig()
        cfg.noise.frontend_refine = refine
        cfg.loop_closure.enabled = False
        g = PoseGraph2D(cfg)
        for k, (p, q) in enumerate(zip(told, truth)):
            g.add_step(OdometryStep(T0 + k * 10**9, se2_matrix(*p), room_scan(*q, seed=k)))
        f = next(f for f in g.factors if f.kind == "frontend")
        out[refine], sig[refine] = f.xy_yaw, f.sigmas
    true_rel = np.linalg.inv(se2_matrix(*truth[0])) @ se2_matrix(*truth[1])
    for refine, limit_m in ((False, 0.02), (True, 0.003)):
        x, y, yaw = out[refine]
        err = math.hypot(x - true_rel[0, 3], y - true_rel[1, 3])
        assert (err < limit_m) if refine else (err > limit_m)
    assert abs(out[True][2] - math.radians(5)) < math.radians(0.1)
    # the step's 2 cm front-end sigma is about the chained motion: the direct registration has its fit's
    assert sig[False][0] > 0.02 and sig[True][0] < 0.012
