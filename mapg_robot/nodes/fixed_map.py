"""A fixed map (`mapg run --map FILE`) on `mapping_node.map_topic`, so consoles show it like a live one.

With a fixed map no mapping node runs, and the planner and grounding nodes read the map from the
file: nothing would publish /map. The planner node publishes its fixed costmap's cells there
(free 0, occupied 100, unknown -1; nav_msgs/OccupancyGrid in the robot's map frame), latched for
late joiners and again every `REPEAT_S` (subscribers without history get it too). The grounding
node answers `mapping_node.graph_key` with the fixed scene graph, as the mapping node would.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np

from mapg_robot.bus.keys import LATCHED_QOS

OCCUPANCY_GRID = "nav_msgs/msg/OccupancyGrid"
REPEAT_S = 5.0


def occupancy_of(costmap: Any) -> np.ndarray:
    """(H, W) int8 occupancy of a Costmap's cells (row 0 = lowest y, as the costmap keeps them)."""
    from mapg_robot.motion.costmap import FREE, OCCUPIED

    cells = np.asarray(costmap.cells)
    out = np.full(cells.shape, -1, np.int8)
    out[cells == FREE] = 0
    out[cells == OCCUPIED] = 100
    return out


def publish_fixed_map(node: Any, costmap: Any, topic: str, frame: str) -> None:
    """Publish `costmap` on `topic` now, latched, and every REPEAT_S from a timer of `node`."""
    from mapg_robot.msgs.nav import occupancy_grid_msg

    pub = node.bus.publisher(topic, OCCUPANCY_GRID, LATCHED_QOS)
    grid, loaded_ns = occupancy_of(costmap), time.time_ns()

    def publish() -> None:
        pub.publish(occupancy_grid_msg(grid, costmap.resolution, tuple(costmap.origin_xy), loaded_ns, frame))

    node.every(1.0 / REPEAT_S, publish, "fixed-map")
    node._subs.append(pub)  # closed with the node


def serve_fixed_graph(node: Any, graph: Any, key: str) -> None:
    """Answer queries on `key` with the whole fixed scene graph (mapg-scene-graph/1), as the mapping node does."""
    from mapg_robot.scenegraph import io as sg_io

    text = sg_io.dumps(graph)
    node._subs.append(node.bus.queryable(key, lambda _key, _payload: text))


def fixed_costmap(path: str | Path, planner_cfg):
    """The Costmap of a fixed map: a map folder, its map.yaml / map.pgm, or a simulator GT JSON's sibling YAML."""
    from mapg_robot.motion.costmap import Costmap

    p = Path(path)
    if p.suffix.lower() == ".json":
        p = p.with_suffix(".yaml") if p.name != "scene_graph.json" else p.parent
    return Costmap.from_map(p, **planner_cfg.costmap_kwargs())
