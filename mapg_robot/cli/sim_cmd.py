"""`mapg sim`: write a simulated apartment log (MCAP) and its ground truth, or (`--live`) run the
simulated robot on the Zenoh bus, driven by Twist on /cmd_vel."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Annotated, Optional

import typer
from rich.text import Text
from rich.markup import escape

from mapg_robot.cli.common import ConfigOpt, console, load


def default_out(seed: int, profile: str) -> Path:
    """Where a log goes without --out: the git-ignored cache/ directory."""
    return Path("cache") / "logs" / f"apartment_s{seed}_{profile}.mcap"


def sim(
    seed: Annotated[Optional[int], typer.Option("--seed", "-s", help="World and noise seed (default 7, or sim.seed of the config).", show_default=False)] = None,
    out: Annotated[Optional[Path], typer.Option("--out", "-o", help="Output .mcap (default cache/logs/apartment_s<seed>_<profile>.mcap).", show_default=False)] = None,
    profile: Annotated[Optional[str], typer.Option("--profile", "-p", help="Sensor profile: 'default' (modest rates, small log) or 'full' (every sensor at full rate, 3D lidar).", show_default=False)] = None,
    duration: Annotated[Optional[float], typer.Option("--duration", "-d", help="Seconds to simulate (default: the whole route, about 90 s; with --live: until Ctrl-C).", show_default=False)] = None,
    live: Annotated[bool, typer.Option("--live", help="Run the robot live on the Zenoh bus: Twist on /cmd_vel in, sensors and ground truth out.")] = False,
    start_pose: Annotated[Optional[str], typer.Option("--start-pose", help="With --live: start pose x,y,yaw in map (m, m, rad); default the world's start.", show_default=False)] = None,
    rate: Annotated[Optional[float], typer.Option("--rate", "-r", help="With --live: sim seconds per wall second (default 1, real time).", show_default=False)] = None,
    rgbd: Annotated[bool, typer.Option("--rgbd", help="With --live: also publish the head RGB-D images (costs CPU).")] = False,
    config: ConfigOpt = None,
) -> None:
    """Simulate the robot driving through a seeded apartment and record a ROS 2 MCAP log.

    Writes the log (2D scans, /odom, /tf, /tf_static, /clock, head RGB-D + CameraInfo, /detections, and with --profile full a 16-ring 3D lidar) and its ground truth next to it: <out>.gt.json (rooms, objects, trajectory), <out>.gt.pgm and <out>.gt.yaml (occupancy). Same seed and config give byte-identical files.

    With --live the robot instead waits in the apartment for geometry_msgs/Twist on robot.base.cmd_vel_topic (command latency, velocity/acceleration limits and the command timeout of the real base), collides with walls and furniture, and publishes the same sensors at the same rates over Zenoh (rmw_zenoh keys), plus its true pose on /mapg/sim/ground_truth and the world's ground truth on the queryable mapg/sim/scene_graph. It runs until Ctrl-C, SIGTERM or --duration, at nice sim.live.nice (-10) when permitted: it stands in for hardware with a computer of its own.

    Examples:

      mapg sim --seed 7 --out logs/my.mcap

      mapg sim --profile full    # -> cache/logs/apartment_s7_full.mcap

      mapg sim --seed 3 --duration 20 --out /tmp/short.mcap -c configs/ai_worker.yaml

      mapg sim --live -c configs/loopback.yaml --start-pose 1.0,4.7,0
    """
    if live:
        if out is not None:
            raise typer.BadParameter("it writes a log and cannot be combined with --live", param_hint="--out")
        _live(seed, profile, duration, start_pose, rate, rgbd, config)
        return
    if start_pose is not None or rate is not None or rgbd:
        raise typer.BadParameter("these options only apply with --live", param_hint="--start-pose/--rate/--rgbd")
    from rich.progress import BarColumn, Progress, TaskProgressColumn, TextColumn, TimeElapsedColumn
    from rich.table import Table

    from mapg_robot.sim.record import simulate

    app = load(config)
    cfg = _sim_config(app.sim, seed, profile, duration)
    path = Path(out) if out is not None else default_out(cfg.seed, cfg.profile)

    t_start = time.perf_counter()
    with Progress(TextColumn("[bold]simulating[/] {task.description}"), BarColumn(), TaskProgressColumn(),
                  TimeElapsedColumn(), console=console, transient=True) as bar:
        task = bar.add_task(f"seed {cfg.seed}, {cfg.profile} profile", total=1.0)
        res = simulate(cfg, app.robot, path, progress=lambda f: bar.update(task, completed=f))
    wall = time.perf_counter() - t_start

    table = Table(title=Text(str(res.mcap_path)))
    table.add_column("Topic")
    table.add_column("Messages", justify="right")
    for topic, n in res.topic_counts.items():
        table.add_row(topic, str(n))
    console.print(table)
    console.print(f"[bold]Messages:[/]  {res.messages}   [bold]Size:[/] {res.size_bytes / 1e6:.2f} MB   "
                  f"[bold]Duration:[/] {res.duration_s:.1f} s (simulated in {wall:.1f} s)", markup=True)
    console.print(f"[bold]World:[/]     {res.rooms} rooms, {res.objects} objects, route {res.route_length_m:.1f} m, "
                  f"odometry drift {res.odom_drift_m:.2f} m", markup=True)
    console.print(f"[bold]Ground truth:[/] {escape(str(res.gt_path))}  (occupancy {escape(res.pgm_path.name)})", markup=True)


def _sim_config(base, seed: int | None, profile: str | None, duration: float | None, live: dict | None = None):
    """The run's SimConfig: the config's `sim` section with the command-line overrides applied."""
    from pydantic import ValidationError

    from mapg_robot.config.sim import SIM_PROFILES, SimConfig
    from mapg_robot.errors import ConfigError

    if profile is not None and profile not in SIM_PROFILES:
        raise ConfigError(f"unknown sim profile '{profile}' (use one of: {', '.join(SIM_PROFILES)})")
    if duration is not None and not duration > 0:
        raise ConfigError(f"--duration must be a positive number of seconds (got {duration})")
    data = base.model_dump()
    data.update({k: v for k, v in (("seed", seed), ("profile", profile), ("duration_s", duration)) if v is not None})
    data["live"].update(live or {})
    try:
        return SimConfig.model_validate(data)
    except ValidationError as exc:
        err = exc.errors()[0]
        key = ".".join(str(p) for p in err["loc"])
        raise ConfigError(f"invalid sim setting '{key}': {err['msg'].lower()}") from None


def _live(seed: int | None, profile: str | None, duration: float | None, start_pose: str | None,
          rate: float | None, rgbd: bool, config: Path | None) -> None:
    """`mapg sim --live`: build the world, join the bus, run until Ctrl-C / SIGTERM / --duration."""
    import signal
    import threading

    from rich.live import Live

    from mapg_robot.bus.session import Bus
    from mapg_robot.cli.ground_cmd import parse_robot_pose
    from mapg_robot.errors import ConfigError, MapgError
    from mapg_robot.nodes.control_process import raise_priority
    from mapg_robot.sim.live import LiveSim

    try:
        pose = parse_robot_pose(start_pose)
    except MapgError:
        raise MapgError(f"--start-pose must be x,y,yaw in metres and radians (e.g. 1.0,4.7,0.0), got '{start_pose}'") from None
    if rate is not None and not 0 < rate <= 100:
        raise ConfigError(f"--rate must be a speed factor in (0, 100] (got {rate})")
    app = load(config)
    over = {k: v for k, v in (("rate", rate), ("start_pose", pose)) if v is not None}
    cfg = _sim_config(app.sim, seed, profile, duration, {**over, **({"rgbd": True} if rgbd else {})})
    # before the bus starts its threads (they inherit it): the stand-in for hardware that has its own CPU
    priority = raise_priority(0, cfg.live.nice)
    stop = threading.Event()

    def on_signal(signum, _frame) -> None:
        if signum == signal.SIGINT and stop.is_set():  # a second Ctrl-C: stop waiting for the loop
            raise KeyboardInterrupt
        stop.set()

    # Ctrl-C and SIGTERM end the loop at its next step (a KeyboardInterrupt raised wherever the main thread
    # happens to be, inside the bus or a lock, once left a sim that did not exit); a second Ctrl-C interrupts
    previous = {}
    if threading.current_thread() is threading.main_thread():
        previous = {sig: signal.signal(sig, on_signal) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        with Bus(app.bus) as bus:
            sim = LiveSim(cfg, app.robot, bus)
            console.print(f"[bold]live sim[/] seed {cfg.seed}, {cfg.profile} profile, rate {cfg.live.rate:g}, start "
                          f"({sim.start_pose[0]:.2f}, {sim.start_pose[1]:.2f}, {sim.start_pose[2]:.2f}), Twist on "
                          f"{app.robot.base.cmd_vel_topic}, domain {app.bus.domain_id}, {priority}; ground truth {escape(str(sim.gt_paths[0]))}", markup=True)
            with Live(_status_line(sim.status()), console=console, refresh_per_second=4, transient=True) as view:
                try:
                    final = sim.run(cfg.duration_s, stop.is_set, lambda st: view.update(_status_line(st)))
                except KeyboardInterrupt:
                    final = sim.status()
                    sim.close()
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    console.print(_status_line(final))
    console.print(f"[bold]CPU:[/] {100 * final.cpu_fraction:.0f}% of one core over {final.wall_s:.1f} s wall; "
                  f"dropped sensor samples {final.dropped}; messages {sum(final.published.values())}", markup=True)
    lat = ", ".join(f"{k} {v['mean_ms']:.0f}/{v['max_ms']:.0f}" for k, v in sorted(final.latency.items()))
    console.print(f"[bold]Stamp -> publish[/] (sim ms, mean/max; a scan waits for its revolution): {lat}", markup=True)


def _status_line(st) -> str:
    age = "-" if st.last_cmd_age_s is None else f"{st.last_cmd_age_s:.2f} s"
    x, y, yaw = st.pose
    return (f"t {st.sim_time_s:7.1f} s  pose ({x:6.2f}, {y:6.2f}, {yaw:5.2f})  speed {st.speed:4.2f} m/s  "
            f"wz {st.velocity[2]:5.2f} rad/s  last cmd {age} ago ({st.commands})  collisions {st.collisions}"
            + ("  [red]in contact[/]" if st.in_contact else ""))
