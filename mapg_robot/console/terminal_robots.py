"""The terminal console's robots: which ones it sees, which one it commands, and switching between them.

    robots = TerminalRobots(client, cfg, out)   # client: the ConsoleClient of cfg.robot.namespace
    robots.lines()                              # `:robots`: one line per robot, the commanded one starred
    robots.switch("robot2")                     # `:robot robot2`: the new ConsoleClient, or None after one sentence
    robots.namespace, robots.client             # the commanded robot and its client
    robots.stop(reason)                         # STOP to the commanded robot only
    robots.close()

Discovery and selection are console/robots.py's (`RobotList`: namespaces with live mapg nodes; `Selection`:
one client at a time, the console's presence token moving with it), each robot's control state and pose
console/fleet.py's `FleetWatch`, the same the web console uses. A switch is atomic and runs between two
prompt lines: every line read after it, a typed-ahead STOP included, goes to the new robot (named in the
"now commanding" line and the prompt), and a STOP is published on one robot's stop topic only. The robot
left behind sees its console leave (`control_node.console_lost`: stopped if it was driving).
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable
from typing import Any

from mapg_robot.bus.namespace import normalize_namespace
from mapg_robot.console.fleet import FleetWatch
from mapg_robot.console.robots import RobotList, Selection
from mapg_robot.errors import MapgError

log = logging.getLogger(__name__)
QUIET_S = 0.3  # a burst of presence changes (a robot's nodes starting, the liveliness history) is one line


def robot_line(robot: dict[str, Any], state: dict[str, Any] | None, k: int, selected: str) -> str:
    """One robot of `:robots`, e.g.
    '* 1. /robot1  commanding  nodes: control, grounding  state: moving  pose: x=1.00 y=2.00 yaw=0.00 (0.4 s ago)'."""
    ns = robot["namespace"]
    mine = ns == selected
    parts = [f"{'*' if mine else ' '} {k}. {ns}", "commanding" if mine else "",
             "nodes: " + (", ".join(robot["nodes"]) or "none seen")]
    if state is not None:
        st = state.get("status") or "no control state"
        parts.append(f"state: {st}" + (f" ({state['reason']})" if state.get("reason") else ""))
        p = state.get("pose")
        if p is not None:
            age = state.get("pose_age_s")
            parts.append(f"pose: x={p[0]:.2f} y={p[1]:.2f} yaw={p[2]:.2f}"
                         + (f" ({age:.1f} s ago)" if age is not None else ""))
    return "  ".join(x for x in parts if x)


class TerminalRobots:
    """See the module docstring. `out` gets the robot list's changes (a Zenoh or worker thread)."""

    def __init__(self, client: Any, cfg: Any, out: Callable[[str], None]):
        from mapg_robot.console.client import ConsoleClient

        self.out = out
        self.selection = Selection(client.bus, cfg, ConsoleClient, client=client)
        self.fleet = FleetWatch(self.selection.root, cfg)
        self._changed, self._closed = threading.Event(), threading.Event()
        self._announced: list[str] | None = None
        self._worker = threading.Thread(target=self._watch, daemon=True, name="console-robots")
        self._worker.start()
        self.list = RobotList(self.selection.root, self._changed.set)

    @property
    def namespace(self) -> str:
        return self.selection.namespace

    @property
    def client(self) -> Any:
        return self.selection.client

    def seen(self) -> list[dict[str, Any]]:
        """The robots on the bus, the commanded one listed even before one of its nodes is seen."""
        robots = self.list.robots()
        if self.namespace not in {r["namespace"] for r in robots}:
            robots = sorted([*robots, {"namespace": self.namespace, "nodes": []}], key=lambda r: r["namespace"])
        return robots

    def _watch(self) -> None:
        """The fleet watches follow the list (off the Zenoh thread); a changed list of several robots is one line."""
        while not self._closed.is_set():
            if not self._changed.wait(1.0):
                continue
            while self._changed.wait(QUIET_S) and not self._closed.is_set():
                self._changed.clear()  # still changing: wait for quiet
            self._changed.clear()
            if self._closed.is_set():
                return
            try:
                names = [r["namespace"] for r in self.list.robots()]
                self.fleet.sync(names)
            except Exception:  # a closing bus; the next change tries again
                log.debug("robot list sync failed", exc_info=True)
                continue
            if names != self._announced and (len(names) > 1 or self._announced is not None):
                self._announced = names
                self.out("robots: " + ", ".join(f"{ns} (commanding)" if ns == self.namespace else ns for ns in names)
                         + ("" if self.namespace in names else f"; commanding {self.namespace}, not seen")
                         + " - :robots lists them, :robot NAME switches")

    def lines(self) -> list[str]:
        """`:robots`: one line per robot with its nodes, control state and pose (its own map frame)."""
        robots = self.seen()
        self.fleet.sync([r["namespace"] for r in robots])
        states = {r["namespace"]: r for r in self.fleet.robots(self.namespace)}
        head = (f"robots on domain {self.selection.root.config.domain_id} ({len(robots)}; * = the one commanded, "
                ":robot NAME or :robot NUMBER switches):")
        return [head, *(robot_line(r, states.get(r["namespace"]), k, self.namespace) for k, r in enumerate(robots, 1))]

    def resolve(self, name: str) -> str:
        """The namespace `name` means ('robot2', '/robot2' or a number of `:robots`); MapgError in one sentence."""
        robots = self.seen()
        listed = [r["namespace"] for r in robots]
        word = name.strip()
        if not word:
            raise MapgError(f"commanding the robot in {self.namespace}; :robot NAME switches to another "
                            f"(seen: {', '.join(listed)})")
        if word.isdigit():
            k = int(word)
            if not 1 <= k <= len(listed):
                raise MapgError(f"there is no robot {k} in the list (1-{len(listed)}: {', '.join(listed)}); "
                                f"still commanding {self.namespace}")
            return listed[k - 1]
        try:
            ns = normalize_namespace(word)
        except MapgError:
            raise MapgError(f"'{word}' is not a robot name (a ROS namespace such as robot2 or /robot2); "
                            f"still commanding {self.namespace}") from None
        if ns not in listed:
            raise MapgError(f"there is no robot {ns} on the bus (seen: {', '.join(listed)}); "
                            f"still commanding {self.namespace}")
        return ns

    def switch(self, name: str) -> Any | None:
        """Command the robot `name` from now on: its client (the old one closed), None after one sentence."""
        try:
            ns = self.resolve(name)
        except MapgError as e:
            self.out(f"status: error - {e}")
            return None
        old, was_moving = self.namespace, bool(self.client.latest.moving)
        if ns == old:
            self.out(f"robot: already commanding the robot in {ns}")
            return None
        try:
            client = self.selection.select(ns)
        except MapgError as e:
            self.out(f"status: error - cannot command the robot in {ns}: {e}; still commanding {old}")
            return None
        nodes = next((r["nodes"] for r in self.list.robots() if r["namespace"] == ns), [])
        left = (f"; {old} was driving: its control node stops it as this console leaves (control_node.console_lost)"
                if was_moving else "")
        self.out(f"robot: now commanding the robot in {ns} (nodes: {', '.join(nodes) or 'none seen'}); commands, "
                 f"teleop and stop go to {ns} only{left}")
        return client

    def stop(self, reason: str) -> str:
        """STOP the commanded robot only; its namespace."""
        ns = self.namespace
        self.selection.stop(ns, reason)
        return ns

    def close(self) -> None:
        """The robot list, the fleet watches and the commanded robot's client (the console's bus stays open)."""
        self._closed.set()
        self._changed.set()
        self._worker.join(2.0)
        self.list.close()
        self.fleet.close()
        self.selection.close()
