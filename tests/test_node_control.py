"""The control node's safety paths, ticked by hand (no timers) on a real loopback bus.

The node is built but not started, so each `_tick()` is one control period under the test's
control; a probe session receives the Twists the driver actually publishes.
"""

from __future__ import annotations

import time

import numpy as np
import pytest

from mapg_robot.bus.types import SampleInfo


@pytest.fixture
def control(loopback_endpoint):
    from mapg_robot.bench.motion_live import Inbox
    from mapg_robot.bus.session import Bus
    from mapg_robot.config.app import load_config
    from mapg_robot.config.bus import BusConfig
    from mapg_robot.nodes.control_node import ControlNode

    cfg = load_config(None, environ={})
    cfg.bus = BusConfig(listen=[loopback_endpoint], multicast_scouting=False, domain_id=30)
    node = ControlNode(cfg)
    probe = Bus(BusConfig(connect=[loopback_endpoint], multicast_scouting=False, domain_id=30, node_name="probe"))
    twists = Inbox()
    probe.subscribe(cfg.robot.base.cmd_vel_topic, "geometry_msgs/msg/Twist", twists)
    getattr(node.driver, "inner", node.driver)._pub.wait_for_subscribers(5.0)  # behind the collision monitor
    yield node, twists
    node.close()
    probe.close()


def _feed_pose(node, xyyaw=(0.0, 0.0, 0.0), age_s: float = 0.0) -> None:
    from mapg_robot.msgs.geometry import se2_matrix
    from mapg_robot.msgs.nav import pose_stamped_msg
    from mapg_robot.msgs.typestore import serialize

    now = time.time_ns()
    cdr = serialize(pose_stamped_msg(se2_matrix(*xyyaw), now - int(age_s * 1e9), "map"), "geometry_msgs/msg/PoseStamped")
    node.pose(cdr, SampleInfo("pose", None, now, cdr))


def _trajectory_cdr(frame: str = "map", length_m: float = 2.0) -> bytes:
    from mapg_robot.config.robot import BaseConfig
    from mapg_robot.motion.trajectory import time_parameterize
    from mapg_robot.msgs.trajectory import trajectory_msgs_of
    from mapg_robot.msgs.typestore import serialize

    path = np.array([[0.0, 0.0, 0.0], [length_m, 0.0, 0.0]])
    traj = time_parameterize(path, BaseConfig())
    _, msg = trajectory_msgs_of(traj, 10.0, 0, frame)  # stamp 0: starts on receipt
    return serialize(msg, "trajectory_msgs/msg/MultiDOFJointTrajectory")


def _follow(node, ticks: int = 15) -> None:
    _feed_pose(node)
    node._take_trajectory(_trajectory_cdr(), node._epoch)
    for _ in range(ticks):
        _feed_pose(node)
        node._tick()
        time.sleep(0.02)


def _zero(m) -> bool:
    return m.linear.x == m.linear.y == m.angular.z == 0.0


def test_follows_then_a_missed_deadline_cancels_with_zero(control):
    node, twists = control
    _follow(node)
    assert node.follower.status.value == "following" and node.sent.vx > 0.0
    assert twists.wait_for(lambda t, m: m.linear.x > 0.0, 2.0) is not None
    node._last_tick = time.monotonic() - 0.6  # the loop stalled for 0.6 s (deadline_s 0.25)
    t0 = time.perf_counter()
    node._tick()
    assert node.follower.status.value == "cancelled" and "deadline" in node.follower.reason
    assert node.sent == (0.0, 0.0, 0.0) and node.missed_deadlines == 1
    assert twists.wait_for(lambda t, m: t > t0 and _zero(m), 2.0) is not None


def test_stale_pose_zeroes_the_command(control):
    node, twists = control
    _follow(node)
    _feed_pose(node, age_s=1.0)  # localisation stopped updating a second ago
    node._tick()
    assert node.follower.status.value == "stale" and node.sent == (0.0, 0.0, 0.0)


def test_a_trajectory_received_before_a_stop_never_starts_after_it(control):
    node, twists = control
    _feed_pose(node)
    epoch = node._epoch  # the trajectory arrived here ...
    node._halt("stop", "operator")  # ... a stop came while it was being decoded
    node._take_trajectory(_trajectory_cdr(), epoch)
    node._tick()
    assert node.follower.status.value == "stopped" and node.rejected == 1 and node.sent == (0.0, 0.0, 0.0)
    node._take_trajectory(_trajectory_cdr(), node._epoch)  # a new one after the stop is followed
    assert node.follower.status.value == "following"


def test_a_trajectory_in_another_frame_is_rejected_and_cancels(control):
    node, _ = control
    _follow(node)
    node._take_trajectory(_trajectory_cdr(frame="odom"), node._epoch)
    assert node.follower.status.value == "cancelled" and "frame 'odom'" in node.follower.reason
    assert node.status().level == 2  # the error shows on the status topic


def test_close_sends_zero_velocity(control):
    node, twists = control
    _follow(node)
    assert node.sent.vx > 0.0
    t0 = time.perf_counter()
    node.close()
    last = twists.wait_for(lambda t, m: t > t0 and _zero(m), 2.0)
    assert last is not None
    time.sleep(0.1)
    assert all(_zero(m) for t, m in twists.items() if t >= last[0])


# ---------------------------------------------------------------- late ticks, localisation, consoles
def _late_tick(node, gap_s: float) -> None:
    _feed_pose(node)
    node._last_tick = time.monotonic() - gap_s
    node._tick()


def test_one_late_tick_is_counted_and_reported_and_the_follower_keeps_going(control):
    node, _ = control
    _follow(node)
    t_ref = node.follower.t_ref_s
    _late_tick(node, 0.15)  # 150 ms: over deadline_s (100 ms), under deadline_hard_s (400 ms)
    st = node.state()
    assert node.follower.status.value == "following" and st["missed_deadlines"] == 1 and st["missed_in_a_row"] == 1
    assert st["max_gap_ms"] >= 150 and node.status().values["missed_deadlines"] == 1
    assert node.follower.t_ref_s - t_ref < 0.05  # re-timed: the reference did not jump 150 ms ahead


def test_late_ticks_in_a_row_cancel_with_zero(control):
    node, twists = control
    _follow(node)
    n = node.cn.deadline_misses
    for k in range(n - 1):
        _late_tick(node, 0.15)
        assert node.follower.status.value == "following", k
    t0 = time.perf_counter()
    _late_tick(node, 0.15)
    assert node.follower.status.value == "cancelled" and f"{n} ticks in a row" in node.follower.reason
    assert node.sent == (0.0, 0.0, 0.0) and twists.wait_for(lambda t, m: t > t0 and _zero(m), 2.0) is not None


@pytest.fixture
def replans(control, loopback_endpoint):
    from mapg_robot.bench.motion_live import Inbox
    from mapg_robot.bus.session import Bus
    from mapg_robot.config.bus import BusConfig

    node, _ = control
    probe = Bus(BusConfig(connect=[loopback_endpoint], multicast_scouting=False, domain_id=30, node_name="probe2"))
    inbox = Inbox()
    probe.subscribe(node.cn.replan_topic, "std_msgs/msg/String", inbox)
    node.replan_pub.wait_for_subscribers(5.0)
    yield inbox
    probe.close()


def test_a_localisation_jump_stops_the_base_and_asks_for_a_replan(control, replans):
    import json

    node, twists = control
    _follow(node)
    t0 = time.perf_counter()
    _feed_pose(node, (0.9, 0.4, 0.0))  # a map->odom correction of ~1 m between two ticks
    node._tick()
    assert node.follower.status.value == "cancelled" and "localisation jumped" in node.follower.reason
    assert node.sent == (0.0, 0.0, 0.0) and twists.wait_for(lambda t, m: t > t0 and _zero(m), 2.0) is not None
    got = replans.wait_for(lambda t, m: t > t0, 2.0)
    assert got is not None
    doc = json.loads(got[1].data)
    assert doc["schema"] == "mapg-replan-request/1" and "jumped" in doc["reason"] and doc["replans"] == 1
    assert node.state()["pose_jumps"] == 1


def test_stale_localisation_that_comes_back_asks_for_one_replan(control, replans):
    node, _ = control
    _follow(node)
    _feed_pose(node, age_s=1.0)
    node._tick()
    assert node.follower.status.value == "stale" and not replans.items()
    t0 = time.perf_counter()
    for _ in range(3):  # fresh poses again
        _feed_pose(node)
        node._tick()
    assert replans.wait_for(lambda t, m: t > t0 and "back after going stale" in m.data, 2.0) is not None
    assert node.replans == 1  # once, not on every tick


def test_a_robot_pushed_off_its_path_stops_and_asks_for_a_replan(control, replans):
    node, twists = control
    _follow(node)
    t0 = time.perf_counter()
    for y in (0.2, 0.4, 0.6):  # pushed sideways, each step below the jump limit: a divergence, not a jump
        _feed_pose(node, (0.0, y, 0.0))
        node._tick()
    assert node.follower.status.value == "diverged" and "from the reference" in node.follower.reason
    assert node.sent == (0.0, 0.0, 0.0) and twists.wait_for(lambda t, m: t > t0 and _zero(m), 2.0) is not None
    got = replans.wait_for(lambda t, m: t > t0 and "replanning from where the robot is" in m.data, 2.0)
    assert got is not None and node.replans == 1 and node.state()["pose_jumps"] == 0


def test_replans_in_a_row_are_bounded(control, replans):
    node, _ = control
    node.cn = node.cn.model_copy(update={"max_replans": 1})
    for k, x in enumerate((1.0, 2.0)):
        _follow(node, ticks=2)
        _feed_pose(node, (x + 1.0, 0.0, 0.0))
        node._tick()
        assert node.follower.status.value == "cancelled"
    assert node.replans == 1 and "not replanned" in node.last_error and node.status().level == 2


def _console_rig(node, loopback_endpoint):
    from mapg_robot.bus.presence import declare_presence
    from mapg_robot.bus.session import Bus
    from mapg_robot.config.bus import BusConfig

    bus = Bus(BusConfig(connect=[loopback_endpoint], multicast_scouting=False, domain_id=30, node_name="console"))
    token = declare_presence(bus, "console")
    end = time.monotonic() + 5.0
    while "console" not in node.peers.alive() and time.monotonic() < end:
        time.sleep(0.01)
    assert "console" in node.peers.alive()
    return bus, token


def test_a_console_that_disconnects_mid_motion_stops_the_base(control, loopback_endpoint):
    node, twists = control
    bus, token = _console_rig(node, loopback_endpoint)
    try:
        _follow(node)
        t0 = time.perf_counter()
        token.close()  # as when the console process ends or dies
        assert twists.wait_for(lambda t, m: t > t0 and _zero(m), 3.0) is not None
        assert node.follower.status.value == "stopped" and "console disconnected" in node.follower.reason
        assert node.consoles_lost == 1
    finally:
        bus.close()


def test_console_lost_continue_keeps_following(control, loopback_endpoint):
    node, _ = control
    node.cn = node.cn.model_copy(update={"console_lost": "continue"})
    bus, token = _console_rig(node, loopback_endpoint)
    try:
        _follow(node)
        token.close()
        end = time.monotonic() + 3.0
        while node.consoles_lost == 0 and time.monotonic() < end:
            time.sleep(0.01)
        assert node.consoles_lost == 1 and node.follower.status.value == "following"
    finally:
        bus.close()


class _StopZone:
    """The base behind a collision monitor whose stop zone holds an obstacle: every command goes out as zero."""

    def __init__(self, inner):
        self.inner = inner

    def send(self, cmd, t_s=None):
        from drivers.base import BaseCommand

        return self.inner.send(BaseCommand(), t_s)

    def collision_state(self):  # what drivers/monitored_base.py reports of its last check
        return {"action": "stop", "polygon": "stop", "source": "scan_left",
                "reason": "26 points inside, nearest 0.198 m beyond the footprint"}

    def __getattr__(self, name):
        return getattr(self.inner, name)


def test_a_base_held_by_the_collision_monitor_waits_then_cancels_and_asks_for_a_replan(control, replans):
    node, _ = control
    _follow(node, ticks=5)
    node.driver = _StopZone(node.driver)
    node.cfg.control.blocked_timeout_s = 0.5
    t_ref, t0, following = node.follower.t_ref_s, time.perf_counter(), 0
    for _ in range(500):  # until the follower gives up (each tick one control period of real time)
        _feed_pose(node)
        node._tick()
        if node.follower.status.value != "following":
            break
        following += 1
        assert not replans.items()  # no replan while the base waits
        time.sleep(node.deadline.period_s)
    waited = time.perf_counter() - t0
    assert node.follower.status.value == "cancelled" and "collision monitor has held" in node.follower.reason
    assert "stop, zone 'stop' from scan_left: 26 points inside" in node.follower.reason  # what held it
    assert waited >= 0.5 and following >= 5
    # the reference waited for the held robot instead of running `waited` seconds ahead of it: each held
    # tick kept it for its control period (a late tick's excess over the period is not a hold; on a
    # loaded machine those excesses add up, so they are allowed for, not a fixed margin)
    assert node.follower.t_ref_s - t_ref <= waited - following * node.deadline.period_s + 0.05
    assert following * node.deadline.period_s >= 0.4
    assert replans.wait_for(lambda t, m: t > t0 and "collision monitor" in m.data, 2.0) is not None


# ---------------------------------------------------------------- the pose from /odom and map -> odom
def _feed_odom_tf(node, odom_xyyaw=(0.0, 0.0, 0.0), T_map_odom=None) -> None:
    """/odom (base in odom, stamped now) and, when given, map -> odom on /tf, into the node's callbacks."""
    from mapg_robot.msgs.geometry import se2_matrix
    from mapg_robot.msgs.nav import odometry_msg, tf_message, transform_stamped_msg
    from mapg_robot.msgs.typestore import serialize

    now = time.time_ns()
    if T_map_odom is not None:
        cdr = serialize(tf_message([transform_stamped_msg(T_map_odom, "map", "odom", now)]), "tf2_msgs/msg/TFMessage")
        node.pose.odom.on_tf(cdr, SampleInfo("/tf", None, now, cdr))
    cdr = serialize(odometry_msg(se2_matrix(*odom_xyyaw), np.zeros(3), now), "nav_msgs/msg/Odometry")
    node.pose.odom.on_odom(cdr, SampleInfo("/odom", None, now, cdr))


def test_the_pose_is_odometry_composed_with_map_to_odom_when_no_mapped_pose_comes():
    """Known answer: map -> odom = (1, 2, 90 deg), the base at (1, 0, 0) in odom -> (1, 3, 90 deg) in map."""
    import math

    from mapg_robot.msgs.geometry import se2_matrix
    from mapg_robot.nodes.odom_pose import ControlPose, OdomMapPose

    class Node:
        pose = ControlPose("map", OdomMapPose("map", "odom", 5.0))

    assert Node.pose.latest is None  # nothing yet
    _feed_odom_tf(Node, (1.0, 0.0, 0.0))
    assert Node.pose.latest is None  # odometry without a correction is not a pose in map
    _feed_odom_tf(Node, (1.0, 0.0, 0.0), se2_matrix(1.0, 2.0, math.pi / 2))
    x, y, yaw = Node.pose.latest.xyyaw
    assert (round(x, 9), round(y, 9), round(yaw, 9)) == (1.0, 3.0, round(math.pi / 2, 9))
    assert Node.pose.source == "odom+tf"
    Node.pose.odom._tf_recv_s -= 6.0  # the correction stopped coming 6 s ago (limit 5 s)
    assert Node.pose.latest is None and Node.pose.source == "none"


def test_a_late_mapped_pose_does_not_stop_the_base_while_odometry_and_map_to_odom_are_fresh(control):
    """A starved mapping process delivers /mapg/pose 1 s late: the follower keeps going on /odom * map -> odom
    (a stale stop before this source existed); once map -> odom stops coming, it stops as stale."""
    from mapg_robot.msgs.geometry import se2_matrix

    node, twists = control
    _follow(node)
    T = se2_matrix(0.0, 0.0, 0.0)
    for _ in range(5):
        _feed_pose(node, age_s=1.0)
        _feed_odom_tf(node, (0.0, 0.0, 0.0), T)
        node._tick()
    assert node.follower.status.value == "following" and node.sent.vx > 0.0
    assert node.state()["pose_source"] == "odom+tf"
    node.pose.odom._tf_recv_s -= node.cn.odom_tf_max_age_s + 1.0  # the mapping node went quiet
    _feed_pose(node, age_s=1.0)
    _feed_odom_tf(node)
    node._tick()
    assert node.follower.status.value == "stale" and node.sent == (0.0, 0.0, 0.0)
