"""`mapg bench fuzz`: generated bad input against the real entry points (issue 16 targets)."""

from __future__ import annotations

import json
import tempfile
import time
from pathlib import Path
from typing import Annotated, Optional

import typer
from rich.markup import escape

from mapg_robot.cli.common import console


def fuzz(
    commands: Annotated[int, typer.Option(help="Generated bad commands (parsed by the orchestrator).")] = 1000,
    logs: Annotated[int, typer.Option(help="Damaged copies of --log read back.")] = 100,
    configs: Annotated[int, typer.Option(help="Generated bad config files loaded.")] = 100,
    cli: Annotated[int, typer.Option(help="Odd-argument invocations of every mapg command (0 = all).")] = 0,
    log: Annotated[Path, typer.Option(help="The log to damage.")] = Path("logs/default.mcap"),
    seed: Annotated[int, typer.Option(help="Seed of the generators.")] = 0,
    report: Annotated[Optional[Path], typer.Option("--report", help="Also write the counts as JSON here.")] = None,
) -> None:
    """Feed generated bad input to the real entry points and count what happens.

    Allowed: ok, refused (one sentence), salvaged (a damaged log read as far as it goes). Bugs:
    crash (a traceback, exit 3, an unexpected exception) and wrong (an exit-0 answer with a sign
    flipped or a distance clipped). Exit 1 when there is any bug; the first ones are listed.

    Examples:

      mapg bench fuzz

      mapg bench fuzz --commands 5000 --logs 20 --seed 7 --report out/fuzz.json
    """
    from rich.table import Table

    from mapg_robot.bench import fuzz as F
    from mapg_robot.cli.fuzz_cli import cli_cases, run_cli
    from mapg_robot.errors import MapgError
    from mapg_robot.logio.reader import check_mcap_file

    check_mcap_file(log)
    rows, t0 = {}, time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="mapg-fuzz-") as tmp:
        work = Path(tmp)
        with console.status("bad commands ..."):
            rows["commands"] = F.run_commands(F.bad_commands(commands, seed))
        with console.status(f"damaged logs (from {log}) ..."):
            rows["logs"] = F.run_logs(log, logs, work / "logs", seed)
        with console.status("bad configs ..."):
            rows["configs"] = F.run_configs(F.bad_configs(configs, seed), work / "configs")
        with console.status("odd CLI arguments ..."):
            rows["cli"] = run_cli(cli_cases(work / "cli", cli or None), work / "cwd")
    table = Table(title=f"mapg bench fuzz (seed {seed}, {time.perf_counter() - t0:.0f} s)")
    kinds = ("ok", "refused", "salvaged", "crash", "wrong")
    for c in ("input", "cases", *kinds):
        table.add_column(c, justify="left" if c == "input" else "right")
    for name, o in rows.items():
        table.add_row(name, str(o.total), *(str(o.counts.get(k, 0)) for k in kinds))
    console.print(table)
    bugs = [(name, b) for name, o in rows.items() for b in o.bugs]
    for name, b in bugs[:20]:
        console.print(f"[red]{name}:[/] {escape(b)}", highlight=False, markup=True, soft_wrap=True)
    if report is not None:
        report.parent.mkdir(parents=True, exist_ok=True)
        report.write_text(json.dumps({k: {"cases": o.total, **dict(o.counts), "bugs": o.bugs} for k, o in rows.items()},
                                     indent=2))
    if bugs:
        raise MapgError(f"{len(bugs)} inputs crashed or gave a wrong answer (listed above)")
