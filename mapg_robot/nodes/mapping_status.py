"""The mapping node's status and benchmark report (nodes/mapping_node.py): counters, lag, drops, skips."""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from mapg_robot.bench.stats import percentile
from mapg_robot.nodes.base import ERROR, OK, WARN, NodeStatus

ERROR_HOLD_S = 10.0  # the status stays ERROR this long after the newest error
DROP_HOLD_S = 10.0  # ... and WARN this long after the newest dropped input


def mapping_report(node) -> dict[str, Any]:
    """Status values plus lag and snapshot-time percentiles and CPU per message (for benchmarks)."""
    lags, snaps = np.asarray(node.lags_s), np.asarray(node.snapshot_s)
    values = node.status().values
    pct = lambda a, q: percentile(a, q, 4)  # noqa: E731
    return {**values, "lag_p50_s": pct(lags, 50), "lag_p95_s": pct(lags, 95),
            "snapshot_p50_s": pct(snaps, 50), "snapshot_max_s": pct(snaps, 100), "snapshots": int(snaps.size),
            "cpu_ms_per_message": round(1e3 * values["cpu_s"] / node.processed, 3) if node.processed else None,
            "feed_cpu_ms_per_message": round(1e3 * node.feed_cpu_s / node.processed, 3) if node.processed else None,
            "snapshot_cpu_s": round(node.snapshot_cpu_s, 2), "feed_cpu_s": round(node.feed_cpu_s, 2),
            "rooms_cpu_s": round(node.rooms_cpu_s, 2),
            "timers": {t.name: {"runs": t.runs, "missed": t.missed, "max_run_s": round(t.max_run_s, 4)}
                       for t in node.timers}}



def mapping_status(node) -> NodeStatus:
    q = node.queue.stats
    g = node._doc or {}
    lag_s, lag_per_topic = node.lag()
    node.max_lag_s = max(node.max_lag_s, lag_s)
    values = {
        "msgs_per_s_in": round(node.rate_in, 1), "msgs_per_s_done": round(node.rate_done, 1),
        "processed": node.processed, "queue_depth": len(node.queue), "queue_max_depth": q.max_depth,
        "lag_s": round(lag_s, 3), "max_lag_s": round(node.max_lag_s, 3), "lag_per_topic_s": lag_per_topic,
        "wait_s": round(node.wait_s, 3), "max_wait_s": round(node.max_wait_s, 3),
        "dropped": q.dropped, "dropped_per_topic": q.dropped_per_key,
        "skipped": node.shedder.skipped, "skipped_per_topic": node.shedder.skipped_per_topic,
        "held_for_order": len(node.reorder), "out_of_order": node.reorder.late,
        "out_of_order_per_topic": node.reorder.late_counts(),
        "decode_errors": node.decode_errors, "errors": node.errors, "keyframes": len(node.mapper.keyframes),
        "objects": len(g.get("objects", [])), "rooms": len(g.get("rooms", [])), "graph_version": node.version,
        "loop_closures": sum(lc.accepted for lc in node.mapper.pose_graph.loop_closures),
        "looks": node.mapper.stats.looks, "looks_refused": node.mapper.stats.looks_refused,
        "cpu_s": round(time.process_time() - node.cpu0_s, 2),
    }
    if node.last_error is not None and time.monotonic() - node.last_error_s < ERROR_HOLD_S:
        return NodeStatus(ERROR, node.last_error, values)
    behind = f"{lag_s:.1f} s of sensor time behind the newest input"
    if lag_s > node.nc.lag_error_s:
        return NodeStatus(ERROR, f"mapping is {behind} (over {node.nc.lag_error_s:g} s)", values)
    drops = ", ".join(f"{t} {n}" for t, n in sorted(q.dropped_per_key.items()))
    if lag_s > node.nc.lag_warn_s:
        return NodeStatus(WARN, f"mapping is {behind} (over {node.nc.lag_warn_s:g} s)"
                          + (f"; dropped {drops}" if drops else ""), values)
    if q.dropped and time.monotonic() - node.queue.last_drop_s < DROP_HOLD_S:
        return NodeStatus(WARN, f"dropped {q.dropped} messages ({drops}): the mapping thread falls behind the "
                                "sensors", values)
    if not node.mapper.keyframes:
        return NodeStatus(WARN, f"waiting for sensor data on {', '.join(sorted(node.inputs))}", values)
    if node.shedder.skipped and time.monotonic() - node.last_skip_s < DROP_HOLD_S:
        skips = ", ".join(f"{t} {n}" for t, n in sorted(node.shedder.skipped_per_topic.items()))
        return NodeStatus(OK, f"mapping; behind for a while: skipped {node.shedder.skipped} superseded samples "
                              f"({skips}), the newest of each mapped", values)
    return NodeStatus(OK, "mapping", values)
