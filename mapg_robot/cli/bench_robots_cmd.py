"""`mapg bench robots`: one edge serving 1, 2, 3 simulated robots: its CPU, command -> first trajectory
latency and mapping lag per fleet size (bench/robots.py)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Optional

import typer

from mapg_robot.cli.bench_report import ReportOpt, write_report
from mapg_robot.cli.common import console, load


def robots(
    sizes: Annotated[str, typer.Option("--robots", help="Fleet sizes to measure, comma-separated.")] = "1,2,3",
    edge: Annotated[str, typer.Option("--edge", help="process: a mapg run per robot on the edge; shared: one "
                                      "process with a runtime per robot (one GIL).")] = "process",
    duration: Annotated[float, typer.Option("--duration", help="Seconds measured per fleet size.")] = 60.0,
    warmup: Annotated[float, typer.Option("--warmup", help="Seconds after start-up before measuring.")] = 15.0,
    gt_dir: Annotated[Path, typer.Option("--gt-dir", help="Where the simulators write their ground truth.")] = Path(
        "cache/sim_live"),
    config: Annotated[Optional[Path], typer.Option("--config", "-c", help="YAML config of every robot.")] = None,
    report: ReportOpt = Path("out/bench_robots.json"),
) -> None:
    """N `mapg sim --live` robots in /robot1..N through one loopback router, each with its control node, and on
    the edge each robot's mapping, grounding and planner nodes; every robot commanded in turn.

    Examples:

      mapg bench robots --robots 1,2,3

      mapg bench robots --robots 3 --edge shared --duration 90
    """
    from rich.table import Table

    from mapg_robot.bench.fleet import EDGE_LAYOUTS
    from mapg_robot.bench.robots import run_size
    from mapg_robot.errors import MapgError

    try:
        ns = [int(v) for v in sizes.split(",") if v.strip()]
    except ValueError:
        raise MapgError(f"--robots must be fleet sizes like 1,2,3 (got '{sizes}')") from None
    if not ns or any(not 1 <= n <= 8 for n in ns):
        raise MapgError(f"--robots must be fleet sizes between 1 and 8 (got '{sizes}')")
    if edge not in EDGE_LAYOUTS:
        raise MapgError(f"--edge must be one of {', '.join(EDGE_LAYOUTS)} (got '{edge}')")
    cfg = load(config)
    rows = []
    for n in ns:
        console.print(f"[bold]{n} robot(s)[/], edge layout {edge}")
        rows.append(run_size(cfg, n, edge=edge, duration_s=duration, warmup_s=warmup, gt_dir=str(gt_dir),
                             log=console.print))
    t = Table(title=f"one edge, {edge} layout ({duration:g} s measured per size)")
    for col in ("robots", "edge CPU s/s", "robots' CPU s/s", "load 1m", "cmd->traj p50/p95/max ms (n)",
                "mapping lag p50/p95/max s", "dropped/skipped", "msgs in / mapped per s", "edge CPU needed at 1x",
                "keeps up"):
        t.add_column(col)
    for r in rows:
        m = r["mapping"]
        lag = "; ".join(f"{p['lag_p50_s']}/{p['lag_p95_s']}/{p['lag_max_s']}" for p in m)
        t.add_row(str(r["robots"]), f"{r['edge_cpu_s_per_s']:.2f}", f"{r['robots_cpu_s_per_s']:.2f}",
                  f"{r['load_avg_1m'][0]:.1f}-{r['load_avg_1m'][1]:.1f}",
                  f"{r['latency_p50_ms']}/{r['latency_p95_ms']}/{r['latency_max_ms']} ({r['trajectories']}/{r['commands']})",
                  lag, "; ".join(f"{p['dropped']}/{p['skipped']}" for p in m),
                  f"{sum(p['msgs_per_s_in'] for p in m):.0f} / {r['mapped_msgs_per_s']:.0f}",
                  str(r["edge_cpu_needed_at_1x_s_per_s"]), "yes" if r["keeps_up"] else "no")
    console.print(t)
    for r in rows:
        for f in r["failed"]:
            console.print(f"  {r['robots']} robots, {f['robot']}: '{f['command']}' -> {f['failed']}")
    write_report(report, {"edge": edge, "sizes": rows})
