"""`mapg info`, `mapg replay`, `mapg monitor`: logs and the bus."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Annotated, Optional

import typer

from mapg_robot.cli.common import ConfigOpt, RobotOpt, console, err_console, fmt_time, load, split_topics

LogArg = Annotated[Path, typer.Argument(help="An MCAP log (ROS 2 profile).", show_default=False)]


def warn_salvage(exc) -> None:  # noqa: ANN001 - TruncatedLogError
    """One 'warning:' line per topic a damaged log lost messages of (the error sentence follows)."""
    from rich.text import Text

    for line in exc.warnings:
        err_console.print(Text(f"warning: {line}"), soft_wrap=True)


def info(log: LogArg) -> None:
    """Print topics, types, counts, rates and duration of a log, like `ros2 bag info`.

    Example:

      mapg info logs/default.mcap
    """
    from rich.table import Table

    from mapg_robot.logio.info import summarize

    from rich.text import Text

    s = summarize(log)
    console.print(Text.assemble(("Files:", "bold"), f"      {s.path}"))
    console.print(f"[bold]Bag size:[/]   {s.size_bytes / 1e6:.2f} MB", markup=True)
    console.print("[bold]Storage id:[/] mcap (profile ros2, cdr)", markup=True)
    console.print(f"[bold]Duration:[/]   {s.duration_s:.3f} s", markup=True)
    console.print(f"[bold]Start:[/]      {fmt_time(s.start_ns)}", markup=True)
    console.print(f"[bold]End:[/]        {fmt_time(s.end_ns)}", markup=True)
    console.print(f"[bold]Messages:[/]   {s.message_count}", markup=True)
    lost = s.truncated.lost if s.truncated is not None else {}
    table = Table(title="Topic information" + (" (salvaged)" if s.truncated is not None else ""))
    cols = [("Topic", "left"), ("Type", "left"), ("Count", "right"), ("Rate (Hz)", "right"), ("MB", "right")]
    for col, just in cols + ([("Lost", "right")] if lost else []):
        table.add_column(col, justify=just, overflow="fold")
    rows = {t.topic: [Text(t.topic), Text(t.msgtype), str(t.count), f"{t.rate_hz:.1f}", f"{t.bytes / 1e6:.2f}"]
            for t in s.topics}
    for topic in lost.keys() - rows.keys():  # every message of it lost
        rows[topic] = [Text(topic), "?", "0", "-", "-"]
    for topic in sorted(rows):
        table.add_row(*rows[topic], *([str(lost.get(topic, 0))] if lost else []))
    console.print(table)
    if s.truncated is not None:
        warn_salvage(s.truncated)
        raise s.truncated


def replay(
    log: LogArg,
    rate: Annotated[float, typer.Option("--rate", "-r", help="Playback speed factor (2 = twice as fast).")] = 1.0,
    max_speed: Annotated[bool, typer.Option("--max", help="Publish as fast as possible, ignoring pacing.")] = False,
    loop: Annotated[bool, typer.Option("--loop", help="Start over at the end (Ctrl-C stops).")] = False,
    topics: Annotated[Optional[list[str]], typer.Option("--topics", help="Only these topics (repeat or comma-separate).")] = None,
    no_clock: Annotated[bool, typer.Option("--no-clock", help="Do not synthesise /clock; replay the log's topics verbatim.")] = False,
    wait: Annotated[float, typer.Option("--wait", help="Seconds to pause after joining the bus, before publishing.")] = 0.0,
    config: ConfigOpt = None,
    robot: RobotOpt = None,
) -> None:
    """Publish a log over Zenoh with rmw_zenoh keys at the recorded pacing, plus /clock.

    ROS 2 nodes on rmw_zenoh in the same domain receive it as if the robot were running.
    A damaged log is replayed as far as it can be salvaged, then the command exits 1.

    Examples:

      mapg replay logs/default.mcap

      mapg replay logs/default.mcap --max --topics /scan_left,/scan_right,/odom

      mapg replay logs/default.mcap --rate 0.5 --loop -c configs/ai_worker.yaml
    """
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    from mapg_robot.bus.session import Bus
    from mapg_robot.errors import MapgError
    from mapg_robot.logio.info import summarize
    from mapg_robot.logio.reader import check_mcap_file, summary_counts
    from mapg_robot.logio.replay import replay as run_replay

    if rate <= 0:
        raise MapgError(f"--rate must be positive (got {rate})")
    cfg = load(config, robot)
    wanted = split_topics(topics)
    check_mcap_file(log)
    counts = summary_counts(log)
    if counts is None:  # damaged or summary-less log: count by scanning (salvaging) it
        counts = {t.topic: t.count for t in summarize(log).topics}
    known = set(counts)
    if wanted and wanted - known:
        raise MapgError(f"{log} has no topic {', '.join(sorted(wanted - known))} (it has {', '.join(sorted(known))})")
    if wait < 0:
        raise MapgError(f"--wait must be zero or positive (got {wait})")
    # a synthesised /clock replaces the recorded one, which is then not replayed
    total = sum(n for t, n in counts.items() if (not wanted or t in wanted) and not (t == "/clock" and not no_clock))
    with Bus(cfg.bus) as bus, Progress(
        TextColumn("[bold]replay[/]"), BarColumn(), MofNCompleteColumn(), TextColumn("{task.fields[mb]:.1f} MB"),
        TimeElapsedColumn(), console=err_console, transient=False,
    ) as progress:
        task = progress.add_task("replay", total=total, mb=0.0)
        if wait > 0:
            time.sleep(wait)
        stats = run_replay(
            log, bus, rate=None if max_speed else rate, loop=loop, topics=wanted,
            clock_hz=None if no_clock else cfg.replay.clock_hz,
            progress=lambda n, b: progress.update(task, completed=n % total if loop and total else n, mb=b / 1e6),
        )
    console.print(
        f"replayed {stats.messages} messages ({stats.bytes / 1e6:.1f} MB) from {len(stats.per_topic)} topics "
        f"in {stats.wall_s:.2f} s: {stats.messages_per_s:.0f} msg/s, {stats.mb_per_s:.1f} MB/s, "
        f"{stats.clock_messages} /clock messages, domain {cfg.bus.domain_id}"
    )
    if stats.truncated is not None:
        warn_salvage(stats.truncated)
        raise stats.truncated


def monitor(
    duration: Annotated[float, typer.Option("--duration", "-d", help="Seconds to listen (0 = until Ctrl-C).")] = 0.0,
    config: ConfigOpt = None,
    robot: RobotOpt = None,
) -> None:
    """Listen to every ROS topic of the domain and show counts, rates and decode errors.

    Examples:

      mapg monitor -c configs/ai_worker.yaml --robot 192.168.1.10

      mapg monitor --duration 10 -c configs/loopback.yaml
    """
    from rich.live import Live

    from mapg_robot.bus.session import Bus
    from mapg_robot.cli.tables import tally_table
    from mapg_robot.monitor import BusMonitor

    cfg = load(config, robot)
    mon = BusMonitor()
    t_end = time.monotonic() + duration if duration > 0 else float("inf")
    with Bus(cfg.bus) as bus:
        mon.attach(bus)
        try:
            with Live(tally_table(mon.snapshot()), console=console, refresh_per_second=4) as live:
                while time.monotonic() < t_end:
                    time.sleep(0.25)
                    live.update(tally_table(mon.snapshot()))
        except KeyboardInterrupt:
            pass
