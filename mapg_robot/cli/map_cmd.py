"""`mapg map`: a log in, a map folder out (trajectory, pose graph, occupancy, scene graph, picture).

With --resume maps/NAME the run is a new session of a saved map: it relocalises against the saved
keyframes (the robot's odom frame after a reboot is unrelated to the map's), then extends the
map: new keyframes close loops with old ones, saved objects fuse with new detections, and the
folder written is the union.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Annotated, Optional

import typer
from rich.text import Text
from rich.markup import escape

from mapg_robot.cli.common import ConfigOpt, console, err_console, load

FrontendOpt = Annotated[Optional[str], typer.Option("--frontend", help="Odometry front end: scan2d, lidar3d or rgbd (default from config).")]


def map_log(
    log: Annotated[Path, typer.Argument(help="An MCAP log (ROS 2 profile).")],
    out: Annotated[Path, typer.Option("--out", "-o", help="Map folder to write (replaced atomically).")],
    frontend: FrontendOpt = None,
    gt: Annotated[Optional[Path], typer.Option("--gt", help="Ground truth to report ATE against (default: LOG's .gt.json if present).")] = None,
    resume: Annotated[Optional[Path], typer.Option("--resume", help="A saved map folder to relocalise in and extend (may equal --out).")] = None,
    initial_pose: Annotated[Optional[str], typer.Option("--initial-pose", help="The robot's map pose at the start, x,y,yaw (m, m, rad): with --resume it narrows the relocalisation search; for a fresh map it places the map frame (mapping.start_pose).")] = None,
    start: Annotated[Optional[float], typer.Option("--start", help="Map from this many seconds after the log's first message.", min=0.0)] = None,
    end: Annotated[Optional[float], typer.Option("--end", help="Map up to this many seconds after the log's first message.", min=0.0)] = None,
    reloc_method: Annotated[str, typer.Option("--reloc-method", help="With --resume: coarse search 'correlative' (2D, default) or 'fpfh' (FPFH + RANSAC per keyframe, ~10x slower).")] = "correlative",
    reloc_attempts: Annotated[int, typer.Option("--reloc-attempts", help="With --resume: probes (every 0.5 m / 30 deg of travel) before giving up.", min=1)] = 5,
    auto: Annotated[bool, typer.Option("--auto/--no-auto", help="Choose the front end and topics from the log's sensors when the configured ones are not in it (--no-auto: the config as it is).")] = True,
    config: ConfigOpt = None,
) -> None:
    """Run odometry, pose graph, loop closures and object fusion over a log and write a map folder.

    The folder holds trajectory.tum, pose_graph.npz, map.pgm + map.yaml (Nav2 map_server),
    scene_graph.json, config.resolved.yaml, map.png and summary.json; it is swapped in as one
    unit, so an interrupted run leaves the previous map intact.

    Without -c the sensors come from the log when the configured ones (the AI Worker's
    /scan_left + /scan_right) are not in it: its LaserScans, else a PointCloud2, else a depth
    camera, plus its odometry; one line on stderr says what was chosen and why (when it differs
    from the config or something is missing), summary.json records it ("autoconfig") and
    config.resolved.yaml holds the chosen topics. Values set with -c or MAPG_* are never changed.

    Examples:

      mapg map logs/default.mcap --out maps/default

      mapg map logs/default.mcap --end 40 --out maps/first   # then, after a reboot:

      mapg map logs/default.mcap --start 40 --resume maps/first --out maps/first

      mapg map cache/logs/intel.mcap --out maps/intel   # or -c configs/mapping_intel.yaml

      mapg map cache/logs/s7_full.mcap --out maps/s7 --frontend lidar3d -c configs/mapping_lidar3d.yaml
    """
    from rich.table import Table

    from mapg_robot.calibration import load_calibration
    from mapg_robot.errors import MapgError
    from mapg_robot.logio.reader import check_mcap_file
    from mapg_robot.mapping.map_store import clean_stale
    from mapg_robot.mapping.outputs import write_map
    from mapg_robot.mapping.pipeline import Mapper

    cfg = load(config)
    if frontend is not None:
        if frontend not in ("scan2d", "lidar3d", "rgbd"):
            raise MapgError(f"--frontend must be scan2d, lidar3d or rgbd (got '{frontend}')")
        cfg.mapping.odom.frontend = frontend
    if start is not None and end is not None and end <= start:
        raise MapgError(f"--end ({end:g} s) must be later than --start ({start:g} s)")
    if initial_pose is not None and resume is None:
        cfg.mapping.start_pose = _parse_initial_pose(initial_pose)
    size = check_mcap_file(log)
    for stale in clean_stale(out):
        err_console.print(f"note: removed {stale}, left by a mapg map that did not finish", highlight=False,
                          markup=False, soft_wrap=True)
    calibration = load_calibration(cfg.robot.id)
    choice = None
    if auto:
        cfg, calibration, choice = _autoconfigure(log, cfg, calibration, frontend is not None)
        if not choice.kept or choice.notes:  # the configured sensors all there, nothing to say: as without auto
            err_console.print(choice.summary, highlight=False, markup=False, soft_wrap=True)
    saved, mapper_kw = None, {}
    if resume is not None:
        if reloc_method not in ("correlative", "fpfh"):
            raise MapgError(f"--reloc-method must be correlative or fpfh (got '{reloc_method}')")
        saved, mapper_kw = _load_resume(resume, cfg, initial_pose)
        from mapg_robot.mapping.relocalize import RelocalizeConfig

        mapper_kw["relocalize"] = RelocalizeConfig(method=reloc_method, max_attempts=reloc_attempts)
    mapper = Mapper(cfg, calibration, **mapper_kw)
    t0 = time.perf_counter()
    try:
        first_ns, last_ns, truncated = _feed(log, mapper, start, end)
        graph = mapper.finish()
    except MapgError as exc:
        from mapg_robot.mapping.relocalize import RelocalizationError

        if isinstance(exc, RelocalizationError):
            raise MapgError(f"could not relocalise {log} against {resume}: {exc}; the map is unchanged "
                            "(is it the same place? --initial-pose x,y,yaw narrows the search)") from None
        raise
    wall = time.perf_counter() - t0
    span = ((last_ns or 0) - (first_ns or 0)) * 1e-9
    closures = mapper.pose_graph.loop_closures
    summary = {
        "source": str(log), "log_bytes": size, "log_duration_s": span, "wall_s": wall,
        "real_time_factor": span / wall if wall > 0 else None, "frontend": cfg.mapping.odom.frontend,
        "window_s": [start, end], "keyframes": len(mapper.keyframes), "objects": len(graph.objects),
        "rooms": len(graph.rooms),
        "loop_closures_accepted": sum(lc.accepted for lc in closures),
        "loop_closures_rejected": sum(not lc.accepted for lc in closures),
        "mapper": vars(mapper.stats), "frontend_stats": dict(vars(mapper.frontend.stats)),
        "pose_graph": mapper.pose_graph.stats(),
        "truncated": str(truncated) if truncated else None,
        "autoconfig": choice.as_dict() if choice is not None else {"enabled": False},
        "notes": mapper.notes(),  # what the input lacked or what was skipped, counted (design §9)
    }
    if saved is not None:
        summary.update(_resume_summary(resume, saved, mapper))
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
                err_console.print(f"[yellow]warning:[/] objects not evaluated: {escape(str(exc))}", markup=True)
    path = write_map(out, mapper, cfg, summary)
    table = Table(title=Text(f"map written to {path}"))
    for k in ("log_duration_s", "wall_s", "real_time_factor", "keyframes", "objects", "rooms",
              "loop_closures_accepted", "loop_closures_rejected", "ate_rmse_m", "object_precision", "object_recall"):
        if k in summary and summary[k] is not None:
            v = summary[k]
            table.add_row(k, f"{v:.3f}" if isinstance(v, float) else str(v))
    if saved is not None:
        r = summary["relocalization"]
        table.add_row("relocalised", f"x {r['x']:.3f} m, y {r['y']:.3f} m, yaw {r['yaw_deg']:.2f} deg "
                                     f"(probe {r['attempts']}, {r['reason']})")
    if summary["notes"]:
        table.add_row("notes", f"{len(summary['notes'])} (below, and in summary.json)")
    console.print(table)
    for note in summary["notes"]:
        err_console.print(f"note: {note}", highlight=False, markup=False, soft_wrap=True)
    if truncated is not None:
        from mapg_robot.cli.log_cmds import warn_salvage

        warn_salvage(truncated)
        raise truncated


def _autoconfigure(log: Path, cfg, calibration, frontend_given: bool):
    """(config, calibration, SensorChoice) from the log's sensors (mapping/autoconfig/); the user's
    values (YAML, MAPG_*, --frontend) stand."""
    from mapg_robot.errors import MapgError
    from mapg_robot.mapping.autoconfig import choose_sensors, explicit_paths, inspect_log

    explicit = explicit_paths(cfg) | ({"mapping.odom.frontend"} if frontend_given else set())
    sensors = inspect_log(log)
    try:
        choice = choose_sensors(sensors, cfg, explicit=explicit, calibration=calibration)
    except MapgError as exc:
        if str(exc).endswith("no range sensor"):
            raise MapgError(f"cannot map {log}, it has no usable scans: {exc}") from None
        raise
    return choice.config, choice.calibration(calibration), choice


def _parse_initial_pose(text: str) -> tuple[float, float, float]:
    from mapg_robot.cli.ground_cmd import parse_robot_pose
    from mapg_robot.errors import MapgError

    try:
        return tuple(parse_robot_pose(text))
    except MapgError:
        raise MapgError(f"--initial-pose must be x,y,yaw in metres and radians (e.g. 4.0,7.5,0.0), got '{text}'") from None


def _load_resume(resume: Path, cfg, initial_pose: str | None):
    """(saved summary, Mapper keyword arguments) for a resumed map; MapgError if it cannot be extended."""
    from mapg_robot.mapping.loop_closure import LoopCloser
    from mapg_robot.mapping.map_store import load_depth_scans, load_map_dir

    guess = None
    if initial_pose is not None:
        from mapg_robot.msgs.geometry import se2_matrix

        guess = se2_matrix(*_parse_initial_pose(initial_pose))
    pg_cfg = cfg.mapping.pose_graph
    summary, pose_graph, scene = load_map_dir(resume, cfg.mapping.odom.frontend, pg_cfg, LoopCloser(pg_cfg.loop_closure))
    return summary, {"pose_graph": pose_graph, "scene_graph": scene, "T_map_base_guess": guess,
                     "depth_scans": load_depth_scans(resume)}


def _feed(log: Path, mapper, start: float | None, end: float | None):
    """Feed the log's messages within [start, end] s of its first message (/tf_static always, it is
    latched) to `mapper` with a progress bar; returns (first_ns, last_ns, TruncatedLogError | None)."""
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    from mapg_robot.errors import TruncatedLogError
    from mapg_robot.logio.reader import read_messages, summary_counts
    from mapg_robot.msgs.typestore import deserialize

    counts = summary_counts(log) or {}
    total = sum(counts.values()) or None
    tf_static = mapper.cfg.robot.topics.tf_static
    log0 = first_ns = last_ns = None
    truncated = None
    t0 = time.perf_counter()
    with Progress(TextColumn("[bold]mapping[/]"), BarColumn(), MofNCompleteColumn(), TextColumn("{task.fields[info]}"),
                  TimeElapsedColumn(), console=err_console) as progress:
        task = progress.add_task("map", total=total, info="")
        n = 0
        try:
            for n, m in enumerate(read_messages(log), 1):
                log0 = m.log_time_ns if log0 is None else log0
                t = (m.log_time_ns - log0) * 1e-9
                if end is not None and t > end:
                    break
                early = start is not None and t < start
                if (early and m.topic != tf_static) or mapper.ignores(m.topic):
                    continue
                if not early:
                    first_ns = m.log_time_ns if first_ns is None else first_ns
                    last_ns = m.log_time_ns
                mapper.feed(m.topic, deserialize(m.cdr, m.msgtype), m.log_time_ns)
                if n % 200 == 0 and first_ns is not None:
                    wall = time.perf_counter() - t0
                    rtf = (last_ns - first_ns) * 1e-9 / wall if wall > 0 else 0.0
                    reloc = mapper.relocalizer
                    info = (f"relocalising (probe {len(reloc.attempts) + 1})" if reloc is not None and not reloc.done
                            else f"{len(mapper.keyframes)} keyframes, {len(mapper.fusion)} object tracks")
                    progress.update(task, completed=n, info=f"x{rtf:.1f} real time, {info}")
        except TruncatedLogError as exc:
            truncated = exc  # map what was salvaged, then say so
        progress.update(task, completed=n if total is None else total)
    return first_ns, last_ns, truncated


def _resume_summary(resume: Path, saved: dict, mapper) -> dict:
    """What summary.json records about the resumed session and its relocalisation."""
    import math

    import numpy as np

    reloc = mapper.relocalizer
    T = reloc.T_map_odom
    best = reloc.attempts[-1].best
    return {
        "resumed_from": str(resume), "sessions": int(saved.get("sessions", 1)) + 1,
        "keyframes_before": mapper.session_first_keyframe,
        "relocalization": {
            "T_map_odom": np.round(T, 6).tolist(), "x": float(T[0, 3]), "y": float(T[1, 3]),
            "yaw_deg": math.degrees(math.atan2(T[1, 0], T[0, 0])), "attempts": len(reloc.attempts),
            "fitness": best.fitness, "rmse_m": best.rmse, "in_free": best.in_free, "see_through": best.see_through,
            "reason": reloc.attempts[-1].reason,
            "method": reloc.matcher.cfg.method,
        },
    }
