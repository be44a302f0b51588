"""The closed loop in simulation: `LiveSim` + the runtime nodes on one loopback Zenoh bus.

    with ClosedLoop(cfg, seed=7) as loop:
        loop.drive([((0.4, 0.0, 0.0), 4.0)])          # teleop until the map covers the start room
        res = loop.command("go 1 meter to the left of the bicycle")
        run = loop.wait_arrival(res)                   # GT pose, collisions, /cmd_vel, control state

The simulator listens on its own Zenoh session (loopback TCP, no multicast); the nodes share a
second session connected to it, and this harness listens with that one too. By default the
simulator (`mapg sim --live`) and the control node (`mapg node control`) run as subprocesses: on a
loaded machine a 50 Hz loop that shares the interpreter (GIL) with the simulator and the mapping
node misses its 100 ms deadline and cancels the motion. Localisation:
- `pipeline` (default): mapping + grounding + planner + control; the nodes' `map` frame is the
  mapping node's. With `site_frame` (default) the mapping node is told where the robot starts
  (`mapping.start_pose` = the sim's start pose, as an operator who placed the robot would), so map
  = world up to the mapping drift and compass directions mean the world's; without it the map is
  anchored at the start pose and T_map_world = T_world_start^-1;
- `gt`: grounding + planner + control on the simulator's ground-truth map (its GT JSON/PGM) and
  the true pose (`mapping_node.pose_topic` = the sim's GT topic); map frame = world frame.
Poses are (x, y, yaw) m / rad; times wall-clock s unless said otherwise.
"""

from __future__ import annotations

import json
import math
import socket
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mapg_robot.bench.sim_handle import InProcessSim, MapgProcess, SimProcess
from mapg_robot.errors import MapgError

LOCALISATION = ("pipeline", "gt")
#: control states the control node recovers from by asking for a replan (localisation back after going
#: stale, a divergence, a jump or a collision-monitor hold that cancelled): a query waits this long for
#: the next trajectory before it counts the stop as the end
RECOVERABLE = ("stale", "diverged", "cancelled")
RECOVER_WAIT_S = 8.0
LOOK_SLACK_S = 2.0  # beyond the grounding node's look after an arrival: its goal, the plan, the first state


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def se2_compose(a: tuple[float, float, float], b: tuple[float, float, float]) -> tuple[float, float, float]:
    """a * b of planar poses (x, y, yaw)."""
    c, s = math.cos(a[2]), math.sin(a[2])
    return (a[0] + c * b[0] - s * b[1], a[1] + s * b[0] + c * b[1], math.remainder(a[2] + b[2], 2 * math.pi))


def se2_inverse(a: tuple[float, float, float]) -> tuple[float, float, float]:
    c, s = math.cos(a[2]), math.sin(a[2])
    return (-c * a[0] - s * a[1], s * a[0] - c * a[1], -a[2])


@dataclass
class Arrival:
    """Outcome of one command: where the robot ended (GT, in the nodes' map frame), how it got there."""

    command_id: str
    status: str  # "arrived" | "timeout" | "failed" (plan / control failure) | "not_grounded"
    message: str
    nav_pose_map: tuple[float, float, float] | None
    final_pose_map: tuple[float, float, float] | None
    position_error_m: float | None
    collisions: int
    duration_s: float  # command sent -> robot at rest after arrival (or timeout)
    trajectories: list[Any] = field(default_factory=list)  # decoded MultiDOFJointTrajectory messages
    plan_results: list[dict] = field(default_factory=list)
    cmd_vel_last: tuple[float, float, float] | None = None  # the last Twist seen on /cmd_vel
    cmd_vel_zero_at_end: bool = False
    path_length_m: float = 0.0  # driven by the true pose
    control_state: dict | None = None
    contacts: list[list[float]] = field(default_factory=list)  # the simulator's LiveStatus.contacts of this command


class ClosedLoop:
    """See the module docstring. `cfg` = AppConfig (its bus section is replaced by loopback)."""

    def __init__(self, cfg, seed: int = 7, start_pose: tuple[float, float, float] | None = None,
                 localisation: str = "pipeline", gt_dir: str | Path = "cache/sim_live", rate: float = 1.0,
                 domain_id: int = 57, sim_process: bool = True,
                 control_process: bool = True, site_frame: bool = True):
        from mapg_robot.bus import Bus
        from mapg_robot.bus.keys import EVENT_QOS
        from mapg_robot.nodes.runtime import Runtime

        if localisation not in LOCALISATION:
            raise MapgError(f"localisation must be one of {', '.join(LOCALISATION)} (got '{localisation}')")
        endpoint, nodes_ep = f"tcp/127.0.0.1:{_free_port()}", f"tcp/127.0.0.1:{_free_port()}"
        common = dict(multicast_scouting=False, domain_id=domain_id, mode="peer")
        sim_bus_cfg = cfg.bus.model_copy(update=dict(listen=[endpoint], connect=[], node_name="mapg_sim", **common))
        node_bus_cfg = cfg.bus.model_copy(update=dict(listen=[nodes_ep], connect=[endpoint], node_name="mapg_run",
                                                      **common))
        control_bus_cfg = cfg.bus.model_copy(update=dict(listen=[], connect=[endpoint, nodes_ep], **common))
        live = cfg.sim.live.model_copy(update={"gt_dir": str(gt_dir), "rate": rate})
        sim_cfg = cfg.sim.model_copy(update={"seed": seed, "live": live})
        updates: dict[str, Any] = {"bus": node_bus_cfg, "sim": sim_cfg}
        if localisation == "gt":
            updates["mapping_node"] = cfg.mapping_node.model_copy(update={"pose_topic": live.ground_truth_topic})
        self.cfg = cfg = cfg.model_copy(update=updates)
        self.localisation = localisation
        self._lock = threading.Lock()
        self._closed = False
        self.bus = None
        self.runtime = None
        self.control = None
        self._cfg_dir = None
        self.sim = (SimProcess(sim_bus_cfg, sim_cfg, start_pose) if sim_process
                    else InProcessSim(sim_bus_cfg, sim_cfg, cfg.robot, start_pose))
        try:
            self.bus = Bus(node_bus_cfg)
            self.sim.connect(self.bus)
            site = localisation == "pipeline" and site_frame
            if site:
                mapping = cfg.mapping.model_copy(update={"start_pose": tuple(self.sim.start_pose)})
                self.cfg = cfg = cfg.model_copy(update={"mapping": mapping})
            names = ("grounding", "planner") if localisation == "gt" else ("mapping", "grounding", "planner")
            if not control_process:
                names += ("control",)
            self.runtime = Runtime(cfg, names, map_path=self.sim.gt_json if localisation == "gt" else None,
                                   bus=self.bus)
            self.T_map_world = (0.0, 0.0, 0.0) if localisation == "gt" or site else se2_inverse(self.sim.start_pose)
            if control_process:
                import tempfile

                from mapg_robot.config.app import write_resolved_config

                self._cfg_dir = tempfile.TemporaryDirectory(prefix="mapg_closed_loop_")
                resolved = write_resolved_config(cfg, self._cfg_dir.name)  # the same config, bus via env
                self.control = MapgProcess(["node", "control", "-c", str(resolved)], control_bus_cfg)
        except BaseException:
            self._close_buses()
            raise
        self._results: dict[str, dict] = {}
        self._plans: list[dict] = []
        self._trajs: list[Any] = []
        self._twists: list[tuple[float, tuple[float, float, float]]] = []
        self._state: dict | None = None
        self._states: list[dict] = []
        self._goal_poses: dict[int, tuple[float, float, float]] = {}  # command stamp -> the newest goal pose sent
        gn, pn, cn = cfg.grounding_node, cfg.planner_node, cfg.control_node
        sub = self.bus.subscribe
        sub(gn.goal_pose_topic, "geometry_msgs/msg/PoseStamped", self._on_goal_pose)
        sub(gn.result_topic, "std_msgs/msg/String", self._on_result)
        sub(pn.plan_result_topic, "std_msgs/msg/String", lambda m, _i: self._append(self._plans, json.loads(m.data)))
        sub(pn.trajectory_topic, "trajectory_msgs/msg/MultiDOFJointTrajectory",
            lambda m, _i: self._append(self._trajs, m))
        sub(cfg.robot.base.cmd_vel_topic, "geometry_msgs/msg/Twist",
            lambda m, _i: self._append(self._twists, (time.monotonic(), (m.linear.x, m.linear.y, m.angular.z))))
        sub(cn.state_topic, "std_msgs/msg/String", self._on_state)
        self.command_pub = self.bus.publisher(gn.command_topic, "std_msgs/msg/String", EVENT_QOS)
        self.teleop_pub = self.bus.publisher(cfg.robot.base.cmd_vel_topic, "geometry_msgs/msg/Twist")
        self._seq = 0

    # ------------------------------------------------------------------ bus callbacks
    def _append(self, rows: list, item: Any) -> None:
        with self._lock:
            rows.append(item)

    def _on_goal_pose(self, msg, _info) -> None:
        from mapg_robot.msgs.geometry import ns_from_stamp, pose_to_matrix, yaw_of

        T = pose_to_matrix(msg.pose)
        with self._lock:
            self._goal_poses[ns_from_stamp(msg.header.stamp)] = (float(T[0, 3]), float(T[1, 3]), yaw_of(T))

    def _on_result(self, msg, _info) -> None:
        doc = json.loads(msg.data)
        with self._lock:
            self._results[str(doc.get("command_id"))] = doc

    def _on_state(self, msg, _info) -> None:
        doc = json.loads(msg.data)
        with self._lock:
            self._state = doc
            self._states.append(doc)

    # ------------------------------------------------------------------ life cycle
    def start(self, settle_s: float = 2.0) -> "ClosedLoop":
        self.runtime.start()
        if not self.teleop_pub.wait_for_subscribers(10.0):
            raise MapgError("the simulator did not subscribe to /cmd_vel within 10 s")
        end = time.monotonic() + 60.0
        while self.control is not None and not self._states:  # the control node's first state message
            self.control.check_alive()
            if time.monotonic() > end:
                raise MapgError("the control node published no state within 60 s")
            time.sleep(0.1)
        time.sleep(settle_s)
        return self

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        try:
            if self.control is not None:  # the base gets its zero first (SIGTERM: the node sends zero)
                self.control.close()
            if self.runtime is not None:
                self.runtime.close()
        finally:
            self._close_buses()

    def _close_buses(self) -> None:
        if self.control is not None:
            self.control.close()
        if self._cfg_dir is not None:
            self._cfg_dir.cleanup()
        if self.bus is not None and not self.bus.closed:
            self.bus.close()
        self.sim.close()

    def __enter__(self) -> "ClosedLoop":
        try:
            return self.start()
        except BaseException:  # __exit__ does not run when __enter__ raises: no orphaned subprocess
            self.close()
            raise

    def __exit__(self, *_exc: object) -> None:
        self.close()

    # ------------------------------------------------------------------ poses
    def gt_pose_map(self) -> tuple[float, float, float]:
        """The true pose in the nodes' map frame."""
        return se2_compose(self.T_map_world, self.sim.status()['pose'])

    def world_to_map(self, pose_world) -> tuple[float, float, float]:
        x, y, yaw = (float(v) for v in pose_world)
        return se2_compose(self.T_map_world, (x, y, yaw))

    # ------------------------------------------------------------------ driving
    def drive(self, segments: list[tuple[tuple[float, float, float], float]], hz: float = 20.0) -> None:
        """Teleop: each (vx, vy, wz) body Twist for its wall seconds at `hz`, then zero and wait for rest."""
        from mapg_robot.msgs.nav import twist_msg

        for twist, seconds in segments:
            end = time.monotonic() + seconds
            while time.monotonic() < end:
                self.teleop_pub.publish(twist_msg(*twist))
                time.sleep(1.0 / hz)
        for _ in range(3):
            self.teleop_pub.publish(twist_msg(0.0, 0.0, 0.0))
        self.wait_rest(5.0)

    def wait_rest(self, timeout_s: float, speed_tol: float = 1e-3) -> bool:
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            v = self.sim.status()['velocity']
            if math.hypot(v[0], v[1]) < speed_tol and abs(v[2]) < speed_tol:
                return True
            time.sleep(0.05)
        return False

    def command(self, text: str, timeout_s: float = 15.0) -> dict:
        """Send `text` on the command topic with our own id; the grounding result JSON (MapgError on timeout)."""
        from mapg_robot.msgs.nav import string_msg

        self._seq += 1
        cid = f"closed-loop-{self._seq}"
        self.command_pub.publish(string_msg(json.dumps({"text": text, "id": cid})))
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            with self._lock:
                doc = self._results.get(cid)
            if doc is not None:
                return doc
            time.sleep(0.02)
        raise MapgError(f"no grounding result for '{text}' within {timeout_s:g} s")

    def _look_after_arrival_s(self, result: dict) -> float | None:
        """How long an arrival may still be followed by a refined trajectory (None: an arrival is final): the
        grounding node's rule (nodes/goal_refine.Approach.look_after_arrival) on the true pose. No event says
        that a look found nothing, so this is a bound on the wait for the refined trajectory."""
        gn, goal = self.cfg.grounding_node, result.get("goal_xyz")
        with self._lock:  # the nav pose driven to: refined on the way (its goal pose under the command's stamp)
            nav = self._goal_poses.get(int(result.get("stamp_ns") or 0)) or result.get("nav_pose")
        if gn.refine_after_arrival_s <= 0 or gn.refine_window_s <= 0 or goal is None or nav is None:
            return None
        at_pose = math.dist(self.gt_pose_map()[:2], nav[:2]) <= gn.refine_stop_m  # as Approach.look_after_arrival
        return gn.refine_after_arrival_s + LOOK_SLACK_S if at_pose and math.dist(goal[:2], nav[:2]) > gn.refine_gain_m \
            else None

    def wait_arrival(self, result: dict, timeout_s: float = 60.0) -> Arrival:
        """Follow one grounded command to its end: the control node idle again after driving
        (or a plan / control failure, or the timeout), then the base at rest. A stop the control node
        recovers from by replanning (RECOVERABLE) ends the query only when no new trajectory follows
        within RECOVER_WAIT_S; an arrival at a nav pose more than `refine_gain_m` off the goal point ends it
        only when no refined trajectory follows within the grounding node's look after an arrival
        (nodes/goal_refine.py) + LOOK_SLACK_S. `timeout_s` grows to twice the longest planned trajectory's duration + 15 s
        (a slowdown zone may halve the pace of a long drive through a narrow passage the whole way)."""
        t0 = time.monotonic()
        cid = str(result["command_id"])
        nav = result.get("nav_pose")
        nav_map = None if nav is None else tuple(float(v) for v in nav[:3])
        with self._lock:
            n_traj, n_plan, n_tw, n_st = len(self._trajs), len(self._plans), len(self._twists), len(self._states)
        st0 = self.sim.status()
        collisions0, sim_t0 = st0['collisions'], st0['sim_time_s']
        if result.get("status") != "grounded" or not result.get("will_move"):
            return Arrival(cid, "not_grounded", result.get("message", ""), nav_map, self.gt_pose_map(), None, 0, 0.0)
        budget, last = timeout_s, self.gt_pose_map()
        length, recover_until = 0.0, None
        looked = in_look = False
        while time.monotonic() - t0 < budget:
            time.sleep(0.05)
            pose = self.gt_pose_map()
            length += math.hypot(pose[0] - last[0], pose[1] - last[1])
            last = pose
            with self._lock:
                plans = [p for p in self._plans[n_plan:] if str(p.get("command_id")) == cid]
                states = self._states[n_st:]
            budget = max([timeout_s] + [2.0 * float(p["duration_s"]) + 15.0 for p in plans if p.get("duration_s")])
            if plans and plans[-1].get("status") not in ("planned", "fallback"):
                status, message = "failed", f"plan {plans[-1].get('status')}: {plans[-1].get('message')}"
                break
            k = next((i for i, s in enumerate(states) if s.get("status") == "following"), None)
            j = None if k is None else next((i for i in range(k, len(states)) if states[i].get("status") != "following"),
                                            None)
            if j is not None:
                end, st = states[j], states[j].get("status")
                status = "arrived" if st == "arrived" else "failed"
                message = f"control {st}" + ("" if st == "arrived" else f": {end.get('reason')}")
                if st == "stale":  # which pose went stale: the odometry chain (odom + map->odom) or the mapping node's
                    message += f" (pose from {end.get('pose_source')})"
                # stale localisation that comes back, a divergence: the control node asks for a replan and
                # the robot goes on, as it would on the robot; the end is the next trajectory's, or this one.
                # An arrival short of the goal point: the grounding node may refine it once from there.
                wait_s = (RECOVER_WAIT_S if st in RECOVERABLE else None if st != "arrived" or looked
                          else self._look_after_arrival_s(result))
                if wait_s is None or recover_until is not None and time.monotonic() > recover_until:
                    break
                if recover_until is None:
                    recover_until, in_look = time.monotonic() + wait_s, st == "arrived"
                if any(s.get("status") == "following" for s in states[j:]):
                    n_st, recover_until, in_look = n_st + j, None, False
                    looked = looked or st == "arrived"
        else:
            if not in_look:  # the budget ran out while the grounding node still had a look: it has arrived
                status, message = "timeout", f"not at rest within {budget:g} s"
        self.wait_rest(5.0)
        time.sleep(0.3)
        final = self.gt_pose_map()
        length += math.hypot(final[0] - last[0], final[1] - last[1])
        with self._lock:
            trajs, plans = list(self._trajs[n_traj:]), [p for p in self._plans[n_plan:]]
            twists, state = list(self._twists[n_tw:]), self._state
        with self._lock:  # a nav pose refined while driving (nodes/goal_refine.py) and planned is the goal now
            refined = self._goal_poses.get(int(result.get("stamp_ns") or 0))
        if refined is not None and any(p.get("status") in ("planned", "fallback") and p.get("goal_xyyaw") and
                                       math.dist(p["goal_xyyaw"][:2], refined[:2]) < 0.02
                                       for p in plans if str(p.get("command_id")) == cid):
            nav_map = refined
        err = None if nav_map is None else math.hypot(final[0] - nav_map[0], final[1] - nav_map[1])
        last_tw = twists[-1][1] if twists else None
        st = self.sim.status()
        return Arrival(cid, status, message, nav_map, final, err, st['collisions'] - collisions0,
                       time.monotonic() - t0, trajs, plans, last_tw,
                       last_tw is not None and all(abs(v) < 1e-9 for v in last_tw), length, state,
                       [c for c in st.get('contacts', []) if c[0] > sim_t0])
