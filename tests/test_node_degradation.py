"""Issue 14 item 5, safe degradation over a real Zenoh loopback bus: the planner and control nodes
(one Runtime, as `mapg run --nodes planner,control`) on a live /map the probe publishes, a probe
base that drives as the Twist says (bench/stop.TwistPoseFeed: perfect localisation), goal
candidates typed straight onto the bus.

(1) localisation jumps mid-motion -> zero Twist, then a trajectory replanned from the new pose;
(2) the goal becomes occupied on a new /map -> replanned to the nearest free pose, or (nothing
free nearby) cancelled with a plan result that asks for a new command; (3) a console process
SIGKILLed mid-motion -> zero Twist (control_node.console_lost: stop).
"""

from __future__ import annotations

import json
import math
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from tests.conftest import REPO, free_port
from tests.test_node_runtime import GT, START

GOAL = (START[0] + 1.0, START[1], 0.0)  # 1 m down the hallway: free, straight line


class Rig:
    def __init__(self, domain_id: int):
        from mapg_robot.bench.motion_live import Inbox
        from mapg_robot.bench.stop import TwistPoseFeed
        from mapg_robot.bus.keys import EVENT_QOS
        from mapg_robot.bus.session import Bus
        from mapg_robot.config.app import load_config
        from mapg_robot.config.bus import BusConfig
        from mapg_robot.mapping.occupancy_files import load_map
        from mapg_robot.nodes.runtime import Runtime
        from drivers.cmd_vel import subscribe_cmd_vel

        cfg = load_config(None, environ={})
        self.endpoint = f"tcp/127.0.0.1:{free_port()}"
        cfg.bus = BusConfig(listen=[self.endpoint], multicast_scouting=False, domain_id=domain_id, node_name="mapg")
        cfg.collision_monitor.enabled = False  # no scans here: the monitor is tested on its own
        # the probe's pose feed runs in this (loaded) test process: staleness, tested in
        # test_node_control, must not interleave its own replans with the ones under test
        cfg.control.stale_after_s = 1.0
        self.cfg = cfg
        self.runtime = Runtime(cfg, ("planner", "control"))
        self.probe = Bus(BusConfig(connect=[self.endpoint], multicast_scouting=False, domain_id=domain_id,
                                   node_name="probe"))
        self.view = load_map(GT.with_suffix(".yaml"))
        self.map_pub = self.probe.publisher(cfg.mapping_node.map_topic, "nav_msgs/msg/OccupancyGrid")
        self.goal_pub = self.probe.publisher(cfg.grounding_node.goal_candidates_topic, "nav_msgs/msg/Path", EVENT_QOS)
        self.inbox = {k: Inbox() for k in ("plan", "state", "traj", "cancel", "replan")}
        for k, topic, t in (("plan", cfg.planner_node.plan_result_topic, "std_msgs/msg/String"),
                            ("state", cfg.control_node.state_topic, "std_msgs/msg/String"),
                            ("traj", cfg.planner_node.trajectory_topic, "trajectory_msgs/msg/MultiDOFJointTrajectory"),
                            ("cancel", cfg.grounding_node.cancel_topic, "std_msgs/msg/String"),
                            ("replan", cfg.control_node.replan_topic, "std_msgs/msg/String")):
            self.probe.subscribe(topic, t, self.inbox[k])
        self.cmd_vel = Inbox()
        self.base = TwistPoseFeed(self.probe, cfg, START)

        def on_cmd(cmd, info, msgtype):
            self.base.on_cmd(cmd, info, msgtype)
            self.cmd_vel(cmd, info)

        self._subs = subscribe_cmd_vel(self.probe, cfg.robot.base.cmd_vel_topic, on_cmd)

    def publish_map(self, grid: np.ndarray | None = None) -> None:
        from mapg_robot.msgs.nav import occupancy_grid_msg

        g = self.view.grid if grid is None else grid
        self.map_pub.publish(occupancy_grid_msg(g, self.view.resolution, self.view.origin_xy, time.time_ns(), "map"))

    def blocked_grid(self, xy, radius_m: float) -> np.ndarray:
        g = self.view.grid.copy()
        res, (ox, oy) = self.view.resolution, self.view.origin_xy
        rows, cols = np.mgrid[0:g.shape[0], 0:g.shape[1]]
        d = np.hypot(ox + (cols + 0.5) * res - xy[0], oy + (rows + 0.5) * res - xy[1])
        g[d <= radius_m] = 100
        return g

    def send_goal(self, goal=GOAL) -> int:
        from mapg_robot.motion.planner import GoalCandidate
        from mapg_robot.nodes.goal_msgs import candidates_path_msg

        stamp = time.time_ns()
        self.goal_pub.publish(candidates_path_msg([GoalCandidate(*goal)], stamp))
        return stamp

    def plan(self, since: float, pred, timeout_s: float = 10.0):
        got = self.inbox["plan"].wait_for(lambda t, m: t > since and pred(json.loads(m.data)), timeout_s)
        return None if got is None else json.loads(got[1].data)

    def state(self, since: float, pred, timeout_s: float = 5.0):
        got = self.inbox["state"].wait_for(lambda t, m: t > since and pred(json.loads(m.data)), timeout_s)
        return None if got is None else json.loads(got[1].data)

    def start(self) -> None:
        self.runtime.start()
        self.base.start()
        planner = self.runtime.nodes["planner"]
        end = time.monotonic() + 20.0
        while not planner.has_map and time.monotonic() < end:  # /map is latched; publish until it is taken
            self.publish_map()
            time.sleep(0.05)
        assert planner.has_map, "the planner never took the /map"
        assert self.goal_pub.wait_for_subscribers(10.0), "the planner never subscribed to the goals"

    def drive(self, goal=GOAL):
        """Send the goal and wait until the control node follows its trajectory (the plan result)."""
        t0 = time.perf_counter()
        stamp = self.send_goal(goal)
        plan = self.plan(t0, lambda d: d["goal_stamp_ns"] == stamp)
        assert plan is not None and plan["status"] in ("planned", "fallback"), plan
        st = self.state(t0, lambda d: d["status"] == "following" and d["trajectory_stamp_ns"] ==
                        plan["trajectory_stamp_ns"])
        assert st is not None, "the control node never followed the trajectory"
        assert self.cmd_vel.wait_for(lambda t, m: t > t0 and abs(m.vx) > 1e-3, 5.0) is not None
        return plan

    def close(self) -> None:
        self.base.close()
        self.runtime.close()
        self.probe.close()


@pytest.fixture
def rig():
    switch = sys.getswitchinterval()
    r = Rig(48)
    try:
        r.start()
        yield r
    finally:
        r.close()
        sys.setswitchinterval(switch)  # Node.start lowers it process-wide


def test_a_localisation_jump_stops_then_replans_from_the_new_pose(rig):
    plan = rig.drive()
    t_jump = time.perf_counter()
    with rig.base._cond:  # a map->odom correction: the pose jumps 0.6 m ahead between two poses
        rig.base.xyyaw = rig.base.xyyaw + np.array([0.6, 0.0, 0.0])
        jumped = rig.base.xyyaw.copy()
    st = rig.state(t_jump, lambda d: d["status"] == "cancelled")
    assert st is not None and "localisation jumped" in st["reason"], st
    assert rig.cmd_vel.wait_for(lambda t, m: t > t_jump and m.vx == m.vy == m.wz == 0.0, 2.0) is not None
    again = rig.plan(t_jump, lambda d: "jumped" in (d["replan"] or ""))
    assert again is not None and again["status"] in ("planned", "fallback"), again
    assert "jumped" in again["replan"] and again["goal_stamp_ns"] == plan["goal_stamp_ns"]
    assert math.hypot(again["start_xyyaw"][0] - jumped[0], again["start_xyyaw"][1] - jumped[1]) < 0.1
    assert np.allclose(again["goal_xyyaw"][:2], GOAL[:2], atol=1e-3)  # the same goal, from where it is now
    follow = rig.state(t_jump, lambda d: d["status"] == "following" and
                       d["trajectory_stamp_ns"] == again["trajectory_stamp_ns"])
    assert follow is not None and rig.runtime.nodes["planner"].replanned >= 1


def test_a_goal_that_becomes_occupied_is_replanned_to_the_nearest_free_pose(rig):
    plan = rig.drive()
    t_map = time.perf_counter()
    rig.publish_map(rig.blocked_grid(GOAL, 0.15))  # a box dropped on the goal while the base drives there
    again = rig.plan(t_map, lambda d: "became occupied" in (d["replan"] or ""))
    assert again is not None and again["status"] in ("planned", "fallback"), (again["message"], again["tried"])
    assert "became occupied" in again["replan"] and again["goal_stamp_ns"] == plan["goal_stamp_ns"]
    d = math.hypot(again["goal_xyyaw"][0] - GOAL[0], again["goal_xyyaw"][1] - GOAL[1])
    assert 0.2 < d <= rig.cfg.planner_node.goal_free_search_m, again["goal_xyyaw"]
    assert rig.state(t_map, lambda s: s["status"] == "following" and
                     s["trajectory_stamp_ns"] == again["trajectory_stamp_ns"]) is not None


def test_a_goal_occupied_with_nothing_free_nearby_cancels_and_says_so(rig):
    rig.drive()
    t_map = time.perf_counter()
    rig.publish_map(rig.blocked_grid(GOAL, 1.6))  # the whole end of the hallway
    failed = rig.plan(t_map, lambda d: d["status"] == "failed")
    assert failed is not None and "became occupied" in failed["message"] and "new command" in failed["message"]
    assert rig.inbox["cancel"].wait_for(lambda t, m: t > t_map and "became occupied" in m.data, 3.0) is not None
    assert rig.state(t_map, lambda s: s["status"] == "cancelled") is not None
    assert rig.cmd_vel.wait_for(lambda t, m: t > t_map and m.vx == m.vy == m.wz == 0.0, 3.0) is not None


CONSOLE = """
import sys, time
from mapg_robot.bus.session import Bus
from mapg_robot.config.app import load_config
from mapg_robot.config.bus import BusConfig
from mapg_robot.console.client import ConsoleClient
cfg = load_config(None, environ={{}})
cfg.bus = BusConfig(connect=[{endpoint!r}], multicast_scouting=False, domain_id={domain})
client = ConsoleClient(Bus(cfg.bus), cfg)
print("ready", flush=True)
time.sleep(120)
"""


def test_a_console_process_killed_mid_motion_stops_the_base(rig):
    control = rig.runtime.nodes["control"]
    proc = subprocess.Popen([sys.executable, "-c", CONSOLE.format(endpoint=rig.endpoint, domain=48)], cwd=REPO,
                            stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline().strip() == "ready"
        end = time.monotonic() + 10.0
        while "console" not in control.peers.alive() and time.monotonic() < end:
            time.sleep(0.01)
        assert "console" in control.peers.alive()
        rig.drive()
        t_kill = time.perf_counter()
        proc.send_signal(signal.SIGKILL)
        st = rig.state(t_kill, lambda d: d["status"] == "stopped")
        assert st is not None and "console disconnected" in st["reason"]
        zero = rig.cmd_vel.wait_for(lambda t, m: t > t_kill and m.vx == m.vy == m.wz == 0.0, 3.0)
        assert zero is not None
        print(f"\nconsole SIGKILLed -> zero Twist after {1e3 * (zero[0] - t_kill):.0f} ms")
    finally:
        proc.kill()
        proc.wait(5)
