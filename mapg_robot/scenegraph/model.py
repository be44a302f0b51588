"""The persistent scene graph: objects, rooms, relations. Pure data and small geometry, no I/O.

Frames (design.md section 2): everything is in `map` (REP-103: x forward, y left, z up), SI
units, radians. An object's frame has its origin at the box center, +x = the object's front
(meaningful only when `has_front`), +z up; `yaw` turns it about +z of `map`; `size` is the
box extent along the object's own x, y, z. Library code never reads the wall clock: stamps
(`first_seen_ns`, `metadata["created_ns"]`, ...) are always passed in.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from mapg_robot.msgs.geometry import se2_matrix
from mapg_robot.scenegraph import geometry as geo
from mapg_robot.scenegraph.places import PlaceNode
from mapg_robot.scenegraph.refs import ObservationRef, OccupancyRef
from mapg_robot.scenegraph.validate import (  # noqa: F401  (SceneGraphError, normalize_label re-exported)
    SceneGraphError,
    as_vec,
    finite,
    nonneg_int,
    normalize_label,
    normalized_labels,
)

#: Relations an Edge may carry: object -> room "in", object <-> object "near", object -> support "on".
RELATIONS = ("in", "near", "on")
#: Yaws within this much outside [-pi, pi] are kept as given (files store 6 decimals: round(pi, 6) > pi).
YAW_SLACK_RAD = 1e-6


@dataclass(eq=False)
class ObjectNode:
    """One object instance. `labels` is a normalised vote distribution; `label` its argmax."""

    id: str
    labels: dict[str, float]
    center: np.ndarray
    size: np.ndarray
    yaw: float = 0.0
    has_front: bool = False
    front_confidence: float | None = None  # None -> 1.0 with a front, 0.0 without
    synonyms: list[str] = field(default_factory=list)
    attributes: dict[str, str] = field(default_factory=dict)
    room: str | None = None
    observations: int = 0
    first_seen_ns: int = 0
    last_seen_ns: int = 0
    observation_refs: list[ObservationRef] = field(default_factory=list)
    embedding: np.ndarray | None = None  # slot for a CLIP-style feature (optional plug-in)
    source_id: str | None = None  # id in the data it was imported from (e.g. Hydra "O(12)")

    def __post_init__(self) -> None:
        if not isinstance(self.id, str) or not self.id:
            raise SceneGraphError(f"object id must be a non-empty string, got {self.id!r}")
        where = f"object {self.id}"
        self.labels = normalized_labels(self.labels, where)
        self.center = as_vec(self.center, 3, f"{where} center")
        self.size = as_vec(self.size, 3, f"{where} size")
        if np.any(self.size < 0):
            raise SceneGraphError(f"{where} size must not be negative, got {self.size.tolist()}")
        yaw = finite(self.yaw, f"{where} yaw")  # wrapped to [-pi, pi) only when outside it by > 1e-6,
        self.yaw = yaw if abs(yaw) <= math.pi + YAW_SLACK_RAD else geo.wrap_angle(yaw)  # so 6-decimal files stay exact
        if not isinstance(self.has_front, (bool, np.bool_)):
            raise SceneGraphError(f"{where} has_front must be true or false, got {self.has_front!r}")
        self.has_front = bool(self.has_front)
        fc = (1.0 if self.has_front else 0.0) if self.front_confidence is None else self.front_confidence
        self.front_confidence = finite(fc, f"{where} front_confidence")
        if not 0.0 <= self.front_confidence <= 1.0:
            raise SceneGraphError(f"{where} front_confidence must be within [0, 1], got {fc}")
        if isinstance(self.synonyms, str) or not all(isinstance(s, str) for s in self.synonyms):
            raise SceneGraphError(f"{where} synonyms must be a list of strings, got {self.synonyms!r}")
        self.synonyms = list(self.synonyms)
        if not isinstance(self.attributes, Mapping) or not all(
                isinstance(k, str) and isinstance(v, str) for k, v in self.attributes.items()):
            raise SceneGraphError(f"{where} attributes must map strings to strings, got {self.attributes!r}")
        self.attributes = dict(self.attributes)
        if self.room is not None and (not isinstance(self.room, str) or not self.room):
            raise SceneGraphError(f"{where} room must be a room id or null, got {self.room!r}")
        self.observations = nonneg_int(self.observations, f"{where} observations")
        self.first_seen_ns = nonneg_int(self.first_seen_ns, f"{where} first_seen_ns")
        self.last_seen_ns = nonneg_int(self.last_seen_ns, f"{where} last_seen_ns")
        if not all(isinstance(r, ObservationRef) for r in self.observation_refs):
            raise SceneGraphError(f"{where} observation_refs must be ObservationRef records")
        self.observation_refs = list(self.observation_refs)
        if self.embedding is not None:
            e = np.asarray(self.embedding, dtype=float).reshape(-1)
            if not np.all(np.isfinite(e)):
                raise SceneGraphError(f"{where} embedding must be finite")
            self.embedding = e
        if self.source_id is not None and not isinstance(self.source_id, str):
            raise SceneGraphError(f"{where} source_id must be a string or null, got {self.source_id!r}")

    # ---- semantics
    @property
    def label(self) -> str:
        """The most probable label (ties: alphabetical first)."""
        return min(self.labels.items(), key=lambda kv: (-kv[1], kv[0]))[0]

    @property
    def label_confidence(self) -> float:
        return self.labels[self.label]

    # ---- geometry
    @property
    def T_map_object(self) -> np.ndarray:
        """4x4 pose of the object frame in `map`."""
        return se2_matrix(self.center[0], self.center[1], self.yaw, self.center[2])

    @property
    def front_dir_map(self) -> np.ndarray:
        """(3,) unit +x of the object frame in `map` (horizontal); the front only when has_front."""
        return np.array([math.cos(self.yaw), math.sin(self.yaw), 0.0])

    @property
    def z_min(self) -> float:
        """Height (m) of the box bottom in `map`."""
        return float(self.center[2] - 0.5 * self.size[2])

    @property
    def z_max(self) -> float:
        """Height (m) of the box top in `map`."""
        return float(self.center[2] + 0.5 * self.size[2])

    def footprint_polygon(self) -> np.ndarray:
        """(4, 2) box footprint in `map`, counter-clockwise from the object's (-x, -y) corner."""
        return geo.rect_corners_xy(self.center[0], self.center[1], self.yaw, self.size[0], self.size[1])

    def corners_map(self) -> np.ndarray:
        """(8, 3) box corners in `map`: the bottom face as in footprint_polygon(), then the top face."""
        fp = self.footprint_polygon()
        bottom = np.column_stack([fp, np.full(4, self.z_min)])
        top = np.column_stack([fp, np.full(4, self.z_max)])
        return np.vstack([bottom, top])

    def contains_xy(self, points_xy: np.ndarray) -> np.ndarray:
        """(N,) True where a `map` point (N, 2) lies inside or on the box footprint."""
        return self.distance_to_surface_xy(points_xy) <= geo.BOUNDARY_EPS_M

    def distance_to_surface_xy(self, points_xy: np.ndarray) -> np.ndarray:
        """(N,) horizontal distance (m) from `map` points (N, 2) to the box footprint; 0 inside."""
        return geo.rect_distance_xy(points_xy, self.center[0], self.center[1], self.yaw, self.size[0], self.size[1])

    def copy(self) -> "ObjectNode":
        return copy.deepcopy(self)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, ObjectNode):
            return NotImplemented
        same_emb = (self.embedding is None and other.embedding is None) or (
            self.embedding is not None and other.embedding is not None
            and np.array_equal(self.embedding, other.embedding))
        return (self.id == other.id and self.labels == other.labels and np.array_equal(self.center, other.center)
                and np.array_equal(self.size, other.size) and self.yaw == other.yaw
                and self.has_front == other.has_front and self.front_confidence == other.front_confidence
                and self.synonyms == other.synonyms and self.attributes == other.attributes
                and self.room == other.room and self.observations == other.observations
                and self.first_seen_ns == other.first_seen_ns and self.last_seen_ns == other.last_seen_ns
                and self.observation_refs == other.observation_refs and same_emb
                and self.source_id == other.source_id)


@dataclass(eq=False)
class RoomNode:
    """A room: a label ("kitchen") and its floor polygon (K, 2) in `map`."""

    id: str
    label: str
    polygon: np.ndarray

    def __post_init__(self) -> None:
        if not isinstance(self.id, str) or not self.id:
            raise SceneGraphError(f"room id must be a non-empty string, got {self.id!r}")
        if not isinstance(self.label, str) or not self.label:
            raise SceneGraphError(f"room {self.id} label must be a non-empty string, got {self.label!r}")
        try:
            p = np.asarray(self.polygon, dtype=float)
        except (TypeError, ValueError):
            raise SceneGraphError(f"room {self.id} polygon must be a list of [x, y] points") from None
        if p.ndim != 2 or p.shape[1] != 2 or len(p) < 3 or not np.all(np.isfinite(p)):
            raise SceneGraphError(f"room {self.id} polygon must be at least 3 finite [x, y] points")
        if abs(geo.polygon_area(p)) <= 0.0:
            raise SceneGraphError(f"room {self.id} polygon has zero area")
        self.polygon = p

    def contains(self, points_xy: np.ndarray) -> np.ndarray:
        """(N,) True where a `map` point (N, 2) is inside or on the room polygon."""
        return geo.polygon_contains_xy(self.polygon, points_xy)

    def distance_xy(self, points_xy: np.ndarray) -> np.ndarray:
        """(N,) distance (m) from `map` points to the room polygon; 0 inside."""
        return geo.polygon_distance_xy(self.polygon, points_xy)

    @property
    def area_m2(self) -> float:
        return abs(geo.polygon_area(self.polygon))

    @property
    def centroid_xy(self) -> np.ndarray:
        """(2,) area centroid of the polygon."""
        p = self.polygon
        cross = p[:, 0] * np.roll(p[:, 1], -1) - np.roll(p[:, 0], -1) * p[:, 1]
        a = 0.5 * cross.sum()
        return np.array([((p[:, 0] + np.roll(p[:, 0], -1)) * cross).sum(),
                         ((p[:, 1] + np.roll(p[:, 1], -1)) * cross).sum()]) / (6.0 * a)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, RoomNode):
            return NotImplemented
        return self.id == other.id and self.label == other.label and np.array_equal(self.polygon, other.polygon)


@dataclass(frozen=True)
class Edge:
    """A relation: object -"in"-> room, object -"near"- object, object -"on"-> its support."""

    source: str
    target: str
    relation: str

    def __post_init__(self) -> None:
        if self.relation not in RELATIONS:
            raise SceneGraphError(f"edge relation must be one of {', '.join(RELATIONS)}, got {self.relation!r}")
        if not isinstance(self.source, str) or not isinstance(self.target, str) or self.source == self.target:
            raise SceneGraphError(f"edge {self.source!r} -> {self.target!r} must join two different node ids")


@dataclass(eq=False)
class SceneGraph:
    """Objects, rooms and places by id (insertion-ordered), relations, and where the occupancy map is."""

    objects: dict[str, ObjectNode] = field(default_factory=dict)
    rooms: dict[str, RoomNode] = field(default_factory=dict)
    edges: list[Edge] = field(default_factory=list)
    frame_id: str = "map"
    floor_z: float = 0.0
    occupancy: OccupancyRef | None = None
    metadata: dict[str, Any] = field(default_factory=dict)  # source, created_ns (passed in), seed ...
    places: dict[str, PlaceNode] = field(default_factory=dict)  # free space the graph holds (Hydra places)

    def __post_init__(self) -> None:
        self.floor_z = finite(self.floor_z, "floor_z")
        for key, node in list(self.objects.items()):
            if key != node.id:
                raise SceneGraphError(f"object stored under {key!r} has id {node.id!r}")
        for key, room in list(self.rooms.items()):
            if key != room.id:
                raise SceneGraphError(f"room stored under {key!r} has id {room.id!r}")

    # ---- editing
    def add_object(self, obj: ObjectNode, replace: bool = False) -> ObjectNode:
        if obj.id in self.objects and not replace:
            raise SceneGraphError(f"object {obj.id} is already in the scene graph")
        if obj.id in self.rooms:
            raise SceneGraphError(f"object id {obj.id} is already used by a room")
        self.objects[obj.id] = obj
        return obj

    def remove_object(self, object_id: str) -> ObjectNode:
        """Remove an object and every edge that mentions it."""
        if object_id not in self.objects:
            raise SceneGraphError(f"there is no object {object_id} in the scene graph")
        self.edges = [e for e in self.edges if object_id not in (e.source, e.target)]
        return self.objects.pop(object_id)

    def add_room(self, room: RoomNode, replace: bool = False) -> RoomNode:
        if room.id in self.rooms and not replace:
            raise SceneGraphError(f"room {room.id} is already in the scene graph")
        if room.id in self.objects:
            raise SceneGraphError(f"room id {room.id} is already used by an object")
        self.rooms[room.id] = room
        return room

    def new_object_id(self, label: str) -> str:
        """The next free id "<label>_<n>" (spaces become underscores), e.g. "chair_3"."""
        stem = normalize_label(label).replace(" ", "_") or "object"
        n = 0
        while f"{stem}_{n}" in self.objects or f"{stem}_{n}" in self.rooms:
            n += 1
        return f"{stem}_{n}"

    # ---- queries
    def objects_by_label(self, label: str, include_synonyms: bool = False) -> list[ObjectNode]:
        """Objects whose most probable label is `label` (case/underscore-insensitive), in graph order."""
        want = normalize_label(label)
        return [o for o in self.objects.values() if normalize_label(o.label) == want
                or (include_synonyms and want in {normalize_label(s) for s in o.synonyms})]

    def room_of_xy(self, point_xy: Iterable[float]) -> str | None:
        """The room containing the point (smallest such room), else the nearest room, else None."""
        from mapg_robot.scenegraph.relations import room_for_points

        return room_for_points(self, np.asarray(list(point_xy), dtype=float)[None, :2])[0]

    def edges_of(self, node_id: str, relation: str | None = None) -> list[Edge]:
        return [e for e in self.edges if node_id in (e.source, e.target) and relation in (None, e.relation)]

    # ---- derived structure
    def assign_rooms(self, overwrite: bool = True) -> dict[str, str | None]:
        """Set each object's room from its center (containing polygon, else nearest); returns id -> room."""
        from mapg_robot.scenegraph.relations import assign_rooms

        return assign_rooms(self, overwrite=overwrite)

    def derive_edges(self, near_m: float = 1.0, on_tol_m: float = 0.05) -> list[Edge]:
        """Replace `edges` with "in", "near" (surface distance <= near_m) and "on" relations."""
        from mapg_robot.scenegraph.relations import derive_edges

        self.edges = derive_edges(self, near_m=near_m, on_tol_m=on_tol_m)
        return self.edges

    def reanchor(self, T_map_keyframe: Mapping[int, np.ndarray]) -> list[str]:
        """Move objects with their re-optimised keyframes; returns the ids that moved."""
        from mapg_robot.scenegraph.relations import reanchor

        return reanchor(self, T_map_keyframe)

    def delta(self, other: "SceneGraph") -> dict[str, list[str]]:
        """Object ids added, removed and changed going from this graph to `other`."""
        return {
            "added": [k for k in other.objects if k not in self.objects],
            "removed": [k for k in self.objects if k not in other.objects],
            "changed": [k for k, o in self.objects.items() if k in other.objects and other.objects[k] != o],
        }

    # ---- persistence (delegates to scenegraph.io)
    def save(self, path: str | Path) -> Path:
        from mapg_robot.scenegraph import io

        return io.save(self, path)

    @classmethod
    def load(cls, path: str | Path) -> "SceneGraph":
        from mapg_robot.scenegraph import io

        return io.load(path)

    def copy(self) -> "SceneGraph":
        return copy.deepcopy(self)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, SceneGraph):
            return NotImplemented
        return (list(self.objects) == list(other.objects) and self.objects == other.objects
                and list(self.rooms) == list(other.rooms) and self.rooms == other.rooms
                and self.edges == other.edges and self.frame_id == other.frame_id
                and self.floor_z == other.floor_z and self.occupancy == other.occupancy
                and self.metadata == other.metadata and self.places == other.places)

    def __repr__(self) -> str:
        return (f"SceneGraph({len(self.objects)} objects, {len(self.rooms)} rooms, {len(self.edges)} edges, "
                f"frame_id={self.frame_id!r})")
