"""How a confirmed track reads as a scene-graph object (ObjectFusion.objects, mapping/objects.py): its
labels, its front, and its observation refs. The votes these read are tallied in mapping/object_track.py.

- front: a vote over k (4 bins), k = an observation's quarter turn relative to the track's box
  axes. When one bin dominates across views (detector yaw consistent) it is the front,
  confidence (top - second / 2) / (total + prior). Otherwise the side of the box with the most
  free cells in front of it in the occupancy grid, confidence (top - second) / top; when that
  side is the vote's too, the two cues combine (noisy-OR: 1 - (1 - vote) (1 - free space); a
  shelf seen 4 times, once flipped, is 0.49 by its votes). has_front = confidence >=
  front_min_confidence, never for frontless classes (table, plant ...). A square footprint is
  thus ambiguous by 90 degrees, an oblong one by 180 degrees, until the votes or the free space decide;
- labels: every hypothesis votes its score for its label group; a narrower group ("office
  chair") also gets `specific_bonus` of its broader groups' votes ("chair"); the object's
  label is the winning group's most voted name, the other names of the group (and the broader
  class its canonical name ends in: "chair" for "office chair", not "table" for a nightstand,
  whose "bedside table" is only a synonym) are synonyms, other groups stay in `labels` as
  alternatives.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from scipy.spatial.transform import Rotation

from mapg_robot.config.mapping_maps import ObjectFusionConfig
from mapg_robot.mapping import association as assoc
from mapg_robot.mapping.grid_view import GridView
from mapg_robot.mapping.object_track import Track
from mapg_robot.scenegraph.refs import ObservationRef


def track_labels(tr: Track, table: assoc.LabelTable,
                 cfg: ObjectFusionConfig) -> tuple[dict[str, float], list[str], str]:
    """(labels {name: p}, synonyms, winning group)."""
    adj = {g: v + cfg.specific_bonus * sum(tr.votes.get(b, 0.0) for b in table.broader(g))
           for g, v in tr.votes.items()}
    rep = {g: min(tr.names[g].items(), key=lambda kv: (-kv[1], kv[0] != g, kv[0]))[0] for g in adj}
    total = sum(adj.values())
    labels = {rep[g]: v / total for g, v in adj.items()}
    win = min(adj, key=lambda g: (-adj[g], g))
    syn = [n for n in table.names(win) + sorted(tr.names[win]) if n != rep[win]]
    # the broader class the object's own name ends in ("chair" for an office chair) is another name for
    # it; one reached only through a synonym's head (a nightstand's "bedside table" -> "table", an
    # armchair's "easy chair" -> "chair") is a kind-of relation the grounding's lexicon weighs itself
    syn += [n for b in sorted(table.broader(win)) if b == assoc.head_noun(win) for n in table.names(b)[:1]]
    return labels, list(dict.fromkeys(syn)), win


def free_cells_by_side(center: np.ndarray, axis_yaw: float, size: np.ndarray, view: GridView,
                       cfg: ObjectFusionConfig) -> np.ndarray:
    """(4,) free cells in front of each box side k (outward normal at axis_yaw + k * 90 deg)."""
    return view.free_cells_beside_box(center, axis_yaw, size, cfg.free_space_gap_m, cfg.free_space_depth_m)


def track_front(tr: Track, group: str, view: GridView | None, table: assoc.LabelTable,
                cfg: ObjectFusionConfig) -> tuple[int, bool, float]:
    """(quarter turn of the front relative to axis_yaw, has_front, confidence)."""
    b = tr.bins
    order = np.argsort(-b, kind="stable")
    det_conf = float((b[order[0]] - 0.5 * b[order[1]]) / (b.sum() + cfg.front_prior_weight))
    if table.frontless(group):
        return int(order[0]), False, 0.0
    if det_conf >= cfg.front_min_confidence or view is None:
        return int(order[0]), det_conf >= cfg.front_min_confidence, det_conf
    free = free_cells_by_side(tr.center, tr.axis_yaw, tr.size, view, cfg)
    fo = np.argsort(-free, kind="stable")
    fs_conf = float((free[fo[0]] - free[fo[1]]) / free[fo[0]]) if free[fo[0]] > 0 else 0.0
    if fo[0] == order[0] and det_conf > 0:  # two independent cues name the same side: either may be right
        conf = 1.0 - (1.0 - det_conf) * (1.0 - max(fs_conf, 0.0))
        return int(order[0]), conf >= cfg.front_min_confidence, conf
    if fs_conf <= det_conf:
        return int(order[0]), False, det_conf
    return int(fo[0]), fs_conf >= cfg.front_min_confidence, fs_conf


def observation_refs(tr: Track, yaw: float, T_map_keyframe: Mapping[int, np.ndarray],
                     kf_ver: Mapping[int, int]) -> list[ObservationRef]:
    """The track's observation refs (observed center, fused orientation in the keyframe frame); each is
    computed once per (object yaw, keyframe pose version in `kf_ver`) and then reused (snapshots call
    this often)."""
    keys = [(yaw, kf_ver.get(o.keyframe_id, 0)) for o in tr.obs]
    todo = [i for i, (o, k) in enumerate(zip(tr.obs, keys)) if o._ref is None or o._ref[0] != k]
    if todo:
        R_map_obj = Rotation.from_euler("z", yaw).as_matrix()
        R_ko = np.einsum("nji,jk->nik", np.stack([T_map_keyframe[tr.obs[i].keyframe_id][:3, :3]
                                                  for i in todo]), R_map_obj)
        for i, q in zip(todo, Rotation.from_matrix(R_ko).as_quat()):
            o = tr.obs[i]
            o._ref = (keys[i], ObservationRef(o.keyframe_id, tuple(o.T_kf_box[:3, 3]), tuple(q), o.stamp_ns))
    return [o._ref[1] for o in tr.obs]
