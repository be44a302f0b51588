"""Rooms for a scene graph that has none: segmented from the free space of its places, named by contents.

A Hydra graph exported without its room layer (a ZED run with room detection off, or an older
build) still holds the 2D places whose boundaries cover the free floor. Rooms come from that floor
as Hydra's own room detection does from its places: the free space is segmented at its doorways
(`mapping.rooms.segment_rooms`: distance transform, watershed, merging across openings wider than a
door; kept on disk by the floor grid's digest, rooms_cache.py), each object joins the room its box center is in, and a room is named by what stands in it
(`mapping.rooms_hints.ROOM_HINTS`: a bed -> bedroom, a toilet -> bathroom ...). Objects with a broad label
("appliance", "storage") vote with their fine-label posterior (`fine_posterior.posterior`: an
appliance box of a fridge's size votes "kitchen" with P(fridge)). A room without enough votes is a
"hallway" when long and narrow, else an unnamed "room". All of it is a guess the source's notes say.
"""

from __future__ import annotations

import math

import numpy as np

from mapg_robot.grounding import lexical
from mapg_robot.grounding.fine_posterior import posterior
from mapg_robot.grounding.freespace import FreeSpace
from mapg_robot.scenegraph.model import RoomNode, SceneGraph

#: an object whose center is outside every room joins the nearest one within this distance (m)
JOIN_M = 0.6
#: rooms smaller than this (m^2) are not added
MIN_AREA_M2 = 1.5


def _class_probs(label: str, size: np.ndarray) -> dict[str, float]:
    post = posterior(label, size)
    return post if post else {lexical.normalize(label): 1.0}


def room_votes(graph: SceneGraph, room_id: str) -> dict[str, float]:
    """{room label: hint weight} from the objects in the room, broad labels through their fine posterior."""
    from mapg_robot.mapping.rooms_hints import ROOM_HINTS

    votes: dict[str, float] = {}
    for o in graph.objects.values():
        if o.room != room_id:
            continue
        probs = _class_probs(o.label, o.size)
        for room, hints in ROOM_HINTS.items():
            w = sum(p * hints.get(f, 0.0) for f, p in probs.items())
            if w > 0:
                votes[room] = votes.get(room, 0.0) + w
    return votes


def _elongation(poly: np.ndarray) -> float:
    p = poly - poly.mean(axis=0)
    ev = np.linalg.eigvalsh(np.cov(p.T))
    return float(math.sqrt(ev[1] / max(ev[0], 1e-12)))


def _places_floor(graph: SceneGraph, fs: FreeSpace) -> np.ndarray | None:
    """The places' own floor on the free space's grid: cracks of one cell between neighbouring places
    closed, not the wider ones (the free space closes 0.3 m cracks, and with them the walls between rooms)."""
    from mapg_robot.grounding.graph_freespace import rasterize
    from mapg_robot.gridops import binary_closing

    polys = [p.boundary for p in graph.places.values() if p.boundary is not None and len(p.boundary) >= 3]
    if not polys:
        return None
    places = rasterize([np.asarray(p, float)[:, :2] for p in polys], fs.origin, fs.resolution, fs.free.shape)
    yy, xx = np.mgrid[-1:2, -1:2]
    return binary_closing(places, xx * xx + yy * yy <= 1) | places


def rooms_from_places(graph: SceneGraph, fs: FreeSpace) -> dict[str, str]:
    """Add rooms (ids "room_k") to a graph without rooms and assign its objects; returns room id -> label."""
    from mapg_robot.grounding.rooms_cache import segmented
    from mapg_robot.mapping.rooms_hints import ROOM_HINT_MIN
    from mapg_robot.scenegraph import geometry as geo

    if graph.rooms or fs is None or not fs.free.any():
        return {}
    floor = _places_floor(graph, fs)
    if floor is None or not floor.any():
        return {}
    grid = np.where(floor, 0, 100).astype(np.int8)
    rooms = [r for r in segmented(grid, fs.resolution, fs.origin)  # kept on disk by the grid's digest
             if abs(geo.polygon_area(r.polygon)) >= MIN_AREA_M2]
    if len(rooms) < 2:  # one region is the whole floor: no rooms told apart
        return {}
    for r in rooms:
        graph.add_room(RoomNode(r.id, "room", r.polygon))
    for o in graph.objects.values():
        xy = np.asarray(o.center[:2], float)[None, :]
        inside = [r.id for r in rooms if bool(r.contains(xy)[0])]
        if inside:
            o.room = inside[0]
            continue
        d = [(float(r.distance_xy(xy)[0]), r.id) for r in rooms]
        best = min(d)
        if best[0] <= JOIN_M:
            o.room = best[1]
    out: dict[str, str] = {}
    for r in list(graph.rooms.values()):
        votes = room_votes(graph, r.id)
        label, w = max(votes.items(), key=lambda kv: (kv[1], kv[0]), default=("room", 0.0))
        if w >= ROOM_HINT_MIN:
            r.label = label
        elif _elongation(r.polygon) >= 2.5:
            r.label = "hallway"
        out[r.id] = r.label
    return out
