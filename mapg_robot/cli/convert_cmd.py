"""`mapg convert`: CARMEN logs, ROS 1 bags and ROS 2 bags -> our ROS 2 MCAP logs."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Optional

import typer

from mapg_robot.cli.common import console, err_console, fmt_time, split_topics


def print_summary(summary, what: str) -> None:  # noqa: ANN001 - ConvertSummary, imported lazily
    """The topic table and what was skipped, as the user needs it to trust the result."""
    from rich.markup import escape
    from rich.table import Table

    console.print(f"[bold]Input:[/]      {escape(str(summary.source))} ({what}, {summary.bytes_in / 1e6:.2f} MB)", markup=True)
    console.print(f"[bold]Output:[/]     {escape(str(summary.output))} ({summary.bytes_out / 1e6:.2f} MB)", markup=True)
    console.print(f"[bold]Span:[/]       {fmt_time(summary.start_ns)} .. {fmt_time(summary.end_ns)} "
                  f"({summary.duration_s:.1f} s)", markup=True)
    console.print(f"[bold]Messages:[/]   {summary.messages} in {summary.wall_s:.2f} s", markup=True)
    table = Table(title="Converted topics")
    carmen = summary.kind == "carmen"  # bags are copied in their own (sorted) order: nothing to re-order
    cols = [("Topic", "left"), ("Type", "left"), ("Count", "right")]
    if carmen:
        cols += [("Re-ordered", "right"), ("Dropped late", "right"), ("Dropped dup.", "right")]
    for col, just in cols:
        table.add_column(col, justify=just, overflow="fold")
    for topic in sorted(summary.topics):
        st = summary.topics[topic]
        row = [topic, st.msgtype, str(st.count)]
        if carmen:
            row += [str(st.reordered), str(st.dropped_late), str(st.dropped_duplicate)]
        table.add_row(*row)
    console.print(table)
    for reason in sorted(summary.skipped_line_counts):
        lines = summary.skipped_lines[reason]
        more = summary.skipped_line_counts[reason] - len(lines)
        console.print(f"[yellow]skipped {summary.skipped_line_counts[reason]} lines[/] {escape(reason)}: line "
                      + ", ".join(map(str, lines)) + (f" and {more} more" if more > 0 else ""), highlight=False, markup=True)
    if summary.ignored_records:
        ignored = ", ".join(f"{k} ({v})" for k, v in sorted(summary.ignored_records.items()))
        console.print(f"ignored record types: {escape(ignored)}", highlight=False)
    for msgtype in sorted(summary.skipped_types):
        console.print(f"[yellow]skipped {summary.skipped_types[msgtype]} messages[/] of {msgtype}: "
                      f"{escape(summary.skipped_type_reasons[msgtype])}", highlight=False, markup=True)
    for note in summary.notes:
        console.print(f"[dim]note:[/] {escape(note)}", highlight=False, markup=True)


def convert(
    src: Annotated[Path, typer.Argument(help="CARMEN log (.clf, .clf.bz2, .clf.gz), ROS 1 .bag, or ROS 2 bag "
                                             "(directory with metadata.yaml, .db3 or .mcap).", show_default=False)],
    out: Annotated[Optional[Path], typer.Argument(help="Output MCAP log (default: cache/logs/<stem>.mcap).",
                                                  show_default=False)] = None,
    topics: Annotated[Optional[list[str]], typer.Option(
        "--topics", "-t", help="Only these input topics (repeat or comma-separate).")] = None,
    rename: Annotated[Optional[list[str]], typer.Option(
        "--rename", "-r", help="Rename a topic, OLD:NEW (repeat or comma-separate), e.g. /base_scan:/scan.")] = None,
    max_range: Annotated[Optional[float], typer.Option(
        "--max-range", help="CARMEN: readings at or beyond this many metres are no-returns, +inf "
                            "(default: PARAM laser_*_max_range, else 50).")] = None,
    scan_odom: Annotated[bool, typer.Option(
        "--scan-odom/--no-scan-odom",
        help="CARMEN: also write the odometry pose of every scan line to /odom and /tf.")] = True,
    reorder_window: Annotated[float, typer.Option(
        "--reorder-window", help="CARMEN: seconds within which out-of-order lines are put back in order.")] = 2.0,
) -> None:
    """Convert a log from another stack into our ROS 2 MCAP conventions (written atomically).

    CARMEN 2D logs become /scan (LaserScan in `laser`), /scan_rear, /odom and /tf
    (odom -> base_link) and /tf_static (base_link -> laser), stamped with the log's own
    timestamps. ROS 1 messages are rebuilt as ROS 2 Jazzy types; ROS 2 messages are
    copied. Skipped lines and message types are counted and named in the summary.

    Examples:

      mapg convert data/radish/intel.clf.bz2

      mapg convert run1.bag logs/run1.mcap --rename /base_scan:/scan

      mapg convert rosbag2_2024_05_01/ --topics /scan,/odom,/tf,/tf_static
    """
    from rich.progress import (BarColumn, DownloadColumn, MofNCompleteColumn, Progress, TextColumn,
                               TimeElapsedColumn, TimeRemainingColumn)

    from mapg_robot.convert import TruncatedInputError, detect_input, parse_renames
    from mapg_robot.convert import convert as run_convert

    kind = detect_input(src)
    renames = parse_renames(rename)
    wanted = split_topics(topics)
    count_col = DownloadColumn() if kind.kind == "carmen" else MofNCompleteColumn()
    with Progress(TextColumn("[bold]convert[/]"), BarColumn(), count_col, TimeElapsedColumn(),
                  TimeRemainingColumn(), console=err_console, transient=True) as progress:
        task = progress.add_task("convert", total=None)
        try:
            summary = run_convert(src, out, topics=wanted, renames=renames, scan_odom=scan_odom,
                                  max_range=max_range, reorder_window_s=reorder_window,
                                  progress=lambda done, total: progress.update(task, completed=done, total=total))
        except TruncatedInputError as exc:
            progress.stop()
            print_summary(exc.summary, kind.what)
            raise
    print_summary(summary, kind.what)
