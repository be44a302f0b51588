"""Export a map as an MCAP file that Foxglove's 3D panel shows out of the box.

Topics (ROS 2 profile, ros2msg schemas, CDR; all geometry in the graph's frame, `map`):

- `/scene` foxglove_msgs/msg/SceneUpdate, one message: an entity per object ("object/<id>":
  a CubePrimitive oriented box coloured by room, a billboard TextPrimitive "label confidence"
  above it, an ArrowPrimitive out of the front face when `has_front`) and an entity per room
  ("room/<id>": a LinePrimitive outline loop on the floor and its name). Each entity carries
  the node's fields as KeyValuePair metadata (shown when you click it in Foxglove).
- `/map` nav_msgs/msg/OccupancyGrid (ROS semantics: 0 free, 100 occupied, -1 unknown).
- `/trajectory` nav_msgs/msg/Path: the base_link poses in `map`, each with its own stamp.
- `/tf` tf2_msgs/msg/TFMessage map -> base_link at every trajectory stamp (the robot moves
  along its path on playback), `/tf_static` the robot's calibrated base_link -> sensor frames.

The scene, map, path and static TF are stamped (header and log time) at the first trajectory
stamp, so they are visible for the whole playback; without a trajectory, at `stamp_ns`.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from mapg_robot.errors import MapgError
from mapg_robot.msgs.geometry import matrix_from_xyz_quat, pose_msg, se2_matrix, stamp_from_ns
from mapg_robot.msgs.typestore import msg_class
from mapg_robot.viz.map_png import _ROOM_COLOURS

SCENE_TYPE = "foxglove_msgs/msg/SceneUpdate"
NO_ROOM_RGBA = (0.6, 0.6, 0.6, 0.55)
BOX_ALPHA = 0.55
TEXT_RGBA = (1.0, 1.0, 1.0, 1.0)
LABEL_FONT_M = 0.15  # object label height (m, world units)
ROOM_FONT_M = 0.35
OUTLINE_M = 0.04  # room outline thickness (m)
FRONT_ARROW_M = 0.35  # arrow length out of the front face (m)

StaticTf = tuple[str, str, np.ndarray]  # (parent, child, T_parent_child 4x4)


@dataclass(frozen=True)
class FoxgloveExport:
    """What an export wrote: the file, messages per topic, scene entities, the scene stamp (ns)."""

    path: Path
    messages: dict[str, int]
    entities: int
    stamp_ns: int
    notes: list[str] = field(default_factory=list)


# ---------------------------------------------------------------- scene entities (pure)
def _hex_rgba(hex_colour: str, alpha: float) -> tuple[float, float, float, float]:
    h = hex_colour.lstrip("#")
    return (int(h[0:2], 16) / 255.0, int(h[2:4], 16) / 255.0, int(h[4:6], 16) / 255.0, alpha)


def room_colours(graph) -> dict[str, tuple[float, float, float, float]]:
    """room id -> RGBA (0..1), the same palette and order as the map PNG."""
    return {rid: _hex_rgba(_ROOM_COLOURS[k % len(_ROOM_COLOURS)], 1.0) for k, rid in enumerate(graph.rooms)}


def _colour(rgba: Sequence[float]) -> Any:
    r, g, b, a = (float(v) for v in rgba)
    return msg_class("foxglove_msgs/msg/Color")(r=r, g=g, b=b, a=a)


def _kv(pairs: dict[str, Any]) -> list[Any]:
    KeyValuePair = msg_class("foxglove_msgs/msg/KeyValuePair")
    return [KeyValuePair(key=k, value=v if isinstance(v, str) else json.dumps(v)) for k, v in pairs.items()]


def _text(T: np.ndarray, text: str, font_m: float, rgba: Sequence[float]) -> Any:
    return msg_class("foxglove_msgs/msg/TextPrimitive")(
        pose=pose_msg(T), billboard=True, font_size=float(font_m), scale_invariant=False,
        color=_colour(rgba), text=text)


def _entity(entity_id: str, frame_id: str, stamp_ns: int, metadata: dict[str, Any], **primitives: list[Any]) -> Any:
    kinds = ("arrows", "cubes", "spheres", "cylinders", "lines", "triangles", "texts", "models")
    Duration = msg_class("builtin_interfaces/msg/Duration")
    return msg_class("foxglove_msgs/msg/SceneEntity")(
        timestamp=stamp_from_ns(stamp_ns), frame_id=frame_id, id=entity_id, lifetime=Duration(sec=0, nanosec=0),
        frame_locked=False, metadata=_kv(metadata), **{k: list(primitives.get(k, [])) for k in kinds})


def object_entity(obj, rgba: Sequence[float], frame_id: str, stamp_ns: int) -> Any:
    """Entity "object/<id>": oriented box (pose T_map_object, size along the object's x, y, z),
    a label above it, and an arrow out of the front face when the object has a front."""
    T = obj.T_map_object
    box = msg_class("foxglove_msgs/msg/CubePrimitive")(
        pose=pose_msg(T), size=msg_class("geometry_msgs/msg/Vector3")(
            x=float(obj.size[0]), y=float(obj.size[1]), z=float(obj.size[2])),
        color=_colour((*rgba[:3], BOX_ALPHA)))
    label_T = se2_matrix(obj.center[0], obj.center[1], 0.0, obj.z_max + 0.6 * LABEL_FONT_M)
    texts = [_text(label_T, f"{obj.label} {obj.label_confidence:.2f}", LABEL_FONT_M, TEXT_RGBA)]
    arrows = []
    if obj.has_front:
        tail_T = T @ se2_matrix(0.5 * float(obj.size[0]), 0.0, 0.0)
        head = 0.35 * FRONT_ARROW_M
        arrows.append(msg_class("foxglove_msgs/msg/ArrowPrimitive")(
            pose=pose_msg(tail_T), shaft_length=FRONT_ARROW_M - head, shaft_diameter=0.03,
            head_length=head, head_diameter=0.08,
            color=_colour((*rgba[:3], max(0.3, float(obj.front_confidence))))))
    meta = {"kind": "object", "id": obj.id, "label": obj.label,
            "labels": {k: round(v, 4) for k, v in obj.labels.items()}, "room": obj.room or "",
            "center_m": [round(float(v), 4) for v in obj.center], "size_m": [round(float(v), 4) for v in obj.size],
            "yaw_rad": round(float(obj.yaw), 6), "has_front": obj.has_front,
            "front_confidence": round(float(obj.front_confidence), 4), "observations": obj.observations,
            "synonyms": obj.synonyms, "attributes": obj.attributes}
    return _entity(f"object/{obj.id}", frame_id, stamp_ns, meta, cubes=[box], texts=texts, arrows=arrows)


def room_entity(room, rgba: Sequence[float], floor_z: float, frame_id: str, stamp_ns: int, n_objects: int) -> Any:
    """Entity "room/<id>": the floor polygon as a closed line just above the floor, and its name."""
    Point = msg_class("geometry_msgs/msg/Point")
    Line = msg_class("foxglove_msgs/msg/LinePrimitive")
    z = float(floor_z) + 0.01
    outline = Line(type=Line.LINE_LOOP, pose=pose_msg(np.eye(4)), thickness=OUTLINE_M, scale_invariant=False,
                   points=[Point(x=float(x), y=float(y), z=z) for x, y in room.polygon], color=_colour(rgba),
                   colors=[], indices=np.zeros(0, dtype=np.uint32))
    cx, cy = room.centroid_xy
    name = _text(se2_matrix(cx, cy, 0.0, z + 0.05), room.label, ROOM_FONT_M, rgba)
    meta = {"kind": "room", "id": room.id, "label": room.label, "area_m2": round(room.area_m2, 3),
            "objects": n_objects}
    return _entity(f"room/{room.id}", frame_id, stamp_ns, meta, lines=[outline], texts=[name])


def scene_update_msg(graph, stamp_ns: int) -> Any:
    """foxglove_msgs/SceneUpdate with one entity per object and one per room (frame graph.frame_id)."""
    colours = room_colours(graph)
    per_room: dict[str, int] = {}
    for o in graph.objects.values():
        per_room[o.room or ""] = per_room.get(o.room or "", 0) + 1
    entities = [object_entity(o, colours.get(o.room or "", NO_ROOM_RGBA), graph.frame_id, stamp_ns)
                for o in graph.objects.values()]
    entities += [room_entity(r, colours[r.id], graph.floor_z, graph.frame_id, stamp_ns, per_room.get(r.id, 0))
                 for r in graph.rooms.values()]
    return msg_class(SCENE_TYPE)(deletions=[], entities=entities)


# ---------------------------------------------------------------- the MCAP file
def _trajectory_rows(trajectory: np.ndarray | None) -> np.ndarray | None:
    if trajectory is None:
        return None
    rows = np.asarray(trajectory, dtype=float)
    if rows.ndim != 2 or rows.shape[1] != 8 or not np.all(np.isfinite(rows)):
        raise MapgError("the trajectory must be finite (N, 8) rows 't x y z qx qy qz qw'")
    return rows[np.argsort(rows[:, 0], kind="stable")] if len(rows) else None


def _default_stamp(graph) -> int:
    created = graph.metadata.get("created_ns")
    if isinstance(created, int) and created >= 0:
        return created
    return max((o.last_seen_ns for o in graph.objects.values()), default=0)


def export_foxglove(out: str | Path, graph, occupancy=None, trajectory: np.ndarray | None = None,
                    static_tf: Sequence[StaticTf] = (), base_frame: str = "base_link",
                    stamp_ns: int | None = None) -> FoxgloveExport:
    """Write `out` (MCAP, atomically: temp file, fsync, rename) from a SceneGraph, an optional
    occupancy GridView and optional (N, 8) TUM rows of T_map_base (stamps in s)."""
    from mapg_robot.logio.writer import McapLogWriter
    from mapg_robot.msgs.nav import pose_stamped_msg, tf_message, transform_stamped_msg

    rows = _trajectory_rows(trajectory)
    poses_ns = [] if rows is None else [int(round(t * 1e9)) for t in rows[:, 0]]
    t0 = poses_ns[0] if poses_ns else int(_default_stamp(graph) if stamp_ns is None else stamp_ns)
    frame = graph.frame_id
    counts: dict[str, int] = {}
    out = Path(out)
    if out.is_dir():
        raise MapgError(f"cannot write {out}: it is a directory; give an .mcap file path")

    def put(w: McapLogWriter, topic: str, msgtype: str, msg: Any, t_ns: int) -> None:
        w.write(topic, msgtype, msg, t_ns)
        counts[topic] = counts.get(topic, 0) + 1

    scene = scene_update_msg(graph, t0)
    try:
        with McapLogWriter(out) as w:
            if static_tf:
                put(w, "/tf_static", "tf2_msgs/msg/TFMessage",
                    tf_message([transform_stamped_msg(T, p, c, t0) for p, c, T in static_tf]), t0)
            if occupancy is not None:
                put(w, "/map", "nav_msgs/msg/OccupancyGrid", occupancy.to_msg(t0, frame), t0)
            put(w, "/scene", SCENE_TYPE, scene, t0)
            if rows is not None:
                Ts = [matrix_from_xyz_quat(r[1:4], r[4:8]) for r in rows]
                path = msg_class("nav_msgs/msg/Path")(
                    header=msg_class("std_msgs/msg/Header")(stamp=stamp_from_ns(t0), frame_id=frame),
                    poses=[pose_stamped_msg(T, t, frame) for T, t in zip(Ts, poses_ns)])
                put(w, "/trajectory", "nav_msgs/msg/Path", path, t0)
                for T, t in zip(Ts, poses_ns):
                    tf = tf_message([transform_stamped_msg(T, frame, base_frame, t)])
                    put(w, "/tf", "tf2_msgs/msg/TFMessage", tf, t)
    except OSError as e:
        raise MapgError(f"cannot write {out}: {e.strerror or e}") from None
    return FoxgloveExport(out, counts, len(scene.entities), t0)


def _map_robot_frames(map_dir: Path) -> tuple[list[StaticTf], str, list[str]]:
    """Static TF edges of the robot named in the map's config.resolved.yaml, its base frame, notes."""
    import yaml

    from mapg_robot.calibration import load_calibration

    cfg_path = map_dir / "config.resolved.yaml"
    try:
        robot = (yaml.safe_load(cfg_path.read_text()) or {}).get("robot") or {}
    except (OSError, yaml.YAMLError, AttributeError):
        return [], "base_link", [f"{cfg_path.name} is missing or unreadable, so /tf_static was left out"]
    base = str((robot.get("frames") or {}).get("base") or "base_link")
    robot_id = robot.get("id")
    if not isinstance(robot_id, str):
        return [], base, [f"{cfg_path.name} names no robot, so /tf_static was left out"]
    try:
        return load_calibration(robot_id).edges(), base, []
    except MapgError as e:
        return [], base, [f"/tf_static left out: {e}"]


def export_map_folder(map_dir: str | Path, out: str | Path | None = None) -> FoxgloveExport:
    """Export a folder written by `mapg map` (default output: <map_dir>/scene.mcap).

    Raises MapgError (one sentence) if the folder is not a map or a file in it is corrupt."""
    from mapg_robot.eval.trajectory import load_tum
    from mapg_robot.mapping.map_store import open_map_dir
    from mapg_robot.mapping.occupancy import load_map
    from mapg_robot.scenegraph.model import SceneGraph

    d = open_map_dir(map_dir)
    graph = SceneGraph.load(d / "scene_graph.json")
    occupancy = load_map(d / "map.yaml")
    trajectory = load_tum(d / "trajectory.tum")
    static_tf, base, notes = _map_robot_frames(d)
    res = export_foxglove(d / "scene.mcap" if out is None else out, graph, occupancy, trajectory,
                          static_tf=static_tf, base_frame=base)
    return FoxgloveExport(res.path, res.messages, res.entities, res.stamp_ns, notes)

