"""The serving loop of `mapg run` and `mapg node ...` and their live status lines (rich markup).

`serve` starts a Node or Runtime, shows a live status until Ctrl-C / SIGTERM (or --duration), then
closes it with the control node first, so the base gets a zero Twist before the process exits 0.
"""

from __future__ import annotations

import time
from typing import Any, Callable

from mapg_robot.cli.common import err_console

_COLOUR = {0: "green", 1: "yellow", 2: "red"}


def status_line(name: str, values: dict, level: int, message: str) -> str:
    """One line of rich markup from the mapping node's status values."""
    colour = _COLOUR.get(level, "dim")
    v = values.get
    return (f"[bold {colour}]{name}[/] {v('msgs_per_s_in', 0):.0f} msg/s in | {v('keyframes', 0)} keyframes | "
            f"{v('objects', 0)} objects, {v('rooms', 0)} rooms (v{v('graph_version', 0)}) | "
            f"queue {v('queue_depth', 0)}, lag {v('lag_s', 0.0):.2f} s | dropped {v('dropped', 0)} | "
            f"[{colour}]{message}[/]")


def node_line(name: str, st: dict[str, Any]) -> str:
    """One line of rich markup for a node's summary ({level, message, values})."""
    from rich.markup import escape

    level, msg, v = st["level"], st["message"], st["values"]
    c = _COLOUR.get(level, "dim")
    g = v.get
    if name == "mapping":
        return status_line(name, v, level, msg)
    if name == "grounding":
        last = f"'{escape(str(g('last_command', '')))}' -> {g('last_status', '')} ({g('last_ms')} ms)" \
            if g("last_command") else "no command yet"
        version = g("graph_version")
        graph = "fixed map" if version is None else (f"graph v{version}" if version >= 0 else "no graph")
        body = (f"{g('commands', 0)} commands, {g('grounded', 0)} grounded, {g('stops', 0)} stops | "
                f"{g('objects', 0)} objects ({graph}) | last {last}")
    elif name == "nav2":
        prog = g("progress")
        body = (f"{g('status')} {'' if prog in (None, 'None') else f'{100 * float(prog):.0f}%'} | Nav2 "
                f"{g('nav2_status') or '-'}, {g('distance_remaining_m') or '-'} m to go | "
                f"{g('goals_sent', 0)} sent, {g('succeeded', 0)} reached, {g('failed', 0)} failed")
    elif name == "planner":
        body = (f"{g('planned', 0)} planned, {g('failed', 0)} failed | plan p50 {g('plan_p50_ms')} / p95 "
                f"{g('plan_p95_ms')} ms, smooth p95 {g('smooth_p95_ms')} ms | last {g('last_status') or '-'}")
    else:
        cmd = ", ".join(f"{x:+.2f}" for x in g("command_sent") or (0, 0, 0))
        prog = g("progress")
        where = f" | pid {g('pid')}, {g('priority')}" if g("pid") else ""
        body = (f"{g('status')} {'' if prog is None else f'{100 * prog:.0f}%'} | error "
                f"{g('tracking_error_m') or 0:.2f} m | cmd ({cmd}) | pose age {g('pose_age_s')} s ({g('pose_time')}) | "
                f"missed {g('missed_deadlines') or 0} (max gap {g('max_gap_ms') or 0} ms){where}")
    return f"[bold {c}]{name:9s}[/] {body} | [{c}]{escape(msg)}[/]"


def serve(target: Any, render: Callable[[], str], duration_s: float = 0.0) -> None:
    """Start `target` (a Node or Runtime), show `render()` live until a signal / `duration_s`, close it.

    SIGINT / SIGTERM only set stop events; closing (zero velocity first) happens here, after. A single
    node whose worker died stops the loop too (its process ends, its peers see it gone); in a Runtime the
    other nodes keep running. The caller reads `failure(s)` and decides what to say."""
    import signal

    from rich.live import Live

    from mapg_robot.errors import MapgError

    if duration_s < 0:
        raise MapgError(f"--duration must be zero or positive (got {duration_s})")
    previous = {s: signal.signal(s, lambda *_: target.stop()) for s in (signal.SIGINT, signal.SIGTERM)}
    t_end = time.monotonic() + duration_s if duration_s > 0 else float("inf")
    try:
        target.start()
        with Live(console=err_console, refresh_per_second=2, transient=False) as live:
            while not target.wait(0.5):
                live.update(render())
                if time.monotonic() >= t_end:
                    target.stop()
            live.update(render())
    finally:
        target.close()
        for s, handler in previous.items():
            signal.signal(s, handler)
