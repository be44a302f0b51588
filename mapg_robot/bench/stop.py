"""Stop latency: stop published on the bus -> the zero Twist received, while a trajectory runs (`mapg bench stop`).

One probe session listens on a loopback endpoint and plays everything but the control node: a
50 Hz localisation that integrates the Twist it receives (a base that does what it is told), the
trajectories (2 m straight ahead from wherever the base is), the stop requests (std_msgs/Empty on
`grounding_node.stop_topic`, published 0.1-0.4 s into each motion) and the /cmd_vel receiver. The
control node runs as `mapg run` places it (`placement="process"`: its own child process with the
priority it can get) or in this process (`"thread"`, beside the probe's threads). `load` starts
that many busy-loop processes (`python -c 'while True: pass'`) for the whole run and ends them.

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


def bench_stop(cfg: Any, n: int = 100, load: int = 0, placement: str = "process", domain_id: int = 77,
               on_trial: Callable[[int, float], None] | None = None) -> dict[str, Any]:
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
    busy = [subprocess.Popen([sys.executable, "-c", BUSY_LOOP]) for _ in range(load)]
    probe = control = base = None
    latencies: list[float] = []
    missed_trials = 0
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
        if placement == "process":
            from mapg_robot.nodes.control_process import ControlProcess

            control = ControlProcess(cfg, probe)
            control.start()
            if not control.wait_ready():
                raise MapgError(f"the control process did not start: {control.failure or 'no answer in 60 s'}")
            priority = control.priority
        else:
            from mapg_robot.nodes.control_node import ControlNode

            control = ControlNode(cfg, bus=probe)
            control.start()
            priority = "the bench's own process"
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
                raise MapgError(f"trial {k + 1}: the base never got a moving Twist after the trajectory")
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
        if control is not None:
            control.close()
        if base is not None:
            base.close()
        if probe is not None:
            probe.close()
    lat = np.asarray(latencies)
    pct = (lambda q: percentile(lat, q, 2))
    return {"n": n, "received": len(latencies), "lost": missed_trials, "load_processes": load,
            "placement": placement, "priority": priority, "cpus": os.cpu_count(),
            "load_average": [round(v, 2) for v in os.getloadavg()], "wall_s": round(wall_s, 1),
            "latency_ms": {"p50": pct(50), "p95": pct(95), "p99": pct(99),
                           "max": None if lat.size == 0 else round(float(lat.max()), 2)},
            "control": {k: last.get(k) for k in ("ticks", "missed_deadlines", "max_gap_ms", "trajectories")},
            "rate_hz": cfg.control.rate_hz, "deadline_ms": 1e3 * cn.deadline_s, "deadline_hard_ms": 1e3 * cn.deadline_hard_s,
            "method": "stop (std_msgs/Empty) published by a probe session -> its receipt of the first zero Twist "
                      "(perf_counter of one process), during a 2 m trajectory 0.1-0.4 s after it started moving"}
