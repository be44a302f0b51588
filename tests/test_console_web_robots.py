"""The web console with several robots on the bus (console/robots.py): a real headless Chromium on
`mapg console --web` (a subprocess) over loopback Zenoh, two robots (/robot1, /robot2) whose nodes'
presence tokens and topics are real sessions of this test. The page lists both and shows which one it
commands; STOP, commands and teleop go to the selected robot's namespace only, a STOP of the selected
robot never reaches the other, and a command for a robot the server no longer commands is refused."""

from __future__ import annotations

import threading

import pytest

from tests.console_browser import wait_js
from tests.conftest import loopback_bus_config, wait_for
from tests.console_rig import SHOTS, chromium_page, need_chromium, web_console
ROBOTS = ("/robot1", "/robot2")


class Seen:
    def __init__(self) -> None:
        self._lock, self.items = threading.Lock(), {}

    def hook(self, key: tuple[str, str]):
        def on(msg, _info) -> None:
            with self._lock:
                self.items.setdefault(key, []).append(msg)
        return on

    def n(self, ns: str, what: str) -> int:
        with self._lock:
            return len(self.items.get((ns, what), []))


@pytest.fixture
def fleet(loopback_endpoint):
    need_chromium()
    from mapg_robot.bus.presence import PresenceWatch, declare_presence
    from mapg_robot.bus.session import Bus
    from mapg_robot.config.app import load_config

    cfg = load_config(None, environ={})
    hub = Bus(loopback_bus_config(loopback_endpoint, "robots", True, domain_id=36))
    seen, watches = Seen(), {}
    g, c = cfg.grounding_node, cfg.control_node
    for ns in ROBOTS:  # each robot's nodes as the console meets them: presence, stop, command, teleop
        view = hub.in_namespace(ns)
        for node in ("control", "grounding"):
            declare_presence(view, node)
        view.subscribe(g.stop_topic, g.stop_msgtype, seen.hook((ns, "stop")))
        view.subscribe(g.command_topic, "std_msgs/msg/String", seen.hook((ns, "command")))
        view.subscribe(c.teleop_topic, "geometry_msgs/msg/Twist", seen.hook((ns, "teleop")))
        watches[ns] = PresenceWatch(view)
    env = {"MAPG_ROBOT__NAMESPACE": "/robot1"}
    try:
        with web_console(loopback_endpoint, 36, env) as url:
            yield url, seen, watches
    finally:
        hub.close()


def test_the_console_lists_the_robots_and_commands_the_selected_one_only(fleet):
    url, seen, watches = fleet
    with chromium_page(url) as (page, errors):
        wait_js(page, "window.mapgRobots.list.length === 2 && window.mapgRobots.selected === '/robot1'", 15,
                "both robots listed, /robot1 selected")
        opts = page.locator("#robot option")
        assert [opts.nth(k).get_attribute("value") for k in range(opts.count())] == list(ROBOTS)
        assert page.locator("#robot").input_value() == "/robot1" and page.locator("#robot").is_enabled()
        assert "console" in wait_for(lambda: watches["/robot1"].alive(), 10.0, "the console present in /robot1")

        page.click("#stop")
        wait_for(lambda: seen.n("/robot1", "stop"), 10.0, "STOP on /robot1")
        page.fill("#command", "go to the fridge")
        page.press("#command", "Enter")
        wait_for(lambda: seen.n("/robot1", "command"), 10.0, "the command on /robot1")
        assert seen.n("/robot2", "stop") == 0 and seen.n("/robot2", "command") == 0

        page.select_option("#robot", "/robot2")
        wait_js(page, "window.mapgRobots.selected === '/robot2' && S.robot === '/robot2'", 15, "/robot2 selected")
        wait_for(lambda: "console" in watches["/robot2"].alive() and "console" not in watches["/robot1"].alive(),
                 10.0, "the console's presence moved to /robot2")
        page.screenshot(path=str(SHOTS / "console_robots.png"))
        page.keyboard.press("Escape")  # STOP, now of /robot2
        wait_for(lambda: seen.n("/robot2", "stop"), 10.0, "STOP on /robot2")
        page.locator("#map").click(position={"x": 5, "y": 5})  # focus off the command field
        page.keyboard.down("w")
        wait_for(lambda: seen.n("/robot2", "teleop"), 10.0, "teleop on /robot2")
        page.keyboard.up("w")
        page.fill("#command", "go to the sofa")
        page.press("#command", "Enter")
        wait_for(lambda: seen.n("/robot2", "command"), 10.0, "the command on /robot2")
        assert (seen.n("/robot1", "stop"), seen.n("/robot1", "command"), seen.n("/robot1", "teleop")) == (1, 1, 0)

        # a page still showing /robot1 (another browser switched): its command is refused, its STOP goes there
        page.evaluate("window.mapgEvents.length = 0")
        page.evaluate("send({type: 'command', text: 'go to the bed', robot: '/robot1'})")
        wait_js(page, "window.mapgEvents.includes('error')", 10, "the refusal")
        assert "now commands the robot in /robot2" in page.inner_text("#status-detail")
        page.evaluate("send({type: 'stop', robot: '/robot1'})")
        wait_for(lambda: seen.n("/robot1", "stop") == 2, 10.0, "the page's STOP on /robot1")
        assert (seen.n("/robot2", "stop"), seen.n("/robot1", "command")) == (1, 1)
        assert not errors, errors
