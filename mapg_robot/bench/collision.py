"""`mapg bench collision`: the collision monitor stopping the live simulated robot for a dropped box.

The rig (`CollisionRig`, also used by tests/test_e2e_collision.py):

`ClosedLoop` with ground-truth localisation (the map is the world as it was at the start, so a box
dropped in later is in no map) and the simulator in its own process (world edits and `reset` between
runs over the bus: a simulator sharing the caller's interpreter starves on a loaded box); the control
node is its own process with `collision_monitor.enabled`. The robot starts in the long hallway of
seed 7 facing +x (5 m of straight free floor). Waits poll with a deadline; nothing sleeps a fixed time.
"""

from __future__ import annotations

import json
import math
import threading
import time
from typing import Any, Callable

import numpy as np

from mapg_robot.bench.closed_loop import ClosedLoop
from mapg_robot.errors import MapgError

HALLWAY_START = (5.4, 4.75, 0.0)  # seed 7: free floor to x = 10.2 along y = 4.75
TRAJECTORY = "trajectory_msgs/msg/MultiDOFJointTrajectory"


def monitored_config(cfg, lidar_timeout_s: float = 1.0, depth_timeout_s: float = 3.0):
    """`cfg` with the collision monitor on. The busy 2-core CI box gets headroom on the timeouts (the
    simulator's 10 Hz scans and 2 Hz depth may come late); their behaviour is unit-tested."""
    cm = cfg.collision_monitor
    sources = [s.model_copy(update={"timeout_s": depth_timeout_s if s.type == "depth" else lidar_timeout_s})
               for s in cm.sources]
    return cfg.model_copy(update={"collision_monitor": cm.model_copy(update={"enabled": True, "sources": sources}),
                                  "control": cfg.control.model_copy(update={"stale_after_s": 0.6})})


def straight_trajectory(start, distance_m: float, speed: float, cfg) -> Any:
    """A MultiDOFJointTrajectory (map, t = 0 on receipt) straight ahead of `start` (x, y, yaw), cruising at `speed`."""
    from mapg_robot.motion.trajectory import time_parameterize
    from mapg_robot.msgs.trajectory import trajectory_msgs_of

    x, y, yaw = start
    s = np.linspace(0.0, distance_m, max(2, int(distance_m / 0.05) + 1))
    path = np.stack([x + s * math.cos(yaw), y + s * math.sin(yaw), np.full(len(s), yaw)], axis=1)
    base = cfg.robot.base
    base = base.model_copy(update={"linear": base.linear.model_copy(update={"velocity": speed})})
    traj = time_parameterize(path, base, cfg.trajectory)
    return trajectory_msgs_of(traj, 10.0, 0, cfg.robot.frames.map)[1]


class CollisionRig:
    """The closed loop + world edits + the control state stream."""

    def __init__(self, cfg, gt_dir, domain_id: int, start=HALLWAY_START):
        from mapg_robot.bus.keys import EVENT_QOS

        self.start = start
        self.loop = ClosedLoop(monitored_config(cfg), seed=7, start_pose=start, localisation="gt", gt_dir=gt_dir,
                               domain_id=domain_id)
        self.cfg = self.loop.cfg
        self._lock = threading.Lock()
        self.states: list[dict] = []
        self.twists: list[tuple[float, tuple[float, float, float]]] = []  # (wall time s, vx, vy, wz)
        bus = self.loop.bus
        bus.subscribe(self.cfg.control_node.state_topic, "std_msgs/msg/String", self._on_state)
        bus.subscribe(self.cfg.robot.base.cmd_vel_topic, "geometry_msgs/msg/Twist", self._on_twist)
        self.gt_poses: list[tuple[float, float]] = []  # (x, y) of the true pose as the control node gets it
        bus.subscribe(self.cfg.mapping_node.pose_topic, "geometry_msgs/msg/PoseStamped", self._on_pose)
        self.traj_pub = bus.publisher(self.cfg.planner_node.trajectory_topic, TRAJECTORY, EVENT_QOS)

    def __enter__(self) -> "CollisionRig":
        self.loop.__enter__()
        if not self.traj_pub.wait_for_subscribers(30.0):
            raise MapgError("the control node did not subscribe to the trajectory topic within 30 s")
        return self

    def __exit__(self, *exc) -> None:
        self.loop.__exit__(*exc)

    def _on_state(self, msg, _info) -> None:
        doc = json.loads(msg.data)
        with self._lock:
            self.states.append(doc)

    def _on_pose(self, msg, _info) -> None:
        with self._lock:
            self.gt_poses.append((msg.pose.position.x, msg.pose.position.y))
            del self.gt_poses[:-50]

    def _on_twist(self, msg, _info) -> None:
        with self._lock:
            self.twists.append((time.time(), (msg.linear.x, msg.linear.y, msg.angular.z)))

    # ------------------------------------------------------------------ world
    def edit(self, op: dict) -> dict:
        """A world edit (sim/live_edit.py)."""
        return self.loop.sim.edit(op)

    def status(self) -> dict:
        return self.loop.sim.status()

    def reset(self) -> None:
        """Robot at rest at the start, no boxes, nothing muted, the control node idle."""
        self.wait_for(lambda: self.last_state() is None or self.last_state().get("status") != "following", 30.0,
                      "the control node to finish the last trajectory")
        self.edit({"op": "clear_boxes"})
        for topic in list(self.status().get("muted", [])):
            self.edit({"op": "mute", "topic": topic, "muted": False})
        self.loop.sim.reset(self.start)
        self.wait_for(lambda: self.status()["speed"] < 1e-3, 10.0, "the robot at rest")
        with self._lock:
            self.gt_poses.clear()

        def seen_at_start() -> bool:  # the pose topic has carried the teleport (the follower would call it a jump)
            with self._lock:
                near = [p for p in self.gt_poses if math.hypot(p[0] - self.start[0], p[1] - self.start[1]) < 0.01]
            return len(near) >= 10

        self.wait_for(seen_at_start, 10.0, "the pose topic at the start pose")

    # ------------------------------------------------------------------ driving and waiting
    def drive(self, distance_m: float, speed: float = 0.5) -> int:
        """Send a straight trajectory from the true pose; the index of the next control state."""
        with self._lock:
            n = len(self.states)
        x, y, yaw = self.status()["pose"]
        self.traj_pub.publish(straight_trajectory((x, y, yaw), distance_m, speed, self.cfg))
        self.wait_for(lambda: any(s.get("status") == "following" for s in self.states_since(n)), 15.0,
                      "the control node to follow the trajectory")
        return n

    def states_since(self, n: int) -> list[dict]:
        with self._lock:
            return list(self.states[n:])

    def last_state(self) -> dict | None:
        with self._lock:
            return self.states[-1] if self.states else None

    def twists_since(self, t_wall: float) -> list[tuple[float, tuple[float, float, float]]]:
        with self._lock:
            return [tw for tw in self.twists if tw[0] >= t_wall]

    def wait_for(self, pred: Callable[[], Any], timeout_s: float, what: str, poll_s: float = 0.02) -> Any:
        end = time.monotonic() + timeout_s
        while True:
            got = pred()
            if got:
                return got
            if time.monotonic() > end:
                raise MapgError(f"timed out after {timeout_s:g} s waiting for {what}")
            time.sleep(poll_s)

    def box_ahead(self, gap_m: float, depth_m: float = 0.3, width_m: float = 0.6, height_m: float = 0.8,
                  lateral_m: float = 0.0) -> dict:
        """Drop a box `gap_m` beyond the footprint's front along the robot's heading (its near face)."""
        x, y, yaw = self.status()["pose"]
        d = self.cfg.robot.base.footprint_radius + gap_m + depth_m / 2
        c, s = math.cos(yaw), math.sin(yaw)
        center = [x + d * c - lateral_m * s, y + d * s + lateral_m * c]
        return self.edit({"op": "add_box", "center": center, "size": [depth_m, width_m, height_m], "yaw": yaw})


# ---------------------------------------------------------------------- the benchmark
DEFAULT_GAPS = (0.5, 0.6, 0.7, 0.8, 0.9, 1.0)  # box's near face beyond the footprint's front when it appears (m)
TARGET_CLEARANCE_M = 0.05
SLOW_MPS = 0.05  # "stopped": the true speed below this


def run_trial(rig: CollisionRig, gap_m: float, speed: float, distance_m: float = 4.0) -> dict:
    """Cruise at `speed`, drop a box `gap_m` ahead, wait until the robot is at rest; what happened."""
    rig.reset()
    c0 = rig.status()["collisions"]
    n = rig.drive(distance_m, speed)
    rig.wait_for(lambda: rig.status()["speed"] > 0.95 * speed, 20.0, "the robot at cruise speed")
    v_drop = rig.status()["speed"]
    drop = rig.box_ahead(gap_m)
    rig.edit({"op": "mark"})
    drop_ns = int(drop["stamp_ns"])
    slow_at: list[float] = []

    def at_rest() -> bool:
        v = rig.status()["speed"]
        if v < SLOW_MPS and not slow_at:
            slow_at.append(time.time())
        return v < 1e-3 and (rig.last_state() or {}).get("status") != "following"

    rig.wait_for(at_rest, 40.0, "the robot at rest")
    st = rig.status()
    states = rig.states_since(n)
    limited = [s["collision"] for s in states if (s.get("collision") or {}).get("action") not in (None, "pass")
               and (s["collision"].get("since_ns") or 0) >= drop_ns]
    zero = next((t for t, v in rig.twists_since(drop_ns * 1e-9) if v == (0.0, 0.0, 0.0)), None)
    actions = sorted({c["action"] for c in limited})
    return {"gap_m": gap_m, "speed_at_drop": round(v_drop, 3), "min_clearance_m": round(st["min_clearance_m"], 4),
            "collisions": st["collisions"] - c0, "reaction_s": round((limited[0]["since_ns"] - drop_ns) * 1e-9, 3)
            if limited else None, "zero_twist_s": None if zero is None else round(zero - drop_ns * 1e-9, 3),
            "slow_s": round(slow_at[0] - drop_ns * 1e-9, 3), "actions": actions,
            "check_ms": [s["collision"]["check_ms"] for s in states if (s.get("collision") or {}).get("checks")]}


def run_bench(cfg, runs: int = 6, speed: float = 0.5, gaps=DEFAULT_GAPS, gt_dir="cache/sim_live_collision",
              domain_id: int = 71, on_run=None) -> dict:
    """`runs` trials cycling through `gaps`; per-run rows and a summary (min / p50 clearance, timings)."""
    import os

    from mapg_robot.bench.stats import percentile

    t0 = time.perf_counter()
    rows = []
    with CollisionRig(cfg, gt_dir, domain_id) as rig:
        for k in range(runs):
            row = run_trial(rig, gaps[k % len(gaps)], speed)
            rows.append(row)
            if on_run is not None:
                on_run(row)
    clear = [r["min_clearance_m"] for r in rows]
    react = [r["reaction_s"] for r in rows if r["reaction_s"] is not None]
    zero = [r["zero_twist_s"] for r in rows if r["zero_twist_s"] is not None]
    slow = [r["slow_s"] for r in rows]
    check_ms = [v for r in rows for v in r.pop("check_ms")]
    summary = {"runs": len(rows), "speed": speed, "collisions": sum(r["collisions"] for r in rows),
               "min_clearance_m": min(clear), "p50_clearance_m": percentile(clear, 50),
               "reaction_p50_s": percentile(react, 50) if react else None, "reaction_max_s": max(react, default=None),
               "slow_p50_s": percentile(slow, 50), "slow_max_s": max(slow),
               "check_ms_p50": percentile(check_ms, 50, 3), "check_ms_p99": percentile(check_ms, 99, 3),
               "zero_twist_p50_s": percentile(zero, 50) if zero else None, "zero_twist_max_s": max(zero, default=None),
               "target": f"stops with >= {TARGET_CLEARANCE_M * 100:.0f} cm to spare at {speed:g} m/s, 0 collisions"}
    summary["target_met"] = bool(summary["min_clearance_m"] >= TARGET_CLEARANCE_M and summary["collisions"] == 0)
    return {"summary": summary, "runs": rows,
            "meta": {"wall_s": round(time.perf_counter() - t0, 1),
                     "load_average": [round(v, 2) for v in os.getloadavg()],
                     "cpus": os.cpu_count(), "gaps_m": list(gaps),
                     "method": "seed 7 hallway, GT localisation, straight ruckig trajectory; at cruise a box "
                               "(0.3 x 0.6 x 0.8 m) appears gap_m beyond the footprint's front; clearance = the "
                               "simulator's true distance from the footprint to the nearest obstacle from the drop "
                               "until rest; reaction = drop -> the monitor's first limited command (the box "
                               "matters once it is within the approach's 1.2 s horizon); slow = drop -> true speed "
                               "below 5 cm/s; zero Twist = drop -> the first zero /cmd_vel (the follower gives up "
                               "0.5 m behind its reference)"}}
