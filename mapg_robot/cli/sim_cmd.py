"""`mapg sim`: write a simulated apartment log (MCAP) and its ground truth."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Annotated, Optional

import typer

from mapg_robot.cli.common import ConfigOpt, console, load


def default_out(seed: int, profile: str) -> Path:
    """Where a log goes without --out: the git-ignored cache/ directory."""
    return Path("cache") / "logs" / f"apartment_s{seed}_{profile}.mcap"


def sim(
    seed: Annotated[Optional[int], typer.Option("--seed", "-s", help="World and noise seed (default 7, or sim.seed of the config).", show_default=False)] = None,
    out: Annotated[Optional[Path], typer.Option("--out", "-o", help="Output .mcap (default cache/logs/apartment_s<seed>_<profile>.mcap).", show_default=False)] = None,
    profile: Annotated[Optional[str], typer.Option("--profile", "-p", help="Sensor profile: 'default' (modest rates, small log) or 'full' (every sensor at full rate, 3D lidar).", show_default=False)] = None,
    duration: Annotated[Optional[float], typer.Option("--duration", "-d", help="Seconds to simulate (default: the whole route, about 90 s).", show_default=False)] = None,
    config: ConfigOpt = None,
) -> None:
    """Simulate the robot driving through a seeded apartment and record a ROS 2 MCAP log.

    Writes the log (2D scans, /odom, /tf, /tf_static, /clock, head RGB-D + CameraInfo, /detections, and with --profile full a 16-ring 3D lidar) and its ground truth next to it: <out>.gt.json (rooms, objects, trajectory), <out>.gt.pgm and <out>.gt.yaml (occupancy). Same seed and config give byte-identical files.

    Examples:

      mapg sim --seed 7 --out logs/my.mcap

      mapg sim --profile full    # -> cache/logs/apartment_s7_full.mcap

      mapg sim --seed 3 --duration 20 --out /tmp/short.mcap -c configs/ai_worker.yaml
    """
    from pydantic import ValidationError
    from rich.progress import BarColumn, Progress, TaskProgressColumn, TextColumn, TimeElapsedColumn
    from rich.table import Table

    from mapg_robot.config.sim import SIM_PROFILES, SimConfig
    from mapg_robot.errors import ConfigError
    from mapg_robot.sim.record import simulate

    app = load(config)
    if profile is not None and profile not in SIM_PROFILES:
        raise ConfigError(f"unknown sim profile '{profile}' (use one of: {', '.join(SIM_PROFILES)})")
    if duration is not None and not duration > 0:
        raise ConfigError(f"--duration must be a positive number of seconds (got {duration})")
    data = app.sim.model_dump()
    data.update({k: v for k, v in (("seed", seed), ("profile", profile), ("duration_s", duration)) if v is not None})
    try:
        cfg = SimConfig.model_validate(data)
    except ValidationError as exc:
        err = exc.errors()[0]
        key = ".".join(str(p) for p in err["loc"])
        raise ConfigError(f"invalid sim setting '{key}': {err['msg'].lower()}") from None
    path = Path(out) if out is not None else default_out(cfg.seed, cfg.profile)

    t_start = time.perf_counter()
    with Progress(TextColumn("[bold]simulating[/] {task.description}"), BarColumn(), TaskProgressColumn(),
                  TimeElapsedColumn(), console=console, transient=True) as bar:
        task = bar.add_task(f"seed {cfg.seed}, {cfg.profile} profile", total=1.0)
        res = simulate(cfg, app.robot, path, progress=lambda f: bar.update(task, completed=f))
    wall = time.perf_counter() - t_start

    table = Table(title=f"{res.mcap_path}")
    table.add_column("Topic")
    table.add_column("Messages", justify="right")
    for topic, n in res.topic_counts.items():
        table.add_row(topic, str(n))
    console.print(table)
    console.print(f"[bold]Messages:[/]  {res.messages}   [bold]Size:[/] {res.size_bytes / 1e6:.2f} MB   "
                  f"[bold]Duration:[/] {res.duration_s:.1f} s (simulated in {wall:.1f} s)")
    console.print(f"[bold]World:[/]     {res.rooms} rooms, {res.objects} objects, route {res.route_length_m:.1f} m, "
                  f"odometry drift {res.odom_drift_m:.2f} m")
    console.print(f"[bold]Ground truth:[/] {res.gt_path}  (occupancy {res.pgm_path.name})")
