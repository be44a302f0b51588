"""Scene-graph deltas (`mapg-scene-graph-delta/1`): what changed between two graph documents.

Pure functions on the JSON documents of `scenegraph.io.to_dict` (schema in
docs/scene_graph_schema.md, section "Live updates"). The mapping node publishes one delta per
change on its updates topic and answers the whole graph on its queryable; a consumer queries
once, then applies deltas whose `base_version` equals its graph's `metadata.version`, and
queries again when it sees a gap.
"""

from __future__ import annotations

import copy
from typing import Any

from mapg_robot.errors import MapgError

DELTA_SCHEMA = "mapg-scene-graph-delta/1"
_WHOLE = ("rooms", "edges", "floor_z", "frame_id")  # sent whole when they change


class DeltaError(MapgError):
    """A delta that does not apply to the graph at hand (wrong base version or schema)."""


def graph_version(doc: dict[str, Any]) -> int:
    """The version a graph document carries (`metadata.version`, 0 when absent)."""
    return int((doc.get("metadata") or {}).get("version", 0))


def make_delta(prev: dict[str, Any] | None, cur: dict[str, Any], version: int, stamp_ns: int) -> dict[str, Any] | None:
    """The delta taking `prev` (None = empty graph) to `cur`, or None when nothing changed.

    `version` is the version `cur` gets (the delta's `base_version` is `version - 1`);
    `stamp_ns` is the data time of `cur` (newest sensor stamp, ns).
    """
    old = {o["id"]: o for o in (prev or {}).get("objects", [])}
    new = {o["id"]: o for o in cur.get("objects", [])}
    delta: dict[str, Any] = {
        "schema": DELTA_SCHEMA, "version": int(version), "base_version": int(version) - 1, "stamp_ns": int(stamp_ns),
        "added": [o for k, o in new.items() if k not in old],
        "updated": [o for k, o in new.items() if k in old and old[k] != o],
        "removed": [k for k in old if k not in new],
    }
    for key in _WHOLE:
        if prev is None or prev.get(key) != cur.get(key):
            delta[key] = cur.get(key)
    if not (delta["added"] or delta["updated"] or delta["removed"] or any(k in delta for k in _WHOLE)):
        return None
    return delta


def apply_delta(doc: dict[str, Any], delta: dict[str, Any]) -> dict[str, Any]:
    """A new graph document: `doc` with `delta` applied (`doc` is not modified).

    A delta the document already contains (`version` <= its version, e.g. one that crossed the
    query) leaves it as it is. Raises DeltaError when the schema is not ours or the delta is
    newer than the next one (`base_version` > the document's version: a delta was missed, query
    the whole graph again). New objects are appended; object order carries no meaning.
    """
    if delta.get("schema") != DELTA_SCHEMA:
        raise DeltaError(f"not a {DELTA_SCHEMA} message (schema {delta.get('schema')!r})")
    have = graph_version(doc)
    if int(delta["version"]) <= have:
        return copy.deepcopy(doc)
    if int(delta["base_version"]) != have:
        raise DeltaError(f"delta {delta['version']} applies to version {delta['base_version']}, "
                         f"the graph is at version {have}; query the whole graph again")
    out = copy.deepcopy(doc)
    gone = set(delta["removed"])
    changed = {o["id"]: o for o in delta["updated"]}
    objects = [changed.get(o["id"], o) for o in out.get("objects", []) if o["id"] not in gone]
    known = {o["id"] for o in objects}
    missing = sorted(set(changed) - known)
    if missing:
        raise DeltaError(f"delta {delta['version']} updates objects the graph does not have: {', '.join(missing)}")
    out["objects"] = objects + [copy.deepcopy(o) for o in delta["added"]]
    for key in _WHOLE:
        if key in delta:
            out[key] = copy.deepcopy(delta[key])
    out.setdefault("metadata", {})["version"] = int(delta["version"])
    out["metadata"]["stamp_ns"] = int(delta["stamp_ns"])
    return out
