"""Teleop through the control node (nodes/teleop.py), ticked by hand on a real loopback bus.

A console's TeleopSender publishes intent on control_node.teleop_topic; the node's ticks send it
through the driver chain (clamped) to /cmd_vel, which a probe session receives. Deadman, refusal
while a trajectory runs, pre-emption by config, the STOP latch and a console lost.
"""

from __future__ import annotations

import time

import pytest

from tests.test_node_control import _feed_pose, _follow, _zero


@pytest.fixture
def rig(loopback_endpoint):
    from mapg_robot.bench.motion_live import Inbox
    from mapg_robot.bus.session import Bus
    from mapg_robot.config.app import load_config
    from mapg_robot.config.bus import BusConfig
    from mapg_robot.console.teleop import TeleopSender
    from mapg_robot.nodes.control_node import ControlNode

    cfg = load_config(None, environ={})
    cfg.bus = BusConfig(listen=[loopback_endpoint], multicast_scouting=False, domain_id=30)
    cfg.console.teleop_linear_mps = 2.0  # more than the node allows: the node clamps to teleop_max_linear_mps
    node = ControlNode(cfg)
    probe = Bus(BusConfig(connect=[loopback_endpoint], multicast_scouting=False, domain_id=30, node_name="probe"))
    twists = Inbox()
    probe.subscribe(cfg.robot.base.cmd_vel_topic, "geometry_msgs/msg/Twist", twists)
    getattr(node.driver, "inner", node.driver)._pub.wait_for_subscribers(5.0)
    sender = TeleopSender(probe, cfg)
    sender._pub.wait_for_subscribers(5.0)
    yield node, twists, sender
    sender.close()
    node.close()
    probe.close()


def _intent(node, sender, forward=0.0, turn=0.0, timeout_s=5.0) -> None:
    """Publish one intent and wait until the node has it (by its counter)."""
    n = node.teleop.received + node.teleop.refused
    sender.send(forward, 0.0, turn)
    deadline = time.monotonic() + timeout_s
    while node.teleop.received + node.teleop.refused == n:
        assert time.monotonic() < deadline, "the teleop intent did not reach the control node"
        time.sleep(0.01)


def _ticks(node, n: int = 5) -> None:
    for _ in range(n):
        _feed_pose(node)
        node._tick()
        time.sleep(0.02)


def test_teleop_drives_clamped_then_release_and_deadman_send_zero(rig):
    node, twists, sender = rig
    _intent(node, sender, forward=1.0)  # 2.0 m/s asked
    _ticks(node, 5)  # well within the deadman (0.5 s)
    st = node.state()["teleop"]
    assert st["active"] and st["intent"][0] == node.cn.teleop_max_linear_mps  # 0.5: the node's bound
    got = twists.wait_for(lambda t, m: m.linear.x > 0.0, 3.0)
    assert got is not None and max(m.linear.x for _, m in twists.items()) <= node.cn.teleop_max_linear_mps + 1e-9
    _intent(node, sender, 0.0)  # key released
    _ticks(node, 2)
    assert not node.state()["teleop"]["active"] and node.sent.vx == 0.0
    assert twists.wait_for(lambda t, m: _zero(m), 3.0) is not None
    _intent(node, sender, forward=0.5)  # then silence: the deadman ends it
    _ticks(node, 2)
    assert node.state()["teleop"]["active"]
    node.teleop.recv_s -= node.cn.teleop_deadman_s + 0.01
    _ticks(node, 1)
    st = node.state()["teleop"]
    assert not st["active"] and "deadman" in st["message"] and node.sent.vx == 0.0


def test_teleop_is_refused_while_a_trajectory_runs_or_preempts_it_by_config(rig):
    node, twists, sender = rig
    _follow(node)
    assert node.follower.active
    _intent(node, sender, turn=1.0)
    assert node.follower.active and node.teleop.refused == 1
    assert "refused: a trajectory is running" in node.state()["teleop"]["message"]
    node.cn.teleop_during_trajectory = "preempt"
    _intent(node, sender, turn=1.0)
    assert not node.follower.active and node.follower.status.value == "cancelled"
    assert "teleop pre-empted" in node.follower.reason
    _ticks(node, 3)
    assert node.state()["teleop"]["active"] and node.sent.wz > 0.0


def test_stop_latches_teleop_until_release_and_a_lost_console_ends_it(rig):
    node, twists, sender = rig
    _intent(node, sender, forward=1.0)
    _ticks(node, 3)
    assert node.teleop.active
    node._halt("stop", "operator pressed STOP")
    _intent(node, sender, forward=1.0)  # the key is still held
    _ticks(node, 3)
    st = node.state()["teleop"]
    assert not st["active"] and st["latched"] and node.sent.vx == 0.0
    _intent(node, sender, 0.0)  # released
    _intent(node, sender, forward=1.0)
    _ticks(node, 3)
    assert node.teleop.active
    node._on_instance("console", "abc", False)
    _ticks(node, 1)
    assert not node.teleop.active and node.sent.vx == 0.0
    assert "console disconnected" in node.state()["teleop"]["message"]
