"""Trajectory follower core on a simulated kinematic base with command latency; safety states; pre-emption."""

from __future__ import annotations

import collections
import math

import numpy as np
import pytest

from drivers.base import BaseCommand
from drivers.safety import clamp_command
from mapg_robot.config.robot import BaseConfig
from mapg_robot.config.trajectory import ControlConfig, TrajectoryConfig
from mapg_robot.errors import MapgError
from mapg_robot.motion.follower import Follower, FollowStatus, base_velocity_in_map
from mapg_robot.motion.trajectory import time_parameterize
from mapg_robot.msgs import deserialize, serialize
from mapg_robot.msgs.geometry import se2_matrix
from mapg_robot.msgs.trajectory import SampledTrajectory, trajectory_msgs_of

SWERVE = BaseConfig()
DIFF = BaseConfig(kind="diff")
CTRL = ControlConfig()
DT = 1.0 / CTRL.rate_hz
PATH = np.array([[0.0, 0.0, 0.0], [3.0, 0.0, 0.2], [3.5, 2.5, 0.9], [1.0, 3.5, 1.6]])


class KinematicBase:
    """x += R(yaw) v dt, integrated at 1 kHz; a command takes effect `latency_s` after it is sent."""

    def __init__(self, pose: np.ndarray, latency_s: float = 0.05):
        self.pose = np.array(pose, dtype=float)
        self.latency_s = latency_s
        self._queue: collections.deque = collections.deque()
        self._applied = BaseCommand()

    def send(self, t: float, cmd: BaseCommand) -> None:
        self._queue.append((t + self.latency_s, cmd))

    def advance(self, t: float, dt: float, substeps: int = 20) -> None:
        h = dt / substeps
        for i in range(substeps):
            while self._queue and self._queue[0][0] <= t + i * h + 1e-12:
                self._applied = self._queue.popleft()[1]
            c, s = math.cos(self.pose[2]), math.sin(self.pose[2])
            vx, vy, wz = self._applied
            self.pose += h * np.array([c * vx - s * vy, s * vx + c * vy, wz])


def drive(follower: Follower, robot: KinematicBase, t0: float, t1: float, on_step=None,
          settle: bool = True) -> tuple[float, list]:
    """Run the 50 Hz loop from t0 until t1 or the follower stops following; returns (t, sent commands)."""
    t, sent = t0, []
    while t < t1 and follower.active:
        cmd = follower.step(t, robot.pose.copy(), t)
        sent.append((t, cmd))
        robot.send(t, cmd)
        if on_step:
            on_step(t, cmd)
        robot.advance(t, DT)
        t += DT
    if settle:
        robot.advance(t, 0.2)  # let the last commands (zero) take effect
    return t, sent


def goal_error(robot: KinematicBase, goal: np.ndarray) -> tuple[float, float]:
    return float(np.hypot(*(robot.pose[:2] - goal[:2]))), abs(math.remainder(robot.pose[2] - goal[2], 2 * math.pi))


@pytest.mark.parametrize("base", [SWERVE, DIFF], ids=["swerve", "diff"])
def test_reaches_the_goal_on_a_base_with_50ms_latency(base):
    traj = time_parameterize(PATH, base)
    f = Follower(traj, CTRL, base, start_s=0.0)
    robot = KinematicBase(PATH[0])
    errors = []
    t, sent = drive(f, robot, 0.0, traj.duration + 10.0, on_step=lambda *_: errors.append(f.error_xy_m))
    assert f.status is FollowStatus.ARRIVED, f.reason
    assert traj.duration <= t <= traj.duration + CTRL.settle_timeout_s
    pos_err, yaw_err = goal_error(robot, PATH[-1])
    assert pos_err <= 0.05 and yaw_err <= CTRL.yaw_tolerance_rad + math.radians(0.5)
    assert max(errors) < 0.1  # tracks the whole way, not only at the end
    assert sent[-1][1] == BaseCommand()
    v = np.array([c for _, c in sent])
    assert np.hypot(v[:, 0], v[:, 1]).max() <= base.linear.velocity + 1e-9
    # acceleration-limited all the way; only the final zero (arrival) is a step, as stops are
    assert (np.hypot(*np.diff(v[:-1, :2], axis=0).T) / DT).max() <= base.linear.acceleration + 1e-6
    if base.kind == "diff":
        assert np.abs(v[:, 1]).max() == 0.0


def test_follows_a_trajectory_received_as_a_message():
    """The control node's case: the MultiDOFJointTrajectory (10 Hz samples) rebuilt and followed."""
    traj = time_parameterize(PATH, SWERVE)
    _, msg = trajectory_msgs_of(traj, TrajectoryConfig().sample_hz, 0)
    msg = deserialize(serialize(msg, "trajectory_msgs/msg/MultiDOFJointTrajectory"),
                      "trajectory_msgs/msg/MultiDOFJointTrajectory")
    f = Follower(SampledTrajectory.from_msg(msg), CTRL, SWERVE, start_s=0.0)
    robot = KinematicBase(PATH[0])
    drive(f, robot, 0.0, traj.duration + 10.0)
    assert f.status is FollowStatus.ARRIVED, f.reason
    assert goal_error(robot, PATH[-1])[0] <= 0.05


def test_feedforward_passes_the_clamp_unchanged_when_on_track():
    """On the reference, the command is the trajectory velocity in base_link, and the clamp leaves it alone."""
    traj = time_parameterize(PATH, SWERVE)
    f = Follower(traj, CTRL, SWERVE, start_s=0.0)
    for t in np.arange(0.0, traj.duration, DT):
        pose, vel, _ = traj.sample(t)
        cmd = f.step(t, pose, t)
        c, s = math.cos(pose[2]), math.sin(pose[2])
        expect = (c * vel[0] + s * vel[1], -s * vel[0] + c * vel[1], vel[2])
        np.testing.assert_allclose(cmd, expect, atol=1e-9)
    assert f.error_xy_m == pytest.approx(0.0, abs=1e-12)


def test_stale_localisation_stops_at_once_and_stays_stopped():
    traj = time_parameterize(PATH, SWERVE)
    f = Follower(traj, CTRL, SWERVE, start_s=0.0)
    for t in np.arange(0.0, 3.0, DT):
        cmd = f.step(t, traj.sample(t)[0], t)
    assert math.hypot(cmd.vx, cmd.vy) > 0.5
    pose = traj.sample(3.0)[0]
    assert f.step(3.0, pose, 3.0 - CTRL.stale_after_s - 0.01) == BaseCommand()
    assert f.status is FollowStatus.STALE and "old" in f.reason
    assert f.step(3.02, pose, 3.02) == BaseCommand()  # fresh again: still stopped, the caller re-plans
    g = Follower(traj, CTRL, SWERVE, start_s=0.0)
    assert g.step(0.0, None, None) == BaseCommand() and g.status is FollowStatus.STALE
    h = Follower(traj, CTRL, SWERVE, start_s=0.0)
    assert h.step(0.0, np.array([np.nan, 0.0, 0.0]), 0.0) == BaseCommand() and h.status is FollowStatus.STALE


def test_a_pose_stamped_in_the_future_stops_the_base():
    """Clocks that disagree (e.g. a sim at --rate 2 against wall time) must not pass for fresh localisation."""
    traj = time_parameterize(PATH, SWERVE)
    f = Follower(traj, CTRL, SWERVE, start_s=0.0)
    for t in np.arange(0.0, 1.0, DT):
        f.step(t, traj.sample(t)[0], t)
    assert f.step(1.0, traj.sample(1.0)[0], 1.0 + CTRL.stale_after_s / 2).vx != 0.0  # small skew is tolerated
    assert f.step(1.02, traj.sample(1.02)[0], 1.02 + CTRL.stale_after_s + 0.01) == BaseCommand()
    assert f.status is FollowStatus.STALE and "future" in f.reason


@pytest.mark.parametrize("action, status", [("stop", FollowStatus.STOPPED), ("cancel", FollowStatus.CANCELLED)])
def test_stop_and_cancel_win_at_once(action, status):
    traj = time_parameterize(PATH, SWERVE)
    f = Follower(traj, CTRL, SWERVE, start_s=0.0)
    for t in np.arange(0.0, 3.0, DT):
        cmd = f.step(t, traj.sample(t)[0], t)
    assert math.hypot(cmd.vx, cmd.vy) > 0.5  # fast, far above what one period of deceleration could remove
    assert getattr(f, action)() == BaseCommand()
    assert f.status is status and f.last_sent == BaseCommand()
    assert f.step(3.0, traj.sample(3.0)[0], 3.0) == BaseCommand()


def test_a_new_trajectory_pre_empts_and_the_robot_reaches_the_new_goal():
    traj_a = time_parameterize(PATH, SWERVE)
    f = Follower(traj_a, CTRL, SWERVE, start_s=0.0)
    robot = KinematicBase(PATH[0])
    t, _ = drive(f, robot, 0.0, 3.0, settle=False)
    before = f.last_sent
    assert math.hypot(before.vx, before.vy) > 0.5
    goal_b = np.array([0.5, -1.0, -1.0])
    # re-planned from where the robot is, with the velocity it has (the last command sent)
    traj_b = time_parameterize(np.vstack([robot.pose, goal_b]), SWERVE,
                               start_velocity=base_velocity_in_map(before, robot.pose[2]))
    f.follow(traj_b, start_s=t)
    first = f.step(t, robot.pose.copy(), t)
    # the switch is acceleration-limited against the last command sent, not a jump
    assert first == clamp_command(first, before, DT, SWERVE)
    assert math.hypot(first.vx - before.vx, first.vy - before.vy) <= SWERVE.linear.acceleration * DT + 1e-9
    robot.send(t, first)
    robot.advance(t, DT)
    drive(f, robot, t + DT, t + traj_b.duration + 10.0)
    assert f.status is FollowStatus.ARRIVED, f.reason
    assert goal_error(robot, goal_b)[0] <= 0.05


def test_arrival_needs_the_trajectory_end_and_divergence_stops():
    traj = time_parameterize(PATH, SWERVE)
    f = Follower(traj, CTRL, SWERVE, start_s=0.0)
    f.step(0.0, PATH[0], 0.0)
    assert f.status is FollowStatus.FOLLOWING  # within tolerance of the reference at t = 0, not arrived
    far = se2_matrix(PATH[0, 0] + 0.6, PATH[0, 1], 0.0)  # a 4x4 T_map_base works as well
    assert f.step(0.02, far, 0.02) == BaseCommand()
    assert f.status is FollowStatus.DIVERGED and "0.60 m" in f.reason


def test_a_robot_that_does_not_move_gives_up_after_the_settle_timeout():
    traj = time_parameterize(np.array([[0.0, 0.0, 0.0], [0.3, 0.0, 0.0]]), SWERVE)
    cfg = ControlConfig(max_tracking_error_m=1.0, settle_timeout_s=1.0, pace_by_lag=False)
    f = Follower(traj, cfg, SWERVE, start_s=0.0)
    t = 0.0
    while f.active and t < traj.duration + 5.0:
        f.step(t, (0.0, 0.0, 0.0), t)
        t += DT
    assert f.status is FollowStatus.DIVERGED and "tolerance" in f.reason
    assert traj.duration + 1.0 <= t <= traj.duration + 1.0 + 2 * DT


def test_idle_and_bad_input():
    f = Follower(None, CTRL, SWERVE)
    assert f.status is FollowStatus.IDLE and f.step(0.0, (0.0, 0.0, 0.0), 0.0) == BaseCommand()
    f.follow(time_parameterize(PATH, SWERVE, TrajectoryConfig()), start_s=0.0)
    with pytest.raises(MapgError, match="4x4 T_map_base or"):
        f.step(0.0, np.zeros(5), 0.0)


def _held(hold: tuple[float, float], factor: float):
    """A safety layer below the follower: between hold[0] and hold[1] s it lets through `factor` of each command."""
    def limit(t: float, cmd: BaseCommand) -> BaseCommand:
        return BaseCommand(*(factor * c for c in cmd)) if hold[0] <= t < hold[1] else cmd
    return limit


@pytest.mark.parametrize("factor", [0.0, 0.5], ids=["stop-zone", "slowdown-zone"])
def test_a_limit_below_the_follower_paces_the_reference_and_the_robot_still_arrives(factor):
    """The collision monitor holds the base (or halves its speed) for 3 s mid-way: told what the base got
    (`throttle`), the reference waits for the robot instead of running 3 s ahead, and the robot arrives.
    Without `throttle` the same hold ends in 'diverged' (the negative control below)."""
    traj = time_parameterize(PATH, SWERVE)
    limit = _held((2.0, 5.0), factor)
    for told in (True, False):
        # the negative control without the lag pacing too, which would otherwise notice the held robot itself
        f = Follower(traj, CTRL if told else ControlConfig(pace_by_lag=False), SWERVE, start_s=0.0)
        robot = KinematicBase(PATH[0])
        t, errors = 0.0, []
        while t < traj.duration + 20.0 and f.active:
            sent = limit(t, f.step(t, robot.pose.copy(), t))
            robot.send(t, sent)
            if told:
                f.throttle(sent, DT)
            errors.append(f.error_xy_m)
            robot.advance(t, DT)
            t += DT
        if told:
            assert f.status is FollowStatus.ARRIVED, f.reason
            assert goal_error(robot, PATH[-1])[0] <= 0.05 and max(errors) < 0.15
            assert f.blocked_s == 0.0
        elif factor == 0.0:
            assert f.status is FollowStatus.DIVERGED, f.reason


def test_blocked_time_counts_only_while_the_base_is_held_at_zero():
    traj = time_parameterize(PATH, SWERVE)
    f = Follower(traj, CTRL, SWERVE, start_s=0.0)
    robot = KinematicBase(PATH[0])
    t = 0.0
    for _ in range(50):  # under way: a second at full speed
        f.throttle(f.step(t, robot.pose.copy(), t), DT)
        t += DT
    assert f.blocked_s == 0.0
    for _ in range(100):  # held for 2 s
        f.step(t, robot.pose.copy(), t)
        f.throttle(BaseCommand(), DT)
        t += DT
    assert f.blocked_s == pytest.approx(2.0, abs=DT) and f.active
    f.throttle(f.step(t, robot.pose.copy(), t), DT)  # let through again
    assert f.blocked_s == 0.0


@pytest.mark.parametrize("pace", [True, False], ids=["paced", "not-paced"])
def test_a_base_that_silently_executes_half_of_each_command_is_waited_for(pace):
    """Between 1 s and 4 s the base moves at half of what it is sent and nothing says so (a starved
    simulator, a payload): paced by the lag it measures, the reference waits and the robot arrives with
    the lag bounded near lag_hold_m; without the pacing the reference runs away and the follower gives up."""
    traj = time_parameterize(PATH, SWERVE)
    cfg = ControlConfig(pace_by_lag=pace)
    f = Follower(traj, cfg, SWERVE, start_s=0.0)
    robot = KinematicBase(PATH[0])
    limit = _held((1.0, 4.0), 0.5)
    t, errors = 0.0, []
    while t < traj.duration + 20.0 and f.active:
        robot.send(t, limit(t, f.step(t, robot.pose.copy(), t)))
        errors.append(f.error_xy_m)
        robot.advance(t, DT)
        t += DT
    if pace:
        assert f.status is FollowStatus.ARRIVED, f.reason
        assert goal_error(robot, PATH[-1])[0] <= 0.05
        assert max(errors) < cfg.lag_hold_m + 0.1 and 0.5 < f.lag_delay_s < 3.0
    else:
        assert f.status is FollowStatus.DIVERGED and "from the reference" in f.reason


def test_a_base_that_does_not_move_at_all_gives_up_once_the_reference_has_waited_long_enough():
    traj = time_parameterize(PATH, SWERVE)
    cfg = ControlConfig(blocked_timeout_s=2.0)
    f = Follower(traj, cfg, SWERVE, start_s=0.0)
    t = 0.0
    while f.active and t < 60.0:
        f.step(t, PATH[0], t)
        t += DT
    assert f.status is FollowStatus.DIVERGED and "does not keep up" in f.reason
    assert f.lag_delay_s > max(cfg.blocked_timeout_s, traj.duration)
    assert f.error_xy_m < cfg.lag_hold_m + 0.05  # the reference waited near the robot, it did not run away


def test_lag_limits_must_be_ordered():
    with pytest.raises(ValueError, match="lag_slow_m"):
        ControlConfig(lag_slow_m=0.3, lag_hold_m=0.25)
    with pytest.raises(ValueError, match="max_tracking_error_m"):
        ControlConfig(lag_hold_m=0.6)
    ControlConfig(lag_hold_m=0.6, pace_by_lag=False)  # not used: not checked


def _near_end_zone(goal: np.ndarray, within_m: float, flicker: bool = False):
    """A stop zone that catches furniture beside the goal: within `within_m` of it every command goes out as
    zero (with `flicker`, every third tick gets through: points at the zone's edge)."""
    ticks = [0]

    def limit(robot: KinematicBase, cmd: BaseCommand) -> BaseCommand:
        ticks[0] += 1
        near = float(np.hypot(*(robot.pose[:2] - goal[:2]))) <= within_m
        return BaseCommand() if near and not (flicker and ticks[0] % 3 == 0) else cmd
    return limit


@pytest.mark.parametrize("flicker", [False, True], ids=["held", "flickering"])
def test_a_base_held_just_short_of_the_end_has_arrived_and_says_how_far_short(flicker):
    traj = time_parameterize(PATH, SWERVE)
    for cfg in (CTRL, ControlConfig(held_arrival_m=0.0)):
        f = Follower(traj, cfg, SWERVE, start_s=0.0)
        robot, limit, t = KinematicBase(PATH[0]), _near_end_zone(PATH[-1], 0.08, flicker), 0.0
        held_from = None
        while t < traj.duration + 20.0 and f.active:
            sent = limit(robot, f.step(t, robot.pose.copy(), t))
            if held_from is None and sent == BaseCommand() and t > 1.0:
                held_from = t
            robot.send(t, sent)
            f.throttle(sent, DT)
            robot.advance(t, DT)
            t += DT
        short, _ = goal_error(robot, PATH[-1])
        if cfg is CTRL:
            assert f.status is FollowStatus.ARRIVED and "short of the trajectory's end" in f.reason, f.reason
            said = float(f.reason.split()[1])  # "arrived 0.063 m, ..."
            assert short <= CTRL.held_arrival_m and said == pytest.approx(short, abs=0.005)
            assert t - held_from < CTRL.held_arrival_s * (3.0 if flicker else 1.0) + 0.5  # not blocked_timeout_s
            if not flicker:  # held 6 cm out, beyond position_tolerance_m: only the held rule ends it
                assert short > CTRL.position_tolerance_m
        elif not flicker:  # off: the robot waits for the control node's blocked_timeout_s to cancel it
            assert f.status is FollowStatus.FOLLOWING and f.held_s > 10.0
