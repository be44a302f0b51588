"""Nav2 mode with robot.namespace: each robot's bridge talks to its own Nav2 only.

Over real loopback Zenoh: two protocol-level fake Nav2s (tests/nav2_fake.py), bt_navigator as launched
with `namespace:=robot1` and `namespace:=robot2` (their NavigateToPose services and topics under
/robot1 and /robot2, the `%robot1` segment in their tokens), and per robot a `Runtime` with the
grounding node and the Nav2 bridge in that namespace. A command to robot1 becomes a goal of robot1's
Nav2, never of robot2's; feedback of robot2's Nav2 is not robot1's progress; a stop cancels robot1's
goal only; a robot whose Nav2 is missing says so with its own action name while the other robots' Nav2s
serve. Every wait is on an event (a goal, a cancel, a state record), with a cap, never a fixed sleep.
"""

from __future__ import annotations

import json

import pytest

from mapg_robot.msgs import nav2_action as na
from tests.conftest import REPO, free_port
from tests.nav2_fake import FakeNav2, States

GT = REPO / "logs" / "default.gt.json"
CAP_S = 30.0
DOMAIN = 62


class Site:
    """A hub session (the fakes' bt_navigator, listening) and the robots' runtimes (its clients)."""

    def __init__(self, fakes=("/robot1", "/robot2"), mode: str = "action"):
        from mapg_robot.bus.session import Bus
        from mapg_robot.config.bus import BusConfig

        self.ep = f"tcp/127.0.0.1:{free_port()}"
        self.mode = mode
        self.hub = Bus(BusConfig(listen=[self.ep], multicast_scouting=False, domain_id=DOMAIN, node_name="bt_navigator"))
        goal_topic = "/goal_pose" if mode == "goal_pose" else None
        self.fakes = {ns: FakeNav2(self.hub.in_namespace(ns), serve_action=mode != "goal_pose", goal_topic=goal_topic)
                      for ns in fakes}
        self.runtimes, self.states, self.views = {}, {}, {}

    def robot(self, ns: str, timeout_s: float = 5.0):
        from mapg_robot.config.app import load_config
        from mapg_robot.config.bus import BusConfig
        from mapg_robot.nodes.runtime import Runtime

        cfg = load_config(None, environ={})
        cfg.bus = BusConfig(connect=[self.ep], mode="client", multicast_scouting=False, domain_id=DOMAIN, namespace=ns)
        cfg.robot = cfg.robot.model_copy(update={"namespace": ns})
        cfg.nav2 = cfg.nav2.model_copy(update={"enabled": True, "mode": self.mode, "answer_timeout_s": timeout_s})
        rt = Runtime(cfg, ("grounding", "nav2"), map_path=GT)
        view = self.hub.in_namespace(ns)
        self.states[ns] = States()
        view.subscribe(cfg.nav2.state_topic, "std_msgs/msg/String", self.states[ns])
        self.runtimes[ns], self.views[ns], self.cfg = rt, view, cfg
        rt.start()
        return rt

    def command(self, ns: str, text: str) -> dict:
        return json.loads(self.views[ns].query(self.cfg.grounding_node.command_key, text, timeout_s=CAP_S))

    def close(self) -> None:
        for rt in self.runtimes.values():
            rt.close()
        for f in self.fakes.values():
            f.close()
        self.hub.close()


@pytest.fixture
def site():
    s = Site()
    yield s
    s.close()


def test_each_robots_bridge_drives_its_own_nav2_only(site):
    from mapg_robot.nav2.graph import RosGraph

    site.robot("/robot1")
    site.robot("/robot2")
    f1, f2 = site.fakes["/robot1"], site.fakes["/robot2"]
    bridge1 = site.runtimes["/robot1"].nodes["nav2"]
    assert bridge1.action == "/robot1/navigate_to_pose"

    reply = site.command("/robot1", "go to the fridge")
    assert reply["status"] == "grounded" and reply["will_move"], reply["message"]
    assert f1.goal_event.wait(CAP_S) and f1.result_asked.wait(CAP_S), "robot1's Nav2 got no goal"
    gid, goal = f1.goals[-1]
    x, y, _yaw = reply["candidates"][0]
    assert abs(goal.pose.pose.position.x - x) < 1e-6 and abs(goal.pose.pose.position.y - y) < 1e-6
    assert f2.goals == [] and not f2.result_asked.is_set()  # robot2's Nav2 never asked
    s1 = site.states["/robot1"].wait(lambda d: d["status"] == "moving")
    assert s1["nav2"]["action"] == "/robot1/navigate_to_pose"

    # the tokens: robot1's bridge is a client of robot1's services only (rmw_zenoh's namespace segment)
    graph = RosGraph(site.hub)
    try:
        sc = graph.wait_for(lambda: graph.find("SC", "/robot1/navigate_to_pose/_action/send_goal"), CAP_S)
        assert sc and all(i.namespace == "/robot1" for i in sc), sc
        assert graph.find("SC", "/robot2/navigate_to_pose/_action/send_goal") == []
        assert graph.find("SC", "/navigate_to_pose/_action/send_goal") == []
    finally:
        graph.close()

    # robot2's Nav2 talking about some goal of its own is not robot1's progress
    pose = goal.pose
    f2.feedback(gid, 0.5, pose)
    f1.feedback(gid, 2.0, pose)
    st = site.states["/robot1"].wait(lambda d: d["nav2"].get("distance_remaining_m") is not None)
    assert st["nav2"]["distance_remaining_m"] == 2.0
    assert not any(d["nav2"].get("distance_remaining_m") == 0.5 for d in site.states["/robot1"].docs)

    # stop on robot1: robot1's goal cancelled, robot2's Nav2 not told anything
    assert site.command("/robot1", "stop")["status"] == "stopped"
    assert f1.cancel_event.wait(CAP_S), "robot1's Nav2 got no cancel"
    assert f1.cancels == [gid] and f2.cancels == []
    site.states["/robot1"].wait(lambda d: d["status"] in ("stopped", "cancelled"))

    # and robot2's command goes to robot2's Nav2
    n1 = len(f1.goals)
    reply2 = site.command("/robot2", "go to the sofa")
    assert reply2["status"] == "grounded", reply2["message"]
    assert f2.goal_event.wait(CAP_S), "robot2's Nav2 got no goal"
    gid2 = f2.goals[-1][0]
    assert len(f1.goals) == n1
    assert f2.result_asked.wait(CAP_S)
    f2.finish(gid2, na.STATUS_SUCCEEDED)
    site.states["/robot2"].wait(lambda d: d["status"] == "arrived")
    assert not any(d["status"] == "arrived" for d in site.states["/robot1"].docs)


def test_a_robot_without_its_own_nav2_does_not_use_another_robots():
    site = Site(fakes=("/robot2",))
    try:
        site.robot("/robot1", timeout_s=0.5)
        reply = site.command("/robot1", "go to the fridge")
        assert reply["status"] == "grounded"
        st = site.states["/robot1"].wait(lambda d: d["status"] == "error")
        assert st["reason"].startswith("Nav2 does not answer: no NavigateToPose action server on /robot1/navigate_to_pose")
        assert site.fakes["/robot2"].goals == []
    finally:
        site.close()


def test_goal_pose_mode_publishes_on_its_own_robots_topic():
    site = Site(mode="goal_pose")
    try:
        site.robot("/robot1")
        reply = site.command("/robot1", "go to the fridge")
        f1, f2 = site.fakes["/robot1"], site.fakes["/robot2"]
        assert f1.topic_event.wait(CAP_S), "nothing arrived on /robot1/goal_pose"
        x, y, _yaw = reply["candidates"][0]
        assert abs(f1.topic_goals[-1].pose.position.x - x) < 1e-6 and abs(f1.topic_goals[-1].pose.position.y - y) < 1e-6
        site.states["/robot1"].wait(lambda d: d["status"] == "sent")
        assert f2.topic_goals == []
    finally:
        site.close()


def test_mapg_run_nav2_with_a_namespace_drives_that_robots_nav2(site):
    """`MAPG_ROBOT__NAMESPACE=/robot1 mapg run --nav2 --map GT` as an operator runs it (a subprocess)."""
    import os
    import subprocess
    import sys

    from mapg_robot.bus.presence import PresenceWatch
    from tests.conftest import wait_for

    env = {**os.environ, "MAPG_ROBOT__NAMESPACE": "/robot1", "MAPG_BUS__CONNECT": json.dumps([site.ep]),
           "MAPG_BUS__LISTEN": "[]", "MAPG_BUS__MODE": "client", "MAPG_BUS__DOMAIN_ID": str(DOMAIN),
           "MAPG_BUS__MULTICAST_SCOUTING": "false", "MAPG_NAV2__ANSWER_TIMEOUT_S": "10"}
    proc = subprocess.Popen([sys.executable, "-m", "mapg_robot", "run", "--nav2", "--map", str(GT)], env=env, cwd=REPO,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    view = site.hub.in_namespace("/robot1")
    watch = PresenceWatch(view)
    try:
        alive = wait_for(lambda: proc.poll() is not None or {"grounding", "nav2"} <= set(watch.alive()), 60.0,
                         "mapg run's grounding and nav2 nodes in /robot1")
        assert alive is True and proc.poll() is None, "mapg run ended early"
        from mapg_robot.config.app import load_config

        key = load_config(None, environ={}).grounding_node.command_key
        reply = json.loads(view.query(key, "go to the fridge", timeout_s=CAP_S))
        assert reply["status"] == "grounded" and reply["will_move"], reply["message"]
        f1, f2 = site.fakes["/robot1"], site.fakes["/robot2"]
        assert f1.goal_event.wait(CAP_S) and f1.result_asked.wait(CAP_S), "robot1's Nav2 got no goal"
        assert f2.goals == []
        proc.terminate()  # exiting cancels the goal it handed over, at robot1's Nav2
        assert proc.wait(30) == 0
        assert f1.cancel_event.wait(CAP_S) and f1.cancels == [f1.goals[-1][0]] and f2.cancels == []
    finally:
        watch.close()
        if proc.poll() is None:
            proc.kill()
        print("mapg run output:\n", proc.communicate(timeout=20)[0][-3000:])
