"""`mapg bench deploy`: the split deployment's targets on the shaped link (bench/deploy.py's Deployment).

Per command (from the operator's console, through the robot's router, grounded and planned on the edge):
command -> the trajectory's receipt on the robot (target p95 <= 400 ms), with the planner's own plan +
smooth time; then STOP from the console -> the first zero Twist on the robot (target p99 <= 150 ms).
Then outages of the robot's link while it drives: the zero Twist after the cut (target: within
robot.base.cmd_timeout_s), the true speed < 5 cm/s, moving Twists and trajectories after that zero until
the deployment is back (target: 0), and when it is back (bench/deploy_recovery.py: the routers' reconnection,
the first fresh pose on the robot, the console's pings).
Last, the bandwidth budget: every topic's messages/s and bytes/s at an edge subscriber to all of them
(what crosses the link when the edge maps from the robot's sensors), against the link's 20 Mbit/s.
One warm-up command goes first (the grounding node's first query builds its caches) and is reported
on its own. Times are CLOCK_MONOTONIC, shared by the namespaces.
"""

from __future__ import annotations

import os
import time
from pathlib import Path
from typing import Any

from mapg_robot.bench.stats import percentile
from mapg_robot.errors import MapgError

COMMANDS = ("go to the fridge", "go two meters in front of the sofa", "go 1 meter to the left of the bicycle")
#: the live edge maps from the start: commands relative to the robot, from a start in seed 7's hall with a
#: metre of hall ahead and behind (bench/robots.HALL_POSES)
LIVE_COMMANDS, LIVE_START = ("go one meter forward", "go one meter back"), (2.6, 4.97, 0.0)
TRAJ_TARGET_MS, STOP_TARGET_MS = 400.0, 150.0


def _ms(v: float | None) -> float | None:
    return None if v is None else round(1e3 * v, 1)


STAGES = ("console_to_grounding", "grounding", "planner", "rest")


def stages(r: dict[str, Any]) -> dict[str, float | None]:
    """Where one command's time went (ms; the namespaces share one kernel's clocks): the console's send ->
    the grounding node's receipt (its result's stamp_ns); grounding (the node's elapsed_ms); the planner
    (goal received -> trajectory published, its total_ms); the rest of command -> trajectory on the robot
    (the node's queue, the goal's hop to the planner, the trajectory's trip to the robot)."""
    reply, plan = r.get("reply") or {}, r.get("plan") or {}
    sent, recv = r.get("sent_wall_ns"), reply.get("stamp_ns")
    out: dict[str, float | None] = dict.fromkeys(STAGES)
    if sent is None or recv is None:
        return out
    out["console_to_grounding"] = round(1e-6 * (recv - sent), 1)
    out["grounding"] = reply.get("elapsed_ms")
    if r.get("traj") is not None and plan.get("total_ms") is not None and out["grounding"] is not None:
        out["planner"] = round(plan["total_ms"], 1)
        whole = 1e3 * (r["traj"] - r["sent"])
        out["rest"] = round(whole - out["console_to_grounding"] - out["grounding"] - out["planner"], 1)
    return out


def measure(workdir: str | Path, n: int = 10, outages: tuple[float, ...] = (5.0,), secure: bool = False,
            commands: tuple[str, ...] | None = None, progress=None, meter_s: float = 10.0,
            edge: str = "gt", drives: int = 0, quality: bool = False, tcp_retries2: int | None = None) -> dict[str, Any]:
    """Run the deployment, `n` command + stop rounds, one outage per entry of `outages` (s), then count every
    topic's bytes/s at an edge subscriber to all of them for `meter_s` (0: not). `edge="live"`: the edge maps
    (bench/deploy_edge.py), and the bandwidth is what crosses: the topics the edge's nodes read, each counted
    at the edge, and the bytes the edge's interface received. `drives`: that many commands more, each driven
    to its end (not stopped; bench/deploy_edge.full_drive): how many stopped for stale localisation, how many
    of those were replanned, how many ended stale for good. `quality` (live edge): at the end, the edge's map scored
    against the simulator's ground truth (bench/deploy_quality.py: keyframe ATE, object precision / recall)."""
    from mapg_robot.bench.deploy import DEPLOY, Deployment
    from mapg_robot.bench.deploy_recovery import recovery
    from mapg_robot.config.app import load_config

    live = edge == "live"
    commands = commands or (LIVE_COMMANDS if live else COMMANDS)
    cmd_timeout = load_config(DEPLOY / "robot.yaml", environ={}).robot.base.cmd_timeout_s
    say = progress or (lambda _m: None)
    t_up = time.monotonic()
    if quality and not live:
        raise MapgError("the mapping quality is the live edge's: give --edge live with --quality")
    save_map = Path(workdir) / "edge_map" if quality else None
    with Deployment(workdir, secure=secure, edge=edge, start_pose=LIVE_START if live else None,
                    save_map=save_map, tcp_retries2=tcp_retries2) as d:
        up_s = time.monotonic() - t_up
        say(f"up in {up_s:.1f} s; robot link: {d.shaping.note}")
        if live:  # the map then covers the metre ahead and behind the start
            from mapg_robot.bench.deploy_edge import warm_up_drive

            warm_up_drive(d)
        warm = d.command(commands[0])
        d.stop()
        d.settle()
        rounds = []
        for i in range(n):
            r = d.command(commands[i % len(commands)])
            row = {"text": r["text"], "status": (r["reply"] or {}).get("status"),
                   "traj_ms": None if r.get("traj") is None else _ms(r["traj"] - r["sent"]),
                   "plan": {k: (r.get("plan") or {}).get(k) for k in ("status", "plan_ms", "smooth_ms", "total_ms",
                                                                       "waited_ms", "publish_ms", "message")},
                   "stages_ms": stages(r)}
            if r.get("moving") is not None:
                resent = d.retransmits("operator")
                t_stop, t_zero = d.stop()
                row["stop_ms"] = None if t_zero is None else _ms(t_zero - t_stop)
                row["stop_retransmits"] = d.retransmits("operator") - resent  # the console's TCP, meanwhile
            d.settle()
            rounds.append(row)
            say(f"{i + 1}/{n}: {row['text']!r} -> trajectory {row['traj_ms']} ms, stop {row.get('stop_ms')} ms"
                + (f" ({row['stop_retransmits']} TCP retransmission(s) by the console meanwhile)"
                   if row.get("stop_retransmits") else ""))
        full = []
        for i in range(drives):
            from mapg_robot.bench.deploy_edge import full_drive

            dr = full_drive(d, commands[i % len(commands)])
            full.append({"text": dr["command"]["text"], "end": dr["end"], "reason": dr["reason"],
                         "stale": dr["stale"], "replans": dr["replans"], "load": round(os.getloadavg()[0], 1)})
            say(f"drive {i + 1}/{drives}: {full[-1]['text']!r} -> {dr['end']} ({dr['reason']}); stale stops "
                f"{len(dr['stale'])}, replanned {dr['replans']}")
            d.settle(30.0)
        outs = []
        for hold in outages:
            r = d.command(commands[1])
            if r.get("moving") is None:
                outs.append({"hold_s": hold, "error": "the base did not move before the outage"})
                continue
            o = d.outage(hold, watch_s=0.0)
            rec = recovery(d, o)  # replayed: from the zero until localisation and the console are back, + 2 s
            outs.append({"hold_s": hold, "zero_ms": _ms(o["zero_s"]), "slow_ms": _ms(o["slow_s"])} | rec
                        | {"speed_after": d.speed()})
            say(f"outage {hold:g} s: zero Twist {outs[-1]['zero_ms']} ms, {rec['replayed']} moving Twists and "
                f"{rec['trajectories']} trajectories replayed; back after the link: routers {rec['routers']} "
                f"{rec['reconnect_s']} s, fresh pose {rec['pose_s']} s, console {rec['console_s']} s")
            d.stop()
            d.settle()
        link_bytes_s = None
        if meter_s > 0 and live:
            from mapg_robot.bench.deploy_edge import count, crossing_topics, topic_meter

            probe = topic_meter(d, crossing_topics(load_config(DEPLOY / "edge.yaml", environ={})))
            ev = count(probe, meter_s, d)
            probe.end()
            bandwidth, link_bytes_s = ev["topics"], ev["link_bytes_s"]
        else:
            bandwidth = d.meter(meter_s) if meter_s > 0 else {}
        mapping = None
        if quality:
            from mapg_robot.bench.deploy_quality import live_edge_quality

            mapping = live_edge_quality(d)
            say(f"edge map: keyframe ATE {mapping['ate_rmse_m']:.3f} m over {mapping['keyframes']} keyframes, objects "
                f"{mapping['objects_matched']} of {mapping['objects']} matched (precision {mapping['precision']:.2f}, "
                f"recall {mapping['recall']:.2f})")
        shaping = {"qdisc": d.shaping.qdisc, "applied": d.shaping.applied, "missing": d.shaping.missing,
                   "note": d.shaping.note}
    traj = [r["traj_ms"] for r in rounds if r["traj_ms"] is not None]
    stops = [r["stop_ms"] for r in rounds if r.get("stop_ms") is not None]
    plan = [r["plan"]["total_ms"] for r in rounds if r["plan"].get("total_ms") is not None]
    q = lambda v, p: percentile(v, p, 1) if v else None  # noqa: E731
    targets = {
        "command -> first trajectory p95 <= 400 ms": bool(traj) and q(traj, 95) <= TRAJ_TARGET_MS,
        "stop -> zero Twist p99 <= 150 ms": bool(stops) and q(stops, 99) <= STOP_TARGET_MS,
        f"outage: zero Twist within cmd_timeout_s {cmd_timeout:g} s": bool(outs) and all(
            o.get("zero_ms") is not None and o["zero_ms"] <= 1e3 * cmd_timeout for o in outs),
        "outage: 0 motion replayed": bool(outs) and all(o.get("replayed") == 0 and o.get("trajectories") == 0
                                                        for o in outs),
    }
    return {"secure": secure, "edge": edge, "tcp_retries2": tcp_retries2, "link": shaping, "up_s": round(up_s, 1), "cpus": os.cpu_count(),
            "load_average": [round(v, 1) for v in os.getloadavg()],
            "warmup": {"traj_ms": None if warm.get("traj") is None else _ms(warm["traj"] - warm["sent"])},
            "command_to_trajectory_ms": {"n": len(traj), "p50": q(traj, 50), "p95": q(traj, 95),
                                         "max": max(traj) if traj else None},
            "planner_total_ms": {"p50": q(plan, 50), "p95": q(plan, 95)},
            "stages_ms": {k: {"p50": q(v, 50), "p95": q(v, 95)} for k in STAGES
                          if (v := [r["stages_ms"][k] for r in rounds if r["stages_ms"].get(k) is not None])},
            "stop_to_zero_twist_ms": {"n": len(stops), "p50": q(stops, 50), "p99": q(stops, 99),
                                      "max": max(stops) if stops else None},
            "drives": {"n": len(full), "arrived": sum(f["end"] == "arrived" for f in full),
                       "with_stale_stops": sum(bool(f["stale"]) for f in full),
                       "stale_stops": sum(len(f["stale"]) for f in full), "replanned": sum(f["replans"] for f in full),
                       "ended_stale": sum(f["end"] == "stale" for f in full), "rows": full},
            "outages": outs, "mapping_quality": mapping, "cmd_timeout_s": cmd_timeout, "targets": targets, "rounds": rounds,
            "bandwidth": {"seconds": meter_s, "topics": bandwidth, "crossing_only": live,
                          "link_mbit_s": None if link_bytes_s is None else round(link_bytes_s * 8e-6, 2),
                          "total_mbit_s": round(sum(v[1] for v in bandwidth.values()) * 8e-6, 2),
                          "compressed_total_mbit_s": round(sum(v[1] if v[2] is None else v[2]
                                                               for v in bandwidth.values()) * 8e-6, 2)}}
