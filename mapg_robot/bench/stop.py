"""Stop latency: stop published on the bus -> the zero Twist received, while a trajectory runs (`mapg bench stop`).

One probe session listens on a loopback endpoint and plays everything but the control node: a
50 Hz localisation that integrates the Twist it receives (a base that does what it is told), the
trajectories (2 m straight ahead from wherever the base is), the stop requests (std_msgs/Empty on
`grounding_node.stop_topic`, published 0.1-0.4 s into each motion) and the /cmd_vel receiver. A
host process stands in for `mapg run`'s process: it runs the control node as `mapg run` places it
(`placement="process"`: in a child process of its own, `nodes/control_process.py`, with the
priority it can get) or in itself (`"thread"`), plus `gil_hogs` threads that hold its GIL for
~30 ms at a time (one C call, `sum(range(N))`: what the mapping and grounding nodes' numpy / C
work does to a control loop beside them in one interpreter). `load` starts that many busy-loop
processes (`python -c 'while True: pass'`) for the whole run; all of them are ended after.

Latency = the probe's receipt of the first zero Twist after the stop minus the stop's publish
time, both on this process's perf_counter: the bus both ways plus the control node's callback. The
control node's own missed deadlines (late ticks, the longest gap between ticks) are reported too.
"""

from __future__ import annotations

import json
import math
import os
import random
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any, Callable

import numpy as np

from mapg_robot.errors import MapgError

BUSY_LOOP = "while True: pass"


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class TwistPoseFeed:
    """A stand-in base with perfect localisation: integrates the Twist it receives (`on_cmd`, a
    drivers.cmd_vel callback) into the pose it publishes at 50 Hz (stamped now, in `map`)."""

    def __init__(self, bus: Any, cfg: Any, start=(0.0, 0.0, 0.0)):
        self.pub = bus.publisher(cfg.mapping_node.pose_topic, "geometry_msgs/msg/PoseStamped")
        self.xyyaw = np.array(start, dtype=np.float64)
        self.cmd = (0.0, 0.0, 0.0)
        self.zero_after: float | None = None  # arm: perf_counter of the stop
        self.zero_at: float | None = None  # receipt of the first zero Twist after it
        self.moving_at: float | None = None
        self._cond = threading.Condition()
        self._done = threading.Event()
        self._thread = threading.Thread(target=self._run, name="bench-stop-base", daemon=True)

    def on_cmd(self, cmd: Any, _info: Any, _msgtype: str) -> None:
        t = time.perf_counter()
        with self._cond:
            self.cmd = (cmd.vx, cmd.vy, cmd.wz)
            zero = cmd.vx == cmd.vy == cmd.wz == 0.0
            if zero and self.zero_after is not None and self.zero_at is None and t > self.zero_after:
                self.zero_at = t
            if not zero and self.moving_at is None:
                self.moving_at = t
            self._cond.notify_all()

    def wait(self, pred: Callable[[], bool], timeout_s: float) -> bool:
        with self._cond:
            return self._cond.wait_for(pred, timeout_s)

    def _run(self) -> None:
        from mapg_robot.msgs.geometry import se2_matrix
        from mapg_robot.msgs.nav import pose_stamped_msg

        last = time.monotonic()
        while not self._done.wait(0.02):
            now = time.monotonic()
            dt, last = now - last, now
            with self._cond:
                vx, vy, wz = self.cmd
                x, y, yaw = self.xyyaw
                c, s = math.cos(yaw), math.sin(yaw)
                self.xyyaw = np.array([x + (c * vx - s * vy) * dt, y + (s * vx + c * vy) * dt, yaw + wz * dt])
                pose = self.xyyaw.copy()
            self.pub.publish(pose_stamped_msg(se2_matrix(*pose), time.time_ns(), "map"))

    def start(self) -> None:
        self._thread.start()

    def close(self) -> None:
        self._done.set()
        self._thread.join(2.0)


def _trajectory_msg(start: np.ndarray, base: Any, length_m: float = 2.0) -> Any:
    from mapg_robot.motion.trajectory import time_parameterize
    from mapg_robot.msgs.trajectory import trajectory_msgs_of

    x, y, yaw = (float(v) for v in start)
    path = np.array([[x, y, yaw], [x + length_m * math.cos(yaw), y + length_m * math.sin(yaw), yaw]])
    _, msg = trajectory_msgs_of(time_parameterize(path, base), 10.0, 0, "map")  # stamp 0: starts on receipt
    return msg


def _gil_hog(done: threading.Event, n: int) -> None:
    while not done.is_set():
        sum(range(n))  # one C call: the GIL is not released until it returns


def host_main(argv: list[str] | None = None) -> int:
    """The host process: `python -m mapg_robot.bench.stop CONFIG.yaml process|thread GIL_HOGS`; serves until
    its stdin closes."""
    from mapg_robot.bus.session import Bus
    from mapg_robot.config.app import load_config

    path, placement, n_hogs = sys.argv[1:4] if argv is None else argv
    cfg = load_config(path, environ={})
    bus = Bus(cfg.bus)
    if placement == "process":
        from mapg_robot.nodes.control_process import ControlProcess

        node = ControlProcess(cfg, bus)
        node.start()
        if not node.wait_ready():
            print(f"the control process did not start: {node.failure}", file=sys.stderr, flush=True)
            return 2
        priority = node.priority
    else:
        from mapg_robot.nodes.control_node import ControlNode

        node = ControlNode(cfg, bus=bus)
        node.start()
        priority = "in the host process"
    done = threading.Event()
    t = time.perf_counter()
    sum(range(1_000_000))
    hog_n = int(1_000_000 * 0.03 / max(time.perf_counter() - t, 1e-4))  # ~30 ms per call on this machine
    for _ in range(int(n_hogs)):
        threading.Thread(target=_gil_hog, args=(done, hog_n), daemon=True).start()
    print(f"ready {priority}", flush=True)
    sys.stdin.read()  # until the bench closes the pipe (or dies)
    done.set()
    node.close()
    bus.close()
    return 0


def bench_stop(cfg: Any, n: int = 100, load: int = 0, placement: str = "process", domain_id: int = 77,
               gil_hogs: int = 0, on_trial: Callable[[int, float], None] | None = None) -> dict[str, Any]:
    """Measure `n` stops (see the module docstring); the numbers as a dict."""
    from drivers.cmd_vel import subscribe_cmd_vel
    from mapg_robot.bench.stats import percentile
    from mapg_robot.bus.keys import EVENT_QOS
    from mapg_robot.bus.session import Bus
    from mapg_robot.msgs.typestore import msg_class

    if n < 1 or load < 0:
        raise MapgError(f"--n must be at least 1 and --load zero or more (got {n}, {load})")
    if placement not in ("process", "thread"):
        raise MapgError(f"placement must be 'process' or 'thread' (got '{placement}')")
    endpoint = f"tcp/127.0.0.1:{_free_port()}"
    bus_cfg = cfg.bus.model_copy(update=dict(listen=[endpoint], connect=[], multicast_scouting=False, mode="peer",
                                             domain_id=domain_id, robot=None))
    cfg = cfg.model_copy(update={"bus": bus_cfg})
    gn, cn = cfg.grounding_node, cfg.control_node
    import tempfile

    from mapg_robot.config.app import dump_config
    from mapg_robot.nodes.control_process import child_bus_config

    busy = [subprocess.Popen([sys.executable, "-c", BUSY_LOOP]) for _ in range(load)]
    tmp = tempfile.TemporaryDirectory(prefix="mapg-bench-stop-")
    host_cfg = Path(tmp.name) / "host.yaml"
    host_cfg.write_text(dump_config(cfg.model_copy(update={"bus": child_bus_config(bus_cfg)})), encoding="utf-8")
    probe = host = base = None
    latencies: list[float] = []
    missed_trials = not_started = 0
    states: list[dict] = []
    try:
        probe = Bus(bus_cfg)
        base = TwistPoseFeed(probe, cfg)
        subs = subscribe_cmd_vel(probe, cfg.robot.base.cmd_vel_topic, base.on_cmd)
        probe.subscribe(cn.state_topic, "std_msgs/msg/String", lambda m, _i: states.append(json.loads(m.data)))
        traj_pub = probe.publisher(cfg.planner_node.trajectory_topic, "trajectory_msgs/msg/MultiDOFJointTrajectory",
                                   EVENT_QOS)
        stop_pub = probe.publisher(gn.stop_topic, gn.stop_msgtype, EVENT_QOS)
        stop_msg = msg_class(gn.stop_msgtype)() if gn.stop_msgtype.endswith("Empty") else \
            msg_class(gn.stop_msgtype)(data="stop")
        host = subprocess.Popen([sys.executable, "-m", "mapg_robot.bench.stop", str(host_cfg), placement,
                                 str(gil_hogs)], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
        line = host.stdout.readline()
        if not line.startswith("ready"):
            raise MapgError(f"the control node's host process did not start (exit code {host.wait()})")
        priority = line[len("ready"):].strip()
        base.start()
        if not traj_pub.wait_for_subscribers(20.0, settle_s=0.3) or not stop_pub.wait_for_subscribers(20.0):
            raise MapgError("the control node never subscribed to the trajectory and stop topics")
        rng = random.Random(0)
        t_start = time.perf_counter()
        for k in range(n):
            with base._cond:
                base.moving_at = base.zero_at = base.zero_after = None
                start = base.xyyaw.copy()
            traj_pub.publish(_trajectory_msg(start, cfg.robot.base))
            if not base.wait(lambda: base.moving_at is not None, 10.0):
                not_started += 1  # e.g. the loop cancelled it (a deadline) before it moved: counted below
                if not_started > max(5, n // 10):
                    raise MapgError(f"{not_started} of {k + 1} trajectories never moved the base")
                continue
            time.sleep(rng.uniform(0.1, 0.4))  # stop at different phases of the acceleration
            with base._cond:
                base.zero_after = t0 = time.perf_counter()
            stop_pub.publish(stop_msg)
            if not base.wait(lambda: base.zero_at is not None, 5.0):
                missed_trials += 1
                continue
            latencies.append(1e3 * (base.zero_at - t0))
            if on_trial is not None:
                on_trial(k, latencies[-1])
            base.wait(lambda: False, 0.05)  # let the zero repeats pass before the next trajectory
        wall_s = time.perf_counter() - t_start
        last = states[-1] if states else {}
    finally:
        for proc in busy:
            proc.kill()
        for proc in busy:
            proc.wait(5.0)
        if host is not None:
            host.stdin.close()  # the host closes its control node (zero Twist), then exits
            try:
                host.wait(20.0)
            except subprocess.TimeoutExpired:
                host.kill()
                host.wait(5.0)
        tmp.cleanup()
        if base is not None:
            base.close()
        if probe is not None:
            probe.close()
    lat = np.asarray(latencies)
    pct = (lambda q: percentile(lat, q, 2))
    cancels, prev = 0, None
    for d in states:  # cancellations by the deadline policy (status transitions)
        key = (d.get("status"), d.get("trajectory_stamp_ns"))
        cancels += key != prev and d.get("status") == "cancelled" and "deadline" in (d.get("reason") or "")
        prev = key
    return {"n": n, "received": len(latencies), "lost": missed_trials, "not_started": not_started,
            "deadline_cancels": cancels, "load_processes": load, "gil_hogs": gil_hogs,
            "placement": placement, "priority": priority, "cpus": os.cpu_count(),
            "load_average": [round(v, 2) for v in os.getloadavg()], "wall_s": round(wall_s, 1),
            "latency_ms": {"p50": pct(50), "p95": pct(95), "p99": pct(99),
                           "max": None if lat.size == 0 else round(float(lat.max()), 2)},
            "control": {k: last.get(k) for k in ("ticks", "missed_deadlines", "max_gap_ms", "trajectories")},
            "rate_hz": cfg.control.rate_hz, "deadline_ms": 1e3 * cn.deadline_s, "deadline_hard_ms": 1e3 * cn.deadline_hard_s,
            "method": "stop (std_msgs/Empty) published by a probe session -> its receipt of the first zero Twist "
                      "(perf_counter of one process), during a 2 m trajectory 0.1-0.4 s after it started moving"}


if __name__ == "__main__":
    sys.exit(host_main())
