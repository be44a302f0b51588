"""Several simulated robots on one bus, each in its namespace (/robot1, /robot2, ...), and their nodes.

    with Fleet(cfg, 2, localisation="gt", processes=False, gt_dir=tmp) as fleet:
        r1, r2 = fleet.robots
        cid, t0 = r1.send("go one meter forward")      # on /robot1/mapg/command
        r1.first_trajectory_after(t0, 30.0)            # from /robot1/mapg/trajectory
        r2.stop()                                      # /robot2/mapg/stop only

A Zenoh router in this process is the hub (what the robot's and the edge's routers are in a deployment);
every other session is its client. Per robot: the simulator (`mapg sim --live` with
MAPG_ROBOT__NAMESPACE, or `LiveSim` in a thread), its control node (`mapg node control`, or in the
robot's runtime) and its edge nodes (`localisation="pipeline"`: mapping, grounding, planner;
`"gt"`: grounding and planner on the simulator's GT map, the true pose as the pose). Edge layouts
with `processes=True`: `edge="process"` one `mapg run --nodes ...` per robot, `edge="shared"` one
process with a runtime per robot on one session (bench/fleet_edge.py). The harness watches each robot
through a namespace view of its own session (Bus.in_namespace).
"""

from __future__ import annotations

import json
import tempfile
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mapg_robot.bench.sim_handle import InProcessSim, MapgProcess, SimProcess
from mapg_robot.errors import MapgError

EDGE_LAYOUTS = ("process", "shared")


@dataclass
class Robot:
    """One robot of the fleet as the harness sees it: its namespace, config, view bus and inboxes (wall s)."""

    ns: str
    cfg: Any
    bus: Any
    sim: Any = None
    trajectories: list[float] = field(default_factory=list)  # monotonic receive times
    twists: list[tuple[float, tuple[float, float, float]]] = field(default_factory=list)
    states: list[tuple[float, dict]] = field(default_factory=list)
    results: dict[str, dict] = field(default_factory=dict)
    plans: list[tuple[float, dict]] = field(default_factory=list)
    mapping: list[dict] = field(default_factory=list)  # the mapping node's status values, one per status
    lock: threading.Lock = field(default_factory=threading.Lock)
    _seq: int = 0

    def watch(self) -> None:
        from mapg_robot.bus.keys import EVENT_QOS

        c, b = self.cfg, self.bus
        b.subscribe(c.planner_node.trajectory_topic, "trajectory_msgs/msg/MultiDOFJointTrajectory",
                    lambda _m, _i: self._add(self.trajectories, time.monotonic()))
        b.subscribe(c.robot.base.cmd_vel_topic, "geometry_msgs/msg/Twist",
                    lambda m, _i: self._add(self.twists, (time.monotonic(), (m.linear.x, m.linear.y, m.angular.z))))
        b.subscribe(c.control_node.state_topic, "std_msgs/msg/String",
                    lambda m, _i: self._add(self.states, (time.monotonic(), json.loads(m.data))))
        b.subscribe(c.grounding_node.result_topic, "std_msgs/msg/String", self._on_result)
        b.subscribe(c.planner_node.plan_result_topic, "std_msgs/msg/String",
                    lambda m, _i: self._add(self.plans, (time.monotonic(), json.loads(m.data))))
        b.subscribe("/mapg/mapping/status", "diagnostic_msgs/msg/DiagnosticArray", self._on_mapping)
        self.command_pub = b.publisher(c.grounding_node.command_topic, "std_msgs/msg/String", EVENT_QOS)
        self.stop_pub = b.publisher(c.grounding_node.stop_topic, c.grounding_node.stop_msgtype, EVENT_QOS)

    def _add(self, rows: list, item: Any) -> None:
        with self.lock:
            rows.append(item)

    def _on_result(self, msg, _info) -> None:
        doc = json.loads(msg.data)
        with self.lock:
            self.results[str(doc.get("command_id"))] = doc

    def _on_mapping(self, msg, _info) -> None:
        for st in msg.status:
            self._add(self.mapping, {kv.key: kv.value for kv in st.values} | {"_t": time.monotonic()})

    def send(self, text: str) -> tuple[str, float]:
        """Publish a command with our own id; (its id, the monotonic time it went out)."""
        from mapg_robot.msgs.nav import string_msg

        self._seq += 1
        cid = f"fleet{self.ns.replace('/', '-')}-{self._seq}"
        t0 = time.monotonic()
        self.command_pub.publish(string_msg(json.dumps({"text": text, "id": cid})))
        return cid, t0

    def stop(self) -> None:
        from mapg_robot.msgs.nav import string_msg
        from mapg_robot.msgs.typestore import msg_class

        mt = self.cfg.grounding_node.stop_msgtype
        self.stop_pub.publish(string_msg("fleet stop") if mt.endswith("/String") else msg_class(mt)())

    def result(self, cid: str) -> dict | None:
        with self.lock:
            return self.results.get(cid)

    def first_trajectory_after(self, t0: float) -> float | None:
        with self.lock:
            return next((t for t in self.trajectories if t >= t0), None)

    def last_state(self) -> dict | None:
        with self.lock:
            return self.states[-1][1] if self.states else None

    def plans_after(self, t0: float) -> list[dict]:
        with self.lock:
            return [p for t, p in self.plans if t >= t0]

    def states_after(self, t0: float) -> list[dict]:
        with self.lock:
            return [s for t, s in self.states if t >= t0]

    def twists_after(self, t0: float) -> list[tuple[float, float, float]]:
        with self.lock:
            return [tw for t, tw in self.twists if t >= t0]


def robot_config(cfg, ns: str, bus, seed: int, gt_dir: str, rate: float, gt: bool):
    """`cfg` for the robot in `ns`: its namespace, bus, simulator seed (and the GT pose as its pose with `gt`)."""
    live = cfg.sim.live.model_copy(update={"gt_dir": str(gt_dir), "rate": rate})
    up: dict[str, Any] = {"bus": bus.model_copy(update={"namespace": ns}),
                          "robot": cfg.robot.model_copy(update={"namespace": ns}),
                          "sim": cfg.sim.model_copy(update={"seed": seed, "live": live})}
    if gt:
        up["mapping_node"] = cfg.mapping_node.model_copy(update={"pose_topic": live.ground_truth_topic})
    return cfg.model_copy(update=up)


class Fleet:
    """See the module docstring. `start_poses[i]` (x, y, yaw in the world) or None for the seed's start."""

    def __init__(self, cfg, n: int, *, localisation: str = "pipeline", processes: bool = True,
                 edge: str = "process", seeds: list[int] | None = None, start_poses: list | None = None,
                 gt_dir: str | Path = "cache/sim_live", rate: float = 1.0, domain_id: int = 59):
        from mapg_robot.bench.closed_loop import _free_port
        from mapg_robot.bus import Bus
        from mapg_robot.bus.router import Router

        if localisation not in ("pipeline", "gt") or edge not in EDGE_LAYOUTS or n < 1:
            raise MapgError(f"a fleet needs n >= 1, localisation pipeline|gt and edge {'|'.join(EDGE_LAYOUTS)}")
        self.n, self.gt, self.processes, self.edge = n, localisation == "gt", processes, edge
        ep = f"tcp/127.0.0.1:{_free_port()}"
        client = cfg.bus.model_copy(update=dict(mode="client", listen=[], connect=[ep], multicast_scouting=False,
                                                domain_id=domain_id))
        self.router = Router(cfg.bus.model_copy(update=dict(multicast_scouting=False, domain_id=domain_id)), [ep], [])
        self.procs: list[MapgProcess] = []
        self.runtimes: list[Any] = []
        self.robots: list[Robot] = []
        self.edge_pids: list[int] = []
        self._tmp = tempfile.TemporaryDirectory(prefix="mapg_fleet_")
        self.bus = Bus(client.model_copy(update={"node_name": "fleet"}))
        try:
            self._build(cfg, client, seeds or [7] * n, start_poses or [None] * n, gt_dir, rate)
        except BaseException:
            self.close()
            raise

    def _build(self, cfg, client, seeds, poses, gt_dir, rate) -> None:
        from mapg_robot.config.app import write_resolved_config

        for i in range(self.n):
            ns = f"/robot{i + 1}"
            rcfg = robot_config(cfg, ns, client, seeds[i], gt_dir, rate, self.gt)
            robot = Robot(ns, rcfg, self.bus.in_namespace(ns))
            robot.sim = (SimProcess(rcfg.bus, rcfg.sim, poses[i]) if self.processes
                         else InProcessSim(rcfg.bus, rcfg.sim, rcfg.robot, poses[i]))
            self.robots.append(robot)
        for robot in self.robots:
            robot.sim.connect(robot.bus)
            robot.watch()
        cfgs = []
        for i, robot in enumerate(self.robots):
            rcfg = robot.cfg
            if not self.gt:  # the operator placed the robot: map = world up to the drift
                rcfg = rcfg.model_copy(update={"mapping": rcfg.mapping.model_copy(
                    update={"start_pose": tuple(robot.sim.start_pose)})})
            robot.cfg = rcfg
            cfgs.append(write_resolved_config(rcfg, self._tmp.name, f"robot{i + 1}.yaml"))
        edge_nodes = "grounding,planner" if self.gt else "mapping,grounding,planner"
        gt_map = ["--map", str(self.robots[0].sim.gt_json)] if self.gt else []
        if not self.processes:
            from mapg_robot.nodes.runtime import Runtime

            for robot in self.robots:
                names = tuple(edge_nodes.split(",")) + ("control",)
                rt = Runtime(robot.cfg, names, map_path=robot.sim.gt_json if self.gt else None)
                self.runtimes.append(rt)
                rt.start()
        else:
            for robot, path in zip(self.robots, cfgs):
                self.procs.append(MapgProcess(["node", "control", "-c", str(path)], robot.cfg.bus))
            if self.edge == "process":
                for robot, path in zip(self.robots, cfgs):
                    p = MapgProcess(["run", "-c", str(path), "--nodes", edge_nodes, *gt_map], robot.cfg.bus)
                    self.procs.append(p)
                    self.edge_pids.append(p.proc.pid)
            else:
                root = self.robots[0].cfg.bus.model_copy(update={"namespace": "/"})  # each config names its robot
                p = MapgProcess([*(str(c) for c in cfgs), "--nodes", edge_nodes, *gt_map], root,
                                module="mapg_robot.bench.fleet_edge")
                self.procs.append(p)
                self.edge_pids.append(p.proc.pid)

    def wait_ready(self, timeout_s: float = 120.0) -> None:
        """Every robot's control node publishes its state and its planner's trajectory reaches the harness."""
        end = time.monotonic() + timeout_s
        for robot in self.robots:
            pub = robot.command_pub
            while not (robot.last_state() and pub.wait_for_subscribers(0.5)):
                for p in self.procs:
                    p.check_alive()
                if time.monotonic() > end:
                    raise MapgError(f"{robot.ns}: its control or grounding node did not come up within {timeout_s:g} s")

    def close(self) -> None:
        for p in self.procs:  # control nodes first: each base gets its zero
            p.close()
        for rt in self.runtimes:
            rt.close()
        for robot in self.robots:
            if robot.sim is not None:
                robot.sim.close()
        if not self.bus.closed:
            self.bus.close()
        self.router.close()
        self._tmp.cleanup()

    def __enter__(self) -> Fleet:
        return self

    def __exit__(self, *_exc: object) -> None:
        self.close()
