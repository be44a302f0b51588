"""`mapg bench console`: Enter -> path drawn in the web console, in a real browser."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Optional

import typer
from rich.table import Table

from mapg_robot.cli.bench_report import ReportOpt, write_report
from mapg_robot.cli.common import console, load


def console_latency(
    commands: Annotated[int, typer.Option("--commands", help="Commands to type, one after the other.")] = 20,
    seed: Annotated[int, typer.Option("--seed", help="Simulated apartment (mapg sim --live world).")] = 7,
    headed: Annotated[bool, typer.Option("--headed", help="Show the browser window.")] = False,
    config: Annotated[Optional[Path], typer.Option("--config", "-c", help="YAML config.")] = None,
    report: ReportOpt = None,
) -> None:
    """Enter -> grounding result and Enter -> path drawn, p50/p95, as the page itself times them.

    The simulated robot on its ground-truth map (grounding, planner, control nodes), `mapg console
    --web`, and Debian's headless Chromium through Playwright; STOP (Escape) after each path.
    Target (issue 15): Enter -> path drawn p50 <= 300 ms.

    Examples:

      mapg bench console

      mapg bench console --commands 40 --report out/bench_console.json
    """
    import os

    from mapg_robot.bench.console_latency import measure

    def on_command(r: dict) -> None:
        path = "no path" if r["path_ms"] is None else f"path {r['path_ms']:.0f} ms"
        console.print(f"{r['command']!r}: {r['status']}, result {r['result_ms'] or 0:.0f} ms, {path}",
                      markup=False, highlight=False)

    res = measure(load(config), n_commands=commands, seed=seed, headed=headed, on_command=on_command)
    res["load_average"] = os.getloadavg()
    table = Table(title="Web console: Enter -> ...", caption=f"load average {res['load_average'][0]:.1f}; "
                  f"{res['paths']} paths of {res['commands']} commands")
    for c in ("stage", "p50 (ms)", "p95 (ms)", "target"):
        table.add_column(c, justify="left" if c == "stage" else "right")
    fmt = (lambda v: "-" if v is None else f"{v:.0f}")
    table.add_row("grounding result shown", fmt(res["result_ms"]["p50"]), fmt(res["result_ms"]["p95"]), "")
    table.add_row("path drawn", fmt(res["path_ms"]["p50"]), fmt(res["path_ms"]["p95"]), "p50 <= 300")
    console.print(table)
    write_report(report, res)
