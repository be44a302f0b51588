"""`mapg bench deploy --robots N`: 1..N robots across the shaped link, one edge serving them (bench/deploy_fleet.py).

For each fleet size k = 1..N the edge serves the first k robots (their grounding + planner + localiser started
when k grows) and every served robot gets `n` rounds, in turn: a command from its console (its own namespace)
-> the first trajectory on that robot, then STOP -> the first zero Twist on it (bench/deploy_measure.py's round).
Per robot: those times (p50 / p95, p50 / p99), its link's bytes per second both ways over the window (every byte
across its link: its eth0 counters) and the trajectories or moving Twists that reached the other robots during its
rounds (a command through the wrong namespace: 0). Per size: the edge processes' CPU seconds per wall second over
the window and the load average (the box is shared). The commands go one at a time: the edge's CPU is what k
robots' idle nodes cost plus one command being grounded and planned.
"""

from __future__ import annotations

import os
import time
from pathlib import Path
from typing import Any

from mapg_robot.bench.deploy_measure import COMMANDS, STOP_TARGET_MS, TRAJ_TARGET_MS, _ms
from mapg_robot.bench.stats import percentile


def _round(f, r, text: str) -> dict[str, Any]:
    """One command + STOP round on robot `r` of fleet `f`."""
    t0 = time.monotonic()
    res = r.command(text)
    row: dict[str, Any] = {"robot": r.ns, "text": text, "status": (res["reply"] or {}).get("status"),
                           "traj_ms": None if res.get("traj") is None else _ms(res["traj"] - res["sent"])}
    if res.get("moving") is not None:
        t_stop, t_zero = r.stop()
        row["stop_ms"] = None if t_zero is None else _ms(t_zero - t_stop)
    r.settle()
    row["crossed"] = f.crossed(r, t0)
    return row


def _summary(rows: list[dict[str, Any]]) -> dict[str, Any]:
    traj = [x["traj_ms"] for x in rows if x["traj_ms"] is not None]
    stops = [x["stop_ms"] for x in rows if x.get("stop_ms") is not None]
    return {"rounds": len(rows), "traj_n": len(traj), "traj_p50": percentile(traj, 50, 1),
            "traj_p95": percentile(traj, 95, 1), "stop_n": len(stops), "stop_p50": percentile(stops, 50, 1),
            "stop_p99": percentile(stops, 99, 1), "crossed": sum(x["crossed"] for x in rows)}


def measure_fleet(workdir: str | Path, robots: int = 3, n: int = 10, commands: tuple[str, ...] = COMMANDS,
                  progress=None) -> dict[str, Any]:
    """The module docstring's runs; returns {"sizes": [{robots, load, edge_cpu_s_per_s, robot: {...}}], ...}."""
    from mapg_robot.bench.deploy_fleet import FleetDeployment

    say = progress or (lambda _m: None)
    t_up = time.monotonic()
    sizes = []
    with FleetDeployment(workdir, robots=robots) as f:
        say(f"{robots} robots up in {time.monotonic() - t_up:.1f} s; their link: {f.shaping.note}")
        for k in range(1, robots + 1):
            f.serve(k)
            for r in f.robots[:k]:  # warm-up: the first query of a grounding node builds its caches
                r.command(commands[0])
                r.stop()
                r.settle()
            load0 = os.getloadavg()[0]
            cpu0, wall0 = f.edge_cpu_s(), time.monotonic()
            link0 = {r.host: f.link_bytes(r.host) for r in f.robots[:k]}
            rows = []
            for i in range(n):
                for r in f.robots[:k]:
                    rows.append(_round(f, r, commands[i % len(commands)]))
                    x = rows[-1]
                    say(f"{k} robot(s), {i + 1}/{n} {r.ns}: {x['text']!r} -> trajectory {x['traj_ms']} ms, stop "
                        f"{x.get('stop_ms')} ms" + (f", {x['crossed']} reached another robot" if x["crossed"] else ""))
            wall = time.monotonic() - wall0
            cpu = f.edge_cpu_s() - cpu0
            per = {}
            for r in f.robots[:k]:
                s = _summary([x for x in rows if x["robot"] == r.ns])
                s["link_kB_s"] = round((f.link_bytes(r.host) - link0[r.host]) / wall / 1e3, 1)
                per[r.ns] = s
            sizes.append({"robots": k, "seconds": round(wall, 1), "load": [round(load0, 1), round(os.getloadavg()[0], 1)],
                          "edge_cpu_s_per_s": round(cpu / wall, 3), "all": _summary(rows), "robot": per, "rows": rows})
            a = sizes[-1]["all"]
            say(f"{k} robot(s): edge CPU {sizes[-1]['edge_cpu_s_per_s']} s/s, command -> trajectory p50 / p95 "
                f"{a['traj_p50']} / {a['traj_p95']} ms, STOP p50 / p99 {a['stop_p50']} / {a['stop_p99']} ms, "
                f"load {sizes[-1]['load']}")
        link = {"qdisc": f.shaping.qdisc, "note": f.shaping.note}
    last = sizes[-1]["all"]
    targets = {"command -> first trajectory p95 <= 400 ms (all robots, largest fleet)":
               last["traj_p95"] is not None and last["traj_p95"] <= TRAJ_TARGET_MS,
               "stop -> zero Twist p99 <= 150 ms (every robot, every size)":
               all(s["stop_p99"] is not None and s["stop_p99"] <= STOP_TARGET_MS
                   for z in sizes for s in z["robot"].values()),
               "each robot commanded through its own namespace only": all(z["all"]["crossed"] == 0 for z in sizes)}
    return {"robots": robots, "n": n, "link": link, "cpus": os.cpu_count(), "sizes": sizes, "targets": targets}
