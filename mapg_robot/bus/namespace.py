"""Per-robot namespaces: where a robot's topics and mapg/** keys live when `robot.namespace` is set.

    resolve_topic("/scan_left", "/robot1")        -> "/robot1/scan_left"   (key 30/robot1/scan_left/...)
    resolve_topic("scan_left", "/robot1")         -> "/robot1/scan_left"   (ROS: relative names)
    resolve_topic("/robot1/scan_left", "/robot1") -> "/robot1/scan_left"   (already under it: unchanged)
    resolve_topic("/clock", "/robot1", ["/clock"]) -> "/clock"             (bus.global_topics stay global)
    raw_key("mapg/command", "/robot1")            -> "mapg/%robot1/command"
    namespace_of_raw_key("mapg/%robot1/command")  -> "/robot1"

The names in mapg's configs are written for one robot and read as that robot's names: with a namespace
every one of them, absolute or relative, moves under it, which is the key a ROS 2 node launched with
`--ros-args -r __ns:=/robot1` gets for its relative names (docs/decisions.md, "Per-robot namespaces").
Only the names in `bus.global_topics` keep the ROS rule "an absolute name ignores the namespace". With
the root namespace "/" (the default) nothing changes: every key is what it was without namespaces.

Our own raw keys (`mapg/command`, `mapg/scene_graph`, ...) get the namespace mangled into one chunk
after `mapg/` (rmw_zenoh mangles '/' to '%' in its liveliness keys the same way): one chunk whatever the
depth of the namespace, and no raw key of ours starts with '%', so a robot named /sim or /nodes never
meets `mapg/sim/...` or the presence tokens `mapg/nodes/...`.
"""

from __future__ import annotations

from collections.abc import Iterable

from mapg_robot.bus.keys import SLASH_REPLACEMENT, fully_qualified_topic, mangle_name
from mapg_robot.config.bus import check_namespace
from mapg_robot.errors import MapgError

ROOT = "/"
RAW_PREFIX = "mapg/"


def normalize_namespace(namespace: str) -> str:
    """'/robot1', 'robot1/' -> '/robot1'; '' or '/' -> '/'; MapgError unless every segment is a ROS name."""
    try:
        return check_namespace(namespace)
    except ValueError as exc:
        raise MapgError(str(exc)) from None


def resolve_topic(topic: str, namespace: str = ROOT, global_topics: Iterable[str] = ()) -> str:
    """The fully qualified name of a config's `topic` on the bus of a robot in `namespace` (module docstring)."""
    ns = normalize_namespace(namespace)
    fq = fully_qualified_topic(topic, ns)
    if ns == ROOT or fq in global_topics or fq == ns or fq.startswith(ns + "/"):
        return fq
    return ns + fq


def raw_key(key: str, namespace: str = ROOT) -> str:
    """A `mapg/...` key (or key expression) of a robot in `namespace`: 'mapg/<%ns>/...' (unchanged at '/')."""
    ns = normalize_namespace(namespace)
    if not key.startswith(RAW_PREFIX) or "//" in key or key.endswith("/"):
        raise MapgError(f"raw key '{key}' must be a clean key under '{RAW_PREFIX}**' (ROS keys are managed by the bus)")
    rest = key[len(RAW_PREFIX):]
    if ns == ROOT or rest.startswith(SLASH_REPLACEMENT):
        return key
    return f"{RAW_PREFIX}{mangle_name(ns)}/{rest}"


def namespace_of_raw_key(key: str) -> str:
    """The namespace a raw key was made for ('/' for one without)."""
    rest = key[len(RAW_PREFIX):] if key.startswith(RAW_PREFIX) else key
    first = rest.split("/", 1)[0]
    return first.replace(SLASH_REPLACEMENT, "/") if first.startswith(SLASH_REPLACEMENT) else ROOT


def topic_pattern(pattern: str, namespace: str = ROOT) -> str:
    """A topic pattern ('**', 'mapg/*/status/**') of a robot in `namespace`: 'robot1/mapg/*/status/**'."""
    ns = normalize_namespace(namespace)
    p = pattern.strip("/") or "**"
    return p if ns == ROOT else f"{ns.strip('/')}/{p}"
