"""Versioned JSON files of the scene graph (schema "mapg-scene-graph/1", docs/scene_graph_schema.md).

- `save` is atomic: the text goes to a temporary file in the target directory, is fsynced,
  then os.replace()d over the target, so a reader sees the old file or the new one, never half.
- Numbers are rounded so files are stable and diffable: metres to 1e-4 (0.1 mm), radians,
  probabilities, quaternions and embeddings to 1e-6. NaN and infinity are rejected both ways.
- `load` accepts "mapg-scene-graph/1" and "mapg-scene-graph/1.<minor>"; unknown keys are
  ignored (additive changes keep the major version); any other major version, or a JSON file
  that is not a scene graph, raises SceneGraphError with one sentence saying what it is.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import stat
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from mapg_robot.scenegraph.model import Edge, ObjectNode, RoomNode, SceneGraph, SceneGraphError
from mapg_robot.scenegraph.places import PlaceNode
from mapg_robot.scenegraph.refs import ObservationRef, OccupancyRef

SCHEMA_NAME = "mapg-scene-graph"
SCHEMA_MAJOR = 1
SCHEMA = f"{SCHEMA_NAME}/{SCHEMA_MAJOR}"

M_DECIMALS = 4  # metres: 0.1 mm
RAD_DECIMALS = 6  # radians
P_DECIMALS = 6  # probabilities, quaternion components, embedding values


def _r(x: float, decimals: int) -> float:
    return round(float(x), decimals) + 0.0  # + 0.0 turns -0.0 into 0.0


def _rl(values: Any, decimals: int) -> list[float]:
    return [_r(v, decimals) for v in values]


# ---------------------------------------------------------------- graph -> document
def _object_record(o: ObjectNode) -> dict[str, Any]:
    rec: dict[str, Any] = {
        "id": o.id, "label": o.label,
        "labels": {k: _r(v, P_DECIMALS) for k, v in o.labels.items()},
        "synonyms": list(o.synonyms), "attributes": dict(o.attributes),
        "center": _rl(o.center, M_DECIMALS), "size": _rl(o.size, M_DECIMALS), "yaw": _r(o.yaw, RAD_DECIMALS),
        "has_front": o.has_front, "front_confidence": _r(o.front_confidence, P_DECIMALS), "room": o.room,
        "observations": o.observations, "first_seen_ns": o.first_seen_ns, "last_seen_ns": o.last_seen_ns,
    }
    if o.observation_refs:
        rec["observation_refs"] = [{"keyframe": r.keyframe_id, "t_xyz": _rl(r.t_xyz, M_DECIMALS),
                                    "q_xyzw": _rl(r.q_xyzw, P_DECIMALS), "stamp_ns": r.stamp_ns}
                                   for r in o.observation_refs]
    if o.embedding is not None:
        rec["embedding"] = _rl(o.embedding, P_DECIMALS)
    if o.source_id is not None:
        rec["source_id"] = o.source_id
    return rec


def to_dict(graph: SceneGraph) -> dict[str, Any]:
    """The JSON document of a graph, with every number already rounded."""
    try:
        json.dumps(graph.metadata, allow_nan=False)
    except (TypeError, ValueError) as e:
        raise SceneGraphError(f"scene graph metadata must be plain finite JSON values ({e})") from None
    occ = graph.occupancy
    doc = {
        "schema": SCHEMA,
        "frame_id": graph.frame_id,
        "floor_z": _r(graph.floor_z, M_DECIMALS),
        "metadata": graph.metadata,
        "occupancy": None if occ is None else {"resolution": _r(occ.resolution, P_DECIMALS),
                                               "origin": _rl(occ.origin_xy, M_DECIMALS), "pgm": occ.pgm},
        "rooms": [{"id": r.id, "label": r.label, "polygon": [_rl(p, M_DECIMALS) for p in r.polygon]}
                  for r in graph.rooms.values()],
        "objects": [_object_record(o) for o in graph.objects.values()],
        "edges": [{"source": e.source, "target": e.target, "relation": e.relation} for e in graph.edges],
    }
    if graph.places:  # an additive key (schema 1): graphs without places are written as before
        doc["places"] = [_place_record(p) for p in graph.places.values()]
    return doc


def _place_record(p: PlaceNode) -> dict[str, Any]:
    rec: dict[str, Any] = {"id": p.id, "kind": p.kind, "position": _rl(p.position, M_DECIMALS),
                           "radius": _r(p.radius, M_DECIMALS),
                           "boundary": None if p.boundary is None else [_rl(q, M_DECIMALS) for q in p.boundary]}
    if p.source_id is not None:
        rec["source_id"] = p.source_id
    return rec


def _compact(value: Any) -> str:
    return json.dumps(value, separators=(", ", ": "), ensure_ascii=False, allow_nan=False)


def dumps(graph: SceneGraph) -> str:
    """The file text: top-level keys one per line, one room / object / edge per line."""
    doc = to_dict(graph)
    try:
        json.dumps(doc, allow_nan=False)
    except ValueError:
        bad = [o.id for o in graph.objects.values()
               if not all(np.all(np.isfinite(v)) for v in (o.center, o.size, [o.yaw]))]
        raise SceneGraphError(f"cannot save the scene graph: {', '.join(bad) or 'a value'} holds a non-finite "
                              "number") from None
    lines = ["{"]
    for k, (key, value) in enumerate(doc.items()):
        comma = "," if k < len(doc) - 1 else ""
        if isinstance(value, list) and value:
            lines.append(f"  {json.dumps(key)}: [")
            lines += [f"    {_compact(v)}{',' if m < len(value) - 1 else ''}" for m, v in enumerate(value)]
            lines.append(f"  ]{comma}")
        else:
            lines.append(f"  {json.dumps(key)}: {_compact(value)}{comma}")
    return "\n".join(lines + ["}"]) + "\n"


def save(graph: SceneGraph, path: str | Path) -> Path:
    """Write the graph atomically (temp file in the same directory, fsync, os.replace); returns the path."""
    p = Path(path)
    text = dumps(graph)  # fails before the disk is touched
    parent = p.parent
    if not parent.is_dir():
        raise SceneGraphError(f"cannot write scene graph {p}: directory {parent} does not exist")
    try:
        mode = stat.S_IMODE(p.stat().st_mode) if p.exists() else 0o644
        fd, tmp = tempfile.mkstemp(prefix=f".{p.name}.", suffix=".tmp", dir=parent)
    except OSError as e:
        raise SceneGraphError(f"cannot write scene graph {p}: {e.strerror or e}") from e
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, mode)
        os.replace(tmp, p)
    except BaseException as e:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        if isinstance(e, OSError):
            raise SceneGraphError(f"cannot write scene graph {p}: {e.strerror or e}") from e
        raise
    with contextlib.suppress(OSError):  # make the rename itself durable
        dfd = os.open(parent, os.O_RDONLY)
        try:
            os.fsync(dfd)
        finally:
            os.close(dfd)
    return p


# ---------------------------------------------------------------- document -> graph
def _reject_constant(name: str) -> float:
    raise ValueError(f"non-finite number {name}")


def _finite_float(text: str) -> float:
    v = float(text)
    if not math.isfinite(v):
        raise ValueError(f"number {text} overflows to infinity")
    return v


def parse_json(text: str, source: str) -> Any:
    """Parse JSON text, rejecting NaN / Infinity / overflowing numbers, as SceneGraphError."""
    try:
        return json.loads(text, parse_constant=_reject_constant, parse_float=_finite_float)
    except json.JSONDecodeError as e:
        raise SceneGraphError(f"{source} is not valid JSON (line {e.lineno}, column {e.colno}: {e.msg})") from None
    except ValueError as e:
        raise SceneGraphError(f"{source} contains a {e}, which scene graphs do not allow") from None


def read_json(path: str | Path, what: str = "scene graph file") -> Any:
    """Read and parse a JSON file; missing, unreadable or invalid files raise SceneGraphError."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise SceneGraphError(f"{what} {p} does not exist") from None
    except IsADirectoryError:
        raise SceneGraphError(f"{what} {p} is a directory, not a file") from None
    except (OSError, UnicodeDecodeError) as e:
        raise SceneGraphError(f"cannot read {what} {p}: {getattr(e, 'strerror', None) or e}") from None
    return parse_json(text, str(p))


def check_schema(doc: Any, source: str) -> None:
    """Raise SceneGraphError unless `doc` is a mapg-scene-graph document of major version 1."""
    if not isinstance(doc, dict):
        raise SceneGraphError(f"{source} is not a {SCHEMA} file (its top level is not a JSON object)")
    schema = doc.get("schema")
    if schema is None:
        if "nodes" in doc and "edges" in doc:
            raise SceneGraphError(f"{source} looks like a Hydra / spark_dsg scene graph, not a {SCHEMA} file; "
                                  "import it with mapg_robot.scenegraph.hydra.from_hydra")
        raise SceneGraphError(f"{source} is not a {SCHEMA} file (it has no \"schema\" field)")
    if not isinstance(schema, str):
        raise SceneGraphError(f"{source} has a \"schema\" field that is not a string: {schema!r}")
    name, _, version = schema.partition("/")
    if name != SCHEMA_NAME:
        hint = "; build a scene graph from it with from_groundtruth" if name == "mapg-sim-gt" else ""
        raise SceneGraphError(f"{source} is a {schema} file, not a {SCHEMA} file{hint}")
    major = version.split(".")[0]
    if not major.isdigit():
        raise SceneGraphError(f"{source} has an unreadable schema version {schema!r}; this version reads {SCHEMA}")
    if int(major) != SCHEMA_MAJOR:
        raise SceneGraphError(f"{source} is a {schema} file; this version reads {SCHEMA}")


def _field(rec: dict[str, Any], key: str, where: str, default: Any = ...) -> Any:
    if key in rec and rec[key] is not None:
        return rec[key]
    if default is ...:
        raise SceneGraphError(f"{where} has no \"{key}\" field")
    return default


def _list(doc: dict[str, Any], key: str, source: str) -> list[Any]:
    value = doc.get(key) or []
    if not isinstance(value, list) or not all(isinstance(v, dict) for v in value):
        raise SceneGraphError(f"{source}: \"{key}\" must be a list of JSON objects")
    return value


def _room(rec: dict[str, Any], where: str) -> RoomNode:
    return RoomNode(_field(rec, "id", where), _field(rec, "label", where), _field(rec, "polygon", where))


def _object(rec: dict[str, Any], where: str) -> ObjectNode:
    labels = rec.get("labels")
    if labels is None:
        labels = {_field(rec, "label", where): 1.0}
    refs, refs_in = [], _field(rec, "observation_refs", where, [])
    if not isinstance(refs_in, list):
        raise SceneGraphError(f"{where} observation_refs must be a list")
    for k, r in enumerate(refs_in):
        w = f"{where} observation_refs[{k}]"
        if not isinstance(r, dict):
            raise SceneGraphError(f"{w} must be a JSON object")
        refs.append(ObservationRef(_field(r, "keyframe", w), _field(r, "t_xyz", w),
                                   _field(r, "q_xyzw", w, (0.0, 0.0, 0.0, 1.0)), _field(r, "stamp_ns", w, 0)))
    return ObjectNode(
        id=_field(rec, "id", where), labels=labels, center=_field(rec, "center", where),
        size=_field(rec, "size", where), yaw=_field(rec, "yaw", where, 0.0),
        has_front=_field(rec, "has_front", where, False), front_confidence=rec.get("front_confidence"),
        synonyms=_field(rec, "synonyms", where, []), attributes=_field(rec, "attributes", where, {}),
        room=rec.get("room"), observations=_field(rec, "observations", where, 0),
        first_seen_ns=_field(rec, "first_seen_ns", where, 0), last_seen_ns=_field(rec, "last_seen_ns", where, 0),
        observation_refs=refs, embedding=rec.get("embedding"), source_id=rec.get("source_id"))


def from_dict(doc: Any, source: str = "scene graph") -> SceneGraph:
    """Build a SceneGraph from a parsed mapg-scene-graph/1 document (validated)."""
    check_schema(doc, source)
    try:
        graph = SceneGraph(frame_id=_field(doc, "frame_id", source, "map"),
                           floor_z=_field(doc, "floor_z", source, 0.0))
        if not isinstance(graph.frame_id, str) or not graph.frame_id:
            raise SceneGraphError(f"frame_id must be a non-empty string, got {graph.frame_id!r}")
        meta = _field(doc, "metadata", source, {})
        if not isinstance(meta, dict):
            raise SceneGraphError("\"metadata\" must be a JSON object")
        graph.metadata = meta
        occ = doc.get("occupancy")
        if occ is not None:
            if not isinstance(occ, dict):
                raise SceneGraphError("\"occupancy\" must be a JSON object or null")
            graph.occupancy = OccupancyRef(_field(occ, "resolution", "occupancy"),
                                           _field(occ, "origin", "occupancy"), _field(occ, "pgm", "occupancy"))
        for k, rec in enumerate(_list(doc, "rooms", source)):
            graph.add_room(_room(rec, f"rooms[{k}]"))
        for k, rec in enumerate(_list(doc, "objects", source)):
            graph.add_object(_object(rec, f"objects[{k}]"))
        for k, rec in enumerate(_list(doc, "places", source)):
            w = f"places[{k}]"
            p = PlaceNode(_field(rec, "id", w), _field(rec, "kind", w), _field(rec, "position", w),
                          rec.get("boundary"), _field(rec, "radius", w, 0.0), rec.get("source_id"))
            if p.id in graph.places:
                raise SceneGraphError(f"{w}: place {p.id} is listed twice")
            graph.places[p.id] = p
        for k, rec in enumerate(_list(doc, "edges", source)):
            w = f"edges[{k}]"
            e = Edge(_field(rec, "source", w), _field(rec, "target", w), _field(rec, "relation", w))
            targets = graph.rooms if e.relation == "in" else graph.objects
            if e.source not in graph.objects or e.target not in targets:
                kind = "room" if e.relation == "in" else "object"
                raise SceneGraphError(f"{w} ({e.source} {e.relation} {e.target}) must join an object to "
                                      f"an existing {kind}")
            graph.edges.append(e)
    except SceneGraphError as e:
        raise SceneGraphError(f"{source}: {e}") from None
    return graph


def load(path: str | Path) -> SceneGraph:
    """Read a scene graph file written by `save` (any mapg-scene-graph/1.x)."""
    return from_dict(read_json(path), source=str(path))
