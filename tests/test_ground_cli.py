"""`mapg ground`: the stable JSON, exit codes 0 / 2 / 1, the rich summary, the Fig. 3 plot."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
import typer
from typer.testing import CliRunner

from mapg_robot.cli.ground_cmd import ground, parse_robot_pose
from mapg_robot.errors import MapgError
from tests.conftest import REPO

GT = str(REPO / "logs" / "default.gt.json")
HYDRA = str(REPO / "tests" / "data" / "hydra" / "apartment_yup.json")
KEYS = {"clauses", "anchor", "goal_xyz", "nav_pose", "waypoints", "frame", "selected_objects", "clarification",
        "ledger"}

app = typer.Typer()
app.command()(ground)
runner = CliRunner()


def run(*args: str):
    return runner.invoke(app, list(args))


def test_json_contract_grounded() -> None:
    r = run("--map", GT, "go two meters to the right of the fridge", "--robot-pose", "4,7.5,0", "--json")
    assert r.exit_code == 0, r.output
    d = json.loads(r.stdout)
    assert KEYS <= set(d)
    assert set(d["anchor"]) >= {"id", "label", "belief"} and d["anchor"]["id"] == "fridge_1"
    assert all(isinstance(p, list) and len(p) == 2 and isinstance(p[0], str) for p in d["anchor"]["belief"])
    assert len(d["goal_xyz"]) == 3 and len(d["nav_pose"]) == 3
    assert len(d["waypoints"]) == 5 and all(len(w) == 4 for w in d["waypoints"])
    assert d["frame"] == "relative" and d["clarification"] is None and d["selected_objects"] == []
    assert d["clauses"][0]["predicate"] == "right_of" and d["clauses"][0]["distance_m"] == 2.0
    assert d["status"] == "grounded" and d["type"] == "object_to_world"
    assert {"parse", "beliefs", "spatial", "checks", "timings_ms", "source"} <= set(d["ledger"])


def test_json_object_to_object() -> None:
    r = run("--map", GT, "what object is about 2 meters in front of the bed?", "--json")
    assert r.exit_code == 0, r.output
    d = json.loads(r.stdout)
    objs = d["selected_objects"]
    assert len(objs) == 2 and set(objs[0]) == {"id", "label", "center", "score"} and len(objs[0]["center"]) == 3
    assert objs[0]["id"] == "door_2" and d["type"] == "object_to_object"


def test_clarification_exit_2() -> None:
    r = run("--map", GT, "go to the chair", "--json")
    assert r.exit_code == 2, r.output
    d = json.loads(r.stdout)
    assert KEYS <= set(d) and d["status"] == "clarification"
    assert d["clarification"].startswith("There are 4 chairs") and d["goal_xyz"] is None and d["nav_pose"] is None
    r = run("--map", GT, "go near the piano")
    assert r.exit_code == 2 and "There is no piano in the map" in r.stdout


def test_errors_exit_1_with_one_sentence() -> None:
    for args, words in ((["--map", GT, "blorp the zzz"], "try a command like"),
                        (["go to the fridge"], "no map given"),
                        (["--map", "/nonexistent/map.json", "go to the fridge"], "does not exist"),
                        (["--map", str(REPO / "logs" / "default.mcap"), "go to the fridge"], "is not a map"),
                        (["--map", GT, "go to the fridge", "--robot-pose", "4,abc"], "--robot-pose must be"),
                        (["--map", GT, "go to the fridge", "--robot-pose", "1,2,3,4"], "--robot-pose must be"),
                        (["--map", GT], "no command given")):
        r = run(*args)
        assert r.exit_code == 1, (args, r.output)
        err = r.stderr.strip()
        assert err.startswith("error:") and words in err and len(err.splitlines()) == 1 and "Traceback" not in err
    r = run("--map", GT, "go to the fridge", "--robot-pose", "nan,1,0", "--json")
    assert r.exit_code == 1 and json.loads(r.stdout)["status"] == "error"


def test_parse_robot_pose() -> None:
    assert parse_robot_pose("1, -2.5, 0.3") == (1.0, -2.5, 0.3)
    assert parse_robot_pose("1,2") == (1.0, 2.0, 0.0)
    with pytest.raises(MapgError):
        parse_robot_pose("x")


def test_negative_pose_value_is_accepted() -> None:
    r = run("--map", GT, "go two meters to the right of the fridge", "--robot-pose=-0.0,7.5,0", "--json")
    assert r.exit_code in (0, 2), r.output


def test_readable_summary() -> None:
    r = run("--map", GT, "go two meters to the right of the fridge", "--robot-pose", "4,7.5,0")
    assert r.exit_code == 0, r.output
    for words in ("understood: right_of", "frame relative", "anchor: fridge_1", "go to", "top-5 waypoints", "timings"):
        assert words in r.stdout, words
    r = run("--map", GT, "go 1 m to the left of the sofa", "--robot-pose", "4,7.5,0")
    assert r.exit_code == 0 and "frame relative" in r.stdout  # default frame used, the ambiguity reported


@pytest.mark.parametrize("text,code", [("go two meters to the right of the fridge", 0), ("go to the chair", 2)])
def test_plot_writes_a_non_blank_png(tmp_path, text: str, code: int) -> None:
    import matplotlib.image as mpimg

    out = tmp_path / "g.png"
    r = run("--map", GT, text, "--robot-pose", "4,7.5,0", "--plot", str(out))
    assert r.exit_code == code, r.output
    img = mpimg.imread(out)
    assert img.shape[0] > 500 and img.shape[1] > 500
    rgb = img[..., :3]
    assert rgb.std() > 0.05  # not blank
    colourful = (np.ptp(rgb, axis=2) > 0.3).mean()  # kernels and belief boxes are drawn in colour
    assert colourful > 0.005
    r = run("--map", GT, text, "--plot", str(tmp_path / "missing" / "g.png"))
    assert r.exit_code == 1 and "does not exist" in r.stderr


def test_hydra_and_map_folder(tmp_path) -> None:
    r = run("--map", HYDRA, "go 1 m to the right of the fridge", "--robot-pose", "2,1.5,0", "--json")
    assert r.exit_code == 0, r.output
    assert json.loads(r.stdout)["anchor"]["id"] == "appliance_1"


def _mapg(*args: str) -> subprocess.CompletedProcess:
    """`mapg ground ...` through cli.main.main(), registering the command if cli/main.py does not yet."""
    code = ("import sys; from mapg_robot.cli import main as m; from mapg_robot.cli.ground_cmd import ground\n"
            "if 'ground' not in {c.name for c in m.app.registered_commands}: m.app.command('ground')(ground)\n"
            f"sys.argv = ['mapg', 'ground', *{list(args)!r}]; m.main()")
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=REPO, timeout=300)


def test_main_exit_codes() -> None:
    p = _mapg("--map", GT, "go to the chair", "--json")
    assert p.returncode == 2, p.stderr
    assert json.loads(p.stdout)["clarification"].startswith("There are 4 chairs")
    p = _mapg("--map", GT, "go to the fridge", "--robot-pose", "4;;")
    assert p.returncode == 1 and p.stderr.startswith("error:") and "Traceback" not in p.stderr
