"""`mapg bench deploy`: the split deployment's targets over network namespaces (root; bench/deploy_measure.py)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated, Optional

import typer

from mapg_robot.cli.common import console


def deploy(
    n: Annotated[int, typer.Option("--n", min=1, max=1000, help="Command + STOP rounds (after one warm-up).")] = 10,
    outage: Annotated[Optional[list[float]], typer.Option(
        "--outage", help="Seconds of one outage of the robot's link while it drives; repeat it (default 5).")] = None,
    secure: Annotated[bool, typer.Option("--secure", help="The secure profile: a site of mapg bus gen-certs, every "
                                         "process its role's certificate, the router's role ACL.")] = False,
    meter: Annotated[float, typer.Option("--meter", min=0, max=600, help="Seconds to count every topic's bytes/s "
                                         "at the edge (the bandwidth budget); 0 = skip.")] = 10.0,
    edge: Annotated[str, typer.Option("--edge", help="gt: the edge grounds and plans on the simulator's GT map with "
                                      "its true pose; live: configs/deploy/edge.yaml's recipe (compress on the "
                                      "robot; edge router, republish, mapping + grounding + planner on the edge), "
                                      "commands relative to the robot, bandwidth of what crosses.")] = "gt",
    drives: Annotated[int, typer.Option("--drives", min=0, max=200, help="Commands more after the rounds, each "
                                        "driven to its end (not stopped): stale-localisation stops, replans, "
                                        "drives that ended stale (the live edge).")] = 0,
    quality: Annotated[bool, typer.Option("--quality", help="Live edge: at the end, score the edge's map against "
                                          "the simulator's ground truth (keyframe ATE, object precision / recall; "
                                          "the mapping node then runs in its own process and saves its map).")] = False,
    workdir: Annotated[Optional[Path], typer.Option("--workdir", help="Keep each process's log and the site here "
                                                    "(default: a temporary folder).")] = None,
    report: Annotated[Optional[Path], typer.Option("--report", help="Also write the numbers as JSON here.")] = None,
    tcp_retries2: Annotated[Optional[int], typer.Option("--tcp-retries2", min=1, max=15, help="Every host's kernel "
                            "gives up a TCP connection after this many retransmissions (net.ipv4.tcp_retries2, "
                            "per namespace; the kernel's 15 when not given).")] = None,
    robots: Annotated[Optional[int], typer.Option("--robots", min=1, max=4, help="A fleet instead: robots 1..N each "
                      "on its own host across the shaped link, one edge (GT grounding + planner per robot) serving "
                      "1, then 2, ... N of them; --n rounds per robot and size; STOP, trajectory, link bytes per "
                      "robot, the edge's CPU per size (bench/deploy_fleet_measure.py).")] = None,
) -> None:
    """Robot (router, sim, control) <-> edge (grounding, planner) <-> operator (console) as network namespaces,
    the robot's link shaped like Wi-Fi: command -> first trajectory, STOP -> zero Twist, outages.

    Needs root (ip netns, tc). Targets: command -> first trajectory p95 <= 400 ms; STOP -> zero Twist on
    the robot p99 <= 150 ms; an outage: zero Twist within robot.base.cmd_timeout_s and 0 motion replayed.

    Examples:

      sudo mapg bench deploy --n 20 --outage 5

      sudo mapg bench deploy --secure --outage 0.5 --outage 5 --report out/bench_deploy.json

      sudo mapg bench deploy --edge live --n 20 --outage 2

      sudo mapg bench deploy --edge live --secure --n 10 --drives 16 --outage 5 --meter 0

      sudo mapg bench deploy --edge live --n 10 --drives 8 --quality --report out/bench_deploy_quality.json

      sudo mapg bench deploy --robots 3 --n 10 --report out/bench_deploy_fleet.json
    """
    import tempfile

    from mapg_robot.bench.deploy_measure import measure
    from mapg_robot.errors import MapgError

    if edge not in ("gt", "live"):
        raise MapgError(f"--edge must be gt or live (got '{edge}')")
    holds = tuple(outage or [5.0])
    if any(not 0 < h <= 60 for h in holds):
        raise MapgError("--outage must be seconds in (0, 60]")
    if robots is not None:
        if secure or edge != "gt" or drives or quality or outage or tcp_retries2 is not None:
            raise MapgError("--robots measures the open profile's GT edge: leave out --secure, --edge live, "
                            "--drives, --quality, --outage and --tcp-retries2")
        return _fleet(robots, n, workdir, report)
    with tempfile.TemporaryDirectory(prefix="mapg_deploy_") as tmp:
        wd = workdir or Path(tmp)
        wd.mkdir(parents=True, exist_ok=True)
        res = measure(wd, n=n, outages=holds, secure=secure, meter_s=meter, edge=edge, drives=drives, quality=quality,
                      tcp_retries2=tcp_retries2, progress=lambda m: console.print(m, highlight=False, markup=False))
    t, s = res["command_to_trajectory_ms"], res["stop_to_zero_twist_ms"]
    console.print(f"link: {res['link']['note']}; {'secure' if secure else 'open'} profile; edge {edge}; "
                  f"{res['cpus']} CPUs, "
                  f"load average {res['load_average'][0]}", highlight=False, markup=False)
    console.print(f"command -> first trajectory on the robot ({t['n']}): p50 {t['p50']} ms, p95 {t['p95']} ms, "
                  f"max {t['max']} ms (warm-up {res['warmup']['traj_ms']} ms; planner plan+smooth+publish p50 "
                  f"{res['planner_total_ms']['p50']} ms)", highlight=False, markup=False)
    if res.get("stages_ms"):
        console.print("  of which (p50 / p95 ms): " + ", ".join(f"{k.replace('_', ' ')} {v['p50']} / {v['p95']}"
                                                              for k, v in res["stages_ms"].items()),
                      highlight=False, markup=False)
    console.print(f"STOP -> zero Twist on the robot ({s['n']}): p50 {s['p50']} ms, p99 {s['p99']} ms, max {s['max']} ms",
                  highlight=False, markup=False)
    dr = res["drives"]
    if dr["n"]:
        console.print(f"full drives ({dr['n']}): {dr['arrived']} arrived; {dr['stale_stops']} stale-localisation stops "
                      f"in {dr['with_stale_stops']} drives, {dr['replanned']} replanned, {dr['ended_stale']} ended "
                      "stale", highlight=False, markup=False)
    for o in res["outages"]:
        if "error" in o:
            console.print(f"outage {o['hold_s']:g} s: {o['error']}", highlight=False, markup=False)
            continue
        console.print(f"outage {o['hold_s']:g} s: zero Twist {o['zero_ms']} ms after the cut, speed < 5 cm/s "
                      f"after {o['slow_ms']} ms, {o['replayed']} moving Twists and {o['trajectories']} trajectories "
                      f"replayed; after the link came back: routers {o['routers'] or '-'} "
                      f"({o['reconnect_s']} s), fresh pose on the robot {o['pose_s']} s, console {o['console_s']} s",
                      highlight=False, markup=False)
    mq = res.get("mapping_quality")
    if mq:
        console.print(f"edge map across the link: keyframe ATE {mq['ate_rmse_m']:.3f} m ({mq['keyframes']} keyframes); "
                      f"objects {mq['objects_matched']} of {mq['objects']} matched, precision {mq['precision']:.2f}, "
                      f"recall {mq['recall']:.2f}", highlight=False, markup=False)
    bw = res["bandwidth"]
    if bw["topics"] and bw.get("crossing_only"):
        console.print(f"across the link (the edge's interface received): {bw['link_mbit_s']} Mbit/s of the link's 20; "
                      f"the topics the edge's nodes read, at the edge: {bw['total_mbit_s']} Mbit/s:",
                      highlight=False, markup=False)
        for topic, (hz, bps, _small) in sorted(bw["topics"].items(), key=lambda kv: -kv[1][1]):
            console.print(f"  {topic}: {hz:.1f} msg/s, {bps / 1e3:.1f} kB/s", highlight=False, markup=False)
    elif bw["topics"]:
        top = sorted(bw["topics"].items(), key=lambda kv: -kv[1][1])
        console.print(f"bandwidth at the edge, all topics subscribed: {bw['total_mbit_s']} Mbit/s of the link's 20; "
                      "largest:", highlight=False, markup=False)
        for topic, (hz, bps, small) in top[:8]:
            comp = "" if small is None else f" (JPEG / PNG depth: {small * 8e-6:.2f} Mbit/s)"
            console.print(f"  {topic}: {hz:.1f} msg/s, {bps * 8e-6:.2f} Mbit/s{comp}", highlight=False, markup=False)
        console.print(f"  with images compressed: {bw['compressed_total_mbit_s']} Mbit/s", highlight=False,
                      markup=False)
    _targets_and_report(res, report)


def _fleet(robots: int, n: int, workdir: Path | None, report: Path | None) -> None:
    """`--robots N`: bench/deploy_fleet_measure.py's runs, printed per fleet size and robot."""
    import tempfile

    from mapg_robot.bench.deploy_fleet_measure import measure_fleet

    with tempfile.TemporaryDirectory(prefix="mapg_deploy_fleet_") as tmp:
        wd = workdir or Path(tmp)
        wd.mkdir(parents=True, exist_ok=True)
        res = measure_fleet(wd, robots=robots, n=n, progress=lambda m: console.print(m, highlight=False, markup=False))
    console.print(f"link: {res['link']['note']}; {res['cpus']} CPUs", highlight=False, markup=False)
    for z in res["sizes"]:
        a = z["all"]
        console.print(f"{z['robots']} robot(s) ({z['seconds']} s, load {z['load'][0]}-{z['load'][1]}): edge CPU "
                      f"{z['edge_cpu_s_per_s']} s/s; command -> first trajectory p50 / p95 {a['traj_p50']} / "
                      f"{a['traj_p95']} ms ({a['traj_n']} of {a['rounds']})", highlight=False, markup=False)
        for ns, s in z["robot"].items():
            console.print(f"  {ns}: trajectory p50 / p95 {s['traj_p50']} / {s['traj_p95']} ms, STOP p50 / p99 "
                          f"{s['stop_p50']} / {s['stop_p99']} ms ({s['stop_n']}), link {s['link_kB_s']} kB/s, "
                          f"{s['crossed']} reached another robot", highlight=False, markup=False)
    _targets_and_report(res, report)


def _targets_and_report(res: dict, report: Path | None) -> None:
    for name, ok in res["targets"].items():
        console.print(f"{'met   ' if ok else 'MISSED'} {name}", highlight=False, markup=False)
    if report is not None:
        report.parent.mkdir(parents=True, exist_ok=True)
        report.write_text(json.dumps(res, indent=2))
        console.print(f"report written to {report}", highlight=False, markup=False)
