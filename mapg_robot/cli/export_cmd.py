"""`mapg export ...`: a map folder out to other tools' formats."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Optional

import typer
from rich.markup import escape

from mapg_robot.cli.common import console, err_console

app = typer.Typer(help="Export a map folder for other tools (Foxglove).", no_args_is_help=True)


@app.command("foxglove")
def foxglove(
    map_dir: Annotated[Path, typer.Argument(help="A map folder written by `mapg map` (e.g. maps/default).",
                                            show_default=False)],
    out: Annotated[Optional[Path], typer.Option(
        "--out", "-o", help="MCAP file to write (default: MAP_DIR/scene.mcap).")] = None,
) -> None:
    """Write an MCAP of a map that Foxglove's 3D panel shows as is.

    Topics: /scene (foxglove_msgs/SceneUpdate: object boxes coloured by room, labels with
    confidence, front arrows, room outlines and names), /map (nav_msgs/OccupancyGrid),
    /trajectory (nav_msgs/Path), /tf (map -> base_link along the path), /tf_static.

    Open the file in Foxglove and add a 3D panel (fixed frame: map). The file is written
    atomically, so an interrupted export leaves the previous one intact.

    Examples:

      mapg export foxglove maps/default

      mapg export foxglove maps/intel --out out/intel_scene.mcap
    """
    from mapg_robot.viz.foxglove_export import export_map_folder

    res = export_map_folder(map_dir, out)
    for note in res.notes:
        err_console.print(f"[yellow]note:[/] {escape(str(note))}", highlight=False, soft_wrap=True, markup=True)
    topics = ", ".join(f"{t} x{n}" for t, n in res.messages.items())
    console.print(f"wrote {res.path}: {res.entities} scene entities; {topics}", highlight=False, soft_wrap=True)
