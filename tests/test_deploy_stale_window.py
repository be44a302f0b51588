"""Issue 17: across the link, a silence of the edge shorter than an outage replans; an outage never does.

configs/deploy/robot.yaml's control node: the pose goes stale after control.stale_after_s (the base stops),
and localisation that comes back within control_node.stale_replan_s of the newest pose before the silence
replans the goal (a TCP retransmission, the edge's mapping process held up); an outage of that length or
more leaves the base stopped until a new command. The window counts from when the silence began, not
from when the follower noticed it. The control node is ticked by hand on a real loopback bus
(tests/test_node_control.py's fixtures); the silences are held for their length by design.
"""

from __future__ import annotations

import time

from tests.test_node_control import _feed_pose, _follow, control, replans  # noqa: F401,F811 (fixtures)


def _deploy_window(node) -> float:
    from mapg_robot.config.app import load_config

    from tests.conftest import REPO

    cn = load_config(REPO / "configs" / "deploy" / "robot.yaml", environ={}).control_node
    node.cn.stale_replan_s = cn.stale_replan_s
    return cn.stale_replan_s


def _silence(node, seconds: float) -> None:
    """No pose for `seconds` after the newest one, the control loop ticking on."""
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        node._tick()
        time.sleep(0.02)


def _back(node) -> None:
    for _ in range(3):  # fresh poses again
        _feed_pose(node)
        node._tick()


def test_a_silence_shorter_than_an_outage_stops_the_base_then_replans(control, replans):
    node, _ = control
    window = _deploy_window(node)
    stale_after = node.cfg.control.stale_after_s
    _follow(node)
    _silence(node, (stale_after + window) / 2)
    assert node.follower.status.value == "stale" and node.sent.vx == 0.0 and node.replans == 0
    _back(node)
    assert node.replans == 1
    assert replans.wait_for(lambda _t, m: "back after going stale" in m.data, 2.0) is not None


def test_localisation_back_after_an_outage_of_the_window_does_not_replan(control, replans):
    """Before, the window counted from when the follower noticed (stale_after_s later): an outage of
    `window` ended inside it and the base drove on without a new command."""
    node, _ = control
    window = _deploy_window(node)
    _follow(node)
    _silence(node, window + 0.05)
    assert node.follower.status.value == "stale" and node.sent.vx == 0.0
    _back(node)
    assert node.replans == 0 and node.follower.status.value == "stale"
