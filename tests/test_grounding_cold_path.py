"""A cold `mapg ground` on a map folder: its map.yaml is read without mapping.occupancy (ray casting,
depth layer, pydantic OccupancyConfig), and the cyclic garbage collector is off while the command
is grounded and on again afterwards (also when the command fails)."""

from __future__ import annotations

import gc
import json
import subprocess
import sys

from typer.testing import CliRunner

import mapg_robot.cli.ground_cmd as ground_cmd
from tests.conftest import REPO
from tests.test_ground_pipeline_sources import _map_folder


def test_a_map_folder_is_read_without_the_occupancy_mapper(tmp_path):
    d = _map_folder(tmp_path)
    code = ("import sys, json; from mapg_robot.grounding.sources import load_source\n"
            f"src = load_source({str(d)!r})\n"
            "print(json.dumps([src.kind, src.freespace.source, 'mapg_robot.mapping.occupancy' in sys.modules]))")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=REPO, timeout=120)
    assert p.returncode == 0, p.stderr
    kind, source, imported = json.loads(p.stdout)
    assert kind == "map_folder" and source.endswith("map.yaml")
    assert not imported


def _app():
    import typer

    app = typer.Typer()
    app.command("ground")(ground_cmd.ground)
    app.command("other")(lambda: None)  # two commands: `ground` is a subcommand, as in mapg
    return app


def test_the_collector_is_off_while_grounding_and_on_again(tmp_path, monkeypatch):
    d = _map_folder(tmp_path)
    seen = []
    orig = ground_cmd._run

    def run(*a):
        seen.append(gc.isenabled())
        return orig(*a)

    monkeypatch.setattr(ground_cmd, "_run", run)
    assert gc.isenabled()
    r = CliRunner().invoke(_app(), ["ground", "--map", str(d), "go to the fridge", "--json"])
    assert r.exit_code == 0, r.output
    assert json.loads(r.stdout)["status"] == "grounded"
    assert seen == [False] and gc.isenabled()
    r = CliRunner().invoke(_app(), ["ground", "--map", str(tmp_path / "missing"), "go to the fridge"])
    assert r.exit_code == 1 and seen == [False, False] and gc.isenabled()
