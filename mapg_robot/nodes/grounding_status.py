"""The grounding node's status (nodes/grounding_node.py): its counters and what it waits for."""

from __future__ import annotations

import time

from mapg_robot.nodes.base import ERROR, OK, WARN, NodeStatus

ERROR_HOLD_S = 10.0


def grounding_status(node) -> NodeStatus:
    """The grounding node's DiagnosticStatus: counts, the map in use, the newest result, errors held 10 s."""
    graph = node._graph()
    last = node.last or {}
    values = {"commands": node.handled, "grounded": node.grounded, "stops": node.stops, "errors": node.errors,
              "refined": node.refined, "stale_refused": node.age.refused,
              "queued": len(node.commands), "dropped": node.commands.stats.dropped,
              "graph_version": None if node.source is not None else node.live.version,
              "objects": 0 if graph is None else len(graph.objects),
              "map": "fixed" if node.source is not None else ("yes" if node._fs is not None else "no"),
              "poses": node.pose.received, "last_command": last.get("query", ""),
              "last_status": last.get("status", ""), "last_ms": last.get("elapsed_ms")}
    if node.failure:
        return NodeStatus(ERROR, node.failure, values)
    if node.last_error is not None and time.monotonic() - node.last_error_s < ERROR_HOLD_S:
        return NodeStatus(ERROR, node.last_error, values)
    if graph is None:
        return NodeStatus(WARN, f"waiting for the scene graph on {node.cfg.mapping_node.graph_key}", values)
    if node._fs is None:
        return NodeStatus(WARN, f"waiting for the occupancy grid on {node.cfg.mapping_node.map_topic}", values)
    return NodeStatus(OK, f"ready: {len(graph.objects)} objects, {len(graph.rooms)} rooms", values)

