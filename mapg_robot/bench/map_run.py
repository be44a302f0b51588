"""`mapg map` as a child process: its command line, its output kept in a log file (shown live on a
pseudo-terminal where there is one), and the one sentence a failed run printed.

    run = run_map(map_command(mcap, out_dir), Path("cache/NAME.map.log"), echo=True)
    if run.returncode != 0: print(run.error)
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

TAIL_BYTES = 64 * 1024  # the end of the output kept for the error sentence


def map_command(mcap: Path, out: Path, config: Path | None = None) -> list[str]:
    """The `mapg map` command line of one log (a config only when one is given)."""
    cmd = [sys.executable, "-m", "mapg_robot", "map", str(mcap), "--out", str(out)]
    if config is not None:
        cmd += ["-c", str(config)]
    return cmd


_ANSI = re.compile(r"\x1b\[[0-9;?]*[ -/]*[@-~]|\x1b\][^\x07\x1b]*(?:\x07|\x1b\\)|\x1b[()][0-9A-Za-z]")
_BOX = "│╭╮╰╯─┃┏┓┗┛━"


def error_sentence(output: str, returncode: int) -> str:
    """The one sentence a failed `mapg map` printed (its `error: ...` line, click's usage error box),
    else its last line, else the exit code."""
    if returncode < 0:
        return f"mapg map was killed by signal {-returncode}"
    lines = [ln.strip() for ln in _ANSI.sub("", output).replace("\r\n", "\n").replace("\r", "\n").split("\n")]
    for ln in reversed(lines):
        m = re.match(r"(internal error|error):\s*(.+)", ln, flags=re.IGNORECASE)
        if m:
            return (m.group(1).lower() + ": " if m.group(1).lower() == "internal error" else "") + m.group(2).strip()
    for i in range(len(lines) - 1, -1, -1):  # typer: ╭─ Error ─╮ │ No such option │ ╰─╯
        if re.match(r"[╭┏]\W*Error", lines[i]):
            body = " ".join(ln.strip(_BOX + " ") for ln in lines[i + 1:] if ln and not ln.startswith(("╰", "┗")))
            if body:
                return re.sub(r"\s+", " ", body)
    rest = [ln.strip(_BOX + " ") for ln in lines if ln.strip(_BOX + " ")]
    return rest[-1] if rest else f"mapg map exited with code {returncode}"


@dataclass
class MapRun:
    returncode: int
    wall_s: float
    error: str | None
    log_path: Path


def run_map(cmd: list[str], log_path: Path, echo: bool = False) -> MapRun:
    """Run `cmd`, keep its output in `log_path`; with `echo` show it live (on a pseudo-terminal where
    there is one, so its progress bar renders)."""
    log_path.parent.mkdir(parents=True, exist_ok=True)
    tail = bytearray()
    t0 = time.perf_counter()
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    if echo:
        sys.stdout.flush()  # what was printed before goes before the child's bytes
    with open(log_path, "wb") as log:
        def take(chunk: bytes) -> None:
            log.write(chunk)
            tail.extend(chunk)
            del tail[:-TAIL_BYTES]
            if echo:
                sys.stdout.buffer.write(chunk)
                sys.stdout.buffer.flush()

        master = None
        if echo and sys.stdout.isatty() and hasattr(os, "openpty"):
            master, slave = os.openpty()
            _copy_window_size(slave)
            proc = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=slave, stderr=slave, env=env, close_fds=True)
            os.close(slave)
        else:
            proc = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                    env=env)
        try:
            while True:
                try:
                    chunk = os.read(master, 65536) if master is not None else proc.stdout.read1(65536)
                except OSError:  # EIO: the pseudo-terminal closed with the child
                    chunk = b""
                if not chunk:
                    break
                take(chunk)
            rc = proc.wait()
        finally:
            if proc.poll() is None:  # Ctrl-C or an error here: the child goes too
                proc.terminate()
                try:
                    proc.wait(timeout=10)
                except subprocess.TimeoutExpired:
                    proc.kill()
                    proc.wait()
            if master is not None:
                os.close(master)
            elif proc.stdout is not None:
                proc.stdout.close()
    wall = time.perf_counter() - t0
    err = None if rc == 0 else error_sentence(tail.decode("utf-8", errors="replace"), rc)
    return MapRun(rc, wall, err, log_path)


def _copy_window_size(fd: int) -> None:
    try:
        import fcntl
        import struct
        import termios

        size = os.get_terminal_size(sys.stdout.fileno())
        fcntl.ioctl(fd, termios.TIOCSWINSZ, struct.pack("HHHH", size.lines, size.columns, 0, 0))
    except (OSError, ImportError, ValueError):
        pass
