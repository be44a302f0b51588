"""Yes/no questions answered by typing: a real grounding node on the ZED-style Hydra graph
(tests/data/hydra/zed_places2d.json: 2D places, no grid; the robot at the origin has not moved)
over loopback Zenoh, asked through its command queryable and through the terminal console.

"go 1 m to the left of the appliance" lies in space the map has not seen: the node asks "should I
get as close as I can?" with the options get-as-close / no; "yes", "2", "no thanks" typed as
commands answer it instead of failing as commands; a bare "yes" to a which-one question says so.
"""

from __future__ import annotations

import pytest

from tests.conftest import loopback_bus_config
from tests.console_rig import GT, ZED, GroundingRig

UNSEEN = "go 1 m to the left of the appliance"
DOMAIN = 33


def Rig(map_path=ZED, pose=(0.0, 0.0, 0.0)) -> GroundingRig:
    return GroundingRig(map_path, DOMAIN, pose=pose)


@pytest.fixture(scope="module")
def rig():
    r = Rig()
    try:
        yield r
    finally:
        r.close()


def _question(rig) -> dict:
    q = rig.ask(UNSEEN)
    assert q["status"] == "clarification" and q["clarification_kind"] == "unknown_space", q["message"]
    assert "in space the map has not seen" in q["message"] and q["goal_xyz"] and q["nav_pose"] is None
    assert [(o["kind"], o["option_id"], o["says"]) for o in q["options"]] == [("closest", "closest", "yes"),
                                                                             ("decline", "no", "no")]
    return q


def test_yes_typed_as_a_command_gets_as_close_as_it_can(rig):
    q = _question(rig)
    a = rig.ask("yes")
    assert a["status"] == "grounded" and a["will_move"], a["message"]
    assert a["answer_to"]["clarification_id"] == q["clarification_id"] and a["answer_to"]["option_id"] == "closest"
    assert a["answer_to"]["reply"] == "yes" and a["query"] == UNSEEN
    assert a["nav_pose"] and a["candidates"] and a["goal_xyz"] == pytest.approx(q["goal_xyz"], abs=1e-3)
    assert any("closest reachable pose" in w for w in a["warnings"])
    assert rig.ask("yes")["status"] == "error"  # nothing waits any more: "yes" is a (meaningless) command


def test_no_and_numbers_answer_too(rig):
    q = _question(rig)
    d = rig.ask("no thanks")
    assert d["status"] == "declined" and not d["will_move"] and d["answer_to"]["option_id"] == "no"
    assert d["answer_to"]["clarification_id"] == q["clarification_id"]
    _question(rig)
    assert rig.ask("2")["status"] == "declined"
    _question(rig)
    assert rig.ask("1")["answer_to"]["option_id"] == "closest"


def test_where_is_the_unseen_spot_is_answered(rig):
    w = rig.ask("where is 1 m to the left of the appliance?")
    assert w["status"] == "grounded" and not w["will_move"] and w["goal_xyz"] and w["nav_pose"] is None
    assert "in space the map has not seen" in w["nav_reason"] and "in space the map has not seen" in w["message"]


def test_the_terminal_console_answers_yes_no_and_numbers(rig):
    from prompt_toolkit.input import create_pipe_input
    from prompt_toolkit.output import DummyOutput

    from mapg_robot.console import terminal

    ccfg = rig.cfg.model_copy(deep=True)
    ccfg.bus = loopback_bus_config(rig.endpoint, "console", False, domain_id=DOMAIN)
    ccfg.console.command_timeout_s = 30.0
    lines: list[str] = []
    with create_pipe_input() as inp:
        for line in (UNSEEN, "yes", UNSEEN, "2", "quit"):
            inp.send_text(line + "\n")
        code = terminal.run(ccfg, input=inp, output=DummyOutput(), out=lines.append)
    text = "\n".join(lines)
    assert code == 0, text
    assert text.count("in space the map has not seen") >= 2, text
    assert "    1. get as close as you can" in text and "    2. no, never mind" in text, text
    assert "answer yes or no (or 1-2), or type a new command" in text, text
    assert "answer: 1. get as close as you can" in text and "status: grounded - going to x=" in text, text
    assert "answer: 2. no, never mind" in text and "status: declined" in text, text
    assert "could not find" not in text, text


def test_a_bare_yes_to_a_which_one_question_keeps_it_open():
    r = Rig(GT, (4.0, 7.5, 0.0))
    try:
        q = r.ask("go to the chair")
        assert q["clarification_kind"] == "ambiguous_anchor"
        y = r.ask("yes")
        assert y["status"] == "error" and y["kind"] == "bad_answer" and y["answer_to"]["reason"] == "not_offered"
        assert "does not answer" in y["message"] and "still open" in y["message"]
        a = r.ask("3")  # the question stayed open: its number answers it
        assert a["status"] == "grounded" and a["anchor"]["id"] == q["options"][2]["option_id"]
    finally:
        r.close()
