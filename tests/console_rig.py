"""The rig the grounding-node and console tests share: real nodes and sessions on loopback Zenoh.

    rig = GroundingRig(GT, domain_id=41, pose=(1.0, 4.705, 0.0))   # a grounding node + a probe bus
    rig.ask("go to the fridge")                                    # its command queryable, JSON reply
    with web_console(rig.endpoint, 41) as url:                     # `mapg console --web`, a subprocess
        with chromium_page(url) as (page, errors): ...             # headless Debian Chromium (Playwright)

Every wait is on an event (the node received the pose, the page answers, a subscriber matched), with a
cap for a loaded 2-core box, never a fixed sleep.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import pytest

from tests.conftest import REPO, free_port, loopback_bus_config, page_up, wait_for

GT = REPO / "logs" / "default.gt.json"
ZED = REPO / "tests" / "data" / "hydra" / "zed_places2d.json"
SHOTS = REPO / "out" / "screenshots"
CHROMIUM = Path("/usr/bin/chromium")


def need_chromium() -> None:
    """Skip the test unless Debian's Chromium is installed."""
    if not CHROMIUM.exists():
        pytest.skip("Debian's chromium is not installed (apt-get install chromium)")


class GroundingRig:
    """A real grounding node on a fixed map (its own bus, listening on `endpoint`) and a probe bus (a client).

    `configure(cfg)` edits the config before the node starts; `pose` (x, y, yaw in map) is published
    from the probe and waited for at the node."""

    def __init__(self, map_path: Path, domain_id: int, *, pose: tuple[float, float, float] | None = None,
                 endpoint: str | None = None, configure: Callable[[Any], None] | None = None):
        from mapg_robot.bus.session import Bus
        from mapg_robot.config.app import load_config
        from mapg_robot.nodes.grounding_node import GroundingNode

        self.endpoint = endpoint or f"tcp/127.0.0.1:{free_port()}"
        self.domain_id = domain_id
        self.cfg = cfg = load_config(None, environ={})
        cfg.bus = loopback_bus_config(self.endpoint, "nodes", True, domain_id=domain_id)
        if configure is not None:
            configure(cfg)
        self.bus = Bus(cfg.bus)
        self.node = GroundingNode(cfg, bus=self.bus, map_path=map_path)
        self.node.start()
        self.probe = Bus(loopback_bus_config(self.endpoint, "probe", False, domain_id=domain_id))
        self._pose_pub = None
        if pose is not None:
            self.publish_pose(pose)

    def ask(self, payload: str | dict, timeout_s: float = 30.0) -> dict:
        """The node's reply to a command (text) or a JSON body (an answer, a stamped command)."""
        body = payload if isinstance(payload, str) else json.dumps(payload)
        return self.probe.query_json(self.cfg.grounding_node.command_key, body, timeout_s=timeout_s)

    def publish_pose(self, xyyaw: tuple[float, float, float], timeout_s: float = 10.0) -> None:
        """Publish the robot's pose in map and wait until the grounding node has it."""
        from mapg_robot.msgs.geometry import se2_matrix
        from mapg_robot.msgs.nav import pose_stamped_msg

        if self._pose_pub is None:
            self._pose_pub = self.probe.publisher(self.cfg.mapping_node.pose_topic, "geometry_msgs/msg/PoseStamped")
            self._pose_pub.wait_for_subscribers(timeout_s)
        self._pose_pub.publish(pose_stamped_msg(se2_matrix(*xyyaw), time.time_ns(), "map"))
        wait_for(lambda: self.node.pose.latest is not None and abs(self.node.pose.latest.xyyaw[0] - xyyaw[0]) <= 1e-6,
                 timeout_s, "the pose at the grounding node")

    def close(self) -> None:
        self.probe.close()
        self.node.close()
        self.bus.close()


@contextmanager
def web_console(endpoint: str, domain_id: int, env: dict[str, str] | None = None,
                ready: Callable[[], bool] | None = None, timeout_s: float = 30.0,
                args: Sequence[str] = ()) -> Iterator[str]:
    """`mapg console --web [args]` as a subprocess, a client of `endpoint`; yields its URL once the page answers
    (and `ready()` holds); its output is printed when it ends."""
    port = free_port()
    full = {**os.environ, "MAPG_BUS__CONNECT": json.dumps([endpoint]), "MAPG_BUS__LISTEN": "[]",
            "MAPG_BUS__DOMAIN_ID": str(domain_id), "MAPG_BUS__MULTICAST_SCOUTING": "false",
            "MAPG_BUS__NODE_NAME": "console", **(env or {})}
    web = subprocess.Popen([sys.executable, "-m", "mapg_robot", "console", "--web", "--port", str(port), *args],
                           env=full,
                           cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    url = f"http://127.0.0.1:{port}/"
    try:
        def up() -> bool:
            assert web.poll() is None, "the web console ended before its page answered"
            return page_up(url) and (ready is None or ready())

        wait_for(up, timeout_s, "the web console to come up", step_s=0.1)
        yield url
    finally:
        web.terminate()
        print("web console output:\n", web.communicate(timeout=20)[0][-3000:])


@contextmanager
def chromium_page(url: str, viewport: tuple[int, int] = (1300, 850)) -> Iterator[tuple[Any, list[str]]]:
    """A headless Chromium page on `url`: (page, the page's uncaught errors so far)."""
    from playwright.sync_api import sync_playwright

    SHOTS.mkdir(parents=True, exist_ok=True)
    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=str(CHROMIUM), headless=True)
        try:
            page = browser.new_page(viewport={"width": viewport[0], "height": viewport[1]})
            errors: list[str] = []
            page.on("pageerror", lambda e: errors.append(str(e)))
            page.goto(url)
            yield page, errors
        finally:
            browser.close()
