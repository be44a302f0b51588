"""`mapg bench ...`: measured numbers for the README (benchmarks, never timed unit tests)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated, Optional

import typer

from mapg_robot.cli import bench_grounding_cmd
from mapg_robot.cli.common import console

app = typer.Typer(help="Benchmarks that print the README's numbers.", no_args_is_help=True)
app.command("grounding")(bench_grounding_cmd.grounding)

ReportOpt = Annotated[Optional[Path], typer.Option("--report", help="Also write the numbers as JSON here.")]


def _write(report: Path | None, data: dict) -> None:
    if report is not None:
        report.parent.mkdir(parents=True, exist_ok=True)
        report.write_text(json.dumps(data, indent=2))
        console.print(f"report written to {report}")


@app.command("bus")
def bus(n: Annotated[int, typer.Option(help="Round trips per payload size.")] = 2000, report: ReportOpt = None) -> None:
    """Zenoh loopback latency p50/p99 for a 64 B and a 1 MB message (ping-pong, one-way = RTT/2).

    Example:

      mapg bench bus --n 2000
    """
    from rich.table import Table

    from mapg_robot.bench.bus import bench_bus_latency

    res = bench_bus_latency(n)
    table = Table(title="Zenoh loopback latency", caption=res["method"])
    for c in ("payload", "n", "lost", "RTT p50 (ms)", "RTT p99 (ms)", "one-way p50 (ms)", "one-way p99 (ms)"):
        table.add_column(c, justify="right")
    for name, r in res["results"].items():
        table.add_row(name, str(r["n"]), str(r["lost"]), f"{r['rtt_p50_us'] / 1e3:.3f}", f"{r['rtt_p99_us'] / 1e3:.3f}",
                      f"{r['one_way_p50_us'] / 1e3:.3f}", f"{r['one_way_p99_us'] / 1e3:.3f}")
    console.print(table)
    _write(report, res)


@app.command("replay")
def replay(
    log: Annotated[Path, typer.Argument(help="The MCAP log.")] = Path("logs/default.mcap"),
    report: ReportOpt = None,
) -> None:
    """Replay throughput at --max over loopback Zenoh into a decoding subscriber (messages/s, MB/s).

    Example:

      mapg bench replay logs/default.mcap
    """
    from rich.table import Table

    from mapg_robot.bench.replay import bench_replay

    res = bench_replay(log)
    table = Table(title=f"Replay --max of {log}")
    for k in ("messages", "mb", "wall_s", "messages_per_s", "mb_per_s", "received", "log_duration_s", "log_size_mb"):
        table.add_column(k, justify="right")
    table.add_row(*(f"{res[k]:.2f}" if isinstance(res[k], float) else str(res[k]) for k in
                    ("messages", "mb", "wall_s", "messages_per_s", "mb_per_s", "received", "log_duration_s", "log_size_mb")))
    console.print(table)
    _write(report, res)
