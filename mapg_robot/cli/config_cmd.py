"""`mapg config ...`: show and validate the resolved configuration."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Optional

import typer

from mapg_robot.cli.common import ConfigOpt, RobotOpt, console, load

Nav2Opt = Annotated[Optional[Path], typer.Option(
    "--nav2", help="A Nav2 params file (navigation.yaml) to compare footprint, inflation, limits and frames "
                   "with (default: nav2.navigation_yaml); each difference is one line, not an error.")]

app = typer.Typer(help="Show or check the resolved configuration.", no_args_is_help=True)


@app.command("dump")
def dump(config: ConfigOpt = None, robot: RobotOpt = None) -> None:
    """Print the resolved config (defaults <- YAML <- MAPG_* environment <- --robot) as YAML.

    Examples:

      mapg config dump

      mapg config dump --config configs/ai_worker.yaml --robot 192.168.1.10

      MAPG_BUS__DOMAIN_ID=42 mapg config dump -c configs/ai_worker.yaml
    """
    from mapg_robot.config.app import dump_config

    console.print(dump_config(load(config, robot)), end="", highlight=False, markup=False)


@app.command("check")
def check(config: ConfigOpt = None, robot: RobotOpt = None, nav2: Nav2Opt = None) -> None:
    """Validate a config and the robot's calibration; exit 1 with the offending key if invalid.

    With --nav2 (or nav2.navigation_yaml) also say, one sentence each, where our footprint, limits and
    frames differ from a Nav2 params file.

    Examples:

      mapg config check --config configs/ai_worker.yaml

      mapg config check -c configs/ai_worker.yaml --nav2 ../shared/data/ai_worker/ffw_navigation/config/navigation.yaml
    """
    from mapg_robot.calibration import load_calibration

    cfg = load(config, robot)
    cal = load_calibration(cfg.robot.id)
    frames = [l.frame_id for l in cfg.robot.lidars_2d]
    if cfg.robot.lidar_3d is not None:
        frames.append(cfg.robot.lidar_3d.frame_id)
    if cfg.robot.camera is not None:
        frames.append(cfg.robot.camera.frame_id)
    for frame in frames:
        cal.T(cfg.robot.frames.base, frame)
    from mapg_robot.cli.calibration_cmd import check_against_urdf
    from mapg_robot.errors import CalibrationError

    wrong, urdf = check_against_urdf(cal)  # the constant extrinsics against the robot's URDF
    if wrong:
        raise CalibrationError("; ".join(wrong) + f" (regenerate with `mapg calibration from-urdf {urdf}`)")
    from mapg_robot.bus.zsecurity import security_settings

    security_settings(cfg.bus, secrets=False)  # bus.security's certificates and password files (the router to
    # connect to may still come from --robot at run time, so a client config without one is not an error here)
    nav2_file = nav2 or cfg.nav2.navigation_yaml
    if nav2_file:
        from mapg_robot.nav2.params import compare, load_nav2_params

        diffs = compare(cfg, load_nav2_params(nav2_file))
        for line in diffs:
            console.print(f"nav2: {line}", highlight=False, markup=False, soft_wrap=True)
        if not diffs:
            console.print(f"nav2: footprint, limits and frames agree with {nav2_file}", highlight=False, markup=False)
    console.print(f"config ok: robot '{cfg.robot.id}', domain {cfg.bus.domain_id}, "
                  f"{len(frames)} sensor frames calibrated, bus security '{cfg.bus.security.profile}'", markup=False)


@app.command("from-nav2")
def from_nav2(path: Annotated[Path, typer.Argument(help="Nav2 params file (navigation.yaml)")],
              config: ConfigOpt = None) -> None:
    """Print robot.base (footprint radius, velocity and acceleration limits) read from a Nav2 params file,
    as YAML to merge into a config; jerk stays ours (Nav2 has none).

    Example:

      mapg config from-nav2 ../shared/data/ai_worker/ffw_navigation/config/navigation.yaml
    """
    from mapg_robot.nav2.params import load_nav2_params, overlay_yaml

    console.print(overlay_yaml(load_nav2_params(path), load(config)), end="", highlight=False, markup=False)
