"""`mapg bench stop` and `mapg bench collision`: the safety layer's numbers (stop latency, stop margin)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Optional

import typer

from mapg_robot.cli.bench_report import ReportOpt, write_report
from mapg_robot.cli.common import console


def stop(
    n: Annotated[int, typer.Option("--n", help="Stops to measure (one per 2 m trajectory).")] = 100,
    load: Annotated[int, typer.Option("--load", help="Busy-loop processes (python -c 'while True: pass') "
                                      "running meanwhile; ended afterwards.")] = 0,
    placement: Annotated[str, typer.Option("--placement", help="process: the control node in its own child "
                                           "process, as mapg run places it; thread: in this process.")] = "process",
    gil_hogs: Annotated[int, typer.Option("--gil-hogs", help="Threads in this process holding the GIL ~30 ms at a "
                                          "time (like mapping's C calls), to compare the placements.")] = 0,
    config: Annotated[Optional[Path], typer.Option("--config", "-c", help="YAML config.")] = None,
    report: ReportOpt = None,
) -> None:
    """Stop -> zero Twist latency p50/p95/p99/max while a trajectory runs, optionally under CPU load.

    A probe session publishes trajectories, a 50 Hz localisation that follows the Twist it gets and
    std_msgs/Empty on the stop topic; latency = stop published -> first zero Twist received (the
    target: <= 50 ms p99). The control node's missed deadlines are reported too.

    Examples:

      mapg bench stop --n 200

      mapg bench stop --n 200 --load 2

      mapg bench stop --n 100 --gil-hogs 1 --placement thread   # why mapg run gives control its own process
    """
    from mapg_robot.bench.stop import bench_stop
    from mapg_robot.cli.common import load as load_cfg

    res = bench_stop(load_cfg(config), n=n, load=load, placement=placement, gil_hogs=gil_hogs)
    lat, c = res["latency_ms"], res["control"]
    console.print(f"stop -> zero Twist over {res['received']}/{res['n']} stops ({res['placement']}, {res['priority']}; "
                  f"{res['load_processes']} busy loops, {res['gil_hogs']} GIL hogs on {res['cpus']} CPUs, load average "
                  f"{res['load_average'][0]}): "
                  f"p50 {lat['p50']} ms, p95 {lat['p95']} ms, p99 {lat['p99']} ms, max {lat['max']} ms", highlight=False)
    console.print(f"control loop: {c['ticks']} ticks at {res['rate_hz']:g} Hz, {c['missed_deadlines']} missed deadlines "
                  f"(> {res['deadline_ms']:g} ms), longest gap {c['max_gap_ms']} ms, {res['deadline_cancels']} "
                  f"cancelled by the deadline policy, {res['not_started']} trajectories never moved", highlight=False)
    write_report(report, res)


def collision(
    runs: Annotated[int, typer.Option("--runs", help="Drives toward a box dropped in the path.")] = 6,
    speed: Annotated[float, typer.Option("--speed", help="Cruise speed (m/s) when the box appears.")] = 0.5,
    gaps: Annotated[str, typer.Option("--gaps", help="Comma-separated distances (m) of the box's near face beyond "
                                      "the footprint's front when it appears, cycled over the runs.")] = "0.5,0.6,0.7,0.8,0.9,1.0",
    config: Annotated[Optional[Path], typer.Option("--config", "-c", help="YAML config (the collision monitor is "
                                                   "turned on for the run).")] = None,
    report: ReportOpt = Path("out/bench_collision.json"),
) -> None:
    """The collision monitor on the live simulator: the stop margin (min / p50 true clearance beyond the
    footprint), drop -> first limited command and -> zero Twist, collisions. Target: stops with >= 5 cm
    to spare at 0.5 m/s, 0 collisions.

    Examples:

      mapg bench collision

      mapg bench collision --runs 12 --speed 0.5 --gaps 0.5,0.8
    """
    from rich.table import Table

    from mapg_robot.bench.collision import run_bench
    from mapg_robot.cli.common import load as load_cfg
    from mapg_robot.errors import MapgError

    try:
        gap_list = tuple(float(g) for g in gaps.split(",") if g.strip())
    except ValueError:
        raise MapgError(f"--gaps must be comma-separated numbers of metres (got '{gaps}')") from None
    if not gap_list or runs < 1 or not 0 < speed <= 1.5:
        raise MapgError("--runs must be >= 1, --gaps non-empty and --speed in (0, 1.5] m/s")

    def on_run(r: dict) -> None:
        ok = "[green]ok[/]" if r["collisions"] == 0 and r["min_clearance_m"] >= 0.05 else "[red]miss[/]"
        console.print(f"{ok} box {r['gap_m']:g} m ahead at {r['speed_at_drop']:.2f} m/s: stopped "
                      f"{100 * r['min_clearance_m']:.1f} cm short, reaction {r['reaction_s']} s, < 5 cm/s after {r['slow_s']} s, zero Twist after "
                      f"{r['zero_twist_s']} s, {r['collisions']} collisions ({', '.join(r['actions'])})", highlight=False)

    res = run_bench(load_cfg(config), runs=runs, speed=speed, gaps=gap_list, on_run=on_run)
    s = res["summary"]
    table = Table(title=f"Collision monitor, {s['runs']} stops at {s['speed']:g} m/s",
                  caption=f"load average {res['meta']['load_average'][0]:.1f} on {res['meta']['cpus']} CPUs; "
                          f"{res['meta']['wall_s']:.0f} s")
    for c in ("metric", "value"):
        table.add_column(c)
    fmt = lambda v, k=1.0, u="": "-" if v is None else f"{v * k:.{1 if k != 1.0 else 3}f}{u}"  # noqa: E731
    table.add_row("stop margin min / p50", f"{fmt(s['min_clearance_m'], 100, ' cm')} / {fmt(s['p50_clearance_m'], 100, ' cm')}")
    table.add_row("drop -> first limited command p50 / max", f"{fmt(s['reaction_p50_s'])} / {fmt(s['reaction_max_s'])} s")
    table.add_row("drop -> true speed < 5 cm/s p50 / max", f"{fmt(s['slow_p50_s'])} / {fmt(s['slow_max_s'])} s")
    table.add_row("drop -> zero Twist p50 / max", f"{fmt(s['zero_twist_p50_s'])} / {fmt(s['zero_twist_max_s'])} s")
    table.add_row("one check (decode + monitor, control process) p50 / p99",
                  f"{fmt(s['check_ms_p50'])} / {fmt(s['check_ms_p99'])} ms")
    table.add_row("collisions", str(s["collisions"]))
    table.add_row(s["target"], "[green]met[/]" if s["target_met"] else "[red]missed[/]")
    console.print(table)
    write_report(report, res)
