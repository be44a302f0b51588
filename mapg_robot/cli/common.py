"""Shared CLI plumbing: consoles, the config option, and turning errors into one sentence."""

from __future__ import annotations

import os
import sys
from pathlib import Path
from typing import Annotated, Optional

import typer
from rich.console import Console

# Piped output (CI logs, `| less`) gets a wide fixed width so tables keep whole topic names.
console = Console(width=None if sys.stdout.isatty() else 160)
err_console = Console(stderr=True, width=None if sys.stderr.isatty() else 160)

ConfigOpt = Annotated[
    Optional[Path],
    typer.Option("--config", "-c", help="YAML config (e.g. configs/ai_worker.yaml); MAPG_* env vars override it."),
]


def load(config: Path | None):
    """Resolve the app config (defaults <- YAML <- MAPG_* environment)."""
    from mapg_robot.config.app import load_config

    return load_config(config)


def debug() -> bool:
    return os.environ.get("MAPG_DEBUG", "") not in ("", "0")


def fmt_time(ns: int | None) -> str:
    """A stamp in ns as 'YYYY-mm-dd HH:MM:SS.mmm UTC' ('-' for None)."""
    import time

    if ns is None:
        return "-"
    return time.strftime("%Y-%m-%d %H:%M:%S", time.gmtime(ns * 1e-9)) + f".{(ns // 1_000_000) % 1000:03d} UTC"


def split_topics(items: list[str] | None) -> set[str] | None:
    """Topic names from repeated and/or comma-separated options; None means all."""
    if not items:
        return None
    names = {t.strip() for item in items for t in item.split(",") if t.strip()}
    return names or None
