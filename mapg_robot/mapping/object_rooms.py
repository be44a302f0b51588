"""Which room an object outside every room outline belongs to: the nearby room it was seen from.
Pure: no I/O, no clock.

Room outlines (mapping/rooms.py) are traced over the floor, so furniture standing against a wall
(a nightstand, a dresser, a wardrobe) is often outside every outline: its cells join the wall's
blob. scenegraph.relations.assign_rooms then gives it the *nearest* outline, and for an object
in a corner or against a thin wall that is often the room on the other side of the wall (a
bedroom's nightstand in the office; the office then holds a nightstand, a dresser and a table
lamp and is labelled "bedroom").

The occupancy grid cannot tell the two sides apart (the furniture touches the wall; its cells and
the wall's are one blob), but the robot's views can: a camera does not see through walls, so each
time the robot detected the object, the straight line from the object to the camera ran through
the free space on the object's open side first. `reassign_outside_objects` walks that line from
the object's center toward each camera position and votes for the first room outline it enters
(a nightstand seen from the hallway through the bedroom door: the bedroom); the object takes the
most voted room. Without any vote the nearest room stays.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from mapg_robot.scenegraph.model import SceneGraph


class RoomRaster:
    """The room outlines rasterised once (cell `res` m): which room, if any, a point is in, for many points."""

    def __init__(self, rooms, res: float = 0.05) -> None:
        from skimage.draw import polygon as draw_polygon

        self.res = res
        pts = np.concatenate([np.asarray(r.polygon, float) for r in rooms])
        self.origin = pts.min(axis=0) - 2 * res
        shape = tuple(int(v) for v in np.ceil((pts.max(axis=0) - self.origin) / res)[::-1] + 3)
        self.label = np.full(shape, -1, np.int32)
        for k, r in enumerate(rooms):  # the earlier room keeps a cell two outlines share
            P = (np.asarray(r.polygon, float) - self.origin) / res - 0.5
            rr, cc = draw_polygon(P[:, 1], P[:, 0], shape)
            free = self.label[rr, cc] < 0
            self.label[rr[free], cc[free]] = k

    def room_at(self, points_xy: np.ndarray) -> np.ndarray:
        """(N,) room index of each point (-1: in no outline)."""
        ij = np.floor((np.asarray(points_xy, float).reshape(-1, 2) - self.origin) / self.res).astype(np.int64)
        H, W = self.label.shape
        ok = (ij[:, 0] >= 0) & (ij[:, 0] < W) & (ij[:, 1] >= 0) & (ij[:, 1] < H)
        out = np.full(len(ij), -1, np.int32)
        out[ok] = self.label[ij[ok, 1], ij[ok, 0]]
        return out


_RASTER: list = [None, None]  # (key, RoomRaster) of the last outlines: snapshots reuse it until rooms change


def _raster(rooms) -> RoomRaster:
    """RoomRaster(rooms), reused while the outlines are the same (the live node snapshots every second and
    segments rooms far less often)."""
    key = tuple((np.asarray(r.polygon, float).shape, np.asarray(r.polygon, float).tobytes()) for r in rooms)
    if _RASTER[0] != key:
        _RASTER[:] = [key, RoomRaster(rooms)]
    return _RASTER[1]


def first_room_towards(raster: RoomRaster, c: np.ndarray, views: np.ndarray, step_m: float = 0.05,
                       max_m: float = 3.0) -> list[int | None]:
    """For each view position (K, 2): the index of the first room outline the segment c -> view
    enters (within max_m of c), or None."""
    views = np.asarray(views, float).reshape(-1, 2)
    d = views - c[None, :]
    length = np.hypot(d[:, 0], d[:, 1])
    t = np.arange(step_m, max_m + 1e-9, step_m)  # (S,) distances from c
    u = d / np.maximum(length, 1e-12)[:, None]
    pts = c[None, None, :] + t[None, :, None] * u[:, None, :]  # (K, S, 2)
    room = raster.room_at(pts.reshape(-1, 2)).reshape(len(views), len(t))
    hit = (room >= 0) & (t[None, :] <= length[:, None] + 1e-9) & (length[:, None] > 0)  # not beyond the camera
    first = hit.argmax(axis=1)
    return [int(room[i, first[i]]) if hit[i, first[i]] else None for i in range(len(views))]


def reassign_outside_objects(graph: SceneGraph, viewpoints: Callable[[str], np.ndarray | None],
                             max_views: int = 32, max_room_m: float = 2.5) -> dict[str, str]:
    """Re-assign each object whose center is in no room outline to the room its views look out into
    (see the module docstring); returns {object id: room id} of the objects that changed.

    `viewpoints(object id)`: (K, 2) map positions of the camera when it detected the object (None:
    unknown); at most `max_views` of them, evenly spread, are used. A room farther than
    `max_room_m` from the object's center is never chosen."""
    rooms = list(graph.rooms.values())
    if len(rooms) < 2 or not graph.objects:  # nothing to move: no room raster (a building's is large)
        return {}
    changed: dict[str, str] = {}
    raster = _raster(rooms)
    objs = list(graph.objects.values())
    outside = raster.room_at(np.array([o.center[:2] for o in objs], float)) < 0 if objs else []
    for o, out in zip(objs, outside):
        if not out:
            continue
        c = np.asarray(o.center[:2], float)
        views = viewpoints(o.id)
        if views is None or not len(views):
            continue
        views = np.asarray(views, float).reshape(-1, 2)
        if len(views) > max_views:
            views = views[np.linspace(0, len(views) - 1, max_views).round().astype(int)]
        votes = np.zeros(len(rooms))
        for k in first_room_towards(raster, c, views, max_m=max_room_m):
            if k is not None:
                votes[k] += 1
        if votes.max() <= 0 or (rooms[int(np.argmax(votes))].id == o.room and (votes == votes.max()).sum() == 1):
            continue
        top = np.flatnonzero(votes == votes.max())
        best = int(top[0]) if len(top) == 1 else \
            int(min(top, key=lambda k: float(rooms[k].distance_xy(c[None, :])[0])))  # a tie: the nearer room
        if rooms[best].id != o.room:
            changed[o.id] = rooms[best].id
            o.room = rooms[best].id
    return changed
