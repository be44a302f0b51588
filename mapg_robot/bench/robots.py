"""`mapg bench robots`: one edge serving 1, 2, 3 ... simulated robots (bench/fleet.py), measured.

For each fleet size N: N `mapg sim --live` robots (/robot1..N, the same seeded apartment, start poses
along its hall), each with its control node, and on the edge each robot's mapping, grounding and
planner nodes (`edge="process"`: a `mapg run` per robot; `"shared"`: one process, a runtime per robot).
After a warm-up, every robot is commanded in turn ("go one meter forward", then "... back") for
`duration_s`; measured on the way:
- edge CPU: CPU seconds per wall second of the edge processes (/proc/<pid>/stat utime + stime);
- command -> first trajectory: the command published -> the robot's first trajectory received (ms);
- mapping lag: `lag_s` of every robot's mapping status (sensor time behind the newest input), and the
  inputs it dropped or skipped meanwhile;
- the load average, and the CPU of everything else (simulators, control nodes) for the context.
A robot "keeps up" when its lag p95 stays under `mapping_node.lag_warn_s` and it drops nothing.
"""

from __future__ import annotations

import math
import os
import threading
import time
from typing import Any

from mapg_robot.bench.stats import percentile

#: Start poses in seed 7's apartment: along the hall, clear of its walls, 1 m of hall ahead and behind
HALL_POSES = [(2.6, 4.97, 0.0), (5.6, 4.85, 0.0), (7.6, 4.7, math.pi), (4.2, 4.98, math.pi)]
#: The warm-up drive (body vx m/s, wall s), on the robot's /cmd_vel before the nodes are commanded: the map
#: then covers the metre ahead and behind that the commands go to
WARMUP_DRIVE = [(0.3, 3.0), (-0.3, 6.0), (0.3, 3.0)]
COMMANDS = ("go one meter forward", "go one meter back")
ENDED = ("arrived", "stopped", "cancelled")
_TICK = os.sysconf("SC_CLK_TCK")


def proc_cpu_s(pid: int) -> float:
    """utime + stime of a live process (s); 0 when it is gone."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            fields = f.read().rsplit(")", 1)[1].split()
    except OSError:
        return 0.0
    return (int(fields[11]) + int(fields[12])) / _TICK


def _drive(robot, stop: threading.Event, out: list[dict], timeout_s: float) -> None:
    """Command the robot in turn until `stop`: latency to its first trajectory, then wait for its end."""
    k = 0
    while not stop.is_set():
        text = COMMANDS[k % len(COMMANDS)]
        k += 1
        cid, t0 = robot.send(text)
        row: dict[str, Any] = {"robot": robot.ns, "command": text}
        end = t0 + timeout_s
        while time.monotonic() < end and not stop.is_set():
            t = robot.first_trajectory_after(t0)
            res = robot.result(cid)
            if t is not None:
                row["latency_ms"] = round(1e3 * (t - t0), 1)
                break
            if res is not None and (res.get("status") != "grounded" or not res.get("will_move")):
                row["failed"] = str(res.get("message") or res.get("status"))[:120]
                break
            plan = next((p for p in robot.plans_after(t0) if str(p.get("command_id")) == cid
                         and p.get("status") not in ("planned", "fallback")), None)
            if plan is not None:
                row["failed"] = f"plan {plan.get('status')}: {str(plan.get('message'))[:100]}"
                break
            time.sleep(0.005)
        else:
            row.setdefault("failed", "no trajectory in time")
        out.append(row)
        if "latency_ms" in row:  # let it drive until the follower ends (arrived / stopped / cancelled)
            t_traj, t_end = time.monotonic(), time.monotonic() + timeout_s
            while time.monotonic() < t_end and not stop.is_set():
                sts = robot.states_after(t_traj)
                j = next((i for i, st in enumerate(sts) if st.get("status") == "following"), None)
                if j is None and time.monotonic() - t_traj > 3.0 or j is not None and any(
                        st.get("status") in ENDED for st in sts[j:]):
                    break
                time.sleep(0.05)
        stop.wait(0.5)


def _demand(first: dict, last: dict, sts: list[dict]) -> dict[str, Any]:
    """The mapping node's messages mapped and its input rate over the window (msg/s)."""
    def f(d: dict, k: str) -> float:
        try:
            return float(d.get(k, 0) or 0)
        except ValueError:
            return 0.0

    rates = [f(s, "msgs_per_s_in") for s in sts]
    return {"processed": int(f(last, "processed") - f(first, "processed")),
            "msgs_per_s_in": round(sum(rates) / len(rates), 1) if rates else 0.0}


def _warmup_drive(robot, hz: float = 20.0) -> None:
    from mapg_robot.msgs.nav import twist_msg

    pub = robot.bus.publisher(robot.cfg.robot.base.cmd_vel_topic, "geometry_msgs/msg/Twist")
    pub.wait_for_subscribers(10.0)
    for vx, seconds in WARMUP_DRIVE:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            pub.publish(twist_msg(vx, 0.0, 0.0))
            time.sleep(1.0 / hz)
    for _ in range(3):
        pub.publish(twist_msg(0.0, 0.0, 0.0))
    pub.close()


def run_size(cfg, n: int, *, edge: str, duration_s: float, warmup_s: float, gt_dir: str,
             log=print) -> dict[str, Any]:
    """One fleet of `n` robots measured (the module docstring); a dict of numbers."""
    from mapg_robot.bench.fleet import Fleet

    poses = [HALL_POSES[i % len(HALL_POSES)] for i in range(n)]
    with Fleet(cfg, n, localisation="pipeline", processes=True, edge=edge, start_poses=poses,
               gt_dir=gt_dir, domain_id=70 + n) as fleet:
        fleet.wait_ready(180.0)
        log(f"  {n} robot(s) up; warm-up drive, then {warmup_s:g} s")
        drives = [threading.Thread(target=_warmup_drive, args=(r,), daemon=True) for r in fleet.robots]
        for th in drives:
            th.start()
        for th in drives:
            th.join(60.0)
        time.sleep(warmup_s)
        others = [p.proc.pid for p in fleet.procs if p.proc.pid not in fleet.edge_pids]
        others += [r.sim.process.proc.pid for r in fleet.robots]
        edge0, other0, t0, m0 = (sum(map(proc_cpu_s, fleet.edge_pids)), sum(map(proc_cpu_s, others)),
                                 time.monotonic(), [len(r.mapping) for r in fleet.robots])
        load0 = os.getloadavg()[0]
        edge_each0 = [proc_cpu_s(p) for p in fleet.edge_pids]
        stop, rows = threading.Event(), []
        threads = [threading.Thread(target=_drive, args=(r, stop, rows, 20.0), daemon=True) for r in fleet.robots]
        for th in threads:
            th.start()
        time.sleep(duration_s)
        stop.set()
        for th in threads:
            th.join(25.0)
        t1 = time.monotonic()
        edge_cpu = (sum(map(proc_cpu_s, fleet.edge_pids)) - edge0) / (t1 - t0)
        edge_each = [round((proc_cpu_s(p) - c0) / (t1 - t0), 3) for p, c0 in zip(fleet.edge_pids, edge_each0)]
        other_cpu = (sum(map(proc_cpu_s, others)) - other0) / (t1 - t0)
        per_robot = []
        for r, k0 in zip(fleet.robots, m0):
            with r.lock:
                sts = r.mapping[k0:]
                first = r.mapping[k0 - 1] if k0 else {}
            lags = [float(s.get("lag_s", "nan")) for s in sts]
            last = sts[-1] if sts else {}
            per_robot.append({"robot": r.ns, "lag_p50_s": percentile(lags, 50, 3), "lag_p95_s": percentile(lags, 95, 3),
                              "lag_max_s": max(lags) if lags else None,
                              "dropped": int(last.get("dropped", 0)) - int(first.get("dropped", 0)),
                              "skipped": int(last.get("skipped", 0)) - int(first.get("skipped", 0)),
                              "keyframes": int(last.get("keyframes", 0)), "statuses": len(lags),
                              **_demand(first, last, sts)})
    lat = [r["latency_ms"] for r in rows if "latency_ms" in r]
    done_per_s = sum(p["processed"] for p in per_robot) / (t1 - t0)
    # what keeping up at 1x would cost the edge: its CPU per mapped message times the messages arriving
    needed = edge_cpu * sum(p["msgs_per_s_in"] for p in per_robot) / done_per_s if done_per_s else None
    warn = cfg.mapping_node.lag_warn_s
    keeps_up = all(p["lag_p95_s"] is not None and p["lag_p95_s"] < warn and p["dropped"] == 0 for p in per_robot)
    return {"robots": n, "edge": edge, "duration_s": round(t1 - t0, 1), "edge_cpu_s_per_s": round(edge_cpu, 3),
            "edge_cpu_per_process": edge_each,
            "edge_cpu_needed_at_1x_s_per_s": None if needed is None else round(needed, 3),
            "mapped_msgs_per_s": round(done_per_s, 1),
            "robots_cpu_s_per_s": round(other_cpu, 3), "load_avg_1m": [round(load0, 2), round(os.getloadavg()[0], 2)],
            "commands": len(rows), "trajectories": len(lat), "failed": [r for r in rows if "failed" in r][:6],
            "latency_p50_ms": percentile(lat, 50, 1), "latency_p95_ms": percentile(lat, 95, 1),
            "latency_max_ms": max(lat) if lat else None, "mapping": per_robot, "keeps_up": keeps_up,
            "lag_warn_s": warn}
