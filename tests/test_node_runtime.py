"""Grounding, planner and control nodes on a fixed map over loopback Zenoh (no mapping, no replay).

The simulator's ground-truth map (logs/default.gt.json beside its Nav2 YAML) stands in for the
mapping node; a probe session publishes the pose, types commands and listens to everything.
"""

from __future__ import annotations

import contextlib
import json
import threading
import time

import numpy as np
import pytest

from tests.conftest import REPO, free_port

GT = REPO / "logs" / "default.gt.json"
START = (1.0, 4.705, 0.0)  # where the default log starts, in the GT map frame


class PoseFeed:
    """The probe publishing /mapg/pose at 50 Hz, stamped now (a live localisation of a robot standing still)."""

    def __init__(self, rig, xyyaw=START):
        self.rig = rig
        self.pub = rig.probe.publisher(rig.cfg.mapping_node.pose_topic, "geometry_msgs/msg/PoseStamped")
        self.xyyaw, self.done = xyyaw, threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True)

    def _run(self):
        from mapg_robot.msgs.geometry import se2_matrix
        from mapg_robot.msgs.nav import pose_stamped_msg

        while not self.done.is_set():
            self.pub.publish(pose_stamped_msg(se2_matrix(*self.xyyaw), time.time_ns(), "map"))
            self.done.wait(0.02)

    def __enter__(self):
        t0 = time.time_ns()
        self.thread.start()
        # until every node of ours that reads the pose has one from this feed (an event, not a margin)
        readers = [n.pose for n in self.rig.runtime.nodes.values() if hasattr(n, "pose")]
        end = time.monotonic() + 10.0
        while any(r.latest is None or r.latest.recv_ns < t0 for r in readers) and time.monotonic() < end:
            time.sleep(0.01)
        return self

    def __exit__(self, *_):
        self.done.set()
        self.thread.join(1.0)
        self.pub.close()


def fixed_map_rig(domain_id: int, nodes=("grounding", "planner", "control")):
    """A LiveRig of `nodes` on the GT map (not started); safety timeouts relaxed for a shared CI box."""
    from mapg_robot.bench.motion_live import LiveRig
    from mapg_robot.config.app import load_config

    cfg = load_config(None, environ={})
    cfg.bus.domain_id = domain_id
    # a machine shared by parallel jobs misses 100-300 ms now and then; these tests are about the data flow
    # (the control node shares this process with the others here, unlike in `mapg run`: a late tick is
    # counted and re-timed anyway; only a 1 s stall cancels)
    cfg.control_node.deadline_hard_s, cfg.control.stale_after_s = 1.0, 1.0
    # the probe's robot stands still: the follower would call it diverged ~1.5 s into a motion, and a
    # loaded machine stretches a test past that (the limit is tested in test_motion_follower)
    cfg.control.max_tracking_error_m = 5.0
    return LiveRig(cfg, f"tcp/127.0.0.1:{free_port()}", nodes=nodes, map_path=GT)


@contextlib.contextmanager
def running(rig):
    """Start a LiveRig, wait until its nodes are ready; close it (and restore the GIL switch interval)."""
    import sys

    switch = sys.getswitchinterval()
    try:
        rig.start()
        rig.wait_ready(10.0)
        rig.command_pub.wait_for_subscribers(5.0)
        yield rig
    finally:
        rig.close()
        sys.setswitchinterval(switch)


@pytest.fixture(scope="module")
def rig():
    from mapg_robot.bench.motion_live import Inbox

    rig = fixed_map_rig(30)
    cfg = rig.cfg
    rig.cancels, rig.stops = Inbox(), Inbox()
    rig.probe.subscribe(cfg.grounding_node.cancel_topic, "std_msgs/msg/String", rig.cancels)
    rig.probe.subscribe(cfg.grounding_node.stop_topic, cfg.grounding_node.stop_msgtype, rig.stops)
    with running(rig):
        yield rig


def ticks_pass(control, n: int = 15, timeout_s: float = 10.0) -> None:
    """Wait until the control node's loop has run `n` more ticks: a "nothing moves afterwards" check
    then covers that many chances to send a Twist, however loaded the machine is."""
    target, end = control.ticks + n, time.monotonic() + timeout_s
    while control.ticks < target and time.monotonic() < end:
        time.sleep(0.01)
    assert control.ticks >= target, f"the control loop ran {control.ticks - target + n} of {n} ticks in {timeout_s} s"


def _moving(m) -> bool:
    return abs(m.linear.x) + abs(m.linear.y) + abs(m.angular.z) > 1e-3


def test_without_a_pose_the_goal_is_grounded_but_not_planned(rig):
    t0 = time.perf_counter()
    out = rig.send("go to the fridge")
    assert out.result["status"] == "grounded" and out.result["robot_pose"] is None
    assert out.plan is not None and out.plan["status"] == "no_pose" and out.trajectory is None
    assert "no robot pose" in out.plan["message"] and out.plan["command_id"] == out.result["command_id"]
    assert rig.cancels.wait_for(lambda t, m: t > t0 and "cannot be planned" in m.data, 2.0) is not None


def test_command_to_motion_then_stale_localisation_stops_the_base(rig):
    with PoseFeed(rig):
        out = rig.send("go two meters in front of the sofa")
        assert out.trajectory is not None, out.plan or out.result
        assert np.allclose(out.plan["start_xyyaw"], START, atol=1e-6)
        moving = rig.cmd_vel.wait_for(lambda t, m: t > out.sent_s and _moving(m), 3.0)
        assert moving is not None
        assert rig.inbox["state"].wait_for(lambda t, m: t > out.sent_s and json.loads(m.data)["status"] ==
                                           "following", 2.0) is not None
        t_lost = time.perf_counter()
    # the feed stopped: after control.stale_after_s the follower halts and a zero Twist goes out
    stale = rig.inbox["state"].wait_for(lambda t, m: t > t_lost and json.loads(m.data)["status"] == "stale", 3.0)
    assert stale is not None and "localisation" in json.loads(stale[1].data)["reason"]
    zero = rig.cmd_vel.wait_for(lambda t, m: t > t_lost and not _moving(m), 3.0)
    assert zero is not None
    ticks_pass(rig.runtime.nodes["control"])
    assert not any(_moving(m) for t, m in rig.cmd_vel.items() if t > zero[0])


def test_stop_command_goes_out_on_the_stop_topic_and_answers(rig):
    t0 = time.perf_counter()
    reply = json.loads(rig.probe.query(rig.cfg.grounding_node.command_key, "halt!", timeout_s=5))
    assert reply["status"] == "stopped" and reply["kind"] == "stop" and not reply["will_move"]
    assert rig.stops.wait_for(lambda t, m: t > t0, 2.0) is not None
    state = rig.inbox["state"].wait_for(lambda t, m: t > t0 and json.loads(m.data)["status"] == "stopped", 2.0)
    assert state is not None


def test_unreachable_goals_fail_with_reasons_and_cancel(rig):
    from mapg_robot.motion.planner import GoalCandidate
    from mapg_robot.nodes.goal_msgs import candidates_path_msg

    pub = rig.probe.publisher(rig.cfg.grounding_node.goal_candidates_topic, "nav_msgs/msg/Path")
    pub.wait_for_subscribers(3.0)
    with PoseFeed(rig):
        t0, stamp = time.perf_counter(), time.time_ns()
        pub.publish(candidates_path_msg([GoalCandidate(50.0, 50.0, 0.0), GoalCandidate(6.76, 8.42, 0.0)], stamp))
        got = rig.inbox["plan"].wait_for(lambda t, m: json.loads(m.data)["goal_stamp_ns"] == stamp, 10.0)
    pub.close()
    assert got is not None
    doc = json.loads(got[1].data)
    assert doc["status"] == "failed" and doc["command_id"] is None and len(doc["tried"]) == 2
    reasons = [t["reason"] for t in doc["tried"]]
    assert "outside the map" in reasons[0] and "candidate 1" in reasons[1], reasons  # the fridge's own box
    assert rig.cancels.wait_for(lambda t, m: t > t0, 2.0) is not None


def test_question_is_answered_without_motion(rig):
    n = len(rig.inbox["plan"].items())
    reply = json.loads(rig.probe.query(rig.cfg.grounding_node.command_key, "where is the bed?", timeout_s=5))
    assert reply["status"] == "grounded" and not reply["will_move"] and reply["candidates"] == []
    assert reply["goal_xyz"] is not None and "bed" in reply["message"]
    time.sleep(0.3)
    assert len(rig.inbox["plan"].items()) == n


def test_grounding_without_any_map_says_so(loopback_endpoint):
    from mapg_robot.bus.session import Bus
    from mapg_robot.config.app import load_config
    from mapg_robot.config.bus import BusConfig
    from mapg_robot.nodes.grounding_node import GroundingNode

    cfg = load_config(None, environ={})
    cfg.bus = BusConfig(listen=[loopback_endpoint], multicast_scouting=False, domain_id=30)
    node = GroundingNode(cfg)  # live mode, and no mapping node anywhere
    probe = Bus(BusConfig(connect=[loopback_endpoint], multicast_scouting=False, domain_id=30, node_name="probe"))
    try:
        node.start()
        reply = json.loads(probe.query("mapg/command", "go to the fridge", timeout_s=5))
        assert reply["status"] == "error" and reply["kind"] == "no_map" and "no map yet" in reply["message"]
        assert node.status().level == 1 and "waiting for the scene graph" in node.status().message
    finally:
        node.close()
        probe.close()
