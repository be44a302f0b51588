"""Why a closed-loop query missed: the live map, objects and pose against the simulator's truth.

For every query of `mapg bench motion` (bench/motion.py) this records, next to the row:
- `pose`: the mapping node's pose when the command went out (`/mapg/pose`, the pose grounding used)
  against the simulator's true pose at that moment (position and yaw error);
- `objects`: for each ground-truth anchor of the query (GtScene, the benchmark's truth), its box
  (label, centre, size) and the live objects near it (label, centre offset, size difference), the
  live object the command was grounded on and which GT object that one really is (nearest centre),
  or "not in the live map" when no live object has its centre within `NEAR_M` of the GT box;
- `free_space`: the live /map against the GT occupancy within `RADIUS_M` of the GT nav pose, in m^2:
  GT-free but live unknown / live occupied, GT-occupied but live free; and the robot's footprint
  disc at the GT nav pose (cells free / unknown / occupied in the live map);
- `grounding`: the result's status, message, nav_reason, anchor, nav pose and the plan results.
`cause(diag, row)` names the likeliest cause in a few words for the miss table.
Poses are map frame (= world with the tour's site frame), metres / radians.
"""

from __future__ import annotations

import math
import threading
from typing import Any

import numpy as np

NEAR_M = 1.0  # a live object with its centre this close to a GT box's footprint is a candidate match
RADIUS_M = 1.0  # free-space comparison radius around the GT nav pose


class LiveProbe:
    """The newest /map and /mapg/pose the nodes publish, kept by subscriptions on the loop's bus."""

    def __init__(self, bus, map_topic: str, pose_topic: str, graph_key: str, status_topic: str | None = None):
        self.bus, self.graph_key = bus, graph_key
        self._lock = threading.Lock()
        self._map = None
        self._pose: tuple[float, float, float] | None = None
        self._status: dict[str, str] = {}
        self._subs = [bus.subscribe(map_topic, "nav_msgs/msg/OccupancyGrid", self._on_map),
                      bus.subscribe(pose_topic, "geometry_msgs/msg/PoseStamped", self._on_pose)]
        if status_topic is not None:
            self._subs.append(bus.subscribe(status_topic, "diagnostic_msgs/msg/DiagnosticArray", self._on_status))

    @classmethod
    def of(cls, loop) -> "LiveProbe":
        mn = loop.cfg.mapping_node
        return cls(loop.bus, mn.map_topic, mn.pose_topic, mn.graph_key, mn.status_topic)

    def _on_status(self, msg, _info) -> None:
        if msg.status:
            st = msg.status[0]
            with self._lock:
                self._status = {"message": st.message, **{kv.key: kv.value for kv in st.values}}

    def mapping_status(self) -> dict[str, Any]:
        """The mapping node's newest status: lag (s of sensor time), drops, keyframes, rates, its message."""
        with self._lock:
            st = dict(self._status)
        keys = ("message", "lag_s", "max_lag_s", "dropped", "dropped_per_topic", "keyframes", "msgs_per_s_in",
                "msgs_per_s_done", "loop_closures", "looks", "looks_refused")
        return {k: st[k] for k in keys if k in st}

    def _on_map(self, msg, _info) -> None:
        with self._lock:
            self._map = msg

    def _on_pose(self, msg, _info) -> None:
        p, q = msg.pose.position, msg.pose.orientation
        yaw = math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))
        with self._lock:
            self._pose = (float(p.x), float(p.y), yaw)

    def pose(self) -> tuple[float, float, float] | None:
        with self._lock:
            return self._pose

    def grid(self):
        """The newest live map as a GridView, or None before the first /map."""
        from mapg_robot.mapping.grid_view import GridView
        from mapg_robot.msgs.nav import occupancy_grid_to_numpy

        with self._lock:
            msg = self._map
        if msg is None:
            return None
        grid, res, origin = occupancy_grid_to_numpy(msg)
        return GridView(grid, res, origin)

    def graph(self, timeout_s: float = 5.0) -> dict[str, Any] | None:
        from mapg_robot.errors import MapgError

        try:
            return self.bus.query_json(self.graph_key, timeout_s=timeout_s)
        except MapgError:
            return None

    def close(self) -> None:
        for s in self._subs:
            s.close()


def _r(v, d: int = 3):
    return None if v is None else [round(float(x), d) for x in v]


def pose_error(live: tuple[float, float, float] | None, truth: tuple[float, float, float]) -> dict[str, Any]:
    if live is None:
        return {"live": None, "gt": _r(truth), "xy_m": None, "yaw_deg": None}
    return {"live": _r(live), "gt": _r(truth), "xy_m": round(math.hypot(live[0] - truth[0], live[1] - truth[1]), 3),
            "yaw_deg": round(math.degrees(abs(math.remainder(live[2] - truth[2], 2 * math.pi))), 2)}


def _live_objects(graph: dict | None) -> list[dict]:
    return list((graph or {}).get("objects") or [])


def object_report(gt, live_objects: list[dict], grounded_id: str | None) -> dict[str, Any]:
    """One GT anchor (GtObject) against the live objects: the near ones and whether it was grounded on."""
    near = []
    for o in live_objects:
        c = np.asarray(o["center"], dtype=float)
        d = float(gt.surface_distance(c[None, :2])[0])
        if d <= NEAR_M:
            off = c[:2] - gt.xy
            near.append({"id": o["id"], "label": o["label"], "offset_m": round(float(np.hypot(*off)), 3),
                         "size": _r(o.get("size")), "size_diff": _r(np.asarray(o.get("size", gt.size)) - gt.size),
                         "same_label": o["label"].lower() in gt.names})
    near.sort(key=lambda n: n["offset_m"])
    return {"gt_id": gt.id, "label": gt.label, "center": _r(gt.center), "size": _r(gt.size),
            "live": near[:3], "in_live_map": any(n["same_label"] for n in near),
            "grounded_on_it": grounded_id is not None and any(n["id"] == grounded_id for n in near)}


def grounded_report(scene, live_objects: list[dict], grounded_id: str | None) -> dict[str, Any] | None:
    """The live object the command was grounded on and the GT object nearest to its centre."""
    o = next((o for o in live_objects if o["id"] == grounded_id), None)
    if o is None:
        return None
    c = np.asarray(o["center"], dtype=float)
    gts = sorted(scene.objects, key=lambda g: float(g.surface_distance(c[None, :2])[0]))
    g = gts[0] if gts else None
    return {"id": o["id"], "label": o["label"], "center": _r(c), "size": _r(o.get("size")),
            "is_gt": None if g is None else g.id, "gt_label": None if g is None else g.label,
            "gt_offset_m": None if g is None else round(float(np.hypot(*(c[:2] - g.xy))), 3)}


def free_space_report(scene, live, goal_xy, radius_m: float = RADIUS_M, footprint_m: float = 0.44) -> dict[str, Any]:
    """Live grid (GridView or None) vs the GT occupancy (scene.pgm_free / pgm_occupied) around goal_xy."""
    res = scene.resolution
    n = int(math.ceil(radius_m / res))
    ax = (np.arange(-n, n + 1) * res)
    X, Y = np.meshgrid(goal_xy[0] + ax, goal_xy[1] + ax)
    disc = np.hypot(X - goal_xy[0], Y - goal_xy[1]) <= radius_m
    pts = np.column_stack([X[disc], Y[disc]])
    col = np.floor((pts[:, 0] - scene.origin[0]) / res).astype(int)
    row = np.floor((pts[:, 1] - scene.origin[1]) / res).astype(int)
    inside = (row >= 0) & (row < scene.pgm_free.shape[0]) & (col >= 0) & (col < scene.pgm_free.shape[1])
    gt_free = np.zeros(len(pts), bool)
    gt_occ = np.zeros(len(pts), bool)
    gt_free[inside] = scene.pgm_free[row[inside], col[inside]]
    gt_occ[inside] = scene.pgm_occupied[row[inside], col[inside]]
    lv = np.full(len(pts), -1, np.int8) if live is None else live.values_at(pts)
    a = res * res
    foot = np.hypot(pts[:, 0] - goal_xy[0], pts[:, 1] - goal_xy[1]) <= footprint_m
    out = {"radius_m": radius_m,
           "gt_free_live_unknown_m2": round(a * np.count_nonzero(gt_free & (lv < 0)), 3),
           "gt_free_live_occupied_m2": round(a * np.count_nonzero(gt_free & (lv > 50)), 3),
           "gt_occupied_live_free_m2": round(a * np.count_nonzero(gt_occ & (lv == 0)), 3),
           "footprint": {"free": int(np.count_nonzero(foot & (lv == 0))),
                         "unknown": int(np.count_nonzero(foot & (lv < 0))),
                         "occupied": int(np.count_nonzero(foot & (lv > 50))),
                         "gt_occupied": int(np.count_nonzero(foot & gt_occ))}}
    return out


def diagnose(scene, query, result: dict | None, live_pose, gt_pose, live_grid, live_graph, plan_results=(),
             mapping: dict | None = None) -> dict:
    """The record described in the module docstring for one query (scene: its seed's GtScene);
    `mapping`: the mapping node's status at command time (LiveProbe.mapping_status)."""
    objs = _live_objects(live_graph)
    anchor = (result or {}).get("anchor") or {}
    gid = anchor.get("id")
    by_id = {o.id: o for o in scene.objects}
    anchors = [by_id[a] for a in (query.anchor_id, query.anchor2_id) if a in by_id]
    nav = query.nav_pose or query.goal
    return {"pose": pose_error(live_pose, gt_pose), "mapping": mapping,
            "objects": [object_report(g, objs, gid) for g in anchors],
            "grounded": grounded_report(scene, objs, gid),
            "live_objects": len(objs),
            "free_space": None if nav is None else free_space_report(scene, live_grid, nav[:2]),
            "grounding": None if result is None else {
                "status": result.get("status"), "message": result.get("message"),
                "nav_reason": result.get("nav_reason"), "clarification": result.get("clarification"),
                "anchor": f"{anchor.get('label')} ({gid})" if gid else None,
                "nav_pose": result.get("nav_pose"), "will_move": result.get("will_move")},
            "plans": [{"status": p.get("status"), "message": p.get("message")} for p in plan_results]}


def cause(row: dict) -> str:
    """The likeliest cause of a miss in a few words (the first that applies, in pipeline order)."""
    d = row.get("diag") or {}
    g = d.get("grounding") or {}
    objs = d.get("objects") or []
    pose = d.get("pose") or {}
    fs = d.get("free_space") or {}
    if row.get("contacts"):  # sim/live_status.py: [t, x, y, yaw, vx, vy, wz, speed before], world frame
        t, x, y, yaw, vx, vy, wz, v0 = row["contacts"][0][:8]
        return (f"collision at ({x:.2f}, {y:.2f}) yaw {math.degrees(yaw):.0f} deg at {v0:.2f} m/s, commanded "
                f"({vx:.2f}, {vy:.2f}, {wz:.2f})")
    if not d:  # no command went out (the operator did not reach the start pose) or no diagnosis
        return f"{row.get('status', '')}: {row.get('message', '')[:70]}"
    if pose.get("xy_m") is not None and (pose["xy_m"] > 0.15 or pose["yaw_deg"] > 5):
        lag = (d.get("mapping") or {}).get("lag_s")
        behind = f" (mapping {float(lag):.1f} s behind)" if lag is not None and float(lag) > 1.0 else ""
        return f"pose error {pose['xy_m']:.2f} m / {pose['yaw_deg']:.1f} deg at command time{behind}"
    missing = [o["label"] for o in objs if not o["in_live_map"]]
    if missing:
        return "not in the live map: " + ", ".join(missing)
    gr = d.get("grounded")
    if gr is not None and objs and gr["is_gt"] not in {o["gt_id"] for o in objs}:
        return f"grounded on the wrong object: live {gr['label']} is GT {gr['gt_label']} ({gr['is_gt']})"
    if g.get("status") != "grounded" or not g.get("will_move"):
        if (fs.get("footprint") or {}).get("unknown"):
            return f"goal in space the live map has not seen free ({fs['footprint']['unknown']} unknown footprint cells)"
        return f"not grounded: {(g.get('message') or g.get('clarification') or '')[:70]}"
    off = [n["offset_m"] for o in objs for n in o["live"] if n["same_label"]][:1]
    if off and off[0] > 0.15:
        return f"anchor mapped {off[0]:.2f} m off"
    if row.get("status") == "failed":
        return f"plan/control: {row.get('message', '')[:70]}"
    return f"arrived {row.get('error_gt_m', float('nan')):.2f} m off (other)"


def miss_table(rows: list[dict]) -> list[tuple[str, ...]]:
    """(run, id, text, status, GT error, cause) for every miss."""
    out = []
    for r in rows:
        if r.get("success"):
            continue
        err = r.get("error_gt_m")
        out.append((str(r.get("run", 0)), r["id"], r["text"][:60], r.get("status", ""),
                    "-" if err is None else f"{err:.2f}", cause(r)))
    return out
