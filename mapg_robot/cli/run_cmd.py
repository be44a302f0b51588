"""`mapg run`: the whole live pipeline (mapping, grounding, planner on one bus; control in a supervised child process).

The serving loop and the status lines are cli/serve.py's (shared with `mapg node ...`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Optional

import typer

from mapg_robot.cli.common import ConfigOpt, RobotOpt, console, load
from mapg_robot.cli.serve import node_line, serve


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
