"""Persistent scene graph: objects, rooms and their relations in `map` (docs/scene_graph_schema.md).

    from mapg_robot.scenegraph import SceneGraph, from_groundtruth, from_hydra
    graph = from_groundtruth("logs/default.gt.json")
    graph.save("maps/scene_graph.json")          # atomic, versioned mapg-scene-graph/1
    graph = SceneGraph.load("maps/scene_graph.json")
"""

from mapg_robot.scenegraph.groundtruth import from_groundtruth
from mapg_robot.scenegraph.hydra import from_hydra
from mapg_robot.scenegraph.io import SCHEMA, load, save
from mapg_robot.scenegraph.model import (
    RELATIONS,
    Edge,
    ObjectNode,
    RoomNode,
    SceneGraph,
    SceneGraphError,
    normalize_label,
)
from mapg_robot.scenegraph.refs import ObservationRef, OccupancyRef

__all__ = [
    "RELATIONS", "SCHEMA", "Edge", "ObjectNode", "ObservationRef", "OccupancyRef", "RoomNode", "SceneGraph",
    "SceneGraphError", "from_groundtruth", "from_hydra", "load", "normalize_label", "save",
]
