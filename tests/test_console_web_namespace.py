"""`mapg console --web --robot-namespace NS`: the web console commands the robot the option names first.

Two robots (/robot1, /robot2), each with a real grounding node (GroundingRig on logs/default.gt.json) and a
real control node in its namespace, all clients of one Zenoh router on loopback (the terminal robots test's
`two_robots` fixture); `mapg console --web --robot-namespace /robot2` as a subprocess and a headless
Chromium on its page. The page comes up with /robot2 selected, the console's presence is in /robot2, a
typed command is answered by /robot2's grounding node (its result on /robot2's topic, none on /robot1's)
and STOP reaches /robot2 only. A namespace no robot is in is refused in one sentence with exit code 1,
before anything is served."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from tests import test_console_terminal_robots as site
from tests.conftest import REPO, free_port, loopback_bus_config, wait_for
from tests.console_browser import wait_js
from tests.console_rig import SHOTS, chromium_page, need_chromium, web_console

two_robots = site.two_robots  # the fixture: two robots' grounding + control nodes through one router
DOMAIN, ROBOTS, CAP_S = site.DOMAIN, site.ROBOTS, site.CAP_S
ENV = {"MAPG_BUS__MODE": "client", "MAPG_CONSOLE__COMMAND_TIMEOUT_S": str(CAP_S)}  # a client of the router


def test_the_web_console_comes_up_commanding_the_robot_its_namespace_names(loopback_endpoint, two_robots):
    from mapg_robot.bus.presence import PresenceWatch

    need_chromium()
    probe, robots = two_robots
    box = {ns: r[2] for ns, r in robots.items()}
    presence = {ns: PresenceWatch(probe.in_namespace(ns)) for ns in ROBOTS}
    with web_console(loopback_endpoint, DOMAIN, ENV, args=["--robot-namespace", "/robot2"]) as url, \
            chromium_page(url) as (page, errors):
        wait_js(page, "window.mapgRobots.list.length === 2 && window.mapgRobots.selected === '/robot2' && "
                "S.robot === '/robot2'", CAP_S, "both robots listed, /robot2 selected")
        assert page.locator("#robot").input_value() == "/robot2"
        wait_for(lambda: "console" in presence["/robot2"].alive(), CAP_S, "the console present in /robot2")
        assert "console" not in presence["/robot1"].alive()

        page.fill("#command", "go to the fridge")
        page.press("#command", "Enter")
        _, result = box["/robot2"]["result"].wait_for(lambda _t, _m: True, CAP_S) or (None, None)
        assert result is not None, "no result from /robot2's grounding node"
        assert json.loads(result.data).get("status") in ("grounded", "clarification"), result.data
        assert "fridge" in result.data, result.data
        wait_js(page, "window.mapgEvents.includes('result')", CAP_S, "the result on the page")
        page.click("#stop")
        assert box["/robot2"]["stop"].wait_for(lambda _t, _m: True, CAP_S) is not None
        page.screenshot(path=str(SHOTS / "console_robot_namespace.png"))
        assert not errors, errors
    # /robot1's grounding node answered nothing and its control node was not stopped
    assert box["/robot1"]["result"].items() == [] and box["/robot1"]["stop"].items() == []
    assert len(box["/robot2"]["result"].items()) == 1 and len(box["/robot2"]["stop"].items()) == 1


def test_a_namespace_without_a_robot_is_one_sentence_and_exit_code_1(loopback_endpoint, two_robots):
    env = {**os.environ, **ENV, "MAPG_BUS__CONNECT": json.dumps([loopback_endpoint]), "MAPG_BUS__LISTEN": "[]",
           "MAPG_BUS__DOMAIN_ID": str(DOMAIN), "MAPG_BUS__MULTICAST_SCOUTING": "false",
           "MAPG_BUS__NODE_NAME": "console"}
    port = free_port()
    done = subprocess.run([sys.executable, "-m", "mapg_robot", "console", "--web", "--port", str(port),
                           "--robot-namespace", "robot9"], env=env, cwd=REPO, capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 1, (done.returncode, done.stdout, done.stderr)
    err = done.stderr.strip()
    assert len(err.splitlines()) == 1, err
    assert err.startswith("error: there is no robot /robot9 on the bus (seen: /robot1, /robot2): start its nodes "
                          "(mapg run with robot.namespace /robot9) or name one of those"), err
    assert "mapg console on" not in done.stdout, done.stdout  # nothing was served


def test_require_robot_names_what_it_saw_when_no_robot_is_on_the_bus(loopback_endpoint):
    from mapg_robot.bus.presence import PresenceWatch, declare_presence
    from mapg_robot.bus.session import Bus
    from mapg_robot.console.robots import require_robot
    from mapg_robot.errors import MapgError

    with Bus(loopback_bus_config(loopback_endpoint, "hub", True, domain_id=39)) as hub:
        declare_presence(hub.in_namespace("/robot9"), "console")  # another operator's console is not a robot
        with Bus(loopback_bus_config(loopback_endpoint, "console", False, domain_id=39)) as bus:
            watch = PresenceWatch(bus.in_namespace("/robot9"))
            wait_for(lambda: "console" in watch.alive(), CAP_S, "the console's token seen by the bus")
            with pytest.raises(MapgError) as exc:
                require_robot(bus, "robot9", wait_s=0.5)  # a cap: nothing is there to arrive
            assert str(exc.value) == ("there is no robot /robot9 on the bus (no robot seen on domain 39 in 0.5 s): "
                                      "start its nodes (mapg run with robot.namespace /robot9), or check bus.connect "
                                      "and the domain")
            declare_presence(hub.in_namespace("/robot9"), "grounding")
            require_robot(bus, "/robot9", wait_s=30.0)  # returns once the token arrives
