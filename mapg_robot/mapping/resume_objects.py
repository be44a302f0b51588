"""A resumed map's objects, fused again with the new session's detections. Pure: no I/O.

Each saved object keeps its observations anchored to pose-graph keyframes (ObservationRef:
T_keyframe_object + stamp). `SavedObjects` turns them back into detection messages -- one per
(stamp, keyframe), every box with the object's fused size and label distribution as hypotheses
-- and feeds them, in stamp order, to the ObjectFusion the new session uses. So a re-observed
object associates with its saved track (same gates as within one run) instead of becoming a
duplicate, and its observations move with the re-optimised old keyframes.

Ids: the fused version of a saved object gets the saved id back when the scene graph is built
(`scene_graph`); new objects never take a saved id. Saved objects that cannot be replayed (no
observation refs, e.g. imported from Hydra, or refs to keyframes the pose graph lacks) stay as
they were. A saved object whose replayed track merged into another one is dropped: its
observations live on in that object. Rooms are always segmented again from the union occupancy.

Limits: a saved object's label scores come back as its label distribution (alternatives below
the fusion's min_score are lost), and `observations` restarts at the number of stored refs.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable, Mapping

import numpy as np

from mapg_robot.mapping.objects import ObjectFusion
from mapg_robot.mapping.occupancy import GridView
from mapg_robot.msgs.detections import Detection
from mapg_robot.scenegraph.model import RoomNode, SceneGraph


class SavedObjects:
    """Seeds `fusion` with a saved scene graph's objects; `scene_graph` builds the union."""

    def __init__(self, saved: SceneGraph, fusion: ObjectFusion, T_map_keyframe: Mapping[int, np.ndarray]):
        self.saved = saved
        msgs: dict[tuple[int, int], list[Detection]] = {}
        self.replayed: list[str] = []
        for obj in saved.objects.values():
            refs = obj.observation_refs
            if not refs or any(r.keyframe_id not in T_map_keyframe for r in refs):
                continue
            hyps = sorted(obj.labels.items(), key=lambda kv: -kv[1])
            for r in refs:
                msgs.setdefault((r.stamp_ns, r.keyframe_id), []).append(
                    Detection(hyps, r.T_keyframe_object, np.asarray(obj.size, dtype=float), id=obj.id))
            self.replayed.append(obj.id)
        for (stamp, kf), dets in sorted(msgs.items()):
            fusion.add_detections(stamp, kf, T_map_keyframe[kf], np.eye(4), dets)
        reserved = set(saved.objects) | set(saved.rooms)
        self.rename = _link(fusion.objects(reserved_ids=reserved), {i: saved.objects[i] for i in self.replayed})
        self.base = saved.copy()  # objects that were not replayed stay as they are; rooms are redone
        self.base.rooms, self.base.edges = {}, []
        for i in self.replayed:
            self.base.remove_object(i)

    def scene_graph(self, fusion: ObjectFusion, rooms: Iterable[RoomNode], view: GridView | None,
                    near_m: float) -> SceneGraph:
        """The union: unreplayed saved objects, fused saved objects under their saved ids, new objects."""
        from mapg_robot.mapping.rooms import label_rooms

        g = self.base.copy()
        for i in self.replayed:  # in the graph while fusing, so new objects never take their ids
            g.add_object(self.saved.objects[i])
        g = fusion.to_scene_graph(rooms, view, graph=g, near_m=near_m, label_rooms=False)
        for fid, sid in self.rename.items():
            if fid not in g.objects:
                if sid in g.objects and g.objects[sid] is self.saved.objects[sid]:
                    g.remove_object(sid)  # its track merged into another object
                continue
            if fid != sid:
                if sid in g.objects and g.objects[sid] is self.saved.objects[sid]:
                    g.remove_object(sid)  # the old copy
                if sid not in g.objects:
                    g.add_object(dataclasses.replace(g.remove_object(fid), id=sid))
        g.assign_rooms()
        if g.rooms:
            label_rooms(g)
        g.derive_edges(near_m=near_m)
        return g


def _link(fused: Iterable, saved: Mapping[str, object]) -> dict[str, str]:
    """{fused object id: saved object id}, one to one, by the most shared observations (same
    keyframe and stamp, center within 1 cm: several objects share a detection message)."""
    owner: dict[tuple[int, int], list[tuple[np.ndarray, str]]] = {}
    for sid, obj in saved.items():
        for r in obj.observation_refs:
            owner.setdefault((r.keyframe_id, r.stamp_ns), []).append((np.asarray(r.t_xyz), sid))
    pairs = []
    for obj in fused:
        counts: dict[str, int] = {}
        for r in obj.observation_refs:
            for t, sid in owner.get((r.keyframe_id, r.stamp_ns), ()):
                if np.linalg.norm(t - np.asarray(r.t_xyz)) < 0.01:
                    counts[sid] = counts.get(sid, 0) + 1
        pairs += [(n, obj.id, sid) for sid, n in counts.items()]
    out: dict[str, str] = {}
    used: set[str] = set()
    for _, fid, sid in sorted(pairs, key=lambda p: (-p[0], p[1], p[2])):
        if fid not in out and sid not in used:
            out[fid] = sid
            used.add(sid)
    return out
