"""Every listed robot where it is: its `map`-frame pose, its control state and which map it is on.

    fleet = FleetWatch(bus, cfg, on_change)     # on_change(): something new (a Zenoh thread; once until read)
    fleet.sync(["/robot1", "/robot2"])          # watch these namespaces (the RobotList's), drop the others
    fleet.robots("/robot1") -> [{"namespace", "selected", "pose": [x, y, yaw] | None, "pose_age_s",
                                 "status", "reason", "map_id", "same_map"}, ...]

Each robot is watched in its own namespace (a `Bus.in_namespace` view of the console's session): its
pose on `mapping_node.pose_topic` (geometry_msgs/PoseStamped in its map frame), its map on
`mapping_node.map_topic` (only the map's id is kept) and its control state on `control_node.state_topic`.

Which robots share the selected robot's map (docs/decisions.md, "Other robots on the console's map"):
a pose is a position in its own robot's map frame, so another robot's pose is drawn on the selected
robot's map only when both maps are the same site map. A map's id is a digest of what defines its
frame and cells: frame_id, resolution, origin, width, height and the cells (`map_id`). Robots on one
fixed site map (`mapg run --map site.json` on each) publish the same grid, so their ids are equal;
two live maps, each built from its own robot's start, never are (their frames are unrelated even
when both are called `map`), and those robots are listed with their pose and state, not drawn.
"""

from __future__ import annotations

import hashlib
import json
import logging
import struct
import threading
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any

from mapg_robot.bus.keys import DEFAULT_QOS, LATCHED_QOS
from mapg_robot.bus.namespace import normalize_namespace

log = logging.getLogger(__name__)


def map_id(frame_id: str, resolution_m: float, origin_xy: tuple[float, float], grid: Any) -> str:
    """The id of a map: equal for two robots exactly when they publish the same grid in the same frame."""
    import numpy as np

    g = np.ascontiguousarray(grid, np.int8)
    h = hashlib.blake2b(digest_size=8)
    h.update(frame_id.encode("utf-8") + b"\0")
    h.update(struct.pack("<3d2q", float(resolution_m), float(origin_xy[0]), float(origin_xy[1]), *g.shape))
    h.update(g.tobytes())
    return h.hexdigest()


@dataclass
class RobotSeen:
    """What the console knows of one robot (None until it arrives)."""

    pose_xyyaw: tuple[float, float, float] | None = None
    pose_frame: str = ""
    pose_mono: float = 0.0
    map_id: str | None = None
    map_frame: str = ""
    status: str | None = None
    reason: str = ""


class _RobotWatch:
    """The three subscriptions of one robot, on a namespace view of the console's session."""

    def __init__(self, root: Any, cfg: Any, namespace: str, changed: Callable[[], None]):
        from mapg_robot.console.views import poses_xyyaw

        self.seen, self._changed, self._lock, self._root = RobotSeen(), changed, threading.Lock(), root
        self.bus = root if namespace == root.namespace else root.in_namespace(namespace)
        m, c = cfg.mapping_node, cfg.control_node

        def on_pose(msg: Any, _info: Any) -> None:
            x, y, yaw = (float(v) for v in poses_xyyaw([msg.pose])[0])
            self._set(pose_xyyaw=(x, y, yaw), pose_frame=str(msg.header.frame_id), pose_mono=time.monotonic())

        self._subs = [self.bus.subscribe(m.pose_topic, "geometry_msgs/msg/PoseStamped", on_pose, DEFAULT_QOS),
                      self.bus.subscribe(m.map_topic, "nav_msgs/msg/OccupancyGrid", self._on_map, LATCHED_QOS),
                      self.bus.subscribe(c.state_topic, "std_msgs/msg/String", self._on_state, DEFAULT_QOS)]

    def _set(self, **fields: Any) -> None:
        with self._lock:
            for k, v in fields.items():
                setattr(self.seen, k, v)
        self._changed()

    def _on_map(self, msg: Any, _info: Any) -> None:
        from mapg_robot.errors import MapgError
        from mapg_robot.msgs.nav import occupancy_grid_to_numpy

        try:
            grid, res, origin = occupancy_grid_to_numpy(msg)
        except MapgError as exc:
            log.warning("ignoring a robot's map: %s", exc)
            return
        frame = str(msg.header.frame_id)
        mid = map_id(frame, res, origin, grid)
        if mid != self.seen.map_id:
            self._set(map_id=mid, map_frame=frame)

    def _on_state(self, msg: Any, _info: Any) -> None:
        try:
            doc = json.loads(msg.data)
        except ValueError:
            return
        if isinstance(doc, dict) and (doc.get("status"), doc.get("reason")) != (self.seen.status, self.seen.reason):
            self._set(status=str(doc.get("status")), reason=str(doc.get("reason") or ""))

    def snapshot(self) -> RobotSeen:
        with self._lock:
            return RobotSeen(**vars(self.seen))

    def close(self) -> None:
        for s in self._subs:
            s.close()
        if self.bus is not self._root and not self.bus.closed:
            self.bus.close()  # the namespace view only: the session stays


class FleetWatch:
    """The robots a console shows on its map and in its robot list (see the module docstring)."""

    def __init__(self, bus: Any, cfg: Any, on_change: Callable[[], None] | None = None):
        self.root, self.cfg, self._on_change = bus, cfg, on_change
        self._lock, self._sync_lock = threading.Lock(), threading.Lock()  # two syncs at once: one watch each
        self._watches: dict[str, _RobotWatch] = {}
        self._pending = False

    def _changed(self) -> None:
        with self._lock:
            if self._pending:  # told already, not read since: one callback per read
                return
            self._pending = True
        if self._on_change is not None:
            try:
                self._on_change()
            except Exception:  # a UI bug must not kill the Zenoh thread
                log.exception("fleet callback raised")

    def sync(self, namespaces: Iterable[str]) -> None:
        """Watch exactly these robots (new ones subscribed, gone ones closed)."""
        wanted = {normalize_namespace(n) for n in namespaces}
        with self._sync_lock:
            with self._lock:
                gone = [self._watches.pop(ns) for ns in list(self._watches) if ns not in wanted]
                new = sorted(wanted - set(self._watches))
            for w in gone:
                w.close()
            for ns in new:
                w = _RobotWatch(self.root, self.cfg, ns, self._changed)
                with self._lock:
                    self._watches[ns] = w
        if gone or new:
            self._changed()

    def robots(self, selected: str) -> list[dict[str, Any]]:
        """Every watched robot as the page shows it (module docstring); `selected`: the commanded one."""
        with self._lock:
            self._pending = False
            seen = {ns: w.snapshot() for ns, w in self._watches.items()}
        mine = seen.get(selected)
        now, out = time.monotonic(), []
        for ns in sorted(seen):
            s = seen[ns]
            pose_ok = s.pose_xyyaw is not None and (not s.map_frame or not s.pose_frame or s.pose_frame == s.map_frame)
            same = ns == selected or (mine is not None and s.map_id is not None and s.map_id == mine.map_id)
            out.append({"namespace": ns, "selected": ns == selected,
                        "pose": [round(v, 4) for v in s.pose_xyyaw] if pose_ok else None,
                        "pose_age_s": round(now - s.pose_mono, 2) if s.pose_xyyaw is not None else None,
                        "status": s.status, "reason": s.reason, "map_id": s.map_id, "same_map": same})
        return out

    def close(self) -> None:
        with self._lock:
            watches, self._watches = list(self._watches.values()), {}
        for w in watches:
            w.close()


class Throttle:
    """At most `hz` calls of `flush()` on an asyncio loop; a poke inside the period is flushed at its end."""

    def __init__(self, loop: Any, hz: float, flush: Callable[[], None]):
        self.loop, self.period, self.flush = loop, 1.0 / hz, flush
        self._last, self._scheduled = 0.0, False

    def poke(self) -> None:
        """Call on the loop: flush now, or once at the end of the current period."""
        now = time.monotonic()
        if now - self._last >= self.period:
            self._run()
        elif not self._scheduled:
            self._scheduled = True
            self.loop.call_later(self.period - (now - self._last), self._run)

    def _run(self) -> None:
        self._scheduled, self._last = False, time.monotonic()
        self.flush()


def fleet_event(console: Any) -> dict[str, Any]:
    """{"type": "fleet", "selected", "robots": [...]}: every robot's pose and state for the page."""
    sel = console.selection.namespace
    robots = console.fleet.robots(sel) if console.fleet is not None else []
    return {"type": "fleet", "selected": sel, "robots": robots}
