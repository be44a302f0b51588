"""ruckig trajectories through planned SE(2) paths: known answers against ruckig itself, limits at 100 Hz.

Limit checks use ruckig's exact samples of position, velocity and acceleration. Finite
differences of an exact quantity over dt are its derivative's mean over the interval, and
the norm of a mean never exceeds the largest norm, so |dv/dt|, |da/dt| from differences
are bounded by the limits themselves: the tolerance only covers float rounding (1e-6),
it does not hide discretisation error. The same holds for the base_link velocity, whose
derivative (the base_link acceleration) is computed exactly from the samples.
"""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
from ruckig import InputParameter, Ruckig
from ruckig import Trajectory as RuckigTrajectory

from mapg_robot.config.app import load_config
from mapg_robot.config.robot import BaseConfig
from mapg_robot.config.trajectory import TrajectoryConfig
from mapg_robot.errors import MapgError
from mapg_robot.motion.polyline import distance_to_polyline
from mapg_robot.motion.segment_limits import rest_to_rest_time
from mapg_robot.motion.trajectory import TrajectoryError, time_parameterize
from mapg_robot.msgs import deserialize, serialize
from mapg_robot.msgs.nav import path_to_matrices
from mapg_robot.msgs.trajectory import SampledTrajectory, multidof_trajectory_to_arrays, trajectory_msgs_of

SWERVE = BaseConfig()  # AI Worker: 1.5 m/s, 0.5 m/s^2, 1 m/s^3; 1.7 rad/s, 1.5 rad/s^2, 3 rad/s^3
DIFF = BaseConfig(kind="diff")
CFG = TrajectoryConfig()
TOL = 1e-6
HZ = 100.0


def single_ruckig_duration(d: float, v: float, a: float, j: float) -> float:
    otg, inp, traj = Ruckig(1), InputParameter(1), RuckigTrajectory(1)
    inp.current_position, inp.target_position = [0.0], [d]
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = [v], [a], [j]
    otg.calculate(inp, traj)
    return traj.duration


def random_path(rng: np.random.Generator, blended_yaw: bool) -> np.ndarray:
    n = int(rng.integers(5, 21))
    xy = np.cumsum(rng.uniform(-2.5, 2.5, (n, 2)), axis=0)
    if blended_yaw:  # what the planner emits for a swerve base: yaw turns in proportion to distance
        s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(xy, axis=0).T))])
        y0, y1 = rng.uniform(-math.pi, math.pi, 2)
        yaw = y0 + (y1 - y0) * s / s[-1]
    else:
        yaw = rng.uniform(-math.pi, math.pi, n)
    return np.column_stack([xy, yaw])


def base_frame(pose, vel, acc):
    """base_link velocity (M, 2) and its exact time derivative (M, 2): R^T v and R^T (a - w S v)."""
    c, s, w = np.cos(pose[:, 2]), np.sin(pose[:, 2]), vel[:, 2]
    rt = lambda x, y: np.stack([c * x + s * y, -s * x + c * y], axis=1)  # noqa: E731
    return rt(vel[:, 0], vel[:, 1]), rt(acc[:, 0] + w * vel[:, 1], acc[:, 1] - w * vel[:, 0])


def assert_within_limits(traj, base: BaseConfig, base_link: bool = True) -> None:
    t, pose, vel, acc = traj.sample_grid(HZ)
    dt = np.diff(t)[:, None]
    lin, ang = base.linear, base.angular
    norm = lambda x: np.hypot(x[..., 0], x[..., 1])  # noqa: E731
    assert norm(vel[:, :2]).max() <= lin.velocity + TOL
    assert norm(acc[:, :2]).max() <= lin.acceleration + TOL
    assert (norm(np.diff(acc[:, :2], axis=0)) / dt[:, 0]).max() <= lin.jerk + TOL
    assert np.abs(vel[:, 2]).max() <= ang.velocity + TOL
    assert np.abs(acc[:, 2]).max() <= ang.acceleration + TOL
    assert (np.abs(np.diff(acc[:, 2])) / dt[:, 0]).max() <= ang.jerk + TOL
    # continuity: position steps bounded by the speed limit, velocity steps by the acceleration limit
    assert (norm(np.diff(pose[:, :2], axis=0)) / dt[:, 0]).max() <= lin.velocity + TOL
    assert (norm(np.diff(vel[:, :2], axis=0)) / dt[:, 0]).max() <= lin.acceleration + TOL
    assert (np.abs(np.diff(pose[:, 2])) / dt[:, 0]).max() <= ang.velocity + TOL
    for tb in traj.segment_start_times[1:]:  # left and right limits agree at every segment switch
        left, right = traj.sample(tb - 1e-9), traj.sample(tb + 1e-9)
        for l_, r_ in zip(left, right):
            np.testing.assert_allclose(l_, r_, atol=1e-6)
    if base_link:
        v_b, a_b = base_frame(pose, vel, acc)
        assert (norm(np.diff(v_b, axis=0)) / dt[:, 0]).max() <= lin.acceleration + TOL
        assert norm(a_b).max() <= lin.acceleration + TOL
        assert (norm(np.diff(a_b, axis=0)) / dt[:, 0]).max() <= lin.jerk + TOL


def assert_rest_to_rest(traj, path: np.ndarray) -> None:
    for t, p in ((0.0, path[0]), (traj.duration, path[-1])):
        pose, vel, acc = traj.sample(t)
        np.testing.assert_allclose(pose[:2], p[:2], atol=1e-9)
        assert math.isclose(math.remainder(pose[2] - p[2], 2 * math.pi), 0.0, abs_tol=1e-9)
        np.testing.assert_allclose(vel, 0.0, atol=1e-9)
        np.testing.assert_allclose(acc, 0.0, atol=1e-9)


def assert_near_path(traj, path: np.ndarray, max_dev: float) -> None:
    _, pose, _, _ = traj.sample_grid(HZ)
    assert distance_to_polyline(pose[:, :2], path[:, :2]).max() <= max_dev + 1e-9  # = traj.max_deviation(HZ)
    miss = distance_to_polyline(path[:, :2], pose[:, :2])  # each waypoint to the sampled trajectory
    assert miss.max() <= max_dev + SWERVE.linear.velocity / HZ


# --------------------------------------------------------------------------- known answers


@pytest.mark.parametrize("d", [0.005, 0.2, 1.0, 2.5, 12.0])
def test_rest_to_rest_time_is_ruckigs(d):
    for v, a, j in ((1.5, 0.5, 1.0), (1.7, 1.5, 3.0), (0.3, 2.0, 0.5)):
        assert rest_to_rest_time(d, v, a, j) == pytest.approx(single_ruckig_duration(d, v, a, j), rel=1e-9)


def test_straight_line_is_one_ruckig_call():
    path = np.array([[0.0, 0.0, 0.3], [6.0, 8.0, 0.3]])
    traj = time_parameterize(path, SWERVE, CFG)
    assert traj.duration == pytest.approx(single_ruckig_duration(10.0, 1.5, 0.5, 1.0), rel=1e-9)
    # a dense 5 cm planner path along the same line is the same motion
    dense = np.column_stack([np.linspace(0, 6, 201), np.linspace(0, 8, 201), np.full(201, 0.3)])
    assert time_parameterize(dense, SWERVE, CFG).duration == pytest.approx(traj.duration, rel=1e-9)
    pose, vel, _ = traj.sample(traj.duration / 2)
    np.testing.assert_allclose(pose, [3.0, 4.0, 0.3], atol=1e-9)
    assert np.hypot(*vel[:2]) == pytest.approx(1.5)  # cruising at the speed limit, along the line
    assert vel[0] / vel[1] == pytest.approx(0.75)
    assert_rest_to_rest(traj, path)


def test_turning_while_driving_shares_the_linear_budget():
    path = np.array([[0.0, 0.0, 0.0], [4.0, 0.0, math.pi / 2]])
    coupled = time_parameterize(path, SWERVE, CFG)
    inertial = time_parameterize(path, SWERVE, TrajectoryConfig(limits_frame="map"))
    assert inertial.duration == pytest.approx(single_ruckig_duration(4.0, 1.5, 0.5, 1.0), rel=1e-9)
    assert coupled.duration > inertial.duration
    assert_within_limits(coupled, SWERVE, base_link=True)
    assert_within_limits(inertial, SWERVE, base_link=False)
    _, pose, vel, acc = inertial.sample_grid(HZ)
    assert np.hypot(*base_frame(pose, vel, acc)[1].T).max() > SWERVE.linear.acceleration  # why the coupling exists


# --------------------------------------------------------------------------- random polylines


@pytest.mark.parametrize("seed", range(8))
def test_random_polylines_stay_within_limits_and_near_the_path(seed):
    rng = np.random.default_rng(seed)
    path = random_path(rng, blended_yaw=seed % 2 == 0)
    traj = time_parameterize(path, SWERVE, CFG)
    assert_within_limits(traj, SWERVE)
    assert_rest_to_rest(traj, path)
    assert_near_path(traj, path, CFG.max_deviation_m)
    assert traj.corner_speeds.max() > 0.05  # it really passes through corners without stopping


@pytest.mark.parametrize("seed", [53, 66, 259])
def test_a_tight_deviation_budget_holds_where_the_corner_speed_estimate_is_not_enough(seed):
    """Short segments and a 3 cm budget: the first corner speeds overshoot; the exact check slows them."""
    rng = np.random.default_rng(seed)
    n, scale = int(rng.integers(4, 10)), rng.choice([0.2, 0.5, 1.0])
    xy = np.cumsum(rng.uniform(-scale, scale, (n, 2)), axis=0)
    path = np.column_stack([xy, rng.uniform(-math.pi, math.pi, n) if seed % 2 else np.zeros(n)])
    tight = TrajectoryConfig(max_deviation_m=0.03, simplify_tolerance_m=0.0)
    traj = time_parameterize(path, SWERVE, tight)
    assert_near_path(traj, path, tight.max_deviation_m)
    assert_within_limits(traj, SWERVE)


def test_dense_planner_path_is_reduced_to_its_corners():
    # an L through a doorway, densified at 5 cm like the planner's output, yaw blended along it
    corners = np.array([[0.0, 0.0], [4.0, 0.0], [4.0, 3.0], [6.0, 5.0]])
    pts = [corners[0]]
    for a, b in zip(corners[:-1], corners[1:]):
        k = int(np.ceil(np.hypot(*(b - a)) / 0.05))
        pts += [a + (b - a) * i / k for i in range(1, k + 1)]
    xy = np.array(pts) + np.random.default_rng(0).normal(0, 0.005, (len(pts), 2))
    xy[[0, -1]] = corners[[0, -1]]
    s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(xy, axis=0).T))])
    path = np.column_stack([xy, 0.5 * s / s[-1]])
    traj = time_parameterize(path, SWERVE, CFG)
    assert 4 <= len(traj.waypoints_map) <= 8
    assert_within_limits(traj, SWERVE)
    assert_near_path(traj, path, CFG.max_deviation_m)
    assert_rest_to_rest(traj, path)


def test_stop_policy_rests_at_every_corner_and_stays_on_the_polyline():
    path = random_path(np.random.default_rng(11), blended_yaw=True)
    traj = time_parameterize(path, SWERVE, TrajectoryConfig(corner_speed="stop"))
    assert traj.corner_speeds.max() == 0.0
    for tb in traj.segment_start_times:
        np.testing.assert_allclose(traj.sample(tb)[1], 0.0, atol=1e-9)
    assert traj.max_deviation(HZ) <= 1e-9
    # passing a corner is chosen only where it is faster, so the default policy is never slower
    assert time_parameterize(path, SWERVE, CFG).duration <= traj.duration + 1e-9


@pytest.mark.parametrize("seed", range(3))
def test_diff_drive_moves_only_forward_along_its_heading(seed):
    path = random_path(np.random.default_rng(100 + seed), blended_yaw=False)
    traj = time_parameterize(path, DIFF, CFG)
    _, pose, vel, acc = traj.sample_grid(HZ)
    v_b, _ = base_frame(pose, vel, acc)
    assert np.abs(v_b[:, 1]).max() <= 1e-9  # no lateral velocity in base_link
    assert v_b[:, 0].min() >= -1e-9  # never reversing
    moving = np.hypot(*v_b.T) > 1e-6
    assert np.abs(vel[moving, 2]).max() <= 1e-9  # rotate in place, then drive straight
    assert_within_limits(traj, DIFF)
    assert_rest_to_rest(traj, path)
    assert traj.max_deviation(HZ) <= CFG.simplify_tolerance_m + 1e-9


def test_a_single_pose_and_a_pure_rotation():
    still = time_parameterize(np.array([[1.0, 2.0, 0.5]]), SWERVE, CFG)
    assert still.duration == 0.0
    np.testing.assert_allclose(still.sample(3.0)[0], [1.0, 2.0, 0.5])
    turn = time_parameterize(np.array([[1.0, 2.0, 3.0], [1.0, 2.0, -3.0]]), SWERVE, CFG)  # the short way: 0.28 rad
    assert turn.duration == pytest.approx(single_ruckig_duration(2 * math.pi - 6.0, 1.7, 1.5, 3.0), rel=1e-9)


@pytest.mark.parametrize("base", [SWERVE, DIFF], ids=["swerve", "diff"])
def test_a_replan_while_moving_starts_from_the_current_velocity(base):
    path = np.array([[1.0, 1.0, 0.5], [3.0, -1.0, 0.0], [4.0, 2.0, 1.0]])
    v0 = np.array([0.8 * math.cos(0.5), 0.8 * math.sin(0.5), 0.3])  # driving ahead at 0.8 m/s, turning
    traj = time_parameterize(path, base, CFG, start_velocity=v0)
    pose, vel, acc = traj.sample(0.0)
    np.testing.assert_allclose(pose, path[0], atol=1e-12)
    np.testing.assert_allclose(vel, v0 if base.kind == "swerve" else [*v0[:2], 0.0], atol=1e-12)
    np.testing.assert_allclose(acc, 0.0, atol=1e-12)
    assert_within_limits(traj, base, base_link=False)  # the braking into the first segment is not coupled
    end, v_end, _ = traj.sample(traj.duration)
    np.testing.assert_allclose(end[:2], path[-1, :2], atol=1e-9)
    np.testing.assert_allclose(v_end, 0.0, atol=1e-9)
    if base.kind == "diff":
        _, p, v, a = traj.sample_grid(HZ)
        assert np.abs(base_frame(p, v, a)[0][:, 1]).max() <= 1e-9
    with pytest.raises(TrajectoryError, match="start velocity"):
        time_parameterize(path, base, CFG, start_velocity=[0.0, np.inf, 0.0])


@pytest.mark.parametrize("bad, why", [
    (np.zeros((0, 3)), "empty"),
    (np.zeros((4, 2)), "(N, 3)"),
    (np.array([[0.0, 0.0, 0.0], [np.nan, 1.0, 0.0]]), "NaN"),
])
def test_bad_paths_are_one_clear_error(bad, why):
    with pytest.raises(TrajectoryError, match=re.escape(why)):
        time_parameterize(bad, SWERVE, CFG)
    assert issubclass(TrajectoryError, MapgError)


# --------------------------------------------------------------------------- messages and config


def test_path_and_multidof_messages_round_trip_through_cdr():
    path = random_path(np.random.default_rng(5), blended_yaw=True)
    traj = time_parameterize(path, SWERVE, CFG)
    path_msg, traj_msg = trajectory_msgs_of(traj, CFG.sample_hz, 1_700_000_000_000_000_000)
    path_msg = deserialize(serialize(path_msg, "nav_msgs/msg/Path"), "nav_msgs/msg/Path")
    traj_msg = deserialize(serialize(traj_msg, "trajectory_msgs/msg/MultiDOFJointTrajectory"),
                           "trajectory_msgs/msg/MultiDOFJointTrajectory")
    T = path_to_matrices(path_msg)
    np.testing.assert_allclose([(m[0, 3], m[1, 3]) for m in T], path[:, :2], atol=1e-12)
    assert (path_msg.header.frame_id, traj_msg.header.frame_id, traj_msg.joint_names) == ("map", "map", ["base"])
    t, pose, vel, acc = multidof_trajectory_to_arrays(traj_msg)
    t_ref, pose_ref, vel_ref, acc_ref = traj.sample_grid(CFG.sample_hz)
    for i in range(0, len(t_ref), 7):  # the grid is the point sampler, vectorised
        for got, want in zip((pose_ref[i], vel_ref[i], acc_ref[i]), traj.sample(t_ref[i])):
            np.testing.assert_allclose(got, want, atol=1e-12)
    np.testing.assert_allclose(t, t_ref, atol=1e-9)
    assert t[-1] == pytest.approx(traj.duration, abs=1e-9)
    np.testing.assert_allclose(pose[:, :2], pose_ref[:, :2], atol=1e-12)
    np.testing.assert_allclose(np.remainder(pose[:, 2] - pose_ref[:, 2] + math.pi, 2 * math.pi) - math.pi, 0.0,
                               atol=1e-9)
    np.testing.assert_allclose(vel, vel_ref, atol=1e-12)
    np.testing.assert_allclose(acc, acc_ref, atol=1e-12)
    # what a follower in another process rebuilds from the 10 Hz message
    rebuilt = SampledTrajectory.from_msg(traj_msg)
    assert rebuilt.duration == pytest.approx(traj.duration, abs=1e-9)
    for t_ in np.linspace(0.0, traj.duration, 997):
        (p_r, v_r, _), (p_o, v_o, _) = rebuilt.sample(t_), traj.sample(t_)
        assert np.hypot(*(p_r[:2] - p_o[:2])) < 1e-3 and abs(math.remainder(p_r[2] - p_o[2], 2 * math.pi)) < 1e-3
        assert np.hypot(*(v_r[:2] - v_o[:2])) < 0.5 * SWERVE.linear.acceleration / CFG.sample_hz


def test_config_sections_and_validation():
    cfg = load_config(None, environ={"MAPG_TRAJECTORY__MAX_DEVIATION_M": "0.2", "MAPG_PLANNER__INFLATION_M": "0.2",
                                     "MAPG_CONTROL__RATE_HZ": "25"})
    assert (cfg.trajectory.max_deviation_m, cfg.control.rate_hz, cfg.control.stale_after_s) == (0.2, 25.0, 0.3)
    with pytest.raises(ValueError, match="simplify_tolerance_m must be below max_deviation_m"):
        TrajectoryConfig(max_deviation_m=0.05, simplify_tolerance_m=0.05)
