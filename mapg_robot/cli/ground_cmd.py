"""`mapg ground`: a command + a map -> a goal the robot can drive to, or a question (MAPG pipeline).

Exit codes (a stable contract): 0 grounded, 2 a clarification is needed (the question is printed,
and is the "clarification" of --json), 1 an error (no map, unreadable map, unparseable command,
malformed --robot-pose, invalid config), as one sentence on stderr.
"""

from __future__ import annotations

import contextlib
import gc
import json
import math
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Optional

import typer
from rich.markup import escape

from mapg_robot.cli.common import ConfigOpt, console, err_console
from mapg_robot.errors import MapgError

if TYPE_CHECKING:
    from mapg_robot.grounding.result import GroundingResult

JSON_KEYS = ("clauses", "anchor", "goal_xyz", "nav_pose", "nav_reason", "waypoints", "frame", "selected_objects",
             "clarification", "ledger")


def parse_robot_pose(text: str | None) -> tuple[float, float, float] | None:
    """"x,y,yaw" (metres, radians; yaw optional) -> a tuple; MapgError with one sentence otherwise."""
    if text is None:
        return None
    parts = [p.strip() for p in text.replace(";", ",").split(",")]
    try:
        vals = [float(p) for p in parts]
    except ValueError:
        vals = []
    if len(vals) not in (2, 3) or not all(math.isfinite(v) for v in vals):
        raise MapgError(f"--robot-pose must be x,y,yaw in metres and radians (e.g. 4.0,7.5,0.0), got '{text}'")
    return (vals[0], vals[1], vals[2] if len(vals) == 3 else 0.0)


def _error_json(text: str, msg: str) -> dict:
    out = {"query": text, "type": None, "status": "error", "error": msg}
    out.update({k: None for k in JSON_KEYS})
    out.update({"waypoints": [], "selected_objects": [], "clauses": [], "options": [],
                "ledger": {"query": text, "error": msg}})
    return out


def _summary(res: "GroundingResult", src_line: str) -> None:

    from mapg_robot.cli.parse_cmd import _referent

    led = res.ledger.sections
    parse = led.get("parse", {})
    console.print(f"[bold]{escape(res.query)}[/]  ({res.type.replace('_', '-')}, parser: {parse.get('backend')})",
                  highlight=False, markup=True)
    console.print(f"map: {escape(src_line)}", highlight=False)
    spatial = {c["index"]: c for c in (led.get("spatial") or {}).get("clauses", [])}
    for i, c in enumerate(res.clauses):
        dist = f", {c.distance_m:g} m" + (" (about)" if c.hedged else "") if c.distance_m is not None else ""
        rep = spatial.get(i)
        frame = f", frame {rep['frame']} ({rep['frame_reason']})" if rep and rep.get("frame") else ""
        a2 = f" and {_referent(c.anchor2)}" if c.anchor2 else ""
        console.print(f"  understood: {c.predicate} {escape(_referent(c.anchor))}{escape(a2)}{dist}{escape(frame)}",
                      highlight=False)
    a = res.anchor
    if a is not None and a.id is not None:
        b = res.beliefs.get("clauses[0].anchor")
        why = ""
        if b is not None and a.id in b.breakdown:
            s = b.breakdown[a.id]
            why = f"; label {s.tier} {s.label:.2f}, attributes {s.attributes:.2f}, relations {s.relations:.2f}"
        alts = ", ".join(f"{i} {p:.2f}" for i, p in a.belief[1:3])
        console.print(f"  anchor: {a.id} ({a.label}) p={dict(a.belief).get(a.id, 0.0):.2f}{why}"
                      + (f"; others: {alts}" if alts else ""), highlight=False)
    g, n = res.goal_xyz, res.nav_pose
    if res.status != "grounded":
        console.print(f"[bold yellow]? {escape(res.clarification or '')}[/]", highlight=False, markup=True)
        if g is not None:
            console.print(f"  goal: ({g[0]:.2f}, {g[1]:.2f}, {g[2]:.2f}) m in map", highlight=False)
        from mapg_robot.grounding.options import option_words

        for k, o in enumerate(res.options, 1):
            console.print(f"  {k}. {escape(option_words(o))}", highlight=False)
        return
    console.print(f"  goal: ({g[0]:.2f}, {g[1]:.2f}, {g[2]:.2f}) m in map", highlight=False)
    if n is None and res.nav_reason:
        console.print(f"  [yellow]no nav pose:[/] {escape(res.nav_reason)}", highlight=False, markup=True)
    nav = res.nav
    if n is not None and nav is not None:
        state = "reachable" if nav.reachable else "NOT reachable"
        console.print(f"  [bold green]go to[/] x={n[0]:.2f} y={n[1]:.2f} facing {math.degrees(n[2]):.0f}° "
                      f"({state}, {nav.distance_to_goal:.2f} m from the goal)", highlight=False, markup=True)
    if res.selected_objects:
        console.print("  answer: " + ", ".join(f"{k}. {o.id} ({o.label}) {o.score:.2f}"
                                               for k, o in enumerate(res.selected_objects, 1)), highlight=False)
    wp = "; ".join(f"({w[0]:.2f}, {w[1]:.2f}) {w[3]:.2f}" for w in res.waypoints)
    console.print(f"  top-{len(res.waypoints)} waypoints: {wp}", highlight=False)
    for r in res.ledger.retries:
        console.print(f"  retry {r.kind}: {escape(r.reason)} -> {escape(r.outcome)}", highlight=False)
    for w in res.warnings:
        console.print(f"  [yellow]warning:[/] {escape(w)}", highlight=False, markup=True)
    t = res.ledger.timings_ms
    console.print("  timings: " + ", ".join(f"{k} {v:.1f} ms" for k, v in t.items()), highlight=False)


def ground(
    text: Annotated[Optional[str], typer.Argument(help="The command or question, quoted.")] = None,
    map_path: Annotated[Optional[Path], typer.Option(
        "--map", "-m", help="Map folder from 'mapg map', scene-graph JSON, Hydra JSON or simulator GT JSON.")] = None,
    robot_pose: Annotated[Optional[str], typer.Option(
        "--robot-pose", help="Robot pose in map: x,y,yaw (m, m, rad); sets the viewer of 'left of'.")] = None,
    json_out: Annotated[bool, typer.Option("--json", help="Print the result as JSON (the stable schema).")] = False,
    plot: Annotated[Optional[Path], typer.Option(
        "--plot", help="Write the paper's Fig. 3 panels (belief, metric, spatial, composed) to this PNG.")] = None,
    config: ConfigOpt = None,
) -> None:
    """Ground a metric-semantic command in a map: the goal, a reachable base pose, or a question.

    Exit code 0: grounded; 2: a clarification is needed; 1: error.

    Examples:

      mapg ground --map logs/default.gt.json "go two meters to the right of the fridge" --robot-pose 4,7.5,0

      mapg ground --map maps/default "what object is about 2 meters in front of the bed?" --json

      mapg ground --map tests/data/hydra/apartment_yup.json "go to the fridge" --plot out.png
    """
    try:
        with _no_cyclic_gc():
            code = _run(text, map_path, robot_pose, json_out, plot, config)
    except MapgError as exc:
        if json_out:
            typer.echo(json.dumps(_error_json(text or "", str(exc)), ensure_ascii=False))
        err_console.print(f"[bold red]error:[/] {escape(str(exc))}", highlight=False, soft_wrap=True, markup=True)
        raise typer.Exit(1) from None
    if code:
        raise typer.Exit(code)


@contextlib.contextmanager
def _no_cyclic_gc() -> Iterator[None]:
    """The cyclic garbage collector off while one command is grounded, and as it was afterwards.

    A cold `mapg ground` allocates its imports' and the map's objects in one go, and the collector,
    run every 700 allocations, walked that growing heap for 45-95 ms of the ≈ 0.45 s after the
    command line is parsed (measured with gc.callbacks). Reference counting still frees what is
    not in a cycle; the few cycles left wait for the collector once it is enabled again (or exit)."""
    was = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was:
            gc.enable()


def grounding_config(config: Path | None):
    """`load_grounding_config(config)`. Without a config file or MAPG_<SECTION>__* overrides that is
    the defaults with the robot's default footprint, built here without importing and validating the
    whole AppConfig (every subsystem's settings: ≈ 0.15 s of a cold `mapg ground`)."""
    import os

    if config is None and not any(k.startswith("MAPG_") and "__" in k for k in os.environ):
        from mapg_robot.config.grounding import GroundingConfig
        from mapg_robot.config.robot import RobotConfig

        return GroundingConfig.from_sections({}, RobotConfig().base.footprint_radius)
    from mapg_robot.config.grounding import load_grounding_config

    return load_grounding_config(config)


def _run(text: str | None, map_path: Path | None, robot_pose: str | None, json_out: bool, plot: Path | None,
         config: Path | None) -> int:
    from mapg_robot.grounding.ledger import Ledger
    from mapg_robot.grounding.pipeline import Grounder
    from mapg_robot.grounding.sources import describe, load_source

    if text is None or not text.strip():
        raise MapgError("no command given: mapg ground --map PATH \"go 2 m to the right of the fridge\"")
    if map_path is None:
        raise MapgError("no map given: pass --map PATH (a map folder, scene-graph JSON, Hydra JSON or "
                        "simulator GT JSON)")
    pose = parse_robot_pose(robot_pose)
    if plot is not None and not plot.parent.is_dir():
        raise MapgError(f"cannot write the plot {plot}: folder {plot.parent} does not exist")
    cfg = grounding_config(config)
    ledger = Ledger(text)
    with ledger.stage("load_map"):
        src = load_source(map_path, cfg)
    ledger.set("source", src.to_json())
    res = Grounder(cfg, density_on_question=plot is not None).ground(text, src.graph, src.freespace, pose, ledger)
    if plot is not None:
        from mapg_robot.viz.grounding_plot import render_grounding_png

        try:
            render_grounding_png(plot, res, src.graph, src.freespace)
        except OSError as e:
            raise MapgError(f"cannot write the plot {plot}: {e.strerror or e}") from None
    if json_out:
        typer.echo(json.dumps(res.to_json(), ensure_ascii=False))
    else:
        _summary(res, describe(src))
        if plot is not None:
            console.print(f"  plot: {plot}", highlight=False)
    return res.exit_code
