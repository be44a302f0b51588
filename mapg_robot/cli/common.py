"""Shared CLI plumbing: consoles, the config option, and turning errors into one sentence."""

from __future__ import annotations

import os
import sys
from pathlib import Path
from typing import Annotated, Optional

import typer
from rich.console import Console

# Piped output (CI logs, `| less`) gets a wide fixed width so tables keep whole topic names.
# emoji=False: a ':x:' in a path or a passwd line is text, not an emoji code. Markup is used where a call
# asks for it with markup=True (user text inside it goes through rich.markup.escape).
console = Console(width=None if sys.stdout.isatty() else 160, emoji=False)
err_console = Console(stderr=True, width=None if sys.stderr.isatty() else 160, emoji=False)

ConfigOpt = Annotated[
    Optional[Path],
    typer.Option("--config", "-c", help="YAML config (e.g. configs/ai_worker.yaml); MAPG_* env vars override it."),
]


RobotOpt = Annotated[
    Optional[str],
    typer.Option("--robot", envvar="MAPG_ROBOT", show_envvar=True,
                 help="Host name or IP of the robot: connect to its rmw_zenoh router tcp/HOST:7447 "
                      "(bus.robot; configs/ai_worker.yaml needs it)."),
]


def load(config: Path | None, robot: str | None = None):
    """Resolve the app config (defaults <- YAML <- MAPG_* environment <- --robot / MAPG_ROBOT)."""
    from mapg_robot.config.app import load_config
    from mapg_robot.config.bus import ROBOT_ENV

    cfg = load_config(config)
    if robot is None:
        robot = os.environ.get(ROBOT_ENV) or None
    return with_robot(cfg, robot) if robot is not None else cfg


def with_robot(cfg, robot: str):
    """`cfg` with `bus.robot = robot`; ConfigError in one sentence for a host that is not one."""
    from pydantic import ValidationError

    from mapg_robot.config.bus import BusConfig
    from mapg_robot.errors import ConfigError

    if not robot.strip():
        raise ConfigError("--robot (or MAPG_ROBOT) needs the robot's host name or IP address, e.g. --robot 192.168.1.10")
    try:
        bus = BusConfig.model_validate({**cfg.bus.model_dump(), "robot": robot})
    except ValidationError as exc:
        raise ConfigError(str(exc.errors()[0]["msg"]).removeprefix("Value error, ")) from None
    return cfg.model_copy(update={"bus": bus})


def debug() -> bool:
    return os.environ.get("MAPG_DEBUG", "") not in ("", "0")


class _OneLineFormatter:
    """Log records as one line each ('warning mapg_robot.nodes.base: ...'); a logged exception adds
    its type and message, the traceback only with MAPG_DEBUG=1."""

    def __init__(self) -> None:
        import logging

        self._full = logging.Formatter("%(levelname)s %(name)s: %(message)s")

    def format(self, record) -> str:
        if debug():
            return self._full.format(record)
        line = f"{record.levelname.lower()} {record.name}: {record.getMessage()}"
        if record.exc_info and record.exc_info[1] is not None:
            exc = record.exc_info[1]
            line += f" ({type(exc).__name__}: {exc}; MAPG_DEBUG=1 for the traceback)"
        return line


def configure_logging() -> None:
    """Warnings and errors of the library to stderr, one line each (INFO too with MAPG_DEBUG=1)."""
    import logging

    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(_OneLineFormatter())  # type: ignore[arg-type]
    root = logging.getLogger()
    root.handlers[:] = [handler]
    root.setLevel(logging.DEBUG if debug() else logging.WARNING)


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
