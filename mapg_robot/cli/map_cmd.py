"""`mapg map`: a log in, a map folder out (trajectory, pose graph, occupancy, scene graph, picture)."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Annotated, Optional

import typer

from mapg_robot.cli.common import ConfigOpt, console, err_console, load

FrontendOpt = Annotated[Optional[str], typer.Option("--frontend", help="Odometry front end: scan2d, lidar3d or rgbd (default from config).")]


def map_log(
    log: Annotated[Path, typer.Argument(help="An MCAP log (ROS 2 profile).")],
    out: Annotated[Path, typer.Option("--out", "-o", help="Map folder to write (replaced atomically).")],
    frontend: FrontendOpt = None,
    gt: Annotated[Optional[Path], typer.Option("--gt", help="Ground truth to report ATE against (default: LOG's .gt.json if present).")] = None,
    config: ConfigOpt = None,
) -> None:
    """Run odometry, pose graph, loop closures and object fusion over a log and write a map folder.

    The folder holds trajectory.tum, pose_graph.npz, map.pgm + map.yaml (Nav2 map_server),
    scene_graph.json, config.resolved.yaml, map.png and summary.json; it is swapped in as one
    unit, so an interrupted run leaves the previous map intact.

    Examples:

      mapg map logs/default.mcap --out maps/default

      mapg map cache/logs/intel.mcap --out maps/intel -c configs/mapping_intel.yaml

      mapg map cache/logs/s7_full.mcap --out maps/s7 --frontend lidar3d -c configs/mapping_lidar3d.yaml
    """
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn
    from rich.table import Table

    from mapg_robot.calibration import load_calibration
    from mapg_robot.errors import MapgError, TruncatedLogError
    from mapg_robot.logio.reader import check_mcap_file, read_messages, summary_counts
    from mapg_robot.mapping.outputs import write_map
    from mapg_robot.mapping.pipeline import Mapper
    from mapg_robot.msgs.typestore import deserialize

    cfg = load(config)
    if frontend is not None:
        if frontend not in ("scan2d", "lidar3d", "rgbd"):
            raise MapgError(f"--frontend must be scan2d, lidar3d or rgbd (got '{frontend}')")
        cfg.mapping.odom.frontend = frontend
    size = check_mcap_file(log)
    counts = summary_counts(log) or {}
    total = sum(counts.values()) or None
    mapper = Mapper(cfg, load_calibration(cfg.robot.id))
    truncated: TruncatedLogError | None = None
    t0 = time.perf_counter()
    first_ns = last_ns = None
    with Progress(TextColumn("[bold]mapping[/]"), BarColumn(), MofNCompleteColumn(), TextColumn("{task.fields[info]}"),
                  TimeElapsedColumn(), console=err_console) as progress:
        task = progress.add_task("map", total=total, info="")
        try:
            for n, m in enumerate(read_messages(log), 1):
                first_ns = m.log_time_ns if first_ns is None else first_ns
                last_ns = m.log_time_ns
                if not mapper.ignores(m.topic):
                    mapper.feed(m.topic, deserialize(m.cdr, m.msgtype), m.log_time_ns)
                if n % 200 == 0:
                    wall = time.perf_counter() - t0
                    rtf = (last_ns - first_ns) * 1e-9 / wall if wall > 0 else 0.0
                    progress.update(task, completed=n, info=f"x{rtf:.1f} real time, {len(mapper.keyframes)} keyframes, "
                                                          f"{len(mapper.fusion)} object tracks")
        except TruncatedLogError as exc:
            truncated = exc  # map what was salvaged, then say so
        progress.update(task, completed=mapper.stats.messages if total is None else total)
        graph = mapper.finish()
    wall = time.perf_counter() - t0
    span = ((last_ns or 0) - (first_ns or 0)) * 1e-9
    closures = mapper.pose_graph.loop_closures
    summary = {
        "source": str(log), "log_bytes": size, "log_duration_s": span, "wall_s": wall,
        "real_time_factor": span / wall if wall > 0 else None, "frontend": cfg.mapping.odom.frontend,
        "keyframes": len(mapper.keyframes), "objects": len(graph.objects), "rooms": len(graph.rooms),
        "loop_closures_accepted": sum(lc.accepted for lc in closures),
        "loop_closures_rejected": sum(not lc.accepted for lc in closures),
        "mapper": vars(mapper.stats), "frontend_stats": dict(vars(mapper.frontend.stats)),
        "truncated": str(truncated) if truncated else None,
    }
    gt_path = gt or log.with_suffix(".gt.json")
    if gt_path.is_file():
        from mapg_robot.eval.trajectory import load_tum, trajectory_errors

        ref = load_tum(gt_path)
        e = trajectory_errors(mapper.trajectory_tum(), ref, max_dt_s=0.05)
        summary["ate_rmse_m"], summary["rpe_trans_rmse_m"] = e.ate_rmse_m, e.rpe_trans_rmse_m
        if gt_path.suffix == ".json":  # a simulator sidecar also has the objects (map aligned as for the ATE)
            from mapg_robot.eval.objects import aligned_object_quality
            from mapg_robot.scenegraph.groundtruth import from_groundtruth

            try:
                q = aligned_object_quality(graph.objects.values(), mapper.trajectory_tum(),
                                           from_groundtruth(gt_path, derive=False).objects.values(), ref)
                summary["objects_eval"] = q.summary()
                summary["object_precision"], summary["object_recall"] = q.precision, q.recall
            except MapgError as exc:  # the map is still good: say why objects are not scored
                err_console.print(f"[yellow]warning:[/] objects not evaluated: {exc}")
    path = write_map(out, mapper, cfg, summary)
    table = Table(title=f"map written to {path}")
    for k in ("log_duration_s", "wall_s", "real_time_factor", "keyframes", "objects", "rooms",
              "loop_closures_accepted", "loop_closures_rejected", "ate_rmse_m", "object_precision", "object_recall"):
        if k in summary and summary[k] is not None:
            v = summary[k]
            table.add_row(k, f"{v:.3f}" if isinstance(v, float) else str(v))
    console.print(table)
    if truncated is not None:
        raise truncated

