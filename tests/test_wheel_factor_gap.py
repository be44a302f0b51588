"""Known answers: a wheel factor is never surer of its turn than the wheel calibration itself
(OdometryStep.wheel_cal_yaw_sigma, PoseGraph2D's wheel factor), and a map run reports the front end's
prior searches (ScanStats.prior_searches / prior_corrections in summary.json)."""

from __future__ import annotations

import math

import numpy as np

from mapg_robot.config.mapping_odom import MappingOdomConfig
from mapg_robot.config.pose_graph import PoseGraphConfig
from mapg_robot.mapping.pose_graph import PoseGraph2D
from mapg_robot.mapping.scan2d import Scan2DFrontEnd
from mapg_robot.mapping.tf_buffer import StaticTf
from mapg_robot.mapping.types import OdometryStep, SensorFrame
from mapg_robot.mapping.wheel_calibration import WheelCalibration, WheelErrorModel
from mapg_robot.msgs.geometry import se2_matrix as _pose
from tests.test_gap_prior_search import _feed
from tests.test_map_bad_input import _drive, _map, _ok, _write_log
from tests.test_map_scan2d import room_scan


def _wheel_yaw_sigmas(steps: list[OdometryStep], **keyframes) -> list[float]:
    g = PoseGraph2D(PoseGraphConfig(keyframes=keyframes, loop_closure={"enabled": False}))
    for s in steps:
        g.add_step(s)
    return [float(f.sigmas[2]) for f in g.factors if f.kind == "wheel"]


def _drive_steps(cal_sigma_of_step) -> list[OdometryStep]:
    """2 m straight at 0.5 m/s, a step every 0.1 s (front end = wheels = truth)."""
    out = []
    for k in range(41):
        T = _pose(0.05 * k, 0.0, 0.0)
        out.append(OdometryStep(k * 100_000_000, T, np.zeros((0, 3)), T_odom_base_wheel=T,
                                wheel_cal_yaw_sigma=cal_sigma_of_step(k)))
    return out


def test_normal_driving_keeps_the_model_and_a_gap_takes_the_calibrations_sigma():
    cal = WheelCalibration()  # calibrated over two minutes of driving with stops: its turn over 0.1 s is known
    _feed(cal, lambda t: 0.5 if (t % 20) < 14 else 0.0, 120.0, math.radians(0.5))
    s_step = cal.yaw_sigma(0.1, 0.0, 0.05)
    assert 0.0 < s_step < 1e-4
    model = _wheel_yaw_sigmas(_drive_steps(lambda k: 0.0))
    assert len(model) == 4 and _wheel_yaw_sigmas(_drive_steps(lambda k: s_step)) == model  # bit for bit
    # the same drive with a 198 s standstill before step 20 (one calibration fitted at one speed)
    one_speed = WheelCalibration()
    _feed(one_speed, lambda t: 0.5, 120.0, math.radians(0.5))
    s_gap = one_speed.yaw_sigma(198.0, 0.0, 0.0)
    assert math.degrees(s_gap) > 10.0
    gapped = _wheel_yaw_sigmas(_drive_steps(lambda k: s_gap if k == 20 else s_step))
    assert gapped[1] >= s_gap and gapped[1] > 5 * model[1]  # the interval holding the gap
    assert gapped[0] == model[0] and gapped[2:] == model[2:]


def test_a_gaps_turn_sigma_widens_the_wheel_factors_xy_and_the_graph_keeps_the_scans_travel():
    """After the gap (step 20) the wheels' turn is 30 deg off, so their 0.5 m of travel to the next keyframe
    swings 0.26 m sideways; the factor's xy sigma is then d x the turn's sigma (capped at d: 0.5 m), and the
    graph keeps the front end's straight line: 0.01 mm off it (1.8 mm without the widening)."""
    s_gap = math.radians(60.0)
    steps = []
    for k in range(41):
        T = _pose(0.05 * k, 0.0, 0.0)
        W = T if k < 20 else _pose(0.05 * 19, 0.0, 0.0) @ _pose(0.0, 0.0, math.radians(30)) @ _pose(0.05 * (k - 19), 0.0, 0.0)
        steps.append(OdometryStep(k * 100_000_000, T, np.zeros((0, 3)), T_odom_base_wheel=W,
                                  sigma_xyz_yaw=np.array([0.002, 0.002, 0.0, 0.001]),
                                  wheel_cal_yaw_sigma=s_gap if k == 20 else 0.0))
    g = PoseGraph2D(PoseGraphConfig(noise={"estimate_wheel_noise": False}, loop_closure={"enabled": False}))
    for s in steps:
        g.add_step(s)
    wheel = [f for f in g.factors if f.kind == "wheel"]
    assert len(wheel) == 4 and wheel[1].sigmas[2] == s_gap
    d = float(np.hypot(*wheel[1].xy_yaw[:2]))
    assert 0.45 < d < 0.55 and math.isclose(wheel[1].sigmas[0], d * min(s_gap, 1.0), rel_tol=1e-9)  # 1.05 rad, capped
    assert max(wheel[0].sigmas[0], wheel[2].sigmas[0], wheel[3].sigmas[0]) < 0.03  # the model elsewhere
    g.optimize()
    lateral = max(abs(k.T_map_base[1, 3]) for k in g.keyframes)
    assert lateral < 1e-3, [k.T_map_base[:2, 3] for k in g.keyframes]


def test_the_front_end_hands_the_gaps_sigma_to_the_graph_and_the_graph_follows_the_scans():
    """The front end across a 198 s gap whose calibrated prior is 32 deg off (test_gap_prior_search): the gap's
    step carries the calibration's yaw sigma, the wheel factor across it is at least that, and the graph's turn
    is the scans' (the wheels' -32 deg do not pull it)."""
    fe = Scan2DFrontEnd(MappingOdomConfig(scan2d={"topics": ["/scan"]}), StaticTf())
    steps = []
    for k in range(0, 101):
        t_ns = k * 20_000_000
        fe.add_odom(t_ns, _pose(0.0, 0.0, 0.0))
        if k % 5 == 0:
            steps.append(fe.register(SensorFrame(t_ns, "scan2d", room_scan(0.3, 0.2, 0.0, seed=k), time_s=None)))
    fe.calibration.estimate = WheelErrorModel(yaw_bias_rad_s=math.radians(-0.66))
    t_ns = 200_000_000_000
    true_turn = math.radians(-0.5)
    fe.add_odom(t_ns, _pose(0.0, 0.0, true_turn + math.radians(0.5 * 198.0)))
    expected = fe.calibration.yaw_sigma(198.0, math.radians(-0.5 + 99.0), 0.0)
    steps.append(fe.register(SensorFrame(t_ns, "scan2d", room_scan(0.3, 0.2, true_turn, seed=200), time_s=None)))
    gap = steps[-1]
    assert fe.stats.prior_searches == 1 and fe.stats.prior_corrections == 1
    assert math.isclose(gap.wheel_cal_yaw_sigma, expected, rel_tol=1e-9) and math.degrees(expected) > 10.0
    assert all(s.wheel_cal_yaw_sigma < math.radians(2.0) for s in steps[1:-1])  # 0.1 s standing: the ridge's
    g = PoseGraph2D(PoseGraphConfig(keyframes={"max_interval_s": 1.0}, loop_closure={"enabled": False}))
    for s in steps:
        g.add_step(s)
    wheel = [f for f in g.factors if f.kind == "wheel"][-1]
    assert wheel.j == len(g.keyframes) - 1 and wheel.sigmas[2] >= expected
    assert math.degrees(wheel.xy_yaw[2]) < -30.0  # the calibrated wheels' turn across the gap
    g.optimize()
    a, b = g.keyframes[-2].T_map_base, g.keyframes[-1].T_map_base
    rel = np.linalg.inv(a) @ b
    assert abs(math.degrees(math.atan2(rel[1, 0], rel[0, 0]) - true_turn)) < 0.2


def test_a_map_run_reports_its_prior_searches(tmp_path):
    """3 s of driving, 150 s standing without scans while the raw /odom turns by a 0.3 deg/s gyro bias, 3 s of
    driving: summary.json counts the searched prior and says so in a note; a log without a gap searches none."""
    def pose(t):
        x, y, yaw = _drive(min(t, 3.0) + max(0.0, t - 153.0))
        return x, y, yaw

    def raw(t):  # what /odom says: the bias while standing
        x, y, yaw = pose(t)
        return x, y, yaw + math.radians(0.3) * min(max(0.0, t - 3.0), 150.0)

    log, out = tmp_path / "gap.mcap", tmp_path / "m"
    _write_log(log, 156.0, pose=raw, odom_hz=20, scan_every=2,
               scan=lambda i, t, r: None if 3.05 < t < 153.0 else (_true_ranges(pose, t), "base_laser"))
    s = _ok(_map(log, out), out)
    fs = s["frontend_stats"]
    assert fs["prior_searches"] >= 1 and fs["prior_corrections"] >= 1, fs
    assert any("were searched against the local map" in n for n in s["notes"]), s["notes"]
    assert s["pose_graph"]["wheel_factors_calibration_yaw"] >= 1
    clean, out2 = tmp_path / "clean.mcap", tmp_path / "m2"
    _write_log(clean, 6.0, odom_hz=20, scan_every=2)
    s2 = _ok(_map(clean, out2), out2)
    assert s2["frontend_stats"]["prior_searches"] == 0 and s2["frontend_stats"]["prior_corrections"] == 0


def _true_ranges(pose, t):
    from tests.test_map_autoconfig import _ranges
    from tests.test_map_bad_input import _FOV, _MOUNT, _N, _RMAX

    L = _pose(*pose(t)) @ _MOUNT
    return _ranges(L[0, 3], L[1, 3], math.atan2(L[1, 0], L[0, 0]), _N, _FOV, _RMAX)
