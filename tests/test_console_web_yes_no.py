"""Yes/no questions in the web console: a real headless Chromium on `mapg console --web` (a
subprocess) in front of a real grounding node on the ZED-style Hydra graph (2D places, no grid,
the robot at the origin not moved yet) over loopback Zenoh.

"go 1 m to the left of the appliance" lies in space the map has not seen: the page shows the
question with numbered buttons (get as close as you can / no, never mind); "yes" and "2" typed in
the command box answer it (they are not sent as new commands). Screenshots go to out/screenshots/.
"""

from __future__ import annotations

import json

import pytest

from tests.console_browser import wait_js
from tests.console_rig import SHOTS, ZED, GroundingRig, chromium_page, need_chromium, web_console
UNSEEN = "go 1 m to the left of the appliance"


@pytest.fixture
def console():
    need_chromium()
    rig = GroundingRig(ZED, 34, pose=(0.0, 0.0, 0.0))
    try:
        with web_console(rig.endpoint, 34, {"MAPG_CONSOLE__COMMAND_TIMEOUT_S": "30"}) as url:
            yield url
    finally:
        rig.close()


def _type(page, text: str) -> None:
    page.fill("#command", text)
    page.press("#command", "Enter")


def _question(page) -> dict:
    page.evaluate("S.result = null")
    _type(page, UNSEEN)
    wait_js(page, f"S.result && S.result.query === {json.dumps(UNSEEN)} && S.result.status === "
              "'clarification' && !S.result.answer_to", 30)
    return page.evaluate("S.result")


def test_yes_and_numbers_typed_answer_the_question(console):
    with chromium_page(console) as (page, errors):
        wait_js(page, "window.mapgEvents.includes('hello')", 10)

        q = _question(page)
        assert q["clarification_kind"] == "unknown_space"
        assert "in space the map has not seen" in page.inner_text("#clarification")
        buttons = page.locator("#options button")
        assert [buttons.nth(k).inner_text() for k in range(buttons.count())] == ["1. get as close as you can",
                                                                                 "2. no, never mind"]
        assert [buttons.nth(k).get_attribute("data-kind") for k in range(2)] == ["closest", "decline"]
        assert "goal at x=" in page.inner_text("#goal")  # the question still says where the spot is
        page.screenshot(path=str(SHOTS / "console_yes_no_question.png"))

        _type(page, "yes")  # an answer, not the command 'yes'
        wait_js(page, "S.result.answer_to && S.result.status === 'grounded'", 30)
        res = page.evaluate("S.result")
        assert res["answer_to"]["clarification_id"] == q["clarification_id"]
        assert res["answer_to"]["option_id"] == "closest" and res["query"] == UNSEEN
        assert "go to x=" in page.inner_text("#goal") and page.locator("#options button").count() == 0
        page.screenshot(path=str(SHOTS / "console_yes_no_answered.png"))

        q = _question(page)
        _type(page, "2")
        wait_js(page, "S.result.answer_to && S.result.status === 'declined'", 30)
        assert page.evaluate("S.result.answer_to.clarification_id") == q["clarification_id"]
        assert page.evaluate("document.getElementById('status').dataset.status") == "idle"

        _question(page)
        page.locator("#options button[data-kind='decline']").click()
        wait_js(page, "S.result.answer_to && S.result.status === 'declined'", 30)
    assert not errors, errors
