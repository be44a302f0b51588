"""`mapg demo`: the bundled log replayed over Zenoh into an independent subscriber."""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Annotated

import typer

from mapg_robot.cli.common import console, err_console

DEFAULT_LOG = Path("logs/default.mcap")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def demo(
    log: Annotated[Path, typer.Argument(help="The MCAP log to replay.")] = DEFAULT_LOG,
    rate: Annotated[float, typer.Option("--rate", "-r", help="Playback speed factor.")] = 4.0,
    domain: Annotated[int, typer.Option("--domain", help="ROS_DOMAIN_ID of the keys.")] = 30,
) -> None:
    """Replay a log over Zenoh into an independent subscriber and check that all of it arrived.

    The replay runs as a separate `mapg replay` process (the robot stand-in); this process
    decodes every sample as a ROS 2 rmw_zenoh node would, with a live progress bar and a
    per-topic summary. Exits 1 if anything was lost or failed to decode.

    Examples:

      mapg demo

      mapg demo logs/default.mcap --rate 1
    """
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    from mapg_robot.bus.session import Bus
    from mapg_robot.cli.tables import tally_table
    from mapg_robot.config.bus import BusConfig
    from mapg_robot.errors import MapgError
    from mapg_robot.logio.info import summarize
    from mapg_robot.monitor import BusMonitor

    if rate <= 0:
        raise MapgError(f"--rate must be positive (got {rate})")
    summary = summarize(log)
    if summary.truncated is not None:
        raise summary.truncated
    expected = {t.topic: t.count for t in summary.topics}
    total = summary.message_count
    port = _free_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    sub_cfg = BusConfig(mode="peer", listen=[endpoint], multicast_scouting=False, domain_id=domain, node_name="mapg_demo")
    env = dict(os.environ, MAPG_BUS__MODE="peer", MAPG_BUS__LISTEN="[]", MAPG_BUS__CONNECT=json.dumps([endpoint]),
               MAPG_BUS__MULTICAST_SCOUTING="false", MAPG_BUS__DOMAIN_ID=str(domain))
    console.print(f"replaying [bold]{log}[/] ({summary.message_count} messages, {summary.duration_s:.1f} s, "
                  f"{len(expected)} topics) at x{rate:g} over Zenoh {endpoint}, domain {domain}")
    mon = BusMonitor()
    # --no-clock: the log's own topics (its /clock too) go out verbatim, so counts must match.
    cmd = [sys.executable, "-m", "mapg_robot", "replay", str(log), "--rate", str(rate), "--wait", "1.0", "--no-clock"]
    with Bus(sub_cfg) as bus, tempfile.TemporaryFile("w+") as out_f, tempfile.TemporaryFile("w+") as err_f:
        mon.attach(bus)
        proc = subprocess.Popen(cmd, env=env, stdout=out_f, stderr=err_f, text=True)
        try:
            with Progress(TextColumn("[bold]received[/]"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
                          console=console) as progress:
                task = progress.add_task("rx", total=total)
                while proc.poll() is None:
                    time.sleep(0.1)
                    progress.update(task, completed=_data_count(mon, expected))
                deadline = time.monotonic() + 3.0
                while _data_count(mon, expected) < total and time.monotonic() < deadline:
                    time.sleep(0.05)
                progress.update(task, completed=_data_count(mon, expected))
        finally:
            if proc.poll() is None:
                proc.terminate()
                proc.wait(5)
        out_f.seek(0)
        err_f.seek(0)
        out, err = out_f.read(), err_f.read()
    console.print(tally_table(mon.snapshot(), expected))
    if proc.returncode != 0:
        err_console.print(err.strip().splitlines()[-1] if err.strip() else "replay failed")
        raise MapgError(f"the replay process exited with code {proc.returncode}")
    console.print(out.strip(), highlight=False)
    got = {t.topic: t for t in mon.snapshot()}
    lost = {k: v - (got[k].count if k in got else 0) for k, v in expected.items()}
    errors = sum(t.decode_errors + t.bad_attachments for t in got.values())
    disordered = sum(t.out_of_order for t in got.values())
    if any(v != 0 for v in lost.values()) or errors or disordered:
        raise MapgError(f"{sum(v for v in lost.values() if v > 0)} messages were lost, {errors} failed to decode "
                        f"and {disordered} arrived out of order")
    console.print(f"[green]ok:[/] all {total} messages of {len(expected)} topics arrived once, in order, "
                  "and decoded as ROS 2 CDR")


def _data_count(mon, expected: dict[str, int]) -> int:
    return sum(t.count for t in mon.snapshot() if t.topic in expected)
