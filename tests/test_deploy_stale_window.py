"""Issue 17: across the link, a silence of the edge shorter than an outage replans; an outage never does.

configs/deploy/robot.yaml's control node: the pose goes stale after control.stale_after_s (the base stops),
and localisation that comes back within control_node.stale_replan_s of the newest pose before the silence
replans the goal (a TCP retransmission, the edge's mapping process held up); an outage of that length or
more leaves the base stopped until a new command. The window counts from when the silence began, not
from when the follower noticed it. The control node is ticked by hand on a real loopback bus
(tests/test_node_control.py's fixtures), on a clock advanced by hand: a silence lasts exactly its length
and the loop never misses its deadline, however busy the machine.
"""

from __future__ import annotations

import time

import pytest

from tests.test_node_control import _trajectory_cdr, control, replans  # noqa: F401,F811 (fixtures)

TICK_S = 0.02


class _Clock:
    """The control node's `time` (wall and monotonic), from the real one at the start, moved by `advance`."""

    def __init__(self) -> None:
        self.t, self.m = time.time(), time.monotonic()

    def time(self) -> float:
        return self.t

    def monotonic(self) -> float:
        return self.m

    def time_ns(self) -> int:
        return int(self.t * 1e9)

    def advance(self, s: float) -> None:
        self.t += s
        self.m += s


@pytest.fixture
def clock(monkeypatch):
    from mapg_robot.nodes import control_node

    c = _Clock()
    monkeypatch.setattr(control_node, "time", c)
    return c


def _feed_pose(node, clock: _Clock) -> None:
    from mapg_robot.bus.types import SampleInfo
    from mapg_robot.msgs.geometry import se2_matrix
    from mapg_robot.msgs.nav import pose_stamped_msg
    from mapg_robot.msgs.typestore import serialize

    now = clock.time_ns()
    cdr = serialize(pose_stamped_msg(se2_matrix(0.0, 0.0, 0.0), now, "map"), "geometry_msgs/msg/PoseStamped")
    node.pose(cdr, SampleInfo("pose", None, now, cdr))


def _tick(node, clock: _Clock) -> None:
    clock.advance(TICK_S)
    node._tick()


def _follow(node, clock: _Clock, ticks: int = 15) -> None:
    _feed_pose(node, clock)
    node._take_trajectory(_trajectory_cdr(), node._epoch)
    for _ in range(ticks):
        _feed_pose(node, clock)
        _tick(node, clock)


def _deploy_window(node) -> float:
    from mapg_robot.config.app import load_config

    from tests.conftest import REPO

    cn = load_config(REPO / "configs" / "deploy" / "robot.yaml", environ={}).control_node
    node.cn.stale_replan_s = cn.stale_replan_s
    return cn.stale_replan_s


def _silence(node, clock: _Clock, seconds: float) -> None:
    """No pose for `seconds` after the newest one, the control loop ticking on."""
    for _ in range(round(seconds / TICK_S)):
        _tick(node, clock)


def _back(node, clock: _Clock) -> None:
    for _ in range(3):  # fresh poses again
        _feed_pose(node, clock)
        _tick(node, clock)


def test_a_silence_shorter_than_an_outage_stops_the_base_then_replans(control, replans, clock):
    node, _ = control
    window = _deploy_window(node)
    stale_after = node.cfg.control.stale_after_s
    _follow(node, clock)
    _silence(node, clock, (stale_after + window) / 2)
    assert node.follower.status.value == "stale" and node.sent.vx == 0.0 and node.replans == 0
    _back(node, clock)
    assert node.replans == 1
    assert replans.wait_for(lambda _t, m: "back after going stale" in m.data, 2.0) is not None


def test_localisation_back_after_an_outage_of_the_window_does_not_replan(control, replans, clock):
    """Before, the window counted from when the follower noticed (stale_after_s later): an outage of
    `window` ended inside it and the base drove on without a new command."""
    node, _ = control
    window = _deploy_window(node)
    _follow(node, clock)
    _silence(node, clock, window + 0.05)
    assert node.follower.status.value == "stale" and node.sent.vx == 0.0
    _back(node, clock)
    assert node.replans == 0 and node.follower.status.value == "stale"
