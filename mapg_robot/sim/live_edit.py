"""Changes to a running `LiveSim` world: boxes dropped in after the start, muted sensor topics.

Requests come from any thread (the bus queryable `edit_key(live)`, a benchmark) and are applied on
the simulator's own thread at its next step, so the physics and the sensors see a consistent world;
`request` waits for that and returns the reply. Operations (JSON objects):

- `{"op": "add_box", "center": [x, y], "size": [sx, sy, sz], "yaw": 0.0}`: a box standing on the
  floor, in `map`, seen by the lidars and the depth camera (the ray-casting scene) and solid for the
  base (its collision obstacles). Refused when it would overlap the robot.
- `{"op": "clear_boxes"}`: every dropped box removed (the scene is rebuilt).
- `{"op": "mute", "topic": "/scan_left", "muted": true}`: stop (or resume) publishing one topic.
- `{"op": "mark"}`: restart the minimum true clearance (`status().min_clearance_m`) from now.
- `{"op": "reset", "pose": [x, y, yaw]}`: the robot at rest at `pose` (default: the start pose), the
  Twists still in flight dropped (`LiveSim.reset`): how a benchmark in another process starts a run.
Every reply has `ok`, `t_s` (sim time of the change) and `stamp_ns` (its stamp on the bus).
"""

from __future__ import annotations

import math
import queue
import threading
from typing import Any

import numpy as np

from mapg_robot.errors import MapgError


def edit_key(live) -> str:
    """The queryable of the edits: next to `live.status_key` (mapg/sim/status -> mapg/sim/edit)."""
    return live.status_key.rsplit("/", 1)[0] + "/edit"


def box_corners(center, size, yaw: float) -> np.ndarray:
    """(4, 2) counter-clockwise map corners of a box's footprint."""
    cx, cy = (float(v) for v in center[:2])
    hx, hy = float(size[0]) / 2, float(size[1]) / 2
    c, s = math.cos(yaw), math.sin(yaw)
    local = np.array([[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy]])
    return local @ np.array([[c, s], [-s, c]]) + np.array([cx, cy])


OPS = ("add_box", "clear_boxes", "mute", "mark", "reset")


class WorldEdits:
    """The edit queue of one LiveSim (`sim`); `apply_pending` runs on the simulator's thread."""

    def __init__(self, sim):
        self.sim = sim
        self._queue: queue.Queue = queue.Queue()
        self.boxes: list[dict[str, Any]] = []
        self.muted: set[str] = set()
        self.running = False  # LiveSim.run sets it: requests then wait for the sim thread
        self._base_obstacles = sim.base.obstacles

    def request(self, op: dict[str, Any], timeout_s: float = 5.0) -> dict[str, Any]:
        """Apply `op` (see the module docstring); MapgError on a bad one or when the sim does not step."""
        if not isinstance(op, dict) or op.get("op") not in OPS:
            raise MapgError(f"a world edit is a JSON object with op: {' | '.join(OPS)}")
        if not self.running:
            return self._apply(op)
        done, out = threading.Event(), {}
        self._queue.put((op, done, out))
        if not done.wait(timeout_s):
            raise MapgError(f"the simulator did not apply the edit within {timeout_s:g} s")
        if "error" in out:
            raise MapgError(out["error"])
        return out["reply"]

    def apply_pending(self) -> None:
        while True:
            try:
                op, done, out = self._queue.get_nowait()
            except queue.Empty:
                return
            try:
                out["reply"] = self._apply(op)
            except (MapgError, ValueError, TypeError, KeyError) as exc:
                out["error"] = str(exc) if isinstance(exc, MapgError) else f"bad world edit {op}: {exc}"
            done.set()

    def _apply(self, op: dict[str, Any]) -> dict[str, Any]:
        sim = self.sim
        kind = op["op"]
        if kind == "add_box":
            from mapg_robot.sim.scene import box_surface

            center, size = [float(v) for v in op["center"]][:2], [float(v) for v in op["size"]]
            yaw = float(op.get("yaw", 0.0))
            if len(size) != 3 or min(size) <= 0 or not all(map(math.isfinite, center + size + [yaw])):
                raise MapgError("add_box needs a finite center [x, y], a positive size [sx, sy, sz] and a yaw")
            corners = box_corners(center, size, yaw)
            obstacles = sim.base.obstacles.with_polygons([corners])
            if obstacles.clearance(sim.base.pose[:2]) < sim.radius:
                raise MapgError(f"a box at ({center[0]:g}, {center[1]:g}) would overlap the robot")
            sim.base.obstacles = obstacles
            sim.suite.scene.add(box_surface(center, size, yaw, sim.world.floor_z))
            self.boxes.append({"center": center, "size": size, "yaw": yaw})
        elif kind == "clear_boxes":
            from mapg_robot.sim.scene import build_scene

            sim.base.obstacles = self._base_obstacles
            sim.suite.scene = build_scene(sim.world)
            self.boxes.clear()
        elif kind == "mute":
            topic = str(op["topic"])
            if topic not in sim._pubs:
                raise MapgError(f"the simulator publishes no topic '{topic}' (it has: {', '.join(sorted(sim._pubs))})")
            (self.muted.add if op.get("muted", True) else self.muted.discard)(topic)
        elif kind == "mark":
            sim.min_clearance_m = math.inf
        elif kind == "reset":
            pose = op.get("pose")
            if pose is not None and (not isinstance(pose, list) or len(pose) != 3):
                raise MapgError("reset takes a pose [x, y, yaw] (or none for the start pose)")
            sim.reset(None if pose is None else tuple(float(v) for v in pose))
        sim.min_clearance_m = min(sim.min_clearance_m, sim.clearance_m())
        return {"ok": True, "op": kind, "t_s": sim.t, "stamp_ns": sim._ns(sim.t), "boxes": len(self.boxes),
                "muted": sorted(self.muted)}
