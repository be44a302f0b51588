"""`mapg console`: the operator console — a web page (`--web`) or the terminal (default)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Optional

import typer

from mapg_robot.cli.common import ConfigOpt, RobotOpt, console, load


def console_cmd(
    web: Annotated[bool, typer.Option("--web", help="Serve the web console (map, commands, STOP, push-to-talk).")] = False,
    host: Annotated[Optional[str], typer.Option("--host", help="Interface to bind (default console.host = 127.0.0.1; "
                                                "anything else needs console.token).")] = None,
    port: Annotated[Optional[int], typer.Option("--port", help="TCP port (default console.port = 8080).")] = None,
    wav: Annotated[Optional[Path], typer.Option("--wav", help="Terminal: recognise this recorded command, then send it.")] = None,
    dry_run: Annotated[bool, typer.Option("--dry-run", help="Terminal: print the recognised text and parsed clauses "
                                          "only; no robot needed.")] = False,
    map_path: Annotated[Optional[Path], typer.Option("--map", help="Terminal --dry-run: map for the speech grammar.")] = None,
    hash_password: Annotated[bool, typer.Option("--hash-password", help="Read a console password (asked twice on a "
                                                "terminal, else the first line of stdin) and print its salted scrypt "
                                                "hash for console.password_hash; nothing else runs.")] = False,
    robot_namespace: Annotated[Optional[str], typer.Option(
        "--robot-namespace",
        help="Several robots: command the robot in this namespace first (robot.namespace, e.g. /robot2; "
             "MAPG_ROBOT__NAMESPACE does the same). The terminal's :robots lists the robots on the bus and "
             ":robot NAME switches; the web page has a selector. A namespace with no robot's node on the bus "
             "is refused (waits up to 5 s for one); one set only by config or environment is not checked.")] = None,
    config: ConfigOpt = None,
    robot: RobotOpt = None,
) -> None:
    """Command the robot by typing or speaking, and watch the map, goal and path live.

    The console joins the Zenoh bus (the `bus` config section) and talks to the grounding,
    planner and control nodes (`mapg run`); STOP (button, Escape or Space on the page) publishes
    the stop topic at once.

    Examples:

      mapg console --web                                  # http://127.0.0.1:8080/

      MAPG_CONSOLE__TOKEN=s3cret-token mapg console --web --host 0.0.0.0 -c configs/ai_worker.yaml

      mapg console -c configs/ai_worker.yaml --robot 192.168.1.10   # terminal console

      mapg console -c configs/loopback.yaml --robot-namespace /robot2   # several robots: robot2 first

      (then, at its prompt "mapg /robot2> ": ":robots" lists them with their state, ":robot robot1" or
      ":robot 1" commands robot1 from then on; stop goes to the robot the prompt names only)

      mapg console --web -c configs/loopback.yaml --robot-namespace /robot2   # the page with robot2 selected

      mapg console --wav cmd.wav --dry-run --map maps/default

      mapg console --hash-password                        # -> console: {password_hash: 'scrypt$...'}
    """
    from mapg_robot.errors import MapgError

    if hash_password:
        if web or wav is not None or dry_run or map_path is not None:
            raise MapgError("--hash-password only prints a hash; drop the other options")
        _print_hash()
        return

    cfg = load(config, robot)
    if robot_namespace is not None:
        cfg = _in_namespace(cfg, robot_namespace)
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

        serve(cfg, announce=lambda line: console.print(line, highlight=False),
              require_robot=robot_namespace is not None)  # named on the command line: it must be on the bus
        return
    try:
        from mapg_robot.console import terminal
    except ImportError:
        raise MapgError("the terminal console is not available in this build; use mapg console --web") from None
    code = terminal.run(cfg, wav=wav, dry_run=dry_run, map_path=map_path,
                        require_robot=robot_namespace is not None)  # as --web: named here, it must be on the bus
    if code:
        raise typer.Exit(code)


def _in_namespace(cfg, namespace: str):
    """`cfg` commanding the robot in `namespace` (robot.namespace and bus.namespace name one thing)."""
    from mapg_robot.bus.namespace import normalize_namespace
    from mapg_robot.errors import MapgError

    try:
        ns = normalize_namespace(namespace)
    except MapgError as exc:
        raise MapgError(f"--robot-namespace: {exc}") from None
    return cfg.model_copy(update={"robot": cfg.robot.model_copy(update={"namespace": ns}),
                                  "bus": cfg.bus.model_copy(update={"namespace": ns})})


def _print_hash() -> None:
    """`--hash-password`: the hash on stdout (for a pipe or the YAML), where to paste it on stderr."""
    import getpass
    import sys

    from mapg_robot.cli.common import err_console
    from mapg_robot.console.password import hash_password
    from mapg_robot.errors import MapgError

    if sys.stdin.isatty():
        password = getpass.getpass("console password: ")
        if getpass.getpass("again: ") != password:
            raise MapgError("the two passwords differ; nothing was printed")
    else:
        password = sys.stdin.readline().rstrip("\r\n")
    encoded = hash_password(password)  # MapgError when too short
    console.print(encoded, highlight=False, soft_wrap=True, markup=False)
    err_console.print("paste it into the config as console: {password_hash: '<the line above>'} "
                      "(or set MAPG_CONSOLE__PASSWORD_HASH); the password itself is stored nowhere", highlight=False,
                      markup=False)
