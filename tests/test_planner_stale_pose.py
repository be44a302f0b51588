"""The planner never plans from a stale pose (issue 17): after a link outage its newest pose can be seconds
old while the base stands elsewhere. A real PlannerNode (fixed GT map) on loopback Zenoh; a probe session
publishes the poses and the goal candidates and reads the plan results. Waits are on events.
"""

from __future__ import annotations

import time
from collections import namedtuple

import pytest

from tests.conftest import REPO, free_port, loopback_bus_config, wait_for

GT = REPO / "logs" / "default.gt.json"
Goal = namedtuple("Goal", "x y yaw")
START, FRESH, GOAL = (1.0, 4.705, 0.0), (1.3, 4.705, 0.0), Goal(2.2, 4.705, 0.0)


class Rig:
    """A PlannerNode on `map_path` (default the GT map) and a probe session; `planner_node` overrides its config."""

    def __init__(self, map_path=GT, **planner_node):
        from mapg_robot.bench.motion_live import Inbox
        from mapg_robot.bus.session import Bus
        from mapg_robot.config.app import load_config
        from mapg_robot.nodes.planner_node import PlannerNode

        endpoint = f"tcp/127.0.0.1:{free_port()}"
        self.cfg = cfg = load_config(None, environ={})
        cfg.bus = loopback_bus_config(endpoint, "nodes", True, domain_id=43)
        for k, v in planner_node.items():
            setattr(cfg.planner_node, k, v)
        self.bus = Bus(cfg.bus)
        self.node = PlannerNode(cfg, bus=self.bus, map_path=map_path)
        self.node.start()
        self.probe = Bus(loopback_bus_config(endpoint, "probe", False, domain_id=43))
        self.results = Inbox()
        self.probe.subscribe(cfg.planner_node.plan_result_topic, "std_msgs/msg/String", self.results)
        self.pose_pub = self.probe.publisher(cfg.mapping_node.pose_topic, "geometry_msgs/msg/PoseStamped")
        self.goal_pub = self.probe.publisher(cfg.grounding_node.goal_candidates_topic, "nav_msgs/msg/Path")
        self.pose_pub.wait_for_subscribers(10.0)
        self.goal_pub.wait_for_subscribers(10.0)
        wait_for(lambda: self.node.has_map, 30.0, "the planner's costmap")

    def pose(self, xyyaw, stamp_ns: int) -> None:
        from mapg_robot.msgs.geometry import se2_matrix
        from mapg_robot.msgs.nav import pose_stamped_msg

        self.pose_pub.publish(pose_stamped_msg(se2_matrix(*xyyaw), stamp_ns, "map"))
        wait_for(lambda: (p := self.node.pose.latest) is not None and p.stamp_ns == stamp_ns, 10.0, "the pose")

    def goal(self, goal: Goal = GOAL) -> int:
        from mapg_robot.nodes.goal_msgs import candidates_path_msg

        stamp = time.time_ns()
        self.goal_pub.publish(candidates_path_msg([goal], stamp, "map"))
        return stamp

    def result(self, stamp: int) -> dict:
        import json

        got = self.results.wait_for(lambda _t, m: json.loads(m.data).get("goal_stamp_ns") == stamp, 60.0)
        assert got is not None, "no plan result for the goal"
        return json.loads(got[1].data)

    def close(self) -> None:
        self.probe.close()
        self.node.close()
        self.bus.close()


@pytest.fixture
def rig(request):
    r = Rig(**getattr(request, "param", {}))
    try:
        yield r
    finally:
        r.close()


@pytest.mark.parametrize("rig", [{"pose_time": "header", "max_pose_age_s": 0.5, "pose_wait_s": 0.2}], indirect=True)
def test_a_goal_with_only_a_stale_pose_is_refused_in_one_sentence(rig):
    rig.pose(START, time.time_ns() - 8 * 10**9)  # the last pose before an outage, 8 s ago
    doc = rig.result(rig.goal())
    assert doc["status"] == "stale_pose" and doc.get("trajectory_stamp_ns") is None, doc
    assert "pose is 8." in doc["message"] and "nothing planned" in doc["message"] and "\n" not in doc["message"]
    assert rig.node.planned == 0


@pytest.mark.parametrize("rig", [{"pose_time": "header", "max_pose_age_s": 0.5, "pose_wait_s": 30.0}], indirect=True)
def test_a_goal_waits_for_a_fresh_pose_and_plans_from_it(rig):
    rig.pose(START, time.time_ns() - 8 * 10**9)
    stamp = rig.goal()
    rig.pose(FRESH, time.time_ns())  # the link is back: localisation flows again
    doc = rig.result(stamp)
    assert doc["status"] in ("planned", "fallback") and doc["trajectory_stamp_ns"] is not None, doc
    assert abs(doc["start_xyyaw"][0] - FRESH[0]) < 1e-6, doc["start_xyyaw"]  # not from the stale pose
    assert doc["pose_age_s"] < 0.5


@pytest.mark.parametrize("rig", [{"pose_time": "auto", "max_pose_age_s": 0.5, "pose_wait_s": 0.2}], indirect=True)
def test_a_replayed_logs_pose_is_not_judged_by_its_stamp(rig):
    rig.pose(START, 1_700_000_000 * 10**9)  # a replay: stamps of another day ('auto' cannot judge them)
    doc = rig.result(rig.goal())
    assert doc["status"] in ("planned", "fallback"), doc
    # in the pose's own clock: its stamp, advanced by the time since it came (the base is at rest)
    assert 1_700_000_000 * 10**9 < doc["trajectory_stamp_ns"] < (1_700_000_000 + 60) * 10**9, doc


@pytest.mark.parametrize("rig", [{"pose_time": "header"}], indirect=True)
def test_a_base_at_rest_starts_its_trajectory_when_it_goes_out_a_moving_one_at_its_pose(rig):
    """t = 0 of a trajectory is its start pose's stamp; a base at rest is still there after the planning
    (seconds on a loaded box, and the follower would find the reference already metres ahead)."""
    from mapg_robot.msgs.nav import twist_msg

    pose_stamp = time.time_ns()
    rig.pose(START, pose_stamp)
    recv_ns = rig.node.pose.latest.recv_ns
    doc = rig.result(rig.goal())
    assert doc["status"] in ("planned", "fallback"), doc
    assert pose_stamp < doc["trajectory_stamp_ns"] <= pose_stamp + (time.time_ns() - recv_ns), doc
    cmd = rig.probe.publisher(rig.cfg.robot.base.cmd_vel_topic, "geometry_msgs/msg/Twist")
    cmd.wait_for_subscribers(10.0)

    def moving():  # the base drives (a /cmd_vel within its timeout)
        cmd.publish(twist_msg(0.2, 0.0, 0.0))
        return rig.node.start_velocity(0.0)[0] > 0.1
    wait_for(moving, 10.0, "the planner's view of /cmd_vel")
    pose_stamp = time.time_ns()
    rig.pose(START, pose_stamp)
    cmd.publish(twist_msg(0.2, 0.0, 0.0))
    doc = rig.result(rig.goal())
    assert doc["trajectory_stamp_ns"] == pose_stamp, doc  # it went on moving from that pose: its stamp
