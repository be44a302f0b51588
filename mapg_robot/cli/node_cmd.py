"""`mapg node ...`: run one live node on the bus until Ctrl-C / SIGTERM (one node per process)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Optional

import typer

from mapg_robot.cli.common import ConfigOpt, RobotOpt, console, err_console, load

app = typer.Typer(help="Run one live node on the Zenoh bus (one node per process for a distributed set-up).",
                  no_args_is_help=True)


@app.command("mapping")
def mapping(
    config: ConfigOpt = None,
    robot: RobotOpt = None,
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

      mapg node mapping -c configs/ai_worker.yaml --robot 192.168.1.10

      mapg node mapping -c configs/loopback.yaml --save maps/live

      MAPG_BUS__LISTEN='[]' MAPG_BUS__CONNECT='["tcp/127.0.0.1:7447"]' mapg replay logs/default.mcap -c configs/loopback.yaml
    """
    from mapg_robot.cli.serve import serve, status_line
    from mapg_robot.errors import MapgError
    from mapg_robot.nodes.mapping_node import MappingNode

    if duration < 0:
        raise MapgError(f"--duration must be zero or positive (got {duration})")
    cfg = load(config, robot)
    node = MappingNode(cfg)
    if node.autoconfig is not None and (not node.autoconfig.kept or node.autoconfig.notes):
        from rich.markup import escape

        err_console.print(escape(node.autoconfig.summary))  # what the bus made it choose, as `mapg map` says it
        for note in node.autoconfig.notes:
            err_console.print(f"note: {escape(note)}")

    def render() -> str:
        st = node.status()
        return status_line("mapping", st.values, st.level, st.message)

    serve(node, render, duration)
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


def _serve_one(name: str, config: Optional[Path], duration: float, map_path: Optional[Path] = None,
               robot: Optional[str] = None) -> None:
    """Build one runtime node (grounding | planner | control) on its own bus and serve it until a signal."""
    from mapg_robot.cli.serve import node_line, serve
    from mapg_robot.nodes.runtime import build_node

    cfg = load(config, robot)
    priority = None
    if name == "control":  # before the node's threads start: they inherit it (nodes/control_process.py)
        from mapg_robot.nodes.control_process import raise_priority

        priority = raise_priority(cfg.control_node.realtime_priority, cfg.control_node.nice)
        err_console.print(f"control loop at {priority}", highlight=False)
    node = build_node(name, cfg, map_path=map_path)
    if priority is not None:
        from mapg_robot.nodes.control_process import freeze_heap

        node.priority = priority
        freeze_heap()

    def render() -> str:
        st = node.status()
        return node_line(name, {"level": st.level, "message": st.message, "values": st.values})

    serve(node, render, duration)
    console.print(render(), highlight=False)
    if node.failure:
        raise RuntimeError(node.failure)


_MapOpt = Annotated[Optional[Path], typer.Option(
    "--map", "-m", help="A fixed map (map folder, or simulator GT JSON beside its YAML) instead of the live one.")]
_DurationOpt = Annotated[float, typer.Option("--duration", "-d",
                                             help="Stop after this many seconds (0 = until Ctrl-C / SIGTERM).")]


@app.command("grounding")
def grounding(config: ConfigOpt = None, map_path: _MapOpt = None, duration: _DurationOpt = 0.0,
              robot: RobotOpt = None) -> None:
    """Ground commands from /mapg/command and the mapg/command queryable; publish goals (grounding_node section).

    The scene graph comes from the mapping node (mapg/scene_graph + deltas) and free space from
    /map, or from --map. "stop" / "halt" go out on /mapg/stop at once.

    Examples:

      mapg node grounding -c configs/ai_worker.yaml

      mapg node grounding -c configs/loopback.yaml --map logs/default.gt.json
    """
    _serve_one("grounding", config, duration, map_path, robot)


@app.command("planner")
def planner(config: ConfigOpt = None, map_path: _MapOpt = None, duration: _DurationOpt = 0.0,
            robot: RobotOpt = None) -> None:
    """Plan (OMPL) and smooth (ruckig) to each goal-candidates message; publish path and trajectory (planner_node).

    Example:

      mapg node planner -c configs/ai_worker.yaml
    """
    _serve_one("planner", config, duration, map_path, robot)


@app.command("control")
def control(config: ConfigOpt = None, duration: _DurationOpt = 0.0, robot: RobotOpt = None) -> None:
    """Follow /mapg/trajectory at control.rate_hz with the latest pose; Twist (or TwistStamped,
    robot.base.cmd_vel_type) on robot.base.cmd_vel_topic.

    Zero velocity at once on /mapg/stop or /mapg/cancel, with a stale or jumping pose, a loop
    that keeps missing its deadline (control_node.deadline_*), and on Ctrl-C / SIGTERM (then exit
    0). Runs at SCHED_FIFO control_node.realtime_priority when permitted, else nice
    control_node.nice, else as it is (said on start). `mapg run` starts this node in a child
    process of its own.

    Example:

      mapg node control -c configs/ai_worker.yaml
    """
    _serve_one("control", config, duration, robot=robot)


@app.command("robot_state")
def robot_state(config: ConfigOpt = None, duration: _DurationOpt = 0.0, robot: RobotOpt = None,
                urdf: Annotated[Optional[Path], typer.Option("--urdf", help="The robot's URDF (default: the one "
                                                             "calibration/<robot>.yaml names)")] = None) -> None:
    """Publish the URDF's transforms like robot_state_publisher: fixed joints on /tf_static (latched),
    the moving ones from each /joint_states on /tf, for a robot that does not run it.

    Example:

      mapg node robot_state -c configs/ai_worker.yaml --robot 192.168.1.10
    """
    from rich.markup import escape

    from mapg_robot.cli.serve import serve
    from mapg_robot.kinematics.state_publisher import RobotStatePublisher

    cfg = load(config, robot)
    node = RobotStatePublisher(cfg, urdf=str(urdf) if urdf else None)

    def render() -> str:
        st = node.status()
        v = st.values
        colour = "green" if st.level == 0 else "yellow"
        return (f"[bold {colour}]robot_state[/] {v['joint_states']} joint states -> {v['tf_published']} /tf | "
                f"[{colour}]{escape(st.message)}[/]")

    serve(node, render, duration)
    console.print(render(), highlight=False)


def _serve_link(which: str, config: Optional[Path], duration: float, robot: Optional[str]) -> None:
    """Serve the link's compressor (robot) or republisher (edge) until a signal (nodes/compress_node.py)."""
    from rich.markup import escape

    from mapg_robot.cli.serve import serve
    from mapg_robot.nodes.compress_node import CompressNode, RepublishNode

    cfg = load(config, robot)
    node = (CompressNode if which == "compress" else RepublishNode)(cfg)

    def render() -> str:
        st = node.status()
        v = st.values
        colour = "green" if st.level == 0 else "yellow"
        ratio = f"{v['bytes_in'] / v['bytes_out']:.1f}x" if v["bytes_out"] else "-"
        return (f"[bold {colour}]{which}[/] {v['streams']} streams | {v['sent']} sent, {v['bytes_in'] / 1e6:.1f} MB "
                f"in -> {v['bytes_out'] / 1e6:.1f} MB out ({ratio}) | dropped {v['dropped']}, errors {v['errors']} | "
                f"[{colour}]{escape(st.message)}[/]")

    serve(node, render, duration)
    console.print(render(), highlight=False)


@app.command("compress")
def compress(config: ConfigOpt = None, duration: _DurationOpt = 0.0, robot: RobotOpt = None) -> None:
    """On the robot: raw camera Images -> image_transport's <topic>/compressed (JPEG) and
    <topic>/compressedDepth (PNG), one frame in N per compress.decimate; other topics named there
    relayed one in N on <topic>_throttle. Scans and odometry are not touched (full rate).

    Example:

      mapg node compress -c configs/deploy/robot.yaml
    """
    _serve_link("compress", config, duration, robot)


@app.command("republish")
def republish(config: ConfigOpt = None, duration: _DurationOpt = 0.0, robot: RobotOpt = None) -> None:
    """On the edge: what `mapg node compress` sends, back to raw sensor_msgs/Image (and the throttled topics) on
    <compress.edge_prefix><topic>, which the edge's mapping node reads (image_transport's republish).

    Example (a client of the edge's own router, so the raw Images stay on the edge; configs/deploy/edge.yaml):

      mapg bus router -c configs/deploy/edge.yaml --listen tcp/127.0.0.1:7448 --connect tcp/192.168.1.10:7447

      MAPG_BUS__CONNECT='["tcp/127.0.0.1:7448"]' mapg node republish -c configs/deploy/edge.yaml
    """
    _serve_link("republish", config, duration, robot)
