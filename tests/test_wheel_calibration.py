"""Known answers of the online wheel-odometry calibration (mapping/wheel_calibration.py)."""

import math

import numpy as np

from mapg_robot.mapping.wheel_calibration import WheelCalibration, WheelErrorModel, _xy_yaw
from mapg_robot.msgs.geometry import se2_matrix as _pose

ODOM_HZ, SCAN_HZ = 50, 10


def _truth(duration_s: float = 300.0) -> tuple[np.ndarray, np.ndarray]:
    """Stamps (ns) and true x, y, yaw of a base that drives, turns both ways and stands (50 Hz)."""
    n = int(duration_s * ODOM_HZ)
    t = np.arange(n) / ODOM_HZ
    v = np.where((t % 40) < 30, 0.5, 0.0)  # drives 30 s, stands 10 s
    w = 0.3 * np.sin(2 * np.pi * t / 25)  # turns left and right
    yaw = np.cumsum(w) / ODOM_HZ
    x = np.cumsum(v * np.cos(yaw)) / ODOM_HZ
    y = np.cumsum(v * np.sin(yaw)) / ODOM_HZ
    return (t * 1e9).astype(np.int64), np.stack([x, y, yaw], axis=1)


def _corrupt(truth: np.ndarray, bias_rad_s: float, scale: float, yaw_per_rad: float = 0.0) -> np.ndarray:
    """Raw odometry: every true increment turned by bias dt + yaw_per_rad dyaw, its length x (1 + scale)."""
    out = [truth[0].copy()]
    for a, b in zip(truth[:-1], truth[1:]):
        c, s = math.cos(a[2]), math.sin(a[2])
        dx, dy = c * (b[0] - a[0]) + s * (b[1] - a[1]), -s * (b[0] - a[0]) + c * (b[1] - a[1])
        dyaw = b[2] - a[2]
        e = bias_rad_s / ODOM_HZ + yaw_per_rad * dyaw
        o = out[-1]
        co, so = math.cos(o[2] + e / 2), math.sin(o[2] + e / 2)
        k = 1 + scale
        out.append(np.array([o[0] + k * (co * dx - so * dy), o[1] + k * (so * dx + co * dy), o[2] + dyaw + e]))
    return np.array(out)


def _run(cal: WheelCalibration, stamps, truth, raw, fe_noise_rad: float = 0.0, seed: int = 0):
    """Feed /odom at 50 Hz and a front end that registers the truth at 10 Hz; returns the calibrated poses."""
    rng = np.random.default_rng(seed)
    calibrated = []
    for k, (t, r) in enumerate(zip(stamps, raw)):
        calibrated.append(_xy_yaw(cal.apply(int(t), _pose(*r))))
        if k % (ODOM_HZ // SCAN_HZ) == 0:
            x, y, yaw = truth[k]
            cal.note_step(int(t), _pose(x, y, yaw + rng.normal(0, fe_noise_rad) if fe_noise_rad else yaw), ok=True)
    return np.array(calibrated)


def test_recovers_a_yaw_rate_bias_and_a_distance_scale():
    stamps, truth = _truth()
    raw = _corrupt(truth, math.radians(0.5), 0.03)
    cal = WheelCalibration(window_s=120.0)
    calibrated = _run(cal, stamps, truth, raw, fe_noise_rad=0.002)
    m = cal.estimate
    assert abs(math.degrees(m.yaw_bias_rad_s) + 0.5) < 0.05, m
    assert abs(m.distance_scale - (1 / 1.03 - 1)) < 0.005, m
    # over the last 100 s the calibrated odometry turns with the truth, the raw one 50 deg away
    last = stamps >= stamps[-1] - 100e9
    raw_err = np.degrees((raw[last, 2] - raw[last][0, 2]) - (truth[last, 2] - truth[last][0, 2]))
    cal_err = np.degrees((calibrated[last, 2] - calibrated[last][0, 2]) - (truth[last, 2] - truth[last][0, 2]))
    assert abs(raw_err[-1]) > 45
    assert np.max(np.abs(cal_err)) < 2.0


def test_recovers_a_turn_scale():
    stamps, truth = _truth()
    raw = _corrupt(truth, 0.0, 0.0, yaw_per_rad=0.05)
    cal = WheelCalibration()
    _run(cal, stamps, truth, raw)
    assert abs(cal.estimate.yaw_scale - (1 / 1.05 - 1)) < 0.01, cal.estimate
    assert abs(math.degrees(cal.estimate.yaw_bias_rad_s)) < 0.05


def test_good_odometry_stays_uncorrected():
    stamps, truth = _truth(120.0)
    cal = WheelCalibration()
    calibrated = _run(cal, stamps, truth, truth, fe_noise_rad=0.002)
    m = cal.estimate.as_dict()
    assert abs(m["yaw_bias_deg_s"]) < 0.05 and abs(m["yaw_scale"]) < 0.01 and abs(m["distance_scale"]) < 0.005, m
    assert np.max(np.abs(calibrated[:, :2] - truth[:, :2])) < 0.1


def test_a_wild_registration_barely_moves_the_estimate():
    stamps, truth = _truth(120.0)
    cal = WheelCalibration()
    _run(cal, stamps, truth, truth)
    before = cal.estimate
    t = int(stamps[-1])
    x, y, yaw = truth[-1]
    cal.note_step(t + int(1.2e9), _pose(x, y, yaw + 0.5), ok=True)  # a 29 deg jump the wheels did not see
    assert abs(math.degrees(cal.estimate.yaw_bias_rad_s - before.yaw_bias_rad_s)) < 0.2


def test_fallback_steps_are_not_observations_and_disabled_passes_raw_through():
    stamps, truth = _truth(30.0)
    raw = _corrupt(truth, math.radians(1.0), 0.0)
    cal = WheelCalibration(enabled=False)
    for k, (t, r) in enumerate(zip(stamps, raw)):
        T = cal.apply(int(t), _pose(*r))
        assert np.allclose(T, _pose(*r))
        if k % 5 == 0:
            cal.note_step(int(t), _pose(*truth[k]), ok=(k // 5) % 2 == 0)  # every other step a fallback
    assert cal.observations == 0  # no two healthy steps a second apart in a row
    for k in range(0, len(stamps), 5):
        cal.note_step(int(stamps[k]), _pose(*truth[k]), ok=True)
    assert cal.observations > 10
    assert math.degrees(cal.estimate.yaw_bias_rad_s) < -0.5  # fitted even when not applied
    assert WheelErrorModel().as_dict()["yaw_bias_deg_s"] == 0.0


def test_an_odometry_jump_passes_through_uncorrected():
    """A reset of /odom (a 50 m jump in one sample) is not scaled or turned by the model."""
    cal = WheelCalibration()
    cal.estimate = WheelErrorModel(yaw_bias_rad_s=0.01, yaw_scale=0.05, yaw_per_m=0.02, distance_scale=0.1)
    cal.apply(0, _pose(0.0, 0.0, 0.0))
    T = cal.apply(20_000_000, _pose(-50.0, 0.0, 0.0))
    assert np.allclose(T[:2, 3], [-50.0, 0.0]) and abs(_xy_yaw(T)[2]) < 1e-12
    T = cal.apply(40_000_000, _pose(-49.9, 0.0, 0.0))  # the next real step is corrected again
    assert abs(T[0, 3] - (-50.0 + 0.11)) < 1e-3


def test_a_gap_in_the_scans_is_no_observation():
    """Two registered steps 200 s apart (a recording gap) would weigh like 200 one-second intervals."""
    cal = WheelCalibration()
    cal.apply(0, _pose(0.0, 0.0, 0.0))
    cal.apply(int(200e9), _pose(0.0, 0.0, 1.0))
    cal.note_step(0, _pose(0.0, 0.0, 0.0), ok=True)
    cal.note_step(int(200e9), _pose(0.0, 0.0, 0.0), ok=True)
    assert cal.observations == 0 and cal.estimate == WheelErrorModel()


def test_the_summary_note_names_the_applied_terms_only():
    from mapg_robot.mapping.scan_guard import ScanGuard
    from mapg_robot.mapping.scan_merge import ScanStats

    guard = ScanGuard(["/scan"], "base_link", 40)
    stats = ScanStats()
    assert guard.notes(stats) == []
    stats.wheel_model = WheelErrorModel(yaw_bias_rad_s=math.radians(-0.4713), yaw_scale=0.0127).as_dict()
    (note,) = guard.notes(stats)
    assert "yaw rate bias -0.471 deg/s" in note and "turn scale +0.0127" in note
    assert "distance scale" not in note and "per metre" not in note and "corrected against" in note
    stats.wheel_model["applied"] = False
    (note,) = guard.notes(stats)
    assert "not corrected (wheel_calibration is off)" in note


def test_steps_keep_the_published_odom_pose_and_hand_the_calibrated_one_to_the_graph():
    """map -> odom is published against /odom as the robot's TF has it (mapping_node: T_map_base(kf) *
    T_odom_base_wheel^-1), so a step's T_odom_base_wheel must stay the raw pose; the calibrated one is for
    the wheel factors. (Mixing them put the live robot 1.4 m / 22 deg off its map in the closed loop.)"""
    from mapg_robot.config.mapping_odom import MappingOdomConfig
    from mapg_robot.mapping.pose_graph import PoseGraph2D
    from mapg_robot.mapping.scan2d import Scan2DFrontEnd
    from mapg_robot.mapping.tf_buffer import StaticTf
    from mapg_robot.mapping.types import SensorFrame
    from tests.test_map_scan2d import room_scan

    fe = Scan2DFrontEnd(MappingOdomConfig(scan2d={"topics": ["/scan"]}), StaticTf())
    fe.calibration.estimate = WheelErrorModel(yaw_bias_rad_s=0.05)  # as if fitted: the chains part at once
    # (the first observation, after 1 s, refits it to the scans, which agree with the raw wheels)
    graph = PoseGraph2D()
    steps = []
    for k in range(0, 101):  # 2 s of /odom at 50 Hz, a scan every 0.1 s, driving 0.25 m/s straight ahead
        t_ns, x = k * 20_000_000, 0.005 * k
        fe.add_odom(t_ns, _pose(x, 0.0, 0.0))
        if k % 5 == 0:
            step = fe.register(SensorFrame(t_ns, "scan2d", room_scan(0.3 + x, 0.2, 0.0, seed=k), time_s=None))
            steps.append(step)
            graph.add_step(step)
    last = steps[-1]
    assert np.allclose(last.T_odom_base_wheel, _pose(0.5, 0.0, 0.0), atol=1e-9)
    assert _xy_yaw(last.T_odom_base_wheel_cal)[2] > 0.04  # ~0.05 rad turned in that first second
    kf = graph.keyframes[-1]
    assert kf.T_odom_base_wheel is not None and abs(_xy_yaw(kf.T_odom_base_wheel)[2]) < 1e-9
    assert kf.T_odom_base_wheel_cal is not None and _xy_yaw(kf.T_odom_base_wheel_cal)[2] > 0.04
    wheel = [f for f in graph.factors if f.kind == "wheel"]
    assert wheel and all(f.xy_yaw[2] > 0 for f in wheel)  # the factors carry the calibrated turn
