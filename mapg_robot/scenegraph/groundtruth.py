"""A SceneGraph from the simulator's ground-truth sidecar (design.md section 6, schema "mapg-sim-gt/1").

This is the graph the grounding benchmark runs on: every object with its true label
(distribution {label: 1.0}), synonyms, attributes, box, yaw and front, every room polygon,
the occupancy reference, then rooms assigned (for objects without one) and edges derived.
Objects count as observed once (observations=1) and carry no stamps; the trajectory is not used.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from mapg_robot.scenegraph.io import read_json
from mapg_robot.scenegraph.model import ObjectNode, RoomNode, SceneGraph, SceneGraphError
from mapg_robot.scenegraph.refs import OccupancyRef

GT_SCHEMA_NAME = "mapg-sim-gt"
GT_SCHEMA = f"{GT_SCHEMA_NAME}/1"


def _need(rec: Mapping[str, Any], key: str, where: str) -> Any:
    if key not in rec or rec[key] is None:
        raise SceneGraphError(f"{where} has no \"{key}\" field")
    return rec[key]


def _records(doc: Mapping[str, Any], key: str, where: str) -> list[Mapping[str, Any]]:
    value = doc.get(key, [])
    if not isinstance(value, list) or not all(isinstance(v, Mapping) for v in value):
        raise SceneGraphError(f"{where}: \"{key}\" must be a list of JSON objects")
    return value


def _check_schema(doc: Any, where: str) -> None:
    if not isinstance(doc, Mapping):
        raise SceneGraphError(f"{where} is not a {GT_SCHEMA} file (its top level is not a JSON object)")
    schema = doc.get("schema")
    if not isinstance(schema, str):
        raise SceneGraphError(f"{where} is not a {GT_SCHEMA} file (it has no \"schema\" string)")
    name, _, version = schema.partition("/")
    if name != GT_SCHEMA_NAME:
        raise SceneGraphError(f"{where} is a {schema} file, not a {GT_SCHEMA} ground-truth sidecar")
    if version.split(".")[0] != "1":
        raise SceneGraphError(f"{where} is a {schema} file; this version reads {GT_SCHEMA}")


def _occupancy(rec: Any, where: str) -> OccupancyRef | None:
    if rec is None:
        return None
    if not isinstance(rec, Mapping):
        raise SceneGraphError(f"{where}: \"occupancy\" must be a JSON object")
    origin = _need(rec, "origin", f"{where} occupancy")
    if isinstance(origin, list) and len(origin) == 3:  # Nav2 style [x, y, yaw]
        if origin[2] not in (0, 0.0):
            raise SceneGraphError(f"{where}: occupancy origin yaw must be 0, got {origin[2]!r}")
        origin = origin[:2]
    return OccupancyRef(_need(rec, "resolution", f"{where} occupancy"), origin, _need(rec, "pgm", f"{where} occupancy"))


def _object(rec: Mapping[str, Any], k: int, rooms: Mapping[str, RoomNode]) -> ObjectNode:
    where = f"objects[{k}]"
    oid = _need(rec, "id", where)
    where = f"objects[{k}] ({oid})"
    label = _need(rec, "label", where)
    if not isinstance(label, str) or not label:
        raise SceneGraphError(f"{where} label must be a non-empty string, got {label!r}")
    room = rec.get("room")
    if room is not None and room not in rooms:
        raise SceneGraphError(f"{where} is in room {room!r}, which the sidecar does not list")
    has_front = rec.get("has_front", False)
    return ObjectNode(
        id=oid, labels={label: 1.0}, center=_need(rec, "center", where), size=_need(rec, "size", where),
        yaw=rec.get("yaw", 0.0), has_front=has_front,
        front_confidence=1.0 if has_front is True else 0.0,
        synonyms=rec.get("synonyms") or [], attributes=rec.get("attributes") or {}, room=room, observations=1)


def from_groundtruth(source: str | Path | Mapping[str, Any], *, near_m: float = 1.0, derive: bool = True,
                     created_ns: int | None = None) -> SceneGraph:
    """Build the scene graph of a simulated scene from its sidecar file (path) or parsed dict.

    `created_ns` (optional) is recorded in metadata; the library never reads the clock.
    Malformed input raises SceneGraphError naming the file and the offending record."""
    is_path = isinstance(source, (str, os.PathLike))
    where = str(source) if is_path else "ground-truth sidecar"
    doc = read_json(source, "ground-truth sidecar") if is_path else source
    _check_schema(doc, where)
    try:
        graph = SceneGraph(floor_z=doc.get("floor_z", 0.0))
        graph.occupancy = _occupancy(doc.get("occupancy"), where)
        for k, rec in enumerate(_records(doc, "rooms", where)):
            rwhere = f"rooms[{k}]"
            graph.add_room(RoomNode(_need(rec, "id", rwhere), _need(rec, "label", rwhere),
                                    _need(rec, "polygon", rwhere)))
        for k, rec in enumerate(_records(doc, "objects", where)):
            graph.add_object(_object(rec, k, graph.rooms))
    except SceneGraphError as e:
        raise SceneGraphError(f"{where}: {e}") from None
    graph.metadata = {"source": GT_SCHEMA}
    if is_path:
        graph.metadata["source_path"] = str(source)
    if isinstance(doc.get("seed"), int) and not isinstance(doc.get("seed"), bool):
        graph.metadata["seed"] = int(doc["seed"])
    if created_ns is not None:
        graph.metadata["created_ns"] = int(created_ns)
    graph.assign_rooms(overwrite=False)
    if derive:
        graph.derive_edges(near_m=near_m)
    return graph

