"""Clarification buttons in the web console: a real headless Chromium (Debian's, through Playwright)
on `mapg console --web` (a subprocess) in front of a real grounding node on the fixed map
logs/default.gt.json over loopback Zenoh.

A button sends {clarification_id, option_id}; the node resumes that command with the choice fixed
(the result names the question it answers, its text is the command as typed, not a rewrite).
Refused answers (repeated, superseded, an option not offered) show one sentence on the page.
Screenshots go to out/screenshots/.
"""

from __future__ import annotations

import json

import pytest

from tests.console_browser import wait_js
from tests.console_rig import GT, SHOTS, GroundingRig, chromium_page, need_chromium, web_console

OBJECTS = {o["id"]: o for o in json.loads(GT.read_text())["objects"]}
POSE = (4.0, 7.5, 0.0)  # facing the sofa, which faces the robot: "left of the sofa" asks which frame


@pytest.fixture
def console():
    need_chromium()
    rig = GroundingRig(GT, 32, pose=POSE, configure=lambda cfg: setattr(cfg.verifier, "ask_on_frame_ambiguity", True))
    try:
        with web_console(rig.endpoint, 32, {"MAPG_CONSOLE__COMMAND_TIMEOUT_S": "30"}) as url:
            yield url
    finally:
        rig.close()


def _status(page) -> str:
    return page.evaluate("document.getElementById('status').dataset.status")


def _ask(page, text: str) -> dict:
    page.fill("#command", text)
    page.press("#command", "Enter")
    # this command's own result (the metric it pushed got its result time): S.result may still hold the previous
    # "go to the chair", and answering that stale question races the fresh one, which clears the answer's error
    wait_js(page, f"window.mapgMetrics.at(-1).text === {json.dumps(text)} && window.mapgMetrics.at(-1).resultMs !== null"
              f" && S.result && S.result.query === {json.dumps(text)}", 30)
    wait_js(page, "document.getElementById('status').dataset.status !== 'grounding'", 30)
    return page.evaluate("S.result")


def _answer_error(page, payload: dict) -> str:
    page.evaluate("document.getElementById('answer-error').textContent = ''")
    page.evaluate(f"send({json.dumps({'type': 'answer', **payload})})")
    wait_js(page, "document.getElementById('answer-error').textContent !== ''", 30)
    return page.inner_text("#answer-error")


def test_clarification_buttons_answer_the_grounding_node(console):
    with chromium_page(console) as (page, errors):
        wait_js(page, "window.mapgEvents.includes('hello')", 10)

        # which chair? one button per chair of the map; the third one answers
        q = _ask(page, "go to the chair")
        assert q["status"] == "clarification" and _status(page) == "clarification"
        buttons = page.locator("#options button")
        chairs = sorted(i for i, o in OBJECTS.items() if o["label"] == "chair")
        assert sorted(buttons.nth(k).get_attribute("data-option") for k in range(buttons.count())) == chairs
        page.screenshot(path=str(SHOTS / "console_clarify_question.png"))
        chosen, words = buttons.nth(2).get_attribute("data-option"), buttons.nth(2).inner_text()
        colour = OBJECTS[chosen]["attributes"]["color"]
        assert colour in words  # the button says which chair it is ("the white one")
        buttons.nth(2).click()
        wait_js(page, "S.result.status === 'grounded' && S.result.answer_to", 30)
        res = page.evaluate("S.result")
        assert res["query"] == "go to the chair"  # the command as typed: not rewritten, not parsed again
        assert res["answer_to"]["clarification_id"] == q["clarification_id"] and res["anchor"]["id"] == chosen
        assert chosen in page.inner_text("#anchor") and "go to x=" in page.inner_text("#goal")
        assert page.locator("#options button").count() == 0
        page.screenshot(path=str(SHOTS / "console_clarify_answered.png"))

        # the same answer again: one sentence on the page, nothing else changes
        again = _answer_error(page, {"clarification_id": q["clarification_id"], "option_id": chosen})
        assert f"was already answered with option {chosen}" in again and _status(page) == "error"

        # an option the question did not offer: said so, the buttons stay and still work
        q = _ask(page, "go to the chair")
        wrong = _answer_error(page, {"clarification_id": q["clarification_id"], "option_id": "sofa_1"})
        assert "did not offer option 'sofa_1'" in wrong and "still open" in wrong
        assert page.locator("#options button").count() == len(chairs) and _status(page) == "clarification"
        page.screenshot(path=str(SHOTS / "console_clarify_not_offered.png"))
        page.locator("#options button").first.click()
        wait_js(page, "S.result.status === 'grounded' && S.result.answer_to", 30)

        # a command typed in between supersedes the question (free text keeps working)
        q = _ask(page, "go to the chair")
        assert _ask(page, "go to the bed")["status"] == "grounded"
        late = _answer_error(page, {"clarification_id": q["clarification_id"], "option_id": chairs[0]})
        assert "superseded by the command 'go to the bed'" in late

        # a frame question: the buttons are the two readings
        q = _ask(page, "go 1 m to the left of the sofa")
        assert q["clarification_kind"] == "ambiguous_frame"
        page.locator("#options button[data-option='intrinsic']").click()
        wait_js(page, "S.result.status === 'grounded' && S.result.answer_to", 30)
        assert page.evaluate("S.result.frame") == "intrinsic" and "frame intrinsic" in page.inner_text("#goal")
    assert not errors, errors
