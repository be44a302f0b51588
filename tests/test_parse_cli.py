"""`mapg parse`: rich clauses or exactly ParsedQuery.to_json(); a ParseError (exit 1 via main) otherwise."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest
import typer
from typer.testing import CliRunner

from mapg_robot.cli.parse_cmd import orchestrator_config, parse
from mapg_robot.errors import ConfigError
from mapg_robot.grounding.orchestrator import Orchestrator, ParseError
from tests.conftest import REPO

app = typer.Typer()
app.command()(parse)
runner = CliRunner()


def test_json_is_exactly_to_json() -> None:
    text = "where is 1 m to the right of the trash can close to the bicycle?"
    r = runner.invoke(app, [text, "--json"])
    assert r.exit_code == 0, r.output
    assert json.loads(r.stdout) == Orchestrator().parse(text).to_json()


def test_table_output() -> None:
    r = runner.invoke(app, ["place the cup near the sink and to the left of the microwave"])
    assert r.exit_code == 0, r.output
    for word in ("near", "left_of", "sink", "microwave", "object_to_world", "embedded", "theme: cup"):
        assert word in r.stdout
    r = runner.invoke(app, ["go 1 m left of the bar stool on the right"])
    assert "bar stool [right_of viewer]" in r.stdout


def test_parse_error_propagates_as_mapg_error() -> None:
    with pytest.raises(ParseError, match="did you mean"):
        app(["go to its left"], standalone_mode=False)


def test_config_section_from_yaml(tmp_path) -> None:
    cfg = tmp_path / "o.yaml"
    cfg.write_text("orchestrator:\n  backend: llm\n  llm:\n    base_url: http://127.0.0.1:9/v1\n"
                   "    model: m\n    timeout_s: 0.5\n")
    assert orchestrator_config(cfg).backend == "llm"
    r = runner.invoke(app, ["go 2 m north of the bed", "-c", str(cfg)])
    assert r.exit_code == 0, r.output
    assert "LLM not used" in r.stdout and "north_of" in r.stdout
    bad = tmp_path / "bad.yaml"
    bad.write_text("orchestrator:\n  llm:\n    timeout_s: -1\n")
    with pytest.raises(ConfigError, match="timeout_s"):
        orchestrator_config(bad)


def _mapg(*args: str) -> subprocess.CompletedProcess:
    """`mapg parse ...` through cli.main.main(), registering the command if cli/main.py does not yet."""
    code = ("import sys; from mapg_robot.cli import main as m; from mapg_robot.cli.parse_cmd import parse\n"
            "if 'parse' not in {c.name for c in m.app.registered_commands}: m.app.command('parse')(parse)\n"
            f"sys.argv = ['mapg', 'parse', *{list(args)!r}]; m.main()")
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=REPO, timeout=120)


def test_main_exit_codes_and_one_sentence() -> None:
    p = _mapg("go 2 m right of the fridge", "--json")
    assert p.returncode == 0, p.stderr
    assert json.loads(p.stdout) == Orchestrator().parse("go 2 m right of the fridge").to_json()
    p = _mapg("go to its left")
    assert p.returncode == 1 and "Traceback" not in p.stderr + p.stdout
    lines = [ln for ln in p.stderr.strip().splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("error:") and "did you mean" in lines[0], p.stderr


def test_mapg_parse_if_registered() -> None:
    from mapg_robot.cli.main import app as mapg

    if "parse" not in {c.name for c in mapg.registered_commands}:
        pytest.skip("`mapg parse` is not registered in cli/main.py yet")
    p = subprocess.run([sys.executable, "-m", "mapg_robot", "parse", "go 2 m right of the fridge", "--json"],
                       capture_output=True, text=True, cwd=REPO, timeout=120)
    assert p.returncode == 0, p.stderr
    assert json.loads(p.stdout)["clauses"][0]["predicate"] == "right_of"
    p = subprocess.run([sys.executable, "-m", "mapg_robot", "parse", "go to its left"],
                       capture_output=True, text=True, cwd=REPO, timeout=120)
    assert p.returncode == 1 and "Traceback" not in p.stderr
    assert p.stderr.strip().startswith("error:") and "did you mean" in p.stderr
