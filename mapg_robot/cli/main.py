"""The `mapg` command line. Commands are thin: load a config, call the library, print.

Heavy libraries (zenoh, open3d, ...) are imported inside the commands, so `mapg --help`
stays instant. Library errors (MapgError) become one sentence on stderr and exit code 1.
"""

from __future__ import annotations

import os
import sys

# OpenMP threads (Open3D's) sleep between parallel regions instead of spinning, unless the caller says
# otherwise. Spinning, the mapping worker's threads took the cores from the same process's publishing
# threads on a loaded host: the pose and map -> odom left 0.15-1.2 s apart and the robot stopped for stale
# localisation (traced on the live edge, bench/deploy_probe.py `gaps`). Read when libgomp loads, so here,
# before any command imports it.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

import typer

from mapg_robot import __version__
from mapg_robot.cli import bench_cmd, config_cmd, console_cmd, convert_cmd, demo_cmd, eval_cmd, export_cmd, ground_cmd, log_cmds, map_cmd, node_cmd, parse_cmd, run_cmd, sim_cmd
from mapg_robot.cli.common import configure_logging, debug, err_console

app = typer.Typer(
    name="mapg",
    help="mapg-robot: metric-semantic commands to robot motion over Zenoh.\n\n"
    "Examples:\n\n"
    "  mapg sim --seed 7 --out logs/my.mcap\n\n"
    "  mapg parse \"go two meters to the right of the fridge\" --json\n\n"
    "  mapg ground --map logs/default.gt.json \"go two meters to the right of the fridge\" --robot-pose 1,4.7,0\n\n"
    "  mapg map logs/default.mcap --out maps/default\n\n"
    "  mapg info logs/default.mcap\n\n"
    "  mapg convert ../shared/data/radish/intel.clf.bz2 cache/logs/intel.mcap\n\n"
    "  mapg replay logs/default.mcap --rate 2 --config configs/ai_worker.yaml\n\n"
    "  mapg config dump --config configs/ai_worker.yaml",
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    add_completion=False,
    context_settings={"help_option_names": ["-h", "--help"]},
)
app.command("sim")(sim_cmd.sim)
app.command("info")(log_cmds.info)
app.command("replay")(log_cmds.replay)
app.command("record")(__import__("mapg_robot.cli.record_cmd", fromlist=["record"]).record)
app.command("monitor")(log_cmds.monitor)
app.command("foxglove")(__import__("mapg_robot.cli.foxglove_cmd", fromlist=["foxglove"]).foxglove)
app.command("convert")(convert_cmd.convert)
app.command("eval-traj")(eval_cmd.eval_traj)
app.command("parse")(parse_cmd.parse)
app.command("map")(map_cmd.map_log)
app.command("ground")(ground_cmd.ground)
app.command("demo")(demo_cmd.demo)
app.command("run")(run_cmd.run)
app.command("console")(console_cmd.console_cmd)
app.add_typer(config_cmd.app, name="config")
app.add_typer(__import__("mapg_robot.cli.calibration_cmd", fromlist=["app"]).app, name="calibration")
app.add_typer(bench_cmd.app, name="bench")
app.add_typer(node_cmd.app, name="node")
app.add_typer(export_cmd.app, name="export")
app.add_typer(__import__("mapg_robot.cli.bus_cmd", fromlist=["app"]).app, name="bus")


@app.callback(invoke_without_command=True)
def _root(version: bool = typer.Option(False, "--version", help="Print the version and exit.")) -> None:
    if version:
        typer.echo(f"mapg-robot {__version__}")
        raise typer.Exit(0)


def main() -> None:
    """Console-script entry point.

    Exit codes: 0 ok, 1 bad input or a failed operation (one sentence on stderr), 2 usage
    error (click's convention: unknown option, missing argument), 3 internal error.
    """
    from mapg_robot.errors import MapgError

    configure_logging()
    try:
        app()  # standalone mode: click handles --help, usage errors and Ctrl-C itself
    except MapgError as exc:
        _print_error("error: ", str(exc))
        sys.exit(1)
    except OSError as exc:  # a path the system refuses (name too long, permission, not a directory): bad input
        where = f": {exc.filename}" if exc.filename else ""
        _print_error("error: ", f"{exc.strerror or exc.__class__.__name__}{where}")
        sys.exit(1)
    except Exception as exc:  # a bug: still one sentence, the traceback only on request
        if debug():
            raise
        _print_error("internal error: ", f"{exc.__class__.__name__}: {exc} (set MAPG_DEBUG=1 for the traceback)")
        sys.exit(3)


def _print_error(prefix: str, text: str) -> None:
    """The message verbatim: user text in it (paths, commands, file lines) is neither rich markup
    ('[x]' in a path) nor emoji codes (':x:' in a passwd line)."""
    from rich.text import Text

    err_console.print(Text.assemble((prefix, "bold red"), text), highlight=False, soft_wrap=True, emoji=False)
