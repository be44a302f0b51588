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
    node.driver._pub.wait_for_subscribers(5.0)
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
