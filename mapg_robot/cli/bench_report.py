"""The `--report FILE` option every benchmark shares, and writing its JSON."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated, Optional

import typer

from mapg_robot.cli.common import console

ReportOpt = Annotated[Optional[Path], typer.Option("--report", help="Also write the numbers as JSON here.")]


def write_report(report: Path | None, data: dict) -> None:
    if report is not None:
        report.parent.mkdir(parents=True, exist_ok=True)
        report.write_text(json.dumps(data, indent=2))
        console.print(f"report written to {report}", markup=False)
