"""The robots a console sees on the bus, and which one it commands (one at a time).

    robots = RobotList(bus, on_change)      # on_change(): a robot's first node came or its last went
    robots.robots() -> [{"namespace": "/robot1", "nodes": ["control", "mapping", ...]}, ...]
    sel = Selection(bus, cfg, make_client)  # commands go to cfg.robot.namespace first
    sel.select("/robot2")                   # a new ConsoleClient in /robot2; the old one closed
    sel.stop("/robot1", reason)             # STOP to that robot only, whichever is selected
    require_robot(bus, "/robot2", wait_s)   # MapgError (one sentence) unless /robot2 is seen within wait_s

A robot is a namespace with a presence token (bus/presence.py: `mapg/nodes/<domain>/<%ns>/<node>/<zid>`)
of a node that is not a console. The selected robot's client holds the console's own presence token, so
that robot's control node sees its console (`control_node.console_lost`); selecting another robot hands
the first one back like a console that leaves: stopped if it was moving.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from typing import Any

import zenoh

from mapg_robot.bus.keys import EVENT_QOS, SLASH_REPLACEMENT
from mapg_robot.bus.namespace import normalize_namespace
from mapg_robot.bus.presence import PRESENCE_PREFIX
from mapg_robot.errors import MapgError

log = logging.getLogger(__name__)


class RobotList:
    """Namespaces with live mapg nodes (consoles left out); `on_change()` from a Zenoh thread."""

    def __init__(self, bus: Any, on_change: Callable[[], None] | None = None):
        self._on_change = on_change
        self._lock = threading.Lock()
        self._nodes: dict[str, dict[str, set[str]]] = {}  # namespace -> node -> zids
        self._prefix = f"{PRESENCE_PREFIX}/{bus.config.domain_id}/"
        expr = self._prefix + "*/*/*"
        sub = bus._declare(lambda s: s.liveliness().declare_subscriber(expr, self._on_sample, history=True),
                           f"robot list subscriber on '{expr}'")
        from mapg_robot.bus.session import _Entity

        self._entity = bus._track(_Entity(bus, [sub]))

    def _on_sample(self, sample: zenoh.Sample) -> None:
        parts = str(sample.key_expr)[len(self._prefix):].split("/")
        if len(parts) != 3 or parts[1] == "console":
            return
        ns = parts[0].replace(SLASH_REPLACEMENT, "/")
        with self._lock:
            before = set(self._live())
            zids = self._nodes.setdefault(ns, {}).setdefault(parts[1], set())
            (zids.add if sample.kind == zenoh.SampleKind.PUT else zids.discard)(parts[2])
            changed = set(self._live()) != before
        if changed and self._on_change is not None:
            try:
                self._on_change()
            except Exception:  # a UI bug must not kill the Zenoh thread
                log.exception("robot list callback raised")

    def _live(self) -> dict[str, list[str]]:
        out = {ns: sorted(n for n, z in nodes.items() if z) for ns, nodes in self._nodes.items()}
        return {ns: names for ns, names in out.items() if names}

    def robots(self) -> list[dict[str, Any]]:
        """[{"namespace", "nodes"}] of every namespace with a live node, by namespace."""
        with self._lock:
            live = self._live()
        return [{"namespace": ns, "nodes": live[ns]} for ns in sorted(live)]

    def close(self) -> None:
        self._entity.close()


def require_robot(bus: Any, namespace: str, wait_s: float = 5.0) -> None:
    """MapgError in one sentence unless a mapg node (not a console) of the robot in `namespace` is seen on the
    bus within `wait_s`: the RobotList's liveliness history, so a robot that is there is seen at once and only
    a missing one costs the wait (a peer found by scouting may need a moment after the session opens)."""
    ns = normalize_namespace(namespace)
    poked = threading.Event()
    robots = RobotList(bus, poked.set)
    try:
        deadline = time.monotonic() + wait_s
        while True:
            seen = [r["namespace"] for r in robots.robots()]
            if ns in seen:
                return
            left = deadline - time.monotonic()
            if left <= 0:
                break
            poked.wait(left)
            poked.clear()
    finally:
        robots.close()
    start = f"start its nodes (mapg run with robot.namespace {ns})"
    if seen:
        raise MapgError(f"there is no robot {ns} on the bus (seen: {', '.join(seen)}): {start} "
                        "or name one of those")
    raise MapgError(f"there is no robot {ns} on the bus (no robot seen on domain {bus.config.domain_id} in "
                    f"{wait_s:g} s): {start}, or check bus.connect and the domain")


class Selection:
    """Which robot a console commands: its ConsoleClient (see the module docstring)."""

    def __init__(self, bus: Any, cfg: Any, make_client: Callable[[Any, Any], Any], client: Any = None):
        self.root, self.cfg, self._make = bus, cfg, make_client
        self._lock = threading.Lock()
        self._stop_pubs: dict[str, Any] = {}
        self.namespace = normalize_namespace(bus.namespace)
        self.client = client if client is not None else make_client(bus, cfg)

    def config_for(self, namespace: str) -> Any:
        """`cfg` with the robot's namespace (everything else shared: one site, one config)."""
        robot = self.cfg.robot.model_copy(update={"namespace": namespace})
        return self.cfg.model_copy(update={"robot": robot, "bus": self.cfg.bus.model_copy(update={"namespace": namespace})})

    def select(self, namespace: str) -> Any:
        """Command the robot in `namespace` from now on: its new client (the old one closed); MapgError if bad."""
        ns = normalize_namespace(namespace)
        with self._lock:
            if ns == self.namespace:
                return self.client
            old, old_ns = self.client, self.namespace
            bus = self.root if ns == self.root.namespace else self.root.in_namespace(ns)
            self.client, self.namespace = self._make(bus, self.config_for(ns)), ns
        log.warning("console: now commanding the robot in %s (was %s)", ns, old_ns)
        old.close()
        if old.bus is not self.root:
            old.bus.close()
        return self.client

    def stop(self, namespace: str | None, reason: str) -> None:
        """STOP the robot in `namespace` (None: the selected one), and no other."""
        ns = self.namespace if namespace is None else normalize_namespace(namespace)
        with self._lock:
            client = self.client if ns == self.namespace else None
            if client is None and ns not in self._stop_pubs:
                g = self.cfg.grounding_node
                bus = self.root if ns == self.root.namespace else self.root.in_namespace(ns)
                self._stop_pubs[ns] = (bus, bus.publisher(g.stop_topic, g.stop_msgtype, EVENT_QOS))
        if client is not None:
            client.stop(reason)
            return
        from mapg_robot.msgs.nav import string_msg
        from mapg_robot.msgs.typestore import msg_class

        log.warning("console stop of %s (not the selected robot): %s", ns, reason)
        mt = self.cfg.grounding_node.stop_msgtype
        self._stop_pubs[ns][1].publish(string_msg(reason) if mt.endswith("/String") else msg_class(mt)())

    def check(self, namespace: str | None) -> None:
        """MapgError unless `namespace` (what the page shows; None: not said) is the selected robot."""
        if namespace is not None and normalize_namespace(namespace) != self.namespace:
            raise MapgError(f"this console now commands the robot in {self.namespace}, not {namespace}: "
                            "nothing was sent; check the robot selector and send it again")

    def close(self) -> None:
        self.client.close()
        for bus, pub in self._stop_pubs.values():
            pub.close()
            if bus is not self.root:
                bus.close()
        if self.client.bus is not self.root:
            self.client.bus.close()


# -- the web console's side (console/web.py) ---------------------------------------------------------------
def robots_event(console: Any) -> dict[str, Any]:
    """{"type": "robots", "robots": [...], "selected": ns}: the selector's content (the selected robot listed
    even before one of its nodes is seen)."""
    sel = console.selection.namespace
    robots = console.robot_list.robots() if console.robot_list is not None else []
    if sel not in {r["namespace"] for r in robots}:
        robots = sorted([*robots, {"namespace": sel, "nodes": []}], key=lambda r: r["namespace"])
    return {"type": "robots", "robots": robots, "selected": sel}


def watch_client(console: Any, client: Any) -> None:
    """The console shows `client`'s streams while it is the selected one (late samples of an old one dropped)."""
    client.on(None, lambda kind, value: console.client is client and console._from_bus(kind, value))


async def select_robot(console: Any, namespace: str) -> None:
    """Command the robot in `namespace`: the page forgets the old robot's map and shows the new one's."""
    from mapg_robot.console.narrate import web_notices

    if normalize_namespace(namespace) == console.selection.namespace:
        console.broadcast(robots_event(console))
        return
    client = await console._run(console.selection.select, namespace)
    task = getattr(console, "notice_task", None)
    if task is not None:
        task.cancel()
    console._control_status, console._ended_ns, console._pending_pose = None, 0, None
    watch_client(console, client)
    web_notices(console)
    console.broadcast({"type": "reset", "reason": f"now commanding the robot in {console.selection.namespace}"})
    console.broadcast(robots_event(console))
    if getattr(console, "fleet", None) is not None:  # the other robots drawn against the new robot's map
        from mapg_robot.console.fleet import fleet_event

        console.broadcast(fleet_event(console))
    for ev in console.snapshot():
        console.broadcast(ev)
    console.loop.run_in_executor(None, client.refresh_scene_graph, 2.0)
