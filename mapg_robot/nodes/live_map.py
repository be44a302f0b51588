"""The map a consumer node keeps from the mapping node: the scene graph (query + deltas) and free space.

`LiveGraph` holds the `mapg-scene-graph/1` document: the whole graph from the `mapg/scene_graph`
queryable, then the `mapg-scene-graph-delta/1` updates (nodes/graph_delta.py); a delta that does
not apply (one was missed) says so and the owner queries again. `freespace_from_grid` is the
grounding's free space from a nav_msgs/OccupancyGrid and the graph, built as for a map folder
(`grounding.sources`): occupancy thresholds of the planner, object footprints, and free cells
farther than `map_source.rooms_margin_m` from every room dropped.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from mapg_robot.errors import MapgError
from mapg_robot.nodes.graph_delta import apply_delta, graph_version


class LiveGraph:
    """The newest scene-graph document and its SceneGraph (built on first use after a change)."""

    def __init__(self) -> None:
        self.doc: dict[str, Any] | None = None
        self._graph = None

    @property
    def version(self) -> int:
        """`metadata.version` of the document (-1 before the first one)."""
        return -1 if self.doc is None else graph_version(self.doc)

    def reset(self, doc: dict[str, Any]) -> None:
        """Take a whole document (a query answer); raises MapgError when it is not a scene graph."""
        if not isinstance(doc, dict) or not str(doc.get("schema", "")).startswith("mapg-scene-graph/"):
            raise MapgError("the scene-graph answer is not a mapg-scene-graph document")
        self.doc, self._graph = doc, None

    def apply(self, delta: dict[str, Any]) -> bool:
        """Apply one delta; True when the graph changed. DeltaError when it does not apply (query again)."""
        if self.doc is None:
            return False  # the query answer is still to come; it contains this delta or a later state
        before = self.version
        self.doc = apply_delta(self.doc, delta)
        changed = self.version != before
        if changed:
            self._graph = None
        return changed

    @property
    def graph(self):
        """The SceneGraph of the document (None before the first one); SceneGraphError if it is malformed."""
        if self.doc is None:
            return None
        if self._graph is None:
            from mapg_robot.scenegraph.io import from_dict

            self._graph = from_dict(self.doc, "the mapping node's scene graph")
        return self._graph


def freespace_from_grid(graph, grid: np.ndarray, resolution: float, origin_xy: tuple[float, float], gcfg,
                        occupied_threshold: int = 65, free_threshold: int = 25):
    """The grounding's FreeSpace of an OccupancyGrid (H, W) int8 (row 0 = lowest y) and a scene graph."""
    from mapg_robot.grounding.freespace import FreeSpace
    from mapg_robot.grounding.kernels import AnchorGeom
    from mapg_robot.grounding.sources import _restrict_to_rooms

    sp = gcfg.spatial
    objs = [AnchorGeom.from_object(o, sp.front_confidence_min) for o in graph.objects.values()]
    fs = FreeSpace.from_occupancy(grid, resolution, origin_xy, objs, occupied_thresh=occupied_threshold,
                                  free_thresh=free_threshold, floor_z=graph.floor_z, block_height_m=sp.block_height_m)
    fs.source = "the live occupancy grid"
    margin = gcfg.map_source.rooms_margin_m
    if margin is not None and graph.rooms:
        fs, _ = _restrict_to_rooms(fs, graph, margin)
    return fs
