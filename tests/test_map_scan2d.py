"""2D-scan front end: KISS-ICP wrapper, scan merging, deskew, bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mapg_robot.calibration import load_calibration
from mapg_robot.config.mapping_odom import KissIcpConfig, MappingOdomConfig
from mapg_robot.errors import CalibrationError, MapgError
from mapg_robot.mapping.odometry_kiss import KissOdometry, project_se2
from mapg_robot.mapping.planar_odom import PlanarOdomBuffer, deskew_wheel
from mapg_robot.mapping.scan2d import Scan2DFrontEnd
from mapg_robot.mapping.scan_merge import ScanMerger, ScanStats
from mapg_robot.mapping.tf_buffer import StaticTf
from mapg_robot.mapping.types import SensorFrame
from mapg_robot.msgs.geometry import se2_matrix
from mapg_robot.msgs.sensors import laserscan_msg

T0 = 1_700_000_000_000_000_000
LIDAR_Z = 0.344


# -- a synthetic 2D room and a ray caster (shared with test_pose_graph) ------------------------
def room_segments(variant: int = 0) -> np.ndarray:
    """(M, 4) wall segments x0, y0, x1, y1 of a 10 x 6 m room with furniture (asymmetric)."""
    segs: list[tuple[float, float, float, float]] = []

    def box(x0: float, y0: float, x1: float, y1: float) -> None:
        segs.extend([(x0, y0, x1, y0), (x1, y0, x1, y1), (x1, y1, x0, y1), (x0, y1, x0, y0)])

    if variant == 0:
        box(-5, -3, 5, 3)
        box(1.0, 0.8, 1.6, 1.4)
        box(-3.0, -2.0, -2.2, -1.5)
        box(2.5, -2.2, 3.5, -1.8)
        segs += [(-1.0, 3.0, -1.0, 1.5), (-4.0, 0.5, -2.5, 0.5)]
    else:  # another place: a narrow L-shaped room
        segs += [(-2, -4, 2, -4), (2, -4, 2, 0), (2, 0, 6, 0), (6, 0, 6, 2), (6, 2, -2, 2), (-2, 2, -2, -4)]
        box(0.0, -2.0, 0.4, -1.0)
    return np.array(segs, dtype=float)


def cast_ranges(x: float, y: float, yaw: float, angles: np.ndarray, segs: np.ndarray) -> np.ndarray:
    """Ranges (N,) of beams at `angles` (sensor frame) from a sensor at (x, y, yaw); inf = no hit."""
    a = yaw + np.asarray(angles)
    d = np.stack([np.cos(a), np.sin(a)], axis=1)
    A, e = segs[:, :2], segs[:, 2:] - segs[:, :2]
    den = d[:, None, 0] * e[None, :, 1] - d[:, None, 1] * e[None, :, 0]
    den = np.where(np.abs(den) < 1e-12, np.nan, den)
    w = A[None] - np.array([x, y])
    t = (w[..., 0] * e[None, :, 1] - w[..., 1] * e[None, :, 0]) / den
    u = (w[..., 0] * d[:, None, 1] - w[..., 1] * d[:, None, 0]) / den
    t = np.where((t > 0) & (u >= 0) & (u <= 1), t, np.inf)
    return np.min(np.nan_to_num(t, nan=np.inf), axis=1)


def room_scan(x: float, y: float, yaw: float, n: int = 720, noise: float = 0.005, seed: int = 0,
              variant: int = 0) -> np.ndarray:
    """(N, 3) points in base_link of a 360-degree planar scan at base pose (x, y, yaw), z = 0.344."""
    ang = np.linspace(-math.pi, math.pi, n, endpoint=False)
    r = cast_ranges(x, y, yaw, ang, room_segments(variant))
    r = r + np.random.default_rng(seed).normal(0.0, noise, r.shape)
    ok = np.isfinite(r)
    return np.stack([r[ok] * np.cos(ang[ok]), r[ok] * np.sin(ang[ok]), np.full(ok.sum(), LIDAR_Z)], axis=1)


def _yaw(T: np.ndarray) -> float:
    return math.atan2(T[1, 0], T[0, 0])


# -- KISS-ICP wrapper ----------------------------------------------------------------------------
def test_kiss_wrapper_recovers_known_motion():
    odo = KissOdometry(KissIcpConfig(voxel_size=0.1), planar=True)
    odo.register(room_scan(0.3, -0.4, 0.1, seed=1))
    true_rel = np.linalg.inv(se2_matrix(0.3, -0.4, 0.1)) @ se2_matrix(0.55, -0.3, 0.1 + math.radians(4.0))
    T = odo.register(room_scan(0.55, -0.3, 0.1 + math.radians(4.0), seed=2))
    err = np.linalg.inv(true_rel) @ T
    assert np.linalg.norm(err[:2, 3]) < 0.01
    assert abs(math.degrees(_yaw(err))) < 0.5
    assert T[2, 3] == 0.0 and np.allclose(T[2, :3], [0, 0, 1])  # planar projection
    assert odo.deskewed_points.shape[1] == 3 and len(odo.registered_points) > 50


def test_kiss_wrapper_rejects_bad_shapes():
    odo = KissOdometry(KissIcpConfig())
    with pytest.raises(MapgError, match="shape"):
        odo.register(np.zeros((10, 2)))
    with pytest.raises(MapgError, match="timestamps"):
        KissOdometry(KissIcpConfig(deskew=True)).register(np.ones((10, 3)), np.zeros(3))


def test_motion_prior_keeps_track_through_in_place_turns():
    yaws = [0.0, 0.0, 0.0]
    for r in (0.17, 0.17, -0.17, -0.17, 0.17, 0.17, 0.17, -0.17, 0.17, 0.0, 0.17, 0.17, -0.17):
        yaws.append(yaws[-1] + r)  # start-stop turning at ~1.7 rad/s, 10 Hz
    errors = {}
    for use_prior in (False, True):
        odo = KissOdometry(KissIcpConfig(), planar=True)
        for k, yaw in enumerate(yaws):
            prior = se2_matrix(0, 0, yaw - yaws[k - 1]) if use_prior and k else None
            T = odo.register(room_scan(0.5, 0.2, yaw, seed=k, noise=0.01), None, prior)
        errors[use_prior] = abs(math.degrees(_yaw(T) - yaws[-1]))
    assert errors[True] < 0.5
    assert errors[False] > 5 * max(errors[True], 0.2)


# -- scan merging ----------------------------------------------------------------------------------
def _static_tf() -> StaticTf:
    return StaticTf(load_calibration("ai_worker"))


def _scan(t_ns: int, frame: str, ranges, angle_min: float = 0.0, inc: float = 0.01, scan_time: float = 0.1):
    return laserscan_msg(np.asarray(ranges, float), t_ns, frame, angle_min, inc, 0.05, 20.0, scan_time=scan_time)


def test_scan_merge_known_answer():
    stats = ScanStats()
    m = ScanMerger(["/scan_left"], _static_tf(), 0.051, stats)
    (frame,) = m.add("/scan_left", _scan(T0, "lidar_l_link", [2.0, np.inf, np.nan, 0.01]))
    assert frame.points_base.shape == (1, 3)
    assert np.allclose(frame.points_base[0], [-0.111881, 2.24, 0.34432], atol=1e-9)
    assert stats.nonfinite_beams == 2 and stats.out_of_range_beams == 1


def test_scan_pairing_dropouts_and_bad_stamps():
    stats = ScanStats()
    m = ScanMerger(["/scan_left", "/scan_right"], _static_tf(), 0.051, stats)
    ms = 1_000_000
    frames = []
    frames += m.add("/scan_left", _scan(T0 + 3 * ms, "lidar_l_link", [2.0] * 10, scan_time=0.01))
    frames += m.add("/scan_right", _scan(T0 + 53 * ms, "lidar_r_link", [3.0] * 10, scan_time=0.01))
    assert len(frames) == 1 and len(frames[0].points_base) == 20  # a pair half a period apart
    assert frames[0].stamp_ns == T0 + 53 * ms + 9 * ms  # the latest beam
    assert frames[0].time_s.min() == pytest.approx(-0.059) and frames[0].time_s.max() == 0.0
    frames += m.add("/scan_left", _scan(T0 + 103 * ms, "lidar_l_link", [2.0] * 10))
    frames += m.add("/scan_left", _scan(T0 + 203 * ms, "lidar_l_link", [2.0] * 10))  # right one missing
    assert len(frames) == 2 and stats.singles == 1
    frames += m.add("/scan_left", _scan(T0 + 203 * ms, "lidar_l_link", [2.0] * 10))  # duplicate
    frames += m.add("/scan_left", _scan(T0 + 150 * ms, "lidar_l_link", [2.0] * 10))  # out of order
    frames += m.add("/scan_right", _scan(T0 + 253 * ms, "lidar_r_link", [np.inf] * 10))  # empty
    assert stats.duplicates == 1 and stats.out_of_order == 1 and stats.empty_scans == 1
    assert len(frames) == 3 and len(frames[-1].points_base) == 10
    assert stats.pairs == 2


def test_missing_extrinsic_names_the_frame():
    m = ScanMerger(["/scan"], StaticTf(), 0.05, ScanStats())
    with pytest.raises(CalibrationError, match="lidar_x_link"):
        m.add("/scan", _scan(T0, "lidar_x_link", [1.0]))


def test_wheel_deskew_undoes_turning_distortion():
    rate = 1.5  # rad/s in place
    wheel = PlanarOdomBuffer()
    for k in range(-5, 20):
        t = T0 + k * 20_000_000
        wheel.add(t, se2_matrix(0.0, 0.0, rate * k * 0.02))
    ang = np.linspace(-2.3, 2.3, 400)
    dt = np.linspace(0.0, 0.1, 400)
    ref_ns = T0 + 100_000_000
    pts, truth = [], []
    for a, d in zip(ang, dt):  # a beam taken at T0 + d while the base turns
        yaw = rate * d
        r = cast_ranges(0.0, 0.0, yaw, [a], room_segments())[0]
        p_then = np.array([r * math.cos(a), r * math.sin(a), 0.344])
        pts.append(p_then)
        c, s = math.cos(yaw - rate * 0.1), math.sin(yaw - rate * 0.1)  # the same point in base at ref time
        truth.append([c * p_then[0] - s * p_then[1], s * p_then[0] + c * p_then[1], 0.344])
    frame = SensorFrame(ref_ns, "scan2d", np.array(pts), time_s=dt - 0.1)
    out = deskew_wheel(frame, wheel)
    assert np.abs(out - np.array(truth)).max() < 1e-6
    assert np.abs(np.array(pts) - np.array(truth)).max() > 0.3  # the distortion was real


# -- the front end on logs ---------------------------------------------------------------------------
def test_front_end_on_default_log_head(tmp_path):
    import json

    from mapg_robot.logio.reader import read_messages
    from mapg_robot.msgs import deserialize
    from tests.conftest import REPO

    fe = Scan2DFrontEnd(MappingOdomConfig(), _static_tf())
    steps = []
    for msg in read_messages(REPO / "logs/default.mcap", set(fe.topics) | {"/odom", "/tf_static"}):
        steps += fe.process(msg.topic, deserialize(msg.cdr, msg.msgtype), msg.log_time_ns)
        if len(steps) >= 200:
            break
    assert fe.stats.pairs >= 199 and fe.stats.fallback == 0
    gt = np.asarray(json.loads((REPO / "logs/default.gt.json").read_text())["trajectory"])
    from scipy.spatial.transform import Rotation

    gyaw = np.unwrap(Rotation.from_quat(gt[:, 4:8]).as_euler("xyz")[:, 2])
    G0 = None
    errs = []
    for s in steps:
        t = s.stamp_ns * 1e-9
        G = se2_matrix(np.interp(t, gt[:, 0], gt[:, 1]), np.interp(t, gt[:, 0], gt[:, 2]), np.interp(t, gt[:, 0], gyaw))
        if G0 is None:
            G0, E0 = G, s.T_odom_base
        rel_g, rel_e = np.linalg.inv(G0) @ G, np.linalg.inv(E0) @ s.T_odom_base
        errs.append(np.linalg.norm(rel_g[:2, 3] - rel_e[:2, 3]))
    assert max(errs) < 0.05  # 20 s, ~7 m with turns: KISS-ICP + wheel prior stays within 5 cm unaligned
    assert all(s.points_base.shape[1] == 3 and len(s.points_base) > 100 for s in steps)
    assert all(np.allclose(s.T_odom_base, project_se2(s.T_odom_base)) for s in steps)


def test_log_without_scans_is_a_clear_error(small_log):
    path, _ = small_log
    fe = Scan2DFrontEnd(MappingOdomConfig(), _static_tf())
    with pytest.raises(MapgError, match="no usable scans on /scan_left, /scan_right"):
        list(fe.steps_from_log(path))


def test_single_topic_config_and_dropout_fallback():
    cfg = MappingOdomConfig.model_validate({"scan2d": {"topics": ["/scan"], "rate_hz": 5}})
    tf = StaticTf()
    tf.add("base_link", "laser", np.eye(4))
    fe = Scan2DFrontEnd(cfg, tf)
    ang0, inc = -math.pi / 2, math.pi / 180
    steps = []
    for k in range(12):
        t = T0 + k * 200_000_000
        fe.add_odom(t, se2_matrix(0.05 * k, 0.0, 0.0))
        ranges = cast_ranges(0.05 * k, 0.0, 0.0, ang0 + inc * np.arange(180), room_segments())
        if k == 6:
            ranges[:] = np.inf  # a dropout: empty scan
        steps += fe.process("/scan", laserscan_msg(ranges, t, "laser", ang0, inc, 0.05, 20.0), t)
    steps += fe.finish()
    assert len(steps) == 12 and fe.stats.too_few_points == 1 and not steps[6].ok
    assert steps[6].sigma_xyz_yaw[0] > steps[5].sigma_xyz_yaw[0]
    assert abs(steps[-1].T_odom_base[0, 3] - 0.55) < 0.02


def test_preset_file_validates_and_matches_the_code_defaults():
    import yaml

    from mapg_robot.config.app import load_config
    from mapg_robot.config.pose_graph import PoseGraphConfig
    from tests.conftest import REPO

    data = yaml.safe_load((REPO / "configs/mapping_scan2d.yaml").read_text())["mapping"]
    assert MappingOdomConfig.model_validate(data["odom"]) == MappingOdomConfig()
    assert PoseGraphConfig.model_validate(data["pose_graph"]) == PoseGraphConfig()
    cfg = load_config(REPO / "configs/mapping_scan2d.yaml", environ={})
    assert cfg.mapping.odom.scan2d.deskew == "wheel"
    with pytest.raises(Exception, match="voxel"):
        MappingOdomConfig.model_validate({"kiss": {"voxel_size": -1}})
    with pytest.raises(Exception, match="extra"):
        MappingOdomConfig.model_validate({"scan2d": {"deskw": "kiss"}})


def test_register_drops_nonfinite_points():
    fe = Scan2DFrontEnd(MappingOdomConfig(), _static_tf())
    pts = room_scan(0.0, 0.0, 0.0)
    pts[::10] = np.nan
    step = fe.register(SensorFrame(T0, "scan2d", pts, time_s=np.zeros(len(pts))))
    assert step.ok and np.isfinite(step.points_base).all()
    assert fe.stats.nonfinite_beams == len(pts[::10]) and fe.stats.no_wheel == 1
