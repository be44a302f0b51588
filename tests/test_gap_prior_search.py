"""Known answers: a motion prior whose turn the wheel calibration does not know is searched, not followed
(mapping/gap_search.py, WheelCalibration.yaw_sigma, Scan2DFrontEnd's prior_search)."""

import math

import numpy as np

from mapg_robot.config.mapping_odom import MappingOdomConfig, Scan2DConfig
from mapg_robot.mapping.gap_search import search_prior
from mapg_robot.mapping.scan2d import Scan2DFrontEnd
from mapg_robot.mapping.tf_buffer import StaticTf
from mapg_robot.mapping.types import SensorFrame
from mapg_robot.mapping.wheel_calibration import WheelCalibration, WheelErrorModel, _xy_yaw
from mapg_robot.msgs.geometry import se2_matrix as _pose
from tests.test_map_scan2d import room_scan


def _feed(cal: WheelCalibration, v_of_t, duration_s: float, bias_rad_s: float) -> None:
    """/odom at 50 Hz of a base driving straight at v(t) whose raw yaw carries `bias_rad_s`; a front end
    that registers the truth at 10 Hz."""
    x = y = 0.0
    for k in range(int(duration_s * 50) + 1):
        t = k / 50
        yaw = bias_rad_s * t
        cal.apply(int(t * 1e9), _pose(x, y, yaw))  # the raw wheels drive ahead along their own turned heading
        if k % 5 == 0:
            cal.note_step(int(t * 1e9), _pose(x, y, 0.0), ok=True)  # the truth: no turn (positions alike)
        x, y = x + v_of_t(t) / 50 * math.cos(yaw), y + v_of_t(t) / 50 * math.sin(yaw)


def test_yaw_sigma_with_no_data_is_the_prior_times_the_seconds():
    cal = WheelCalibration()
    assert math.isclose(cal.yaw_sigma(200.0, 0.0, 0.0), 0.02 * 200.0, rel_tol=1e-9)  # the ridge's 0.02 rad/s
    assert WheelCalibration(enabled=False).yaw_sigma(200.0, 0.0, 0.0) == 0.0


def test_a_bias_seen_only_at_one_speed_is_unknown_over_a_standstill():
    """Driving at one speed, dx = v dt: yaw rate bias and yaw per metre are one number, so the turn over
    200 s standing is unknown although the turn over a second of driving is known well."""
    one_speed = WheelCalibration()
    _feed(one_speed, lambda t: 0.5, 120.0, math.radians(0.5))
    with_stops = WheelCalibration()
    _feed(with_stops, lambda t: 0.5 if (t % 20) < 14 else 0.0, 120.0, math.radians(0.5))
    assert math.degrees(one_speed.yaw_sigma(1.0, 0.0, 0.5)) < 0.5
    assert math.degrees(one_speed.yaw_sigma(200.0, 0.0, 0.0)) > 10.0
    # standing still now and then tells the two apart: the same 200 s are known more than twice as well
    assert one_speed.yaw_sigma(200.0, 0.0, 0.0) > 2.0 * with_stops.yaw_sigma(200.0, 0.0, 0.0)


def test_search_finds_the_turn_far_outside_the_prior_and_refuses_a_corridor():
    cfg = Scan2DConfig()
    local = room_scan(0.3, 0.2, 0.0, seed=1)  # the local map, odom frame = previous base frame here
    truth = _pose(0.1, 0.0, math.radians(-0.5))
    cur = room_scan(0.4, 0.2, math.radians(-0.5), seed=2)
    T_prev_odom = np.eye(4)
    prior = _pose(0.1, 0.0, math.radians(-32.0))
    found = search_prior(prior, math.radians(120.0), T_prev_odom, local, cur, cfg)
    assert found is not None
    err = np.linalg.inv(truth) @ found
    assert abs(math.degrees(math.atan2(err[1, 0], err[0, 0]))) < 1.0 and np.hypot(err[0, 3], err[1, 3]) < 0.1
    near = _pose(0.1, 0.0, math.radians(-0.5 + 0.3))  # the grid cannot tell 0.3 deg apart: keep the prior
    assert search_prior(near, math.radians(120.0), T_prev_odom, local, cur, cfg) is None
    xs = np.linspace(-15, 15, 600)
    walls = np.concatenate([np.stack([xs, np.full_like(xs, 1.0), np.zeros_like(xs)], 1),
                            np.stack([xs, np.full_like(xs, -1.0), np.zeros_like(xs)], 1)])
    scan = walls[np.abs(walls[:, 0]) < 8]
    assert search_prior(np.eye(4), math.radians(60.0), np.eye(4), walls, scan, cfg) is None  # slides along x


def _across_a_gap(prior_search: bool) -> float:
    """A base standing in a room, 2 s of scans, then 198 s without scans in which the raw /odom turned by
    a 0.5 deg/s bias and the calibration's estimate says -0.66 deg/s: the calibrated prior is 32 deg off.
    Returns the error (deg) of the front end's turn across the gap."""
    fe = Scan2DFrontEnd(MappingOdomConfig(scan2d={"topics": ["/scan"], "prior_search": prior_search}), StaticTf())
    for k in range(0, 101):
        t_ns = k * 20_000_000
        fe.add_odom(t_ns, _pose(0.0, 0.0, 0.0))
        if k % 5 == 0:
            before = fe.register(SensorFrame(t_ns, "scan2d", room_scan(0.3, 0.2, 0.0, seed=k), time_s=None))
    fe.calibration.estimate = WheelErrorModel(yaw_bias_rad_s=math.radians(-0.66))  # fitted at one speed
    t_ns = 2_000_000_000 + 198_000_000_000
    true_turn = math.radians(-0.5)
    fe.add_odom(t_ns, _pose(0.0, 0.0, true_turn + math.radians(0.5 * 198.0)))
    after = fe.register(SensorFrame(t_ns, "scan2d", room_scan(0.3, 0.2, true_turn, seed=200), time_s=None))
    rel = np.linalg.inv(before.T_odom_base) @ after.T_odom_base
    return abs(math.degrees(_xy_yaw(rel)[2] - true_turn))


def test_the_front_end_searches_a_prior_it_cannot_trust():
    assert _across_a_gap(prior_search=True) < 1.0
    assert _across_a_gap(prior_search=False) > 10.0  # followed the wheels: what fr-clinic's drifting log did
