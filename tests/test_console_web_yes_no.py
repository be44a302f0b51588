"""Yes/no questions in the web console: a real headless Chromium on `mapg console --web` (a
subprocess) in front of a real grounding node on the ZED-style Hydra graph (2D places, no grid,
the robot at the origin not moved yet) over loopback Zenoh.

"go 1 m to the left of the appliance" lies in space the map has not seen: the page shows the
question with numbered buttons (get as close as you can / no, never mind); "yes" and "2" typed in
the command box answer it (they are not sent as new commands). Screenshots go to out/screenshots/.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.console_browser import wait_js
from tests.conftest import REPO, free_port, loopback_bus_config, page_up

ZED = REPO / "tests" / "data" / "hydra" / "zed_places2d.json"
SHOTS = REPO / "out" / "screenshots"
CHROMIUM = Path("/usr/bin/chromium")
UNSEEN = "go 1 m to the left of the appliance"


@pytest.fixture
def console(loopback_endpoint):
    if not CHROMIUM.exists():
        pytest.skip("Debian's chromium is not installed (apt-get install chromium)")
    from mapg_robot.bus.session import Bus
    from mapg_robot.config.app import load_config
    from mapg_robot.msgs.geometry import se2_matrix
    from mapg_robot.msgs.nav import pose_stamped_msg
    from mapg_robot.nodes.grounding_node import GroundingNode

    cfg = load_config(None, environ={})
    cfg.bus = loopback_bus_config(loopback_endpoint, "nodes", True, domain_id=34)
    bus = Bus(cfg.bus)
    node = GroundingNode(cfg, bus=bus, map_path=ZED)
    node.start()
    probe = Bus(loopback_bus_config(loopback_endpoint, "probe", False, domain_id=34))
    pose_pub = probe.publisher(cfg.mapping_node.pose_topic, "geometry_msgs/msg/PoseStamped")
    pose_pub.wait_for_subscribers(10.0)
    pose_pub.publish(pose_stamped_msg(se2_matrix(0.0, 0.0, 0.0), time.time_ns(), "map"))
    port = free_port()
    env = {**os.environ, "MAPG_BUS__CONNECT": json.dumps([loopback_endpoint]), "MAPG_BUS__LISTEN": "[]",
           "MAPG_BUS__DOMAIN_ID": "34", "MAPG_BUS__MULTICAST_SCOUTING": "false", "MAPG_BUS__NODE_NAME": "console",
           "MAPG_CONSOLE__COMMAND_TIMEOUT_S": "30"}
    web = subprocess.Popen([sys.executable, "-m", "mapg_robot", "console", "--web", "--port", str(port)], env=env,
                           cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    url = f"http://127.0.0.1:{port}/"
    try:
        deadline = time.monotonic() + 30
        while not page_up(url) or node.pose.latest is None:
            assert web.poll() is None and time.monotonic() < deadline, "the web console (or the pose) did not come"
            time.sleep(0.1)
        yield url
    finally:
        web.terminate()
        print("web console output:\n", web.communicate(timeout=20)[0][-3000:])
        probe.close()
        node.close()
        bus.close()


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
    from playwright.sync_api import sync_playwright

    SHOTS.mkdir(parents=True, exist_ok=True)
    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=str(CHROMIUM), headless=True)
        page = browser.new_page(viewport={"width": 1300, "height": 850})
        errors: list[str] = []
        page.on("pageerror", lambda e: errors.append(str(e)))
        page.goto(console)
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
        browser.close()
    assert not errors, errors
