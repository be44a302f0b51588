"""`mapg parse`: command text -> Spatial Description Clauses (the Orchestrator)."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

from mapg_robot.cli.common import ConfigOpt, console

if TYPE_CHECKING:
    from mapg_robot.config.orchestrator import OrchestratorConfig
    from mapg_robot.grounding.clauses import Referent


def orchestrator_config(path: Path | None) -> "OrchestratorConfig":
    """The `orchestrator` section of the app config (YAML <- MAPG_ORCHESTRATOR__* environment)."""
    from mapg_robot.config.app import AppConfig, load_config

    if "orchestrator" in AppConfig.model_fields:
        return load_config(path).orchestrator  # type: ignore[attr-defined]
    # The app config does not carry the section yet: read it from the YAML and the environment alone.
    import os

    import yaml
    from pydantic import ValidationError

    from mapg_robot.config.app import _deep_merge, _explain, env_overrides
    from mapg_robot.config.orchestrator import OrchestratorConfig
    from mapg_robot.errors import ConfigError

    data: dict = {}
    if path is not None:
        if not Path(path).is_file():
            raise ConfigError(f"config file {path} does not exist")
        try:
            loaded = yaml.safe_load(Path(path).read_text()) or {}
        except yaml.YAMLError:
            raise ConfigError(f"config file {path} is not valid YAML") from None
        if not isinstance(loaded, dict):
            raise ConfigError(f"config file {path} must hold a mapping of sections (robot, bus, ...)")
        data = loaded.get("orchestrator") or {}
    data = _deep_merge(data, env_overrides(os.environ).get("orchestrator", {}))
    try:
        return OrchestratorConfig.model_validate(data)
    except ValidationError as exc:
        msg = _explain(exc, f" in {path}" if path else "")
        raise ConfigError(msg.replace("invalid config: '", "invalid config: 'orchestrator.", 1)) from None


def _referent(r: "Referent") -> str:
    s = r.head
    if r.attributes:
        s = f"{' '.join(r.attributes)} {s}"
    for rel in r.relations:
        s += f" [{rel.predicate} {_referent(rel.anchor)}]"
    return s


def parse(
    text: Annotated[str, typer.Argument(help="The command or question, quoted.")],
    json_out: Annotated[bool, typer.Option("--json", help="Print the clauses as JSON (the stable schema).")] = False,
    config: ConfigOpt = None,
) -> None:
    """Turn a command or question into Spatial Description Clauses (predicate, anchor, metric, frame).

    Examples:

      mapg parse "go two meters to the right of the fridge"

      mapg parse "where is 1 m to the right of the trash can close to the bicycle?" --json

      mapg parse "place the cup near the sink and to the left of the microwave"
    """
    import json

    from rich.markup import escape
    from rich.table import Table

    from mapg_robot.grounding.orchestrator import Orchestrator

    res = Orchestrator(orchestrator_config(config)).parse_detailed(text)
    q = res.query
    if json_out:
        typer.echo(json.dumps(q.to_json(), indent=2, ensure_ascii=False))
        return
    backend = q.backend + (f" (LLM not used: {res.fallback_reason})" if res.fallback_reason else "")
    extra = f"   target: {_referent(res.target)}" if res.target else ""
    extra += f"   theme: {_referent(res.theme)}" if res.theme else ""
    console.print(f"[bold]{escape(q.query)}[/]\ntype: {q.type}   backend: {escape(backend)}{escape(extra)}",
                  highlight=False, markup=True)
    table = Table()
    for c in ("#", "predicate", "anchor", "anchor2", "distance (m)", "frame", "hedged"):
        table.add_column(c, justify="right" if c in ("#", "distance (m)") else "left")
    for k, c in enumerate(q.clauses, 1):
        table.add_row(str(k), c.predicate, escape(_referent(c.anchor)), escape(_referent(c.anchor2)) if c.anchor2 else "-",
                      "-" if c.distance_m is None else f"{c.distance_m:.4g}", c.frame, "yes" if c.hedged else "no")
    console.print(table)
