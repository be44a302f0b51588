"""`mapg node ...`: run one live node on the bus until Ctrl-C / SIGTERM (one node per process)."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Annotated, Optional

import typer

from mapg_robot.cli.common import ConfigOpt, console, err_console, load

app = typer.Typer(help="Run one live node on the Zenoh bus (one node per process for a distributed set-up).",
                  no_args_is_help=True)


def status_line(name: str, values: dict, level: int, message: str) -> str:
    """One line of rich markup from a node's status values."""
    colour = {0: "green", 1: "yellow", 2: "red"}.get(level, "dim")
    v = values.get
    return (f"[bold {colour}]{name}[/] {v('msgs_per_s_in', 0):.0f} msg/s in | {v('keyframes', 0)} keyframes | "
            f"{v('objects', 0)} objects, {v('rooms', 0)} rooms (v{v('graph_version', 0)}) | "
            f"queue {v('queue_depth', 0)}, lag {v('lag_s', 0.0):.2f} s | dropped {v('dropped', 0)} | "
            f"[{colour}]{message}[/]")


@app.command("mapping")
def mapping(
    config: ConfigOpt = None,
    save: Annotated[Optional[Path], typer.Option("--save", help="On exit, write the map folder here (atomically, as `mapg map`).")] = None,
    duration: Annotated[float, typer.Option("--duration", "-d", help="Stop after this many seconds (0 = until Ctrl-C / SIGTERM).")] = 0.0,
    report: Annotated[Optional[Path], typer.Option("--report", help="On exit, write counters, lag / snapshot percentiles and CPU per message as JSON.")] = None,
) -> None:
    """Map live from the bus: /map, map->odom TF, /mapg/pose, scene-graph deltas and the mapg/scene_graph queryable.

    Inputs follow `mapping.odom.frontend` (2D scans, 3D lidar or RGB-D) plus /odom, /tf_static
    and the detections; outputs and rates are the `mapping_node` config section. The status
    line shows input rate, keyframes, objects, queue depth, lag behind the newest message and
    drops; the same values go out as diagnostic_msgs/DiagnosticArray on the status topic.

    Examples:

      mapg node mapping -c configs/ai_worker.yaml

      mapg node mapping -c configs/loopback.yaml --save maps/live

      MAPG_BUS__LISTEN='[]' MAPG_BUS__CONNECT='["tcp/127.0.0.1:7447"]' mapg replay logs/default.mcap -c configs/loopback.yaml
    """
    import signal

    from rich.live import Live

    from mapg_robot.errors import MapgError
    from mapg_robot.nodes.mapping_node import MappingNode

    if duration < 0:
        raise MapgError(f"--duration must be zero or positive (got {duration})")
    cfg = load(config)
    node = MappingNode(cfg)
    previous = {s: signal.signal(s, lambda *_: node.stop()) for s in (signal.SIGINT, signal.SIGTERM)}
    t_end = time.monotonic() + duration if duration > 0 else float("inf")
    try:
        node.start()
        with Live(console=err_console, refresh_per_second=2, transient=False) as live:
            while not node.wait(0.5):
                st = node.status()
                live.update(status_line("mapping", st.values, st.level, st.message))
                if time.monotonic() >= t_end:
                    node.stop()
    finally:
        node.close()
        for s, handler in previous.items():
            signal.signal(s, handler)
    st = node.status()
    console.print(status_line("mapping", st.values, st.level, "stopped" if node.failure is None else "failed"))
    if report is not None:
        import json

        from mapg_robot.fsutil import atomic_write_text

        atomic_write_text(report, json.dumps(node.report(), indent=2))
    if save is not None:
        from mapg_robot.mapping.outputs import write_map

        mapper = node.mapper
        if not mapper.keyframes:
            raise MapgError(f"no keyframes were mapped (nothing usable arrived on {', '.join(sorted(node.inputs))}); "
                            f"{save} was not written")
        graph = mapper.finish()
        closures = mapper.pose_graph.loop_closures
        summary = {"source": f"mapg node mapping ({cfg.bus.mode}, domain {cfg.bus.domain_id})",
                   "frontend": cfg.mapping.odom.frontend, "keyframes": len(mapper.keyframes),
                   "objects": len(graph.objects), "rooms": len(graph.rooms),
                   "loop_closures_accepted": sum(lc.accepted for lc in closures),
                   "loop_closures_rejected": sum(not lc.accepted for lc in closures),
                   "mapper": vars(mapper.stats), "node": st.values}
        console.print(f"map written to {write_map(save, mapper, cfg, summary)}")
    if node.failure is not None:  # after --save: what was mapped before the failure is not lost
        raise MapgError(node.failure)
