"""Derived structure of a SceneGraph: object -> room assignment, "in"/"near"/"on" edges, re-anchoring.

Conventions (documented in docs/scene_graph_schema.md):
- room of an object: the room polygon containing its center (the smallest one when polygons
  overlap), else the nearest polygon; None when the graph has no rooms.
- "near": the surface distance of two boxes is at most `near_m`. It combines the horizontal
  gap of their footprints with the vertical gap of their height intervals,
  sqrt(gap_xy^2 + gap_z^2); boxes that touch or overlap are at distance 0. Stored once per
  pair, source = the object that comes first in the graph.
- "on": A's bottom is within `on_tol_m` of B's top and their footprints overlap by more than
  `ON_MIN_OVERLAP_M`; the edge is A -"on"-> B (source = the supported object).
- "in": object -> its room, for every object whose room is in the graph.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import TYPE_CHECKING

import numpy as np

from mapg_robot.msgs.geometry import yaw_of
from mapg_robot.scenegraph import geometry as geo

if TYPE_CHECKING:
    from mapg_robot.scenegraph.model import Edge, SceneGraph

#: Footprints must interpenetrate by this much (m) for "on" (edge contact is not support).
ON_MIN_OVERLAP_M = 1e-3


def room_for_points(graph: "SceneGraph", points_xy: np.ndarray) -> list[str | None]:
    """For each `map` point (N, 2): the containing room (smallest), else the nearest room, else None."""
    pts = geo.as_points_xy(points_xy)
    rooms = list(graph.rooms.values())
    if not rooms:
        return [None] * len(pts)
    inside = np.stack([r.contains(pts) for r in rooms])  # (R, N)
    dist = np.stack([r.distance_xy(pts) for r in rooms])  # (R, N)
    area = np.array([r.area_m2 for r in rooms])
    out: list[str | None] = []
    for n in range(len(pts)):
        hits = np.flatnonzero(inside[:, n])
        if len(hits):
            out.append(rooms[int(hits[np.argmin(area[hits])])].id)
        else:
            out.append(rooms[int(np.argmin(dist[:, n]))].id)
    return out


def assign_rooms(graph: "SceneGraph", overwrite: bool = True) -> dict[str, str | None]:
    """Set `room` of every object (or only of those without one); returns object id -> room id."""
    todo = [o for o in graph.objects.values() if overwrite or o.room is None]
    if todo:
        for obj, room in zip(todo, room_for_points(graph, np.array([o.center[:2] for o in todo]))):
            obj.room = room
    return {k: o.room for k, o in graph.objects.items()}


def derive_edges(graph: "SceneGraph", near_m: float = 1.0, on_tol_m: float = 0.05) -> list["Edge"]:
    """The "in", "near" and "on" edges of the graph (see the module docstring), in a deterministic order."""
    from mapg_robot.scenegraph.model import Edge, SceneGraphError

    if not (math.isfinite(near_m) and near_m >= 0 and math.isfinite(on_tol_m) and on_tol_m >= 0):
        raise SceneGraphError(f"near_m and on_tol_m must be non-negative, got {near_m} and {on_tol_m}")
    objs = list(graph.objects.values())
    edges = [Edge(o.id, o.room, "in") for o in objs if o.room is not None and o.room in graph.rooms]
    if len(objs) < 2:
        return edges
    centers = np.array([o.center[:2] for o in objs])
    sizes = np.array([o.size[:2] for o in objs])
    yaws = np.array([o.yaw for o in objs])
    radii = 0.5 * np.hypot(sizes[:, 0], sizes[:, 1])
    zlo = np.array([o.z_min for o in objs])
    zhi = np.array([o.z_max for o in objs])
    gap = np.linalg.norm(centers[:, None, :] - centers[None, :, :], axis=2) - (radii[:, None] + radii[None, :])
    ii, jj = np.nonzero(np.triu(gap <= near_m + 1e-9, k=1))  # coarse: bounding circles
    if len(ii) == 0:
        return edges
    gap_xy, penetration = geo.rect_pairs_gap_xy(centers[ii], yaws[ii], sizes[ii], centers[jj], yaws[jj], sizes[jj])
    gap_z = np.maximum(0.0, np.maximum(zlo[ii], zlo[jj]) - np.minimum(zhi[ii], zhi[jj]))
    near = np.hypot(gap_xy, gap_z) <= near_m
    for i, j, is_near, pen in zip(ii.tolist(), jj.tolist(), near.tolist(), penetration.tolist()):
        a, b = objs[i], objs[j]
        if is_near:
            edges.append(Edge(a.id, b.id, "near"))
        if pen > ON_MIN_OVERLAP_M:
            if abs(zlo[i] - zhi[j]) <= on_tol_m:
                edges.append(Edge(a.id, b.id, "on"))
            elif abs(zlo[j] - zhi[i]) <= on_tol_m:
                edges.append(Edge(b.id, a.id, "on"))
    return edges


def reanchor(graph: "SceneGraph", T_map_keyframe: Mapping[int, np.ndarray]) -> list[str]:
    """Recompute center and yaw of objects from their observation_refs and the given keyframe poses.

    Each observation gives T_map_object = T_map_keyframe @ T_keyframe_object; the object takes
    the mean position and the circular-mean yaw of the observations whose keyframe is known.
    Objects without such observations stay where they are. Returns the ids that moved."""
    moved = []
    for obj in graph.objects.values():
        poses = [np.asarray(T_map_keyframe[r.keyframe_id], dtype=float) @ r.T_keyframe_object
                 for r in obj.observation_refs if r.keyframe_id in T_map_keyframe]
        if not poses:
            continue
        center = np.mean([T[:3, 3] for T in poses], axis=0)
        yaws = np.array([yaw_of(T) for T in poses])
        yaw = geo.wrap_angle(math.atan2(np.sin(yaws).mean(), np.cos(yaws).mean()))
        if not np.array_equal(center, obj.center) or yaw != obj.yaw:
            obj.center, obj.yaw = center, yaw
            moved.append(obj.id)
    return moved
