"""The operator console in a real headless Chromium (Debian's, through Playwright): teleop keys, the
map view (zoom, pan, follow, 800 px wide), the status line, a clarification answered by a button.

Real components over loopback Zenoh: the control node (its driver chain publishes /cmd_vel, a
probe session receives it), the planner and grounding nodes on the fixed map logs/default.gt.json
(the planner publishes it on /map: `mapg run --map`), `mapg console --web` in a subprocess.
Every wait polls a condition against a deadline (tests/console_browser.wait_js).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from tests.console_browser import wait_js
from tests.conftest import REPO, free_port, loopback_bus_config, page_up

GT = REPO / "logs" / "default.gt.json"
SHOTS = REPO / "out" / "screenshots"
CHROMIUM = Path("/usr/bin/chromium")
POSE = (4.0, 7.5, 0.0)
DOMAIN = 33


@pytest.fixture(scope="module")
def rig():
    if not CHROMIUM.exists():
        pytest.skip("Debian's chromium is not installed (apt-get install chromium)")
    from playwright.sync_api import sync_playwright

    from mapg_robot.bench.motion_live import Inbox
    from mapg_robot.bus.session import Bus
    from mapg_robot.config.app import load_config
    from mapg_robot.msgs.geometry import se2_matrix
    from mapg_robot.msgs.nav import pose_stamped_msg
    from mapg_robot.nodes.control_node import ControlNode
    from mapg_robot.nodes.grounding_node import GroundingNode
    from mapg_robot.nodes.planner_node import PlannerNode

    endpoint = f"tcp/127.0.0.1:{free_port()}"
    cfg = load_config(None, environ={})
    cfg.bus = loopback_bus_config(endpoint, "nodes", True, domain_id=DOMAIN)
    cfg.verifier.ask_on_frame_ambiguity = True
    bus = Bus(cfg.bus)
    nodes = [ControlNode(cfg, bus=bus), GroundingNode(cfg, bus=bus, map_path=GT),
             PlannerNode(cfg, bus=bus, map_path=GT)]
    for n in nodes:
        n.start()
    twists = Inbox()
    bus.subscribe(cfg.robot.base.cmd_vel_topic, "geometry_msgs/msg/Twist", twists)
    pose_pub = bus.publisher(cfg.mapping_node.pose_topic, "geometry_msgs/msg/PoseStamped")
    done = threading.Event()

    def poses() -> None:  # the robot stands at POSE (a localiser would say so)
        while not done.wait(0.05):
            pose_pub.publish(pose_stamped_msg(se2_matrix(*POSE), time.time_ns(), "map"))

    threading.Thread(target=poses, daemon=True).start()
    port = free_port()
    env = {**os.environ, "MAPG_BUS__CONNECT": json.dumps([endpoint]), "MAPG_BUS__LISTEN": "[]",
           "MAPG_BUS__DOMAIN_ID": str(DOMAIN), "MAPG_BUS__MULTICAST_SCOUTING": "false",
           "MAPG_BUS__NODE_NAME": "console", "MAPG_CONSOLE__COMMAND_TIMEOUT_S": "30"}
    web = subprocess.Popen([sys.executable, "-m", "mapg_robot", "console", "--web", "--port", str(port)], env=env,
                           cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    url = f"http://127.0.0.1:{port}/"
    pw = browser = None
    try:
        deadline = time.monotonic() + 40
        while not page_up(url):
            assert web.poll() is None and time.monotonic() < deadline, "the web console did not start"
            time.sleep(0.1)
        pw = sync_playwright().start()
        browser = pw.chromium.launch(executable_path=str(CHROMIUM), headless=True)
        page = browser.new_page(viewport={"width": 800, "height": 900})
        errors: list[str] = []
        page.on("pageerror", lambda e: errors.append(str(e)))
        page.goto(url)
        wait_js(page, "window.mapgEvents.includes('hello')", 20)
        SHOTS.mkdir(parents=True, exist_ok=True)
        yield {"page": page, "browser": browser, "url": url, "twists": twists, "control": nodes[0], "bus": bus, "cfg": cfg, "errors": errors}
    finally:
        done.set()
        if browser is not None:
            browser.close()
        if pw is not None:
            pw.stop()
        web.terminate()
        print("web console output:\n", web.communicate(timeout=20)[0][-3000:])
        for n in reversed(nodes):
            n.close()
        bus.close()


def _detail(page) -> str:
    return page.inner_text("#status-detail")


def test_keys_in_the_page_come_out_as_clamped_twist_on_cmd_vel_and_release_stops(rig):
    page, twists, control = rig["page"], rig["twists"], rig["control"]
    page.locator("#map").click(position={"x": 5, "y": 5})  # focus off the command field
    t0 = time.perf_counter()
    page.keyboard.down("w")
    try:
        got = twists.wait_for(lambda t, m: t > t0 and m.linear.x > 0.0, 20.0)
        assert got is not None, "no forward Twist on /cmd_vel while W was held"
        wait_js(page, "window.mapgNotices.some((n) => n.text.startsWith('Teleop driving'))", 20)
    finally:
        page.keyboard.up("w")
    t1 = time.perf_counter()
    assert twists.wait_for(lambda t, m: t > t1 and m.linear.x == m.linear.y == m.angular.z == 0.0, 10.0) is not None
    limit = min(rig["cfg"].console.teleop_linear_mps, control.cn.teleop_max_linear_mps)
    assert max(m.linear.x for _, m in twists.items()) <= limit + 1e-9  # the clamp held
    deadline = time.monotonic() + 10
    while control.teleop.active:
        assert time.monotonic() < deadline, "teleop stayed active after the key release"
        time.sleep(0.02)
    assert not rig["errors"]


def test_the_on_screen_joystick_drives_and_letting_go_stops(rig):
    page, twists, control = rig["page"], rig["twists"], rig["control"]
    pad = page.locator("#joystick")
    pad.scroll_into_view_if_needed()
    box = pad.bounding_box()
    cx, cy = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
    t0 = time.perf_counter()
    page.mouse.move(cx, cy)
    page.mouse.down()
    try:
        page.mouse.move(cx, cy - box["height"] * 0.4, steps=3)  # pushed up: forward
        assert twists.wait_for(lambda t, m: t > t0 and m.linear.x > 0.0, 20.0) is not None
    finally:
        page.mouse.up()
    t1 = time.perf_counter()
    assert twists.wait_for(lambda t, m: t > t1 and m.linear.x == 0.0, 10.0) is not None
    wait_js(page, "window.mapgTeleop.last.every((v) => v === 0)", 10, "a zero intent on release")
    page.evaluate("window.scrollTo(0, 0)")


def test_the_fixed_map_shows_and_zooms_pans_and_follows_at_800_px(rig):
    page = rig["page"]
    wait_js(page, "S.map && window.mapgView.scale > 0 && window.mapgView.scaleBarM > 0", 40, "the fixed map on /map")
    assert page.evaluate("document.documentElement.scrollWidth") <= 800  # no sideways scrolling at 800 px
    box = page.locator("#map").bounding_box()
    cx, cy = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
    s0 = page.evaluate("window.mapgView.scale")
    page.mouse.move(cx, cy)
    page.mouse.wheel(0, -400)
    wait_js(page, f"window.mapgView.scale > {s0} * 1.3", 10, "zoom in by the wheel")
    x0 = page.evaluate("window.mapgView.cx")
    page.mouse.down()
    page.mouse.move(cx + 120, cy, steps=4)
    page.mouse.up()
    wait_js(page, f"window.mapgView.cx < {x0} - 0.1", 10, "pan by dragging (the map moves right: centre left)")
    page.click("#follow")
    wait_js(page, f"window.mapgView.follow && Math.abs(window.mapgView.cx - {POSE[0]}) < 0.01", 10, "follow")
    page.screenshot(path=str(SHOTS / "console_operator_map_800.png"))
    page.click("#fit")
    wait_js(page, "window.mapgView.fitted && !window.mapgView.follow", 10)


def test_a_cancel_reason_is_the_status_line(rig):
    from mapg_robot.config.robot import BaseConfig
    from mapg_robot.motion.trajectory import time_parameterize
    from mapg_robot.msgs.nav import string_msg
    from mapg_robot.msgs.trajectory import trajectory_msgs_of

    page, bus, cfg, control = rig["page"], rig["bus"], rig["cfg"], rig["control"]
    path = np.array([[POSE[0], POSE[1], 0.0], [POSE[0] + 3.0, POSE[1], 0.0]])
    _, msg = trajectory_msgs_of(time_parameterize(path, BaseConfig()), 10.0, 0, "map")
    bus.publisher(cfg.planner_node.trajectory_topic, "trajectory_msgs/msg/MultiDOFJointTrajectory").publish(msg)
    deadline = time.monotonic() + 20
    while not control.follower.active:
        assert time.monotonic() < deadline, "the control node did not take the trajectory"
        time.sleep(0.02)
    wait_js(page, "S.traj.length > 0 && S.lastControl === 'following'", 20, "the page showing the motion")
    bus.publisher(cfg.grounding_node.cancel_topic, "std_msgs/msg/String").publish(
        string_msg("the operator changed their mind"))
    wait_js(page, "document.getElementById('status-detail').textContent.includes('changed their mind')", 20)
    assert _detail(page) == "Motion cancelled: the operator changed their mind."
    assert page.evaluate("document.getElementById('status').dataset.status") == "stopped"


def test_a_missing_object_is_an_answer_and_a_question_is_answered_by_a_button(rig):
    page = rig["page"]
    page.fill("#command", "go to the piano")
    page.press("#command", "Enter")
    wait_js(page, "document.getElementById('status').dataset.status === 'not-found'", 40, "the 'not found' answer")
    assert "There is no piano in the map" in page.inner_text("#clarification")
    assert page.locator("#dismiss button").count() == 1  # never without a choice
    page.fill("#command", "go to the left of the sofa")
    page.press("#command", "Enter")
    wait_js(page, "document.getElementById('status').dataset.status === 'clarification' && "
                  "document.querySelectorAll('#options button').length > 0", 40, "the frame question")
    page.screenshot(path=str(SHOTS / "console_operator_question.png"))
    page.locator("#options button").first.click()
    wait_js(page, "S.result && S.result.status === 'grounded' && S.result.answer_to", 40, "the answer's result")
    assert page.locator("#options button").count() == 0


def test_a_tablet_pinches_to_zoom_and_drags_with_one_finger(rig):
    """A touch screen (1024 x 768, touch events from the DevTools protocol as a tablet sends them)."""
    ctx = rig["browser"].new_context(viewport={"width": 1024, "height": 768}, has_touch=True, is_mobile=True)
    try:
        page = ctx.new_page()
        page.goto(rig["url"])
        wait_js(page, "S.map && window.mapgView.scale > 0", 40, "the map on the tablet")
        assert page.evaluate("document.documentElement.scrollWidth") <= 1024
        box = page.locator("#map").bounding_box()
        cx, cy = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
        cdp = ctx.new_cdp_session(page)

        def touch(kind: str, points: list[tuple[float, float]]) -> None:
            cdp.send("Input.dispatchTouchEvent", {"type": kind, "touchPoints": [
                {"x": x, "y": y, "id": i} for i, (x, y) in enumerate(points)]})

        s0 = page.evaluate("window.mapgView.scale")
        touch("touchStart", [(cx - 40, cy), (cx + 40, cy)])
        for d in (60, 90, 120):
            touch("touchMove", [(cx - d, cy), (cx + d, cy)])
        touch("touchEnd", [])
        wait_js(page, f"window.mapgView.scale > {s0} * 2", 10, "a pinch to zoom in")
        x0 = page.evaluate("window.mapgView.cx")
        touch("touchStart", [(cx, cy)])
        for dx in (30, 60, 90):
            touch("touchMove", [(cx + dx, cy)])
        touch("touchEnd", [])
        wait_js(page, f"window.mapgView.cx < {x0}", 10, "a one-finger drag to pan")
        page.screenshot(path=str(SHOTS / "console_operator_tablet.png"))
    finally:
        ctx.close()
