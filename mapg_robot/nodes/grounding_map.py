"""The live map the grounding node (nodes/grounding_node.py) grounds on, kept current on its worker:
the mapping node's scene graph (the whole graph queried, retried every `graph_retry_s` until it
answers, then the deltas that came, in order; a missed delta queries again) and the free space
rebuilt from it and the newest occupancy grid whenever either changed. With a fixed map
(`map_path`) both do nothing.
"""

from __future__ import annotations

import json
import logging
import time

from mapg_robot.errors import MapgError
from mapg_robot.msgs.nav import occupancy_grid_to_numpy
from mapg_robot.msgs.typestore import deserialize
from mapg_robot.nodes.live_map import freespace_from_grid

log = logging.getLogger(__name__)
STRING, OCCUPANCY_GRID = "std_msgs/msg/String", "nav_msgs/msg/OccupancyGrid"


def sync_graph(node) -> None:
    """Live mode: query the whole graph when needed (retrying), else apply the deltas that came."""
    from mapg_robot.nodes.graph_delta import DeltaError

    if node.source is not None:
        return
    now = time.monotonic()
    if node._need_query and now >= node._next_query_s:
        try:
            node.live.reset(json.loads(node.bus.query(node.cfg.mapping_node.graph_key, timeout_s=0.25)))
            node._need_query = False
        except (MapgError, ValueError) as exc:
            node._next_query_s = now + node.gn.graph_retry_s
            log.debug("scene graph not available: %s", exc)
    while node._deltas:
        cdr = node._deltas.popleft()
        try:
            node.live.apply(json.loads(deserialize(cdr, STRING).data))
        except DeltaError:
            node._need_query, node._next_query_s = True, 0.0  # a delta was missed: the whole graph again
        except Exception as exc:  # undecodable delta: the next query repairs the graph
            node._error(f"a scene-graph delta was rejected: {exc}")
            node._need_query = True


def refresh_freespace(node) -> None:
    """Live mode: rebuild the free space when the graph or /map changed since the last build."""
    if node.source is not None or node.live.doc is None:
        return
    cdr, map_version = node.map_in.get()
    key = (node.live.version, map_version)
    if cdr is None or key == node._fs_key:
        return
    grid, res, origin = occupancy_grid_to_numpy(deserialize(cdr, OCCUPANCY_GRID))
    p = node.cfg.planner
    fs = freespace_from_grid(node.live.graph, grid, res, origin, node.gcfg, p.occupied_threshold, p.free_threshold)
    node._fs, node._fs_key = fs, key
