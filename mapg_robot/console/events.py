"""Browser events of the web console: ConsoleClient updates -> JSON-able dicts (pure, no I/O).

Coordinates stay in the `map` frame (m, rad); grids go as base64 int8 rows (row 0 = lowest y).
"""

from __future__ import annotations

import base64
from typing import Any

import numpy as np

from mapg_robot.console.views import GridView


def _grid_event(kind: str, g: GridView) -> dict[str, Any]:
    h, w = g.grid.shape
    return {"type": kind, "w": int(w), "h": int(h), "res": g.resolution_m, "ox": g.origin_xy[0], "oy": g.origin_xy[1],
            "stamp_ns": g.stamp_ns, "frame": g.frame_id,
            "data": base64.b64encode(np.ascontiguousarray(g.grid, np.int8).tobytes()).decode()}


def _poses(a: np.ndarray | None) -> list[list[float]]:
    return [] if a is None else np.round(np.asarray(a, float), 4).tolist()


def _graph_event(doc: dict[str, Any]) -> dict[str, Any]:
    objs = [{k: o.get(k) for k in ("id", "label", "center", "size", "yaw", "room")} for o in doc.get("objects", [])]
    rooms = [{k: r.get(k) for k in ("id", "label", "polygon")} for r in doc.get("rooms", [])]
    return {"type": "graph", "objects": objs, "rooms": rooms, "version": (doc.get("metadata") or {}).get("version")}


def result_event(res: dict[str, Any]) -> dict[str, Any]:
    """The grounding result for the page (the ledger stays on the bus: it is large)."""
    out = {k: v for k, v in res.items() if k != "ledger"}
    out["query_type"] = out.pop("type", None)  # object_to_world | object_to_object
    return {**out, "type": "result"}


def event_of(kind: str, value: Any) -> dict[str, Any] | None:
    """The browser event of one ConsoleClient update (None: nothing to show)."""
    if kind in ("map", "goal_density"):
        return _grid_event("map" if kind == "map" else "density", value)
    if kind == "pose":
        return {"type": "pose", "x": float(value[0]), "y": float(value[1]), "yaw": float(value[2])}
    if kind == "scene_graph":
        return _graph_event(value)
    if kind in ("goal_candidates", "path", "goal_pose"):
        name = {"goal_candidates": "candidates", "goal_pose": "goal_pose"}.get(kind, kind)
        return {"type": name, "poses": _poses(np.atleast_2d(value))}
    if kind == "trajectory":
        return {"type": "trajectory", "poses": _poses(value.poses_xyyaw[:: max(1, len(value.t_s) // 400)]),
                "duration_s": value.duration_s}
    if kind == "control_state":
        return {**value, "type": "control"}
    if kind == "grounding_result":
        return result_event(value)
    if kind == "plan_result":
        return {**value, "type": "plan"}
    if kind == "status":
        name, h = value
        return {"type": "status", "node": name, "level": h.level, "message": h.message}
    if kind == "reset":
        return {"type": "reset", "reason": str(value)}
    return None
