"""Bad command text (issue 12 'Bad input'): one sentence or a grounded answer, never a traceback, a hang
or NaN coordinates. Orchestrator-level known answers, and `mapg ground` end to end on the default scene."""

from __future__ import annotations

import json
import math

import pytest
import typer
from typer.testing import CliRunner

from mapg_robot.cli.ground_cmd import ground
from mapg_robot.grounding.orchestrator import Orchestrator, ParseError
from tests.conftest import REPO

GT = str(REPO / "logs" / "default.gt.json")
app = typer.Typer()
app.command()(ground)


@pytest.mark.parametrize("text, sentence", [
    ("go -2 m right of the fridge", "a distance cannot be negative ('-2 m')"),
    ("go \u22122 m right of the fridge", "a distance cannot be negative"),
    ("go nan m right of the fridge", "'nan m' is not a distance"),
    ("go inf meters right of the fridge", "'inf meters' is not a distance"),
    ("go 1e308 m right of the fridge", "'1e308' is too far"),
    ("go 5000 m right of the fridge", "5000 m is too far: a command can ask for at most 1000 m"),
    ("go minus 2 meters left of the bed", "a distance cannot be negative ('minus 2"),
    ("go negative three metres left of the bed", "a distance cannot be negative"),
    ("go 1/0 meters left of the bed", "'1/0' is not a distance I can use"),
    ("go 0/0 m left of the bed", "'0/0' is not a distance I can use"),
    ("go 3+4 m left of the bed", "'3+4 m' is not a distance I can use"),
    ("go " + "9" * 400 + " m left of the bed", "is too large a number for a command"),
    ("go " + "1" * 10000 + " m left of the bed", "the command is 10,"),
    ("go 0000012345678 m left of the bed", "is too large a number for a command"),
    ("\u53bb\u51b0\u7bb1", "has no English word"),
    ("go to the fridge " * 600, "the command is 10,200 characters long"),
    ("", "the command is empty"),
])
def test_refusals_are_one_sentence(text: str, sentence: str) -> None:
    with pytest.raises(ParseError) as e:
        Orchestrator().parse(text)
    msg = str(e.value)
    assert sentence in msg and "\n" not in msg and len(msg) < 400


@pytest.mark.parametrize("text, metres", [
    ("go 2-3 m left of the bed", 2.5), ("go 2 - 3 m left of the bed", 2.5), ("go 1 1/2 m left of the bed", 1.5),
    ("go 0.5 m left of the bed", 0.5), ("go 000002 m left of the bed", 2.0),
])
def test_ranges_fractions_and_leading_zeros_are_still_distances(text: str, metres: float) -> None:
    assert Orchestrator().parse(text).clauses[0].distance_m == pytest.approx(metres)


def test_a_maximum_length_command_parses_in_linear_time() -> None:
    import time

    words = ("please go to the left of the bed near the lamp by the window " * 20)[:1000]
    t0 = time.perf_counter()
    Orchestrator().parse(words[: len(words) // 4])
    quarter = time.perf_counter() - t0
    t0 = time.perf_counter()
    Orchestrator().parse(words)
    full = time.perf_counter() - t0
    assert full < 2.0 and full < 20 * quarter + 0.5, (quarter, full)  # no blow-up: 4x the text, not 100x the time


def test_control_characters_and_scientific_numbers_are_read() -> None:
    q = Orchestrator().parse("go 1e0 m to the right of the \x01\x1b fridge")
    assert q.clauses[0].predicate == "right_of" and q.clauses[0].anchor.head == "fridge"
    assert q.clauses[0].distance_m == pytest.approx(1.0)


def _finite(v) -> bool:
    return v is None or all(math.isfinite(float(x)) for x in v)


@pytest.mark.parametrize("text", [
    "go to the chair " + " ".join(["near the table"] * 30),       # 30-deep nested relations
    "go 2 right of the fridge",                                     # a number without a unit
    "go to the \x07fridge",
    "go 0 m from the fridge",
])
def test_mapg_ground_answers_bad_text_without_a_traceback(text: str) -> None:
    r = CliRunner().invoke(app, ["--map", GT, text, "--robot-pose", "4,7.5,0", "--json"])
    assert r.exit_code in (0, 1, 2), r.output
    assert r.exception is None or isinstance(r.exception, SystemExit), repr(r.exception)
    d = json.loads(r.stdout.splitlines()[0])
    if r.exit_code == 1:  # the JSON says why, in one sentence
        assert d["status"] == "error" and d["error"] and "\n" not in d["error"]
        return
    assert _finite(d["goal_xyz"]) and _finite(d["nav_pose"])
    assert all(_finite(w) for w in d["waypoints"])


@pytest.mark.parametrize("text, reach", [("go 50 m to the left of the bed", "that way, not 50 m"),
                                         ("go 40 m from the bed", "at its farthest, not 40 m")])
def test_a_distance_beyond_the_map_is_refused_not_clipped(text: str, reach: str) -> None:
    r = CliRunner().invoke(app, ["--map", GT, text, "--robot-pose", "4,7.5,0", "--json"])
    d = json.loads(r.stdout.splitlines()[0])
    assert r.exit_code == 2 and d["status"] == "clarification", r.output
    assert "lies outside the map" in d["clarification"] and reach in d["clarification"], d["clarification"]
    assert d["goal_xyz"] is None and d["nav_pose"] is None and [o["kind"] for o in d["options"]] == ["decline"]
