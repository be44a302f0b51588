"""`mapg console`: the operator console — a web page (`--web`) or the terminal (default)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Optional

import typer

from mapg_robot.cli.common import ConfigOpt, console, load


def console_cmd(
    web: Annotated[bool, typer.Option("--web", help="Serve the web console (map, commands, STOP, push-to-talk).")] = False,
    host: Annotated[Optional[str], typer.Option("--host", help="Interface to bind (default console.host = 127.0.0.1; "
                                                "anything else needs console.token).")] = None,
    port: Annotated[Optional[int], typer.Option("--port", help="TCP port (default console.port = 8080).")] = None,
    wav: Annotated[Optional[Path], typer.Option("--wav", help="Terminal: recognise this recorded command, then send it.")] = None,
    dry_run: Annotated[bool, typer.Option("--dry-run", help="Terminal: print the recognised text and parsed clauses "
                                          "only; no robot needed.")] = False,
    map_path: Annotated[Optional[Path], typer.Option("--map", help="Terminal --dry-run: map for the speech grammar.")] = None,
    config: ConfigOpt = None,
) -> None:
    """Command the robot by typing or speaking, and watch the map, goal and path live.

    The console joins the Zenoh bus (the `bus` config section) and talks to the grounding,
    planner and control nodes (`mapg run`); STOP (button, Escape or Space on the page) publishes
    the stop topic at once.

    Examples:

      mapg console --web                                  # http://127.0.0.1:8080/

      MAPG_CONSOLE__TOKEN=s3cret-token mapg console --web --host 0.0.0.0 -c configs/ai_worker.yaml

      mapg console -c configs/ai_worker.yaml              # terminal console

      mapg console --wav cmd.wav --dry-run --map maps/default
    """
    from mapg_robot.errors import MapgError

    cfg = load(config)
    if host is not None:
        cfg.console.host = host
    if port is not None:
        if not 0 <= port <= 65535:
            raise MapgError(f"--port must be in 0..65535 (got {port})")
        cfg.console.port = port
    if web:
        if wav is not None or dry_run or map_path is not None:
            raise MapgError("--wav, --dry-run and --map belong to the terminal console; drop them or drop --web")
        from mapg_robot.console.web import serve

        serve(cfg, announce=lambda line: console.print(line, highlight=False))
        return
    try:
        from mapg_robot.console import terminal
    except ImportError:
        raise MapgError("the terminal console is not available in this build; use mapg console --web") from None
    code = terminal.run(cfg, wav=wav, dry_run=dry_run, map_path=map_path)
    if code:
        raise typer.Exit(code)
