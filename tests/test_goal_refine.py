"""A motion command's nav pose comes nearer its goal point as the map fills in (nodes/goal_refine.py).

Known answers on a hand-made 8 x 6 m grid (5 cm cells, the default 0.44 m footprint): a cabinet at
x 6.25-6.75, y 2.5-3.5; "1 m in front of the cabinet" seen from the robot at (1, 3) is the goal
point (5.25, 3.0). With the cells from x = 5.45 m to the cabinet unknown, the nearest pose keeping
the planner's 0.538 m stands at x = 4.875 m (0.375 m off); once they are seen free, on the goal point.
"""

from __future__ import annotations

import json
import time
from types import SimpleNamespace

import numpy as np
import pytest

from mapg_robot.config.motion import PlannerConfig
from mapg_robot.grounding.freespace import FreeSpace
from mapg_robot.grounding.goals import nav_pose
from mapg_robot.motion.plan_types import GoalCandidate
from mapg_robot.nodes.goal_refine import approach_of
from tests.conftest import free_port, wait_for

RES, FOOTPRINT = 0.05, 0.44
GOAL = (5.25, 3.0, 0.5)
ROBOT = (1.0, 3.0, 0.0)


def grid(unknown: bool) -> np.ndarray:
    g = np.zeros((120, 160), np.int8)
    g[0, :] = g[-1, :] = g[:, 0] = g[:, -1] = 100
    g[50:70, 125:135] = 100  # the cabinet
    if unknown:
        g[40:80, 109:124] = -1  # x 5.45-6.2, y 2.0-4.0: not seen yet
    return g


def approach(fs: FreeSpace):
    nav = nav_pose(GOAL, fs, FOOTPRINT, ROBOT)
    res = SimpleNamespace(goal_xyz=GOAL, nav_pose=(nav.x, nav.y, nav.yaw), density=None)
    cands = [GoalCandidate(nav.x, nav.y, nav.yaw, "nav_pose"), GoalCandidate(GOAL[0], GOAL[1], nav.yaw, "waypoint 0"),
             GoalCandidate(4.0, 2.0, nav.yaw, "waypoint 1")]
    return approach_of(res, cands, 123, 0, time.monotonic(), 60.0), nav


def test_a_pose_held_off_by_unseen_cells_comes_onto_the_goal_once_they_are_seen() -> None:
    seen = FreeSpace.from_occupancy(grid(False), RES, (0.0, 0.0))
    ap, nav = approach(FreeSpace.from_occupancy(grid(True), RES, (0.0, 0.0)))
    assert nav.x == pytest.approx(4.875) and nav.distance_to_goal == pytest.approx(0.375, abs=0.03)
    cfg = PlannerConfig()
    assert ap.refine(FreeSpace.from_occupancy(grid(True), RES, (0.0, 0.0)), (2.0, 3.0, 0.0), FOOTPRINT, cfg,
                     0.15, 0.3) is None  # nothing new
    assert ap.refine(seen, None, FOOTPRINT, cfg, 0.15, 0.3) is None  # no robot pose: no reachability
    assert ap.refine(seen, (4.7, 3.0, 0.0), FOOTPRINT, cfg, 0.15, 0.3) is None  # 0.18 m from its pose: arriving
    assert ap.refine(seen, (2.0, 3.0, 0.0), FOOTPRINT, cfg, 0.4, 0.3) is None  # nearer by less than the gain
    cands, new = ap.refine(seen, (2.0, 3.0, 0.0), FOOTPRINT, cfg, 0.15, 0.3)
    assert (new.x, new.y) == pytest.approx(GOAL[:2]) and new.distance_to_goal == pytest.approx(0.0)
    # the new nav pose first, under its label; the old one next (a fallback the planner reached before);
    # waypoint 0 stood on the goal point, so it goes; the rest stay in order
    assert [(c.label, round(c.x, 3), round(c.y, 3)) for c in cands] == [
        ("nav_pose", 5.25, 3.0), ("nav_pose before", round(nav.x, 3), round(nav.y, 3)), ("waypoint 1", 4.0, 2.0)]
    assert ap.refined == 1 and ap.refine(seen, (2.0, 3.0, 0.0), FOOTPRINT, cfg, 0.15, 0.3) is None  # at the goal now


def test_no_approach_without_a_goal_point_or_candidates() -> None:
    res = SimpleNamespace(goal_xyz=None, nav_pose=(1.0, 1.0, 0.0), density=None)
    assert approach_of(res, [GoalCandidate(1.0, 1.0, 0.0)], 1, 0, 0.0, 60.0) is None
    res = SimpleNamespace(goal_xyz=GOAL, nav_pose=(1.0, 1.0, 0.0), density=None)
    assert approach_of(res, [], 1, 0, 0.0, 60.0) is None
    assert approach_of(res, [GoalCandidate(1.0, 1.0, 0.0)], 1, 0, 0.0, 0.0) is None  # refine_window_s 0: off


class Rig:
    """A live grounding node on loopback Zenoh; the probe plays the mapping node (graph, /map, pose)."""

    def __init__(self, domain_id: int):
        from mapg_robot.bench.motion_live import Inbox
        from mapg_robot.bus.keys import LATCHED_QOS
        from mapg_robot.bus.session import Bus
        from mapg_robot.config.app import load_config
        from mapg_robot.config.bus import BusConfig
        from mapg_robot.nodes.grounding_node import GroundingNode
        from mapg_robot.scenegraph import io as sgio
        from mapg_robot.scenegraph.model import ObjectNode, SceneGraph

        cfg = load_config(None, environ={})
        endpoint = f"tcp/127.0.0.1:{free_port()}"
        cfg.bus = BusConfig(listen=[endpoint], multicast_scouting=False, domain_id=domain_id, node_name="mapg")
        self.cfg = cfg
        self.probe = Bus(BusConfig(connect=[endpoint], multicast_scouting=False, domain_id=domain_id,
                                   node_name="probe"))
        graph = SceneGraph(frame_id="map")
        graph.add_object(ObjectNode("cabinet_0", {"cabinet": 1.0}, np.array([6.5, 3.0, 0.5]), np.array([0.5, 1.0, 1.0]),
                                    0.0, False))
        doc = sgio.to_dict(graph)
        self.node = GroundingNode(cfg)
        self.probe.queryable(cfg.mapping_node.graph_key, lambda _k, _p: doc)
        self.map_pub = self.probe.publisher(cfg.mapping_node.map_topic, "nav_msgs/msg/OccupancyGrid", LATCHED_QOS)
        self.pose_pub = self.probe.publisher(cfg.mapping_node.pose_topic, "geometry_msgs/msg/PoseStamped")
        self.cands = Inbox()
        self.probe.subscribe(cfg.grounding_node.goal_candidates_topic, "nav_msgs/msg/Path", self.cands)
        self.node.start()

    def pose(self, x: float, y: float) -> None:
        from mapg_robot.msgs.geometry import se2_matrix
        from mapg_robot.msgs.nav import pose_stamped_msg

        def taken():
            self.pose_pub.publish(pose_stamped_msg(se2_matrix(x, y, 0.0), time.time_ns(), "map"))
            p = self.node.pose.latest
            return p is not None and abs(p.xyyaw[0] - x) < 1e-6
        wait_for(taken, 20.0, "the grounding node never took the robot pose")

    def map(self, unknown: bool) -> None:
        from mapg_robot.msgs.nav import occupancy_grid_msg

        self.map_pub.publish(occupancy_grid_msg(grid(unknown), RES, (0.0, 0.0), time.time_ns(), "map"))

    def command(self, text: str) -> dict:
        return json.loads(self.probe.query(self.cfg.grounding_node.command_key, text, timeout_s=20.0))

    def close(self) -> None:
        self.node.close()
        self.probe.close()


@pytest.fixture
def rig():
    r = Rig(46)
    try:
        r.map(True)
        r.pose(*ROBOT[:2])
        wait_for(lambda: r.node.ready, 30.0, "the grounding node never had a map")
        yield r
    finally:
        r.close()


def test_the_node_sends_the_nearer_pose_again_under_the_same_stamp_while_the_base_drives(rig) -> None:
    res = rig.command("go 1 m in front of the cabinet")
    assert res["status"] == "grounded" and res["will_move"], res["message"]
    assert res["nav_pose"][:2] == pytest.approx([4.875, 2.975], abs=0.051)
    t1, first = rig.cands.wait_for(lambda t, m: True, 10.0)
    rig.pose(2.0, 3.0)  # on its way
    rig.map(False)  # its scans saw the cells beside the goal
    got = rig.cands.wait_for(lambda t, m: t > t1, 20.0)
    assert got is not None, "no refined goal candidates"
    second = got[1]
    assert second.header.stamp == first.header.stamp  # the same command for the planner
    p = second.poses[0].pose.position
    assert (p.x, p.y) == pytest.approx(GOAL[:2], abs=1e-6) and rig.node.refined == 1


@pytest.mark.parametrize("ending", ["typed stop", "console STOP", "planner cancel", "arrived"])
def test_a_stop_a_cancel_or_an_arrival_ends_the_refinement(rig, ending) -> None:
    from mapg_robot.msgs.typestore import msg_class
    from mapg_robot.msgs.nav import string_msg

    res = rig.command("go 1 m in front of the cabinet")
    assert res["will_move"] and rig.cands.wait_for(lambda t, m: True, 10.0) is not None
    wait_for(lambda: rig.node.approach is not None, 10.0, "the approach being watched")
    gn = rig.cfg.grounding_node
    if ending == "typed stop":
        assert rig.command("stop")["status"] == "stopped"
    elif ending == "console STOP":  # the consoles publish straight on the stop topic
        rig.probe.publisher(gn.stop_topic, gn.stop_msgtype).publish(msg_class(gn.stop_msgtype)())
    elif ending == "planner cancel":
        rig.probe.publisher(gn.cancel_topic, "std_msgs/msg/String").publish(string_msg("cancel: the goal is blocked"))
    else:  # the control node repeats its last status: an "arrived" before "following" is the last motion's
        pub = rig.probe.publisher(rig.cfg.control_node.state_topic, "std_msgs/msg/String")
        for status in ("arrived", "following"):
            pub.publish(string_msg(json.dumps({"stamp_ns": time.time_ns(), "status": status})))
        wait_for(lambda: rig.node.approach.following, 10.0, "the control node's 'following' taken in")
        assert rig.node.approach is not None  # the previous motion's "arrived" ended nothing
        pub.publish(string_msg(json.dumps({"stamp_ns": time.time_ns(), "status": "arrived"})))
    wait_for(lambda: rig.node.approach is None, 20.0, f"the approach never ended on the {ending}")
    first_map = rig.node._fs_key[1]
    rig.pose(2.0, 3.0)
    rig.map(False)
    wait_for(lambda: rig.node._fs_key[1] > first_map, 20.0, "the grounding node never took the new map")
    assert rig.node.refined == 0 and len(rig.cands.items()) == 1


def _state(pub, status: str) -> None:
    from mapg_robot.msgs.nav import string_msg

    pub.publish(string_msg(json.dumps({"stamp_ns": time.time_ns(), "status": status})))


def test_an_arrival_short_of_the_goal_point_gets_one_more_look_from_where_it_stands(rig) -> None:
    """Arrived at the nav pose held 0.375 m off by unseen cells: the scans from there fill them, and the
    node sends the pose on the goal point once more (same stamp); the next arrival is final."""
    res = rig.command("go 1 m in front of the cabinet")
    assert res["will_move"] and (first := rig.cands.wait_for(lambda t, m: True, 10.0)) is not None
    nav = res["nav_pose"]
    pub = rig.probe.publisher(rig.cfg.control_node.state_topic, "std_msgs/msg/String")
    _state(pub, "following")
    wait_for(lambda: rig.node.approach is not None and rig.node.approach.following, 10.0, "'following' taken in")
    rig.pose(nav[0], nav[1])  # it drove there without seeing the wedge
    _state(pub, "arrived")
    wait_for(lambda: rig.node.approach is not None and rig.node.approach.look_until_s is not None, 10.0,
             "the look after the arrival")
    rig.map(False)  # what it sees from its pose
    got = rig.cands.wait_for(lambda t, m: t > first[0], 20.0)
    assert got is not None, "no refined goal candidates after the arrival"
    p = got[1].poses[0].pose.position
    assert got[1].header.stamp == first[1].header.stamp and (p.x, p.y) == pytest.approx(GOAL[:2], abs=1e-6)
    assert rig.node.refined == 1 and rig.node.approach.looked
    _state(pub, "following")
    wait_for(lambda: rig.node.approach.following, 10.0, "'following' taken in")
    rig.pose(*GOAL[:2])
    _state(pub, "arrived")
    wait_for(lambda: rig.node.approach is None, 10.0, "the second arrival to be final")


def test_the_look_after_an_arrival_ends_when_its_window_passes_with_nothing_new(rig) -> None:
    rig.node.gn = rig.node.gn.model_copy(update={"refine_after_arrival_s": 0.5})
    res = rig.command("go 1 m in front of the cabinet")
    assert res["will_move"] and rig.cands.wait_for(lambda t, m: True, 10.0) is not None
    pub = rig.probe.publisher(rig.cfg.control_node.state_topic, "std_msgs/msg/String")
    _state(pub, "following")
    wait_for(lambda: rig.node.approach is not None and rig.node.approach.following, 10.0, "'following' taken in")
    rig.pose(*res["nav_pose"][:2])
    _state(pub, "arrived")
    wait_for(lambda: rig.node.approach is None or rig.node.approach.look_until_s is not None, 10.0, "the arrival")
    ap = rig.node.approach
    assert ap is not None, "no look after an arrival short of the goal point"
    look_until = ap.look_until_s
    wait_for(lambda: rig.node.approach is None, 10.0, "the look to end with its window")
    assert time.monotonic() > look_until and not ap.looked  # it ended when its window had passed, unused
    first_map = rig.node._fs_key[1]
    rig.map(False)
    wait_for(lambda: rig.node._fs_key[1] > first_map, 20.0, "the grounding node never took the new map")
    assert rig.node.refined == 0 and len(rig.cands.items()) == 1
