"""When a console's picture of the robot is out of date: a new run or a new map frame.

A console left running across runs would otherwise keep the old live map, scene graph, path and
trajectory (and draw the new pose over them in the wrong frame). The map's publisher coming back
as a new process (its presence token, bus/presence.py: `mapping` for a live map, `planner` for a
fixed one from `mapg run --map`), or a map in another frame than the one before, resets
everything map-related: `ConsoleClient` clears its `latest` fields and emits ("reset", reason);
the web page clears its layers and view, the terminal prints the reason.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import Any

#: fields of `Latest` that belong to one map session (statuses and the control state stay)
SESSION_FIELDS = ("map", "pose_xyyaw", "goal_density", "goal_pose_xyyaw", "goal_candidates_xyyaw", "path_xyyaw",
                  "trajectory", "grounding_result", "plan_result", "scene_graph")
WATCHED = ("mapping", "planner")


def clear_session(latest: Any) -> None:
    """Forget everything of the previous map session in a `Latest`."""
    for name in SESSION_FIELDS:
        setattr(latest, name, None)


def frame_change(old: Any, new: Any) -> str | None:
    """The reset reason when the map `new` (GridView) is in another frame than `old`, else None."""
    if old is None or not getattr(old, "frame_id", "") or old.frame_id == new.frame_id:
        return None
    return f"the map is now in frame '{new.frame_id}' (was '{old.frame_id}')"


class SessionWatch:
    """Calls `on_reset(reason)` when a watched node comes back as a new process after it was gone."""

    def __init__(self, bus: Any, on_reset: Callable[[str], None]):
        from mapg_robot.bus.presence import PresenceWatch

        self.on_reset = on_reset
        self._lock = threading.Lock()
        self._alive: dict[str, set[str]] = {}
        self._seen: set[str] = set()
        self._watch = PresenceWatch(bus, on_instance=self._on_instance)

    def _on_instance(self, name: str, zid: str, alive: bool) -> None:
        if name not in WATCHED:
            return
        with self._lock:
            inst = self._alive.setdefault(name, set())
            restarted = alive and name in self._seen and not inst
            (inst.add if alive else inst.discard)(zid)
            self._seen.add(name)
        if restarted:
            self.on_reset(f"the {name} node restarted (a new run): the old map, path and goals are cleared")

    def close(self) -> None:
        self._watch.close()
