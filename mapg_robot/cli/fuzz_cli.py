"""Odd arguments to every `mapg` command through its own entry point (the CLI part of `mapg bench fuzz`).

`cli_cases` walks the typer app for every (sub)command and builds argv lists with odd paths in its
arguments and its --config; `run_cli` runs them in this process, in a scratch folder, and sorts the
outcomes like the other fuzz runners (bench/fuzz.py): an exit code 0 / 1 / 2 without a traceback is
allowed, anything else is a crash.
"""

from __future__ import annotations

import contextlib
import io
import os
import sys
from pathlib import Path

from mapg_robot.bench.fuzz import Outcome


def odd_paths(workdir: Path) -> list[str]:
    workdir.mkdir(parents=True, exist_ok=True)
    garbage = workdir / "garbage [x] :smile:.bin"
    garbage.write_bytes(b"\x00\x01garbage" * 100)
    return [str(workdir / "[x]" / "a.mcap"), "a[/x]b.yaml", ":smile:.mcap", "/dev/null", str(workdir), "x" * 300,
            "ü∂ß/€.yaml", str(garbage), "-", "--", "'", "\\", "%n%s"]


def run_cli(argvs: list[list[str]], workdir: Path) -> Outcome:
    """Each argv through `mapg`'s own entry point in this process (exit code, no traceback), run in
    `workdir` so that what a command writes to a relative odd path lands there."""
    from mapg_robot.cli.main import main

    out = Outcome()
    saved = (sys.argv, os.getcwd())  # the CLI's consoles follow sys.stdout / sys.stderr (never pinned here)
    workdir.mkdir(parents=True, exist_ok=True)
    os.chdir(workdir)
    try:
        for argv in argvs:
            buf = io.StringIO()
            sys.argv = ["mapg", *argv]
            code: int | str = 0
            try:
                with contextlib.redirect_stdout(buf), contextlib.redirect_stderr(buf):
                    main()
            except SystemExit as exc:
                code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
            except BaseException as exc:  # noqa: BLE001 - a bug, counted
                code = f"{exc.__class__.__name__}: {exc}"
            text = buf.getvalue()
            bug = code not in (0, 1, 2) or "Traceback" in text or "internal error" in text
            out.add("crash" if bug else ("ok" if code == 0 else "refused"), f"{argv}: {code}: {text.strip()[-200:]}")
    finally:
        sys.argv = saved[0]
        os.chdir(saved[1])
    return out


#: commands that serve until stopped: only their config option is fuzzed (it fails before they start)
LONG_RUNNING = {("console",), ("run",), ("monitor",), ("record",), ("foxglove",), ("demo",),
                ("node", "mapping"), ("node", "grounding"), ("node", "planner"), ("node", "control"),
                ("node", "robot_state"), ("sim",)}


def cli_cases(workdir: Path, limit: int | None = None) -> list[list[str]]:
    """Every (sub)command with odd paths in its arguments and its --config."""
    import typer

    from mapg_robot.cli.main import app

    paths = odd_paths(workdir)

    def walk(cmd, prefix=()):
        subs = getattr(cmd, "commands", None)
        if subs is not None:
            for name, sub in subs.items():
                yield from walk(sub, prefix + (name,))
        else:
            yield prefix, cmd

    cases: list[list[str]] = []
    for path, cmd in walk(typer.main.get_command(app)):
        if path[:1] == ("bench",) and path != ("bench", "fuzz"):
            continue  # the benchmarks' own inputs are generated; their --config is covered below
        names = {p.name for p in cmd.params}
        if "config" in names:
            cases += [[*path, "--config", p] for p in paths[:4] + paths[7:8]]
        args = [p for p in cmd.params if p.param_type_name == "argument"]
        if args and path not in LONG_RUNNING:
            for p in paths:
                cases.append([*path, *[p] * sum(max(1, a.nargs) for a in args)])
    return cases[:limit] if limit else cases
