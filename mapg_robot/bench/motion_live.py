"""Live motion latency: command -> first trajectory on Zenoh, and plan + smooth times, once a map exists.

A log is replayed over loopback Zenoh (a `mapg replay` subprocess at `rate` times the recorded
pacing) into the runtime (mapping, grounding, planner and control nodes in this process, on
one bus, as `mapg run`). Once the map has settled, each command is published on
`grounding_node.command_topic` by a second session (the probe, as a console would) and the
time from that publish to the trajectory's arrival on `planner_node.trajectory_topic` is
taken on the probe's clock; plan and smooth times are the planner node's own (its
mapg-plan-result/1 record). Wall-clock numbers on a shared machine include the other
processes' load (the load average is reported). `stages` splits each command's time by stage
(hops, queues, grounding, plan, smooth, publish) from the nodes' records on the shared wall clock;
`mapg bench motion` prints their p50 / p95. `LiveRig` is also what the end-to-end test
drives. Targets (design notes section 8): command -> trajectory p95 <= 300 ms, plan + smooth
p95 <= 200 ms.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from mapg_robot.bench.stats import percentile
from mapg_robot.errors import MapgError

REPO = Path(__file__).resolve().parents[2]
DEFAULT_LOG = REPO / "logs" / "default.mcap"
#: commands that ground in the default world (logs/default.gt.json), each once per round
DEFAULT_COMMANDS = (
    "go to the fridge", "go two meters in front of the sofa", "go to the bed", "go to the dining table",
    "go next to the toilet", "go to the desk", "go one meter in front of the tv", "go to the kitchen island",
    "go to the wardrobe", "go to the oven", "go to the washing machine", "go to the coat rack",
    "go to the left of the coffee table", "go 1 m in front of the dishwasher", "go to the bathtub",
    "go to the shoe rack", "go to the dresser", "go to the microwave", "go to the office chair",
    "go to the sink in the kitchen",
)


class Inbox:
    """Messages of one topic as (probe receipt time, perf_counter s; message), thread-safe."""

    def __init__(self) -> None:
        self._items: list[tuple[float, Any]] = []
        self._cond = threading.Condition()

    def __call__(self, msg: Any, _info: Any) -> None:
        with self._cond:
            self._items.append((time.perf_counter(), msg))
            self._cond.notify_all()

    def items(self) -> list[tuple[float, Any]]:
        with self._cond:
            return list(self._items)

    def wait_for(self, pred: Callable[[float, Any], bool], timeout_s: float) -> tuple[float, Any] | None:
        """The first (t, msg) with pred(t, msg), waiting up to `timeout_s`; None on timeout."""
        deadline = time.monotonic() + timeout_s
        with self._cond:
            while True:
                for t, m in self._items:
                    if pred(t, m):
                        return t, m
                left = deadline - time.monotonic()
                if left <= 0:
                    return None
                self._cond.wait(left)


@dataclass
class Outcome:
    """What one command produced: grounding result, plan result (None if no goal), trajectory, latency."""

    text: str
    result: dict[str, Any] | None
    plan: dict[str, Any] | None
    trajectory: Any
    sent_s: float
    latency_s: float | None  # publish -> trajectory received (probe clock)
    sent_ns: int | None = None  # the publish on the wall clock (the nodes' records are stamped with it)


class LiveRig:
    """The runtime on a loopback endpoint, a probe session listening to its outputs, and a log replay."""

    STREAMS = {"result": ("grounding_node", "result_topic", "std_msgs/msg/String"),
               "plan": ("planner_node", "plan_result_topic", "std_msgs/msg/String"),
               "trajectory": ("planner_node", "trajectory_topic", "trajectory_msgs/msg/MultiDOFJointTrajectory"),
               "path": ("planner_node", "path_topic", "nav_msgs/msg/Path"),
               "state": ("control_node", "state_topic", "std_msgs/msg/String"),
               "map": ("mapping_node", "map_topic", "nav_msgs/msg/OccupancyGrid"),
               "pose": ("mapping_node", "pose_topic", "geometry_msgs/msg/PoseStamped"),
               "goal_pose": ("grounding_node", "goal_pose_topic", "geometry_msgs/msg/PoseStamped"),
               "density": ("grounding_node", "goal_density_topic", "nav_msgs/msg/OccupancyGrid")}

    def __init__(self, cfg, endpoint: str, nodes: tuple[str, ...] | None = None, map_path: str | Path | None = None):
        from mapg_robot.bus.keys import EVENT_QOS
        from mapg_robot.bus.session import Bus
        from mapg_robot.config.bus import BusConfig
        from mapg_robot.nodes.runtime import NODE_NAMES, Runtime

        self.endpoint = endpoint
        cfg.bus = BusConfig(listen=[endpoint], connect=[], multicast_scouting=False, domain_id=cfg.bus.domain_id,
                            node_name="mapg")
        self.cfg = cfg
        self.runtime = Runtime(cfg, nodes or NODE_NAMES, map_path=map_path)
        try:
            self.probe = Bus(BusConfig(connect=[endpoint], multicast_scouting=False, domain_id=cfg.bus.domain_id,
                                       node_name="probe"))
        except BaseException:
            self.runtime.close()
            raise
        self.inbox = {k: Inbox() for k in self.STREAMS}
        for k, (section, field, msgtype) in self.STREAMS.items():
            self.probe.subscribe(getattr(getattr(cfg, section), field), msgtype, self.inbox[k])
        self.cmd_vel = Inbox()
        self.probe.subscribe(cfg.robot.base.cmd_vel_topic, "geometry_msgs/msg/Twist", self.cmd_vel)
        self.command_pub = self.probe.publisher(cfg.grounding_node.command_topic, "std_msgs/msg/String", EVENT_QOS)

    def start(self) -> None:
        self.runtime.start()

    def replay(self, log: str | Path, rate: float, timeout_s: float = 300.0) -> subprocess.CompletedProcess:
        """`mapg replay LOG --rate RATE` into the runtime (a subprocess); blocks until it ends."""
        env = {**os.environ, "MAPG_BUS__CONNECT": json.dumps([self.endpoint]), "MAPG_BUS__LISTEN": "[]",
               "MAPG_BUS__DOMAIN_ID": str(self.cfg.bus.domain_id), "MAPG_BUS__MULTICAST_SCOUTING": "false"}
        done = subprocess.run([sys.executable, "-m", "mapg_robot", "replay", str(log), "--rate", str(rate),
                               "--no-clock", "--wait", "0.5"], env=env, cwd=REPO, capture_output=True, text=True,
                              timeout=timeout_s)
        if done.returncode != 0:
            raise MapgError(f"the replay of {log} failed: {done.stderr.strip()[-500:]}")
        return done

    def wait_ready(self, timeout_s: float = 60.0) -> None:
        """Until the mapping node has settled, the grounding node holds its newest graph and free space,
        the planner has a costmap, and both have done their first-map warm-up (their `warm` events: an
        unpublished command, so the first one sent is not queued behind it); MapgError naming what is
        missing otherwise."""
        nodes = self.runtime.nodes
        deadline = time.monotonic() + timeout_s
        checks: dict[str, Callable[[], bool]] = {}
        if "mapping" in nodes:
            checks["mapping settled"] = lambda: nodes["mapping"].settled and nodes["mapping"].version > 0
        if "grounding" in nodes:
            g = nodes["grounding"]
            checks["grounding map"] = lambda: g.ready and ("mapping" not in nodes
                                                           or g.graph_version == nodes["mapping"].version)
        if "planner" in nodes:
            checks["planner costmap"] = lambda: nodes["planner"].has_map
        while time.monotonic() < deadline:
            if all(c() for c in checks.values()):
                for name in ("grounding", "planner"):
                    warm = getattr(nodes.get(name), "warm", None)
                    if warm is not None and not warm.wait(max(deadline - time.monotonic(), 0.0)):
                        raise MapgError(f"the live pipeline was not ready within {timeout_s:g} s: the {name} "
                                        "node's warm-up on its first map")
                return
            time.sleep(0.05)
        missing = [k for k, c in checks.items() if not c()]
        raise MapgError(f"the live pipeline was not ready within {timeout_s:g} s: {', '.join(missing)}")

    def send(self, text: str, command_id: str | None = None, timeout_s: float = 10.0) -> Outcome:
        """Publish one command and wait for its grounding result, plan result and trajectory."""
        from mapg_robot.msgs.geometry import ns_from_stamp
        from mapg_robot.msgs.nav import string_msg

        payload = text if command_id is None else json.dumps({"text": text, "id": command_id})
        msg = string_msg(payload)
        t0, sent_ns = time.perf_counter(), time.time_ns()
        self.command_pub.publish(msg)
        got = self.inbox["result"].wait_for(
            lambda t, m: t >= t0 and _doc(m).get("query") == text and (command_id is None
                                                                        or _doc(m).get("command_id") == command_id),
            timeout_s)
        if got is None:
            return Outcome(text, None, None, None, t0, None, sent_ns)
        result = _doc(got[1])
        if not result.get("will_move"):
            return Outcome(text, result, None, None, t0, None, sent_ns)
        cid = result["command_id"]
        plan = self.inbox["plan"].wait_for(lambda t, m: _doc(m).get("command_id") == cid, timeout_s)
        if plan is None or _doc(plan[1]).get("trajectory_stamp_ns") is None:
            return Outcome(text, result, None if plan is None else _doc(plan[1]), None, t0, None, sent_ns)
        pdoc = _doc(plan[1])
        traj = self.inbox["trajectory"].wait_for(
            lambda t, m: t >= t0 and ns_from_stamp(m.header.stamp) == pdoc["trajectory_stamp_ns"], timeout_s)
        if traj is None:
            return Outcome(text, result, pdoc, None, t0, None, sent_ns)
        return Outcome(text, result, pdoc, traj[1], t0, traj[0] - t0, sent_ns)

    def close(self) -> None:
        self.runtime.close()
        self.probe.close()


def _doc(msg: Any) -> dict[str, Any]:
    try:
        d = json.loads(msg.data)
    except ValueError:
        return {}
    return d if isinstance(d, dict) else {}


STAGES = ("to_grounding", "grounding_queue", "parse", "grounding", "to_planner", "planner_queue", "plan", "smooth",
          "publish", "planner_other", "to_robot")


def stages(o: Outcome) -> dict[str, float] | None:
    """Where one command's time went (ms; one machine's wall clock, so the hops are real): the command's trip
    to the grounding node; its wait there (queue, free-space refresh); grounding (of it: parsing, also
    inside `grounding`); the result and goal messages out and the goal's trip to the planner; its wait
    there (queue, costmap rebuild); plan; smooth; the trajectory's CDR and publish; the planner's other
    work (pose, ids); the trajectory's trip to the probe (the robot's side). None without a trajectory."""
    r, p = o.result or {}, o.plan or {}
    need = (o.latency_s, o.sent_ns, r.get("stamp_ns"), r.get("elapsed_ms"), r.get("waited_ms"), p.get("received_ns"),
            p.get("total_ms"), p.get("plan_ms"), p.get("smooth_ms"), p.get("publish_ms"), p.get("waited_ms"))
    if any(v is None for v in need):
        return None
    to_g = 1e-6 * (r["stamp_ns"] - o.sent_ns)
    grounded = to_g + r["waited_ms"] + r["elapsed_ms"]
    at_planner = 1e-6 * (p["received_ns"] - o.sent_ns)
    inner = p["waited_ms"] + p["plan_ms"] + p["smooth_ms"] + p["publish_ms"]
    out = {"to_grounding": to_g, "grounding_queue": r["waited_ms"], "parse": (r.get("timings_ms") or {}).get("parse", 0.0),
           "grounding": r["elapsed_ms"], "to_planner": at_planner - grounded, "planner_queue": p["waited_ms"],
           "plan": p["plan_ms"], "smooth": p["smooth_ms"], "publish": p["publish_ms"],
           "planner_other": p["total_ms"] - inner, "to_robot": 1e3 * o.latency_s - at_planner - p["total_ms"]}
    return {k: round(v, 2) for k, v in out.items()}


def stage_table(outcomes: list[Outcome]) -> dict[str, dict[str, float | None]]:
    """p50 / p95 / max (ms) of every stage over the commands that got a trajectory (see `stages`)."""
    rows = [st for o in outcomes if (st := stages(o)) is not None]
    return {k: {"p50": percentile([r[k] for r in rows], 50, 1), "p95": percentile([r[k] for r in rows], 95, 1),
                "max": percentile([r[k] for r in rows], 100, 1)} for k in STAGES} if rows else {}


def measure(log: str | Path = DEFAULT_LOG, commands: tuple[str, ...] = DEFAULT_COMMANDS, rate: float = 8.0,
            cfg=None, endpoint: str | None = None, progress: Callable[[Outcome], None] | None = None) -> dict[str, Any]:
    """Replay `log`, then send each command once; the latency and plan/smooth report (JSON-able)."""
    from mapg_robot.config.app import load_config

    if endpoint is None:
        import socket

        with socket.socket() as s:
            s.bind(("127.0.0.1", 0))
            endpoint = f"tcp/127.0.0.1:{s.getsockname()[1]}"
    cfg = cfg or load_config(None)
    rig = LiveRig(cfg, endpoint)
    try:
        rig.start()
        t0 = time.perf_counter()
        rig.replay(log, rate)
        rig.wait_ready()
        ready_s = time.perf_counter() - t0
        outcomes = []
        for k, text in enumerate(commands):
            out = rig.send(text, f"bench-{k}")
            outcomes.append(out)
            if progress is not None:
                progress(out)
    finally:
        rig.close()
    lat = [1e3 * o.latency_s for o in outcomes if o.latency_s is not None]
    plans = [o.plan for o in outcomes if o.plan is not None and o.plan.get("plan_ms") is not None
             and o.trajectory is not None]
    ps = [p["plan_ms"] + p["smooth_ms"] for p in plans]
    ground = [o.result["elapsed_ms"] for o in outcomes if o.result and o.result.get("elapsed_ms") is not None]
    pct = (lambda a, q: percentile(a, q, 1))
    return {"log": str(log), "rate": rate, "commands": len(commands), "trajectories": len(lat),
            "ready_after_s": round(ready_s, 2), "load_average": [round(v, 2) for v in os.getloadavg()],
            "command_to_trajectory_ms": {"p50": pct(lat, 50), "p95": pct(lat, 95), "max": pct(lat, 100)},
            "plan_smooth_ms": {"p50": pct(ps, 50), "p95": pct(ps, 95), "max": pct(ps, 100)},
            "plan_ms": {"p50": pct([p["plan_ms"] for p in plans], 50), "p95": pct([p["plan_ms"] for p in plans], 95)},
            "smooth_ms": {"p50": pct([p["smooth_ms"] for p in plans], 50),
                          "p95": pct([p["smooth_ms"] for p in plans], 95)},
            "grounding_ms": {"p50": pct(ground, 50), "p95": pct(ground, 95)},
            "stages_ms": stage_table(outcomes),
            "per_command": [{"text": o.text, "status": (o.result or {}).get("status"),
                             "plan": (o.plan or {}).get("status"), "message": (o.plan or o.result or {}).get("message"),
                             "latency_ms": None if o.latency_s is None else round(1e3 * o.latency_s, 1),
                             "grounding_ms": (o.result or {}).get("elapsed_ms"),
                             "plan_ms": (o.plan or {}).get("plan_ms"), "smooth_ms": (o.plan or {}).get("smooth_ms"),
                             "stages_ms": stages(o)}
                            for o in outcomes]}


if __name__ == "__main__":  # python -m mapg_robot.bench.motion_live [LOG]
    report = measure(sys.argv[1] if len(sys.argv) > 1 else DEFAULT_LOG,
                     progress=lambda o: print(f"{o.text!r}: {(o.result or {}).get('status')} "
                                              f"{(o.plan or {}).get('status')} latency "
                                              f"{None if o.latency_s is None else round(1e3 * o.latency_s, 1)} ms",
                                              flush=True))
    print(json.dumps({k: v for k, v in report.items() if k != "per_command"}, indent=2))
