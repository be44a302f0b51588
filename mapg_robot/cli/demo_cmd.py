"""`mapg demo`: the bundled log replayed over Zenoh into the live runtime, one command, one trajectory, a picture."""

from __future__ import annotations

import socket
import time
from pathlib import Path
from typing import Annotated

import typer
from rich.markup import escape

from mapg_robot.cli.common import console

DEFAULT_LOG = Path("logs/default.mcap")
DEFAULT_COMMAND = "go to the fridge"


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def demo(
    log: Annotated[Path, typer.Argument(help="The MCAP log to replay.")] = DEFAULT_LOG,
    rate: Annotated[float, typer.Option("--rate", "-r", help="Playback speed factor.")] = 4.0,
    command: Annotated[str, typer.Option("--command", help="The typed command sent once the map exists.")] = DEFAULT_COMMAND,
    out: Annotated[Path, typer.Option("--out", "-o", help="Where the picture goes.")] = Path("out/demo.png"),
    domain: Annotated[int, typer.Option("--domain", help="ROS_DOMAIN_ID of the keys.")] = 30,
) -> None:
    """Replay a log over Zenoh into the live runtime, send one command, receive its trajectory, draw it.

    The replay runs as a separate `mapg replay` process (the robot stand-in) into the mapping,
    grounding, planner and control nodes (one process, as `mapg run`, on loopback Zenoh); an
    independent probe session checks that every log message arrived and decoded as ROS 2 CDR.
    Once the map has settled, COMMAND goes out on the command topic; the grounding result, the
    plan outcome and the MultiDOFJointTrajectory come back over Zenoh. The trajectory is checked
    against the robot limits (100 Hz) and the footprint's clearance on the live /map, and the map,
    goal density, path and trajectory are drawn to --out. Exits 1 if messages were lost, the
    command did not produce a trajectory, or the trajectory breaks a limit or hits the map.

    Examples:

      mapg demo

      mapg demo logs/default.mcap --command "go two meters in front of the sofa" --out out/sofa.png
    """
    from mapg_robot.bench.motion import message_violations
    from mapg_robot.bench.motion_live import LiveRig
    from mapg_robot.cli.tables import tally_table
    from mapg_robot.config.app import load_config
    from mapg_robot.errors import MapgError
    from mapg_robot.logio.info import summarize
    from mapg_robot.monitor import BusMonitor

    if rate <= 0:
        raise MapgError(f"--rate must be positive (got {rate})")
    summary = summarize(log)
    if summary.truncated is not None:
        raise summary.truncated
    expected = {t.topic: t.count for t in summary.topics}
    cfg = load_config(None)
    cfg.bus.domain_id = domain
    endpoint = f"tcp/127.0.0.1:{_free_port()}"
    t0 = time.monotonic()
    console.print(f"replaying [bold]{log}[/] ({summary.message_count} messages, {summary.duration_s:.1f} s, "
                  f"{len(expected)} topics) at x{rate:g} over Zenoh {endpoint}, domain {domain}, into the mapping, "
                  "grounding, planner and control nodes", markup=True)
    rig = LiveRig(cfg, endpoint)
    try:
        mon = BusMonitor()
        mon.attach(rig.runtime.bus)  # the session the replay talks to (the probe only hears the nodes)
        rig.start()
        with console.status("replaying and mapping ..."):
            rig.replay(log, rate)
            rig.wait_ready()
        tallies = {t.topic: t for t in mon.snapshot()}
        console.print(tally_table([t for t in tallies.values() if t.topic in expected], expected))
        _check_delivery(expected, tallies, cfg.robot.topics.tf)
        mapping = rig.runtime.nodes["mapping"].status().values
        console.print(f"map: {mapping.get('keyframes')} keyframes, {mapping.get('objects')} objects, "
                      f"{mapping.get('rooms')} rooms; sending [bold]{escape(repr(command))}[/] on {cfg.grounding_node.command_topic}", markup=True)
        res = rig.send(command, "demo-1")
        outcome = _describe(res)
        if res.trajectory is None:
            raise MapgError(f"'{command}' produced no trajectory: {outcome}")
        violations = message_violations(res.trajectory, cfg.robot.base)
        picture, clearance = _draw(rig, res, cfg, out, command)
    finally:
        rig.close()
    console.print(outcome, highlight=False)
    console.print(f"trajectory: limits at 100 Hz {'[green]kept[/]' if not violations else '[red]broken: ' + ', '.join(violations) + '[/]'}; "
                  f"smallest clearance on /map {clearance:.2f} m (footprint {cfg.robot.base.footprint_radius:.2f} m)")
    console.print(f"picture (map, goal density, path, trajectory) written to [bold]{escape(str(picture.resolve()))}[/]", markup=True)
    if violations or clearance < cfg.robot.base.footprint_radius:
        raise MapgError("the trajectory breaks a robot limit or comes closer to the mapped walls than the footprint")
    console.print(f"[green]ok:[/] log -> map -> '{escape(command)}' -> trajectory over Zenoh in {time.monotonic() - t0:.0f} s", markup=True)


def _check_delivery(expected: dict[str, int], got: dict, runtime_topic: str) -> None:
    """Every log message arrived once, in order, decoded; `runtime_topic` (/tf, which the mapping node
    also publishes) only needs at least the log's count."""
    from mapg_robot.errors import MapgError

    lost = {k: v - (got[k].count if k in got else 0) for k, v in expected.items()}
    lost = {k: v for k, v in lost.items() if v > 0 or (v < 0 and k != runtime_topic)}
    checked = [t for k, t in got.items() if k in expected and k != runtime_topic]
    errors = sum(t.decode_errors + t.bad_attachments for t in checked)
    disordered = sum(t.out_of_order for t in checked)
    if lost or errors or disordered:
        raise MapgError(f"{sum(v for v in lost.values() if v > 0)} messages were lost ({', '.join(lost) or 'none'}), "
                        f"{errors} failed to decode and {disordered} arrived out of order")


def _describe(res) -> str:
    r, p = res.result or {}, res.plan or {}
    if not r:
        return "no grounding result arrived"
    text = f"grounding: {r.get('status')} - {r.get('message')}"
    if p:
        text += (f"\nplan: {p.get('status')} - {p.get('message')}; plan {p.get('plan_ms')} ms + smooth "
                 f"{p.get('smooth_ms')} ms, {p.get('length_m')} m, {p.get('duration_s')} s")
    if res.latency_s is not None:
        text += f"\ncommand -> trajectory on Zenoh: {1e3 * res.latency_s:.0f} ms"
    return text


def _draw(rig, res, cfg, out: Path, command: str):
    """(the PNG path, the trajectory's smallest clearance (m) on the newest /map)."""
    from mapg_robot.errors import MapgError
    from mapg_robot.motion.costmap import Costmap
    from mapg_robot.msgs.geometry import yaw_of
    from mapg_robot.msgs.nav import occupancy_grid_to_numpy, path_to_matrices
    from mapg_robot.msgs.trajectory import multidof_trajectory_to_arrays
    from mapg_robot.viz.motion_plot import render_motion_png

    import numpy as np

    maps = rig.inbox["map"].items()
    if not maps:
        raise MapgError(f"no occupancy grid arrived on {cfg.mapping_node.map_topic}")
    grid_msg = maps[-1][1]
    dens = rig.inbox["density"].items()
    paths = [m for _, m in rig.inbox["path"].items() if m.header.stamp == res.trajectory.header.stamp]
    path = None
    if paths:
        path = np.array([(T[0, 3], T[1, 3], yaw_of(T)) for T in path_to_matrices(paths[-1])])
    _, poses, vel, _ = multidof_trajectory_to_arrays(res.trajectory)
    clearance = float(Costmap.from_msg(grid_msg, **cfg.planner.costmap_kwargs()).clearance(poses[:, :2]).min())
    r = res.result or {}
    start = tuple(r["robot_pose"]) if r.get("robot_pose") else (tuple(poses[0]) if len(poses) else None)
    goal = tuple(r["nav_pose"]) if r.get("nav_pose") else None
    picture = render_motion_png(out, occupancy_grid_to_numpy(grid_msg),
                                occupancy_grid_to_numpy(dens[-1][1]) if dens else None, path, poses,
                                np.hypot(vel[:, 0], vel[:, 1]), start, goal, cfg.robot.base.footprint_radius,
                                f"'{command}': {r.get('message', '')}")
    return picture, clearance
