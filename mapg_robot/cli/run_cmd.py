"""`mapg run`: the whole live pipeline (mapping, grounding, planner on one bus; control in a supervised child process).

Also the serving loop `mapg node grounding|planner|control` use: start, show a live status until
Ctrl-C / SIGTERM (or --duration), then close with the control node first, so the base gets a
zero Twist before the process exits 0.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Annotated, Any, Callable, Optional

import typer

from mapg_robot.cli.common import ConfigOpt, RobotOpt, console, err_console, load

_COLOUR = {0: "green", 1: "yellow", 2: "red"}


def node_line(name: str, st: dict[str, Any]) -> str:
    """One line of rich markup for a node's summary ({level, message, values})."""
    from rich.markup import escape

    level, msg, v = st["level"], st["message"], st["values"]
    c = _COLOUR.get(level, "dim")
    g = v.get
    if name == "mapping":
        from mapg_robot.cli.node_cmd import status_line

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


def run(
    config: ConfigOpt = None,
    robot: RobotOpt = None,
    map_path: Annotated[Optional[Path], typer.Option(
        "--map", "-m", help="Ground and plan in this fixed map (map folder, or simulator GT JSON beside its YAML) "
                            "instead of the mapping node's live graph and /map; the pose must come in that map's "
                            "frame on mapping_node.pose_topic (a localiser), so the mapping node is left out.")] = None,
    nodes: Annotated[Optional[str], typer.Option(
        "--nodes", help="Comma-separated subset of mapping,grounding,planner,control (default: all four; with "
                        "--map: grounding,planner,control).")] = None,
    duration: Annotated[float, typer.Option("--duration", "-d", help="Stop after this many seconds (0 = until Ctrl-C / SIGTERM).")] = 0.0,
    report: Annotated[Optional[Path], typer.Option("--report", help="On exit, write every node's final status as JSON.")] = None,
    nav2: Annotated[bool, typer.Option(
        "--nav2", help="Hand the grounded nav pose to an existing Nav2 (NavigateToPose action, or /goal_pose with "
                       "nav2.mode) instead of our planner and follower, which stay off; same as nav2.enabled.")] = False,
) -> None:
    """Run the live pipeline: mapping -> grounding -> planner -> control on one bus.

    The control node runs in its own child process (control_node.placement: process; the GIL
    of this one would starve its loop), supervised here: shown in the status, stopped first.

    Commands arrive as std_msgs/String on /mapg/command or through the mapg/command queryable
    (reply = the grounding result JSON); "stop" stops the base at once. Topics and rates are
    the grounding_node / planner_node / control_node / mapping_node config sections (table in
    mapg_robot/nodes/__init__.py). Ctrl-C / SIGTERM: zero velocity to the base, then exit 0.

    Examples:

      mapg run -c configs/ai_worker.yaml --robot 192.168.1.10

      MAPG_ROBOT=ai-worker.local mapg run -c configs/ai_worker.yaml

      mapg run -c configs/loopback.yaml --map logs/default.gt.json

      mapg run -c configs/ai_worker.yaml --robot 192.168.1.10 --nav2   # the robot's own Nav2 drives

      MAPG_BUS__LISTEN='[]' MAPG_BUS__CONNECT='["tcp/127.0.0.1:7447"]' mapg replay logs/default.mcap
    """
    from rich.console import Group

    from mapg_robot.nodes.runtime import FIXED_MAP_NODES, Runtime, nav2_nodes, parse_nodes

    cfg = load(config, robot)
    chosen = parse_nodes(nodes) if nodes or map_path is None else FIXED_MAP_NODES
    if nav2 or cfg.nav2.enabled:  # Nav2 plans and drives: our planner and control never run beside it
        cfg = cfg.model_copy(update={"nav2": cfg.nav2.model_copy(update={"enabled": True})})
        chosen = nav2_nodes(chosen)
    rt = Runtime(cfg, chosen, map_path=map_path, control_placement=cfg.control_node.placement)
    names = list(rt.nodes)

    def render():
        s = rt.summary()
        return Group(*(node_line(n, s[n]) for n in names))

    serve(rt, render, duration)
    final = rt.summary()
    for n in names:
        console.print(node_line(n, final[n]), highlight=False)
    if report is not None:
        import json

        from mapg_robot.fsutil import atomic_write_text

        atomic_write_text(report, json.dumps(final, indent=2, default=str))
    if rt.failures:
        raise RuntimeError("; ".join(rt.failures))
