"""Scene-graph objects fused from Detection3DArray boxes over many views. Pure: no I/O, no clock.

Per detection message (`add_detections`): boxes go from the camera frame into the keyframe's
frame (kept per observation, so `relocate` moves objects with re-optimised keyframes) and
into `map`; each is matched to at most one track (Hungarian assignment) among tracks with a
compatible label (association.LabelTable) that pass the Mahalanobis gate on the center or
overlap it (3D IoU); unmatched boxes start tracks. Overlapping or coinciding compatible tracks
merge unless they were seen together in several messages (then they are distinct objects).

Fusion of a track (recomputed from its observations):
- center: Huber-weighted mean (weights score / sigma^2), covariance floored;
- box axes: circular mean of the yaws modulo 90 degrees; each observation's quarter turn k
  relative to it swaps its sx/sy when odd; sizes are weighted medians of the aligned sizes;
- front (side votes, else free space) and labels (group votes): mapping/object_reading.py;
- colour: every observation with a colour name (colour.detection_colours) votes its score;
  colour.colour_attributes writes the winner as attributes "color" / "color_confidence".
Objects are output once they have `min_observations` (or one very confident one).
The track state and the per-track statistics are in mapping/object_track.py.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence

import numpy as np

from mapg_robot.config.mapping_maps import ObjectFusionConfig
from mapg_robot.errors import MapgError
from mapg_robot.mapping import association as assoc
from mapg_robot.mapping.colour import ColourConfig, colour_attributes
from mapg_robot.mapping.object_reading import free_cells_by_side, observation_refs, track_front, track_labels
from mapg_robot.mapping.object_rooms import reassign_outside_objects
from mapg_robot.mapping.object_track import HALF_PI, Obs, Track, fuse_axes, fuse_center, tally_votes, wrap
from mapg_robot.mapping.occupancy import GridView, OccupancyGridMap
from mapg_robot.msgs.detections import Detection
from mapg_robot.msgs.geometry import se2_matrix
from mapg_robot.scenegraph.model import ObjectNode, RoomNode, SceneGraph
from mapg_robot.scenegraph.validate import normalize_label

__all__ = ["HALF_PI", "ObjectFusion", "ObjectFusionError"]


class ObjectFusionError(MapgError):
    """Input the object fusion cannot use (a bad pose, an unknown keyframe)."""


def _as_pose(T: np.ndarray, what: str) -> np.ndarray:
    M = np.asarray(T, dtype=float)
    if M.shape != (4, 4) or not np.all(np.isfinite(M)):
        raise ObjectFusionError(f"{what} must be a finite 4x4 transform, got shape {M.shape}")
    return M


class ObjectFusion:
    """Multi-view object fusion; see the module docstring."""

    def __init__(self, config: ObjectFusionConfig | None = None):
        self.cfg = config or ObjectFusionConfig()
        self.table = assoc.LabelTable(self.cfg.labels)
        self.colour_min_confidence = ColourConfig.min_confidence  # a colour needs this vote share to be output
        self.T_map_keyframe: dict[int, np.ndarray] = {}
        self._kf_ver: dict[int, int] = {}  # keyframe -> version of its pose in T_map_keyframe
        self._ver_counter = 0
        self._tracks: list[Track] = []
        self._used_ids: set[str] = set()
        self.stats = {"messages": 0, "detections": 0, "ignored": 0, "associated": 0, "new_tracks": 0, "merged": 0}

    # ---------------------------------------------------------------- input
    def add_detections(self, stamp_ns: int, keyframe_id: int, T_map_keyframe: np.ndarray,
                       T_keyframe_camera: np.ndarray, detections: Iterable[Detection],
                       colours: Sequence[str | None] | None = None, view=None) -> int:
        """Fuse one detection message (boxes in the camera frame); returns how many boxes were used.
        `colours`: a colour name (or None) per detection, from the camera image (colour.py);
        `view`: what the exposure could see (camera_view.CameraView; None: unknown), for `Track.misses`."""
        T_mk = _as_pose(T_map_keyframe, "T_map_keyframe")
        T_kc = _as_pose(T_keyframe_camera, "T_keyframe_camera")
        kf = int(keyframe_id)
        if kf in self.T_map_keyframe and not np.allclose(self.T_map_keyframe[kf], T_mk, atol=1e-9):
            self.relocate({kf: T_mk})
        self._set_pose(kf, T_mk)
        self.stats["messages"] += 1
        dets = list(detections)
        per_msg = (T_mk @ T_kc, np.linalg.inv(T_mk))  # the same for every box of the message
        obs = [self._observation(d, kf, T_mk, T_kc, int(stamp_ns), per_msg) for d in dets]
        if colours is not None:
            if len(colours) != len(dets):
                raise ObjectFusionError(f"{len(colours)} colours for {len(dets)} detections")
            for o, c in zip(obs, colours):
                if o is not None:
                    o.colour = c
        obs = [o for o in obs if o is not None]
        if obs:
            self._associate(obs, T_mk, int(stamp_ns))
        if view is not None and self._tracks:
            self._count_misses(view, per_msg[0], int(stamp_ns))
        return len(obs)

    def _associate(self, obs: list[Obs], T_mk: np.ndarray, stamp_ns: int) -> None:
        """Match one message's observations to tracks, start tracks for the rest, fuse them, merge."""
        boxes = [(T_mk @ o.T_kf_box, T_mk[:3, :3] @ o.cov_kf @ T_mk[:3, :3].T) for o in obs]
        cost = np.zeros((len(obs), len(self._tracks)))
        gated = np.zeros_like(cost, dtype=bool)
        if self._tracks:
            centers = np.stack([tr.center[:2] for tr in self._tracks])
            radii = np.array([0.5 * math.hypot(tr.size[0], tr.size[1]) for tr in self._tracks])
            for i, (o, (T, cov)) in enumerate(zip(obs, boxes)):
                reach = radii + 0.5 * math.hypot(o.size[0], o.size[1]) + 1.0
                near = np.hypot(*(centers - T[:2, 3]).T) <= reach
                for j in np.flatnonzero(near).tolist():
                    gated[i, j], cost[i, j] = self._match(o, T, cov, self._tracks[j])
        pairs = assoc.assign(cost, gated)
        touched: list[Track] = []
        matched = {i for i, _ in pairs}
        for i, j in pairs:
            self._tracks[j].obs.append(obs[i])
            touched.append(self._tracks[j])
        for i, o in enumerate(obs):
            if i not in matched:
                self._tracks.append(Track(obs=[o]))
                touched.append(self._tracks[-1])
        for tr in touched:
            tr.stamps.add(int(stamp_ns))
            tr.seen += 1
            tr.first_ns, tr.last_ns = min(tr.first_ns, int(stamp_ns)), max(tr.last_ns, int(stamp_ns))
            self._thin(tr)
            self._fuse(tr)
        self.stats["associated"] += len(pairs)
        self.stats["new_tracks"] += len(obs) - len(pairs)
        self._merge(touched)

    def _count_misses(self, view, T_map_camera: np.ndarray, stamp_ns: int) -> None:
        """Every track this exposure should have seen (in view, in range, not hidden) and did not: one miss."""
        others = [tr for tr in self._tracks if stamp_ns not in tr.stamps]  # (merged tracks keep both stamps)
        if not others:
            return
        T_cm = np.linalg.inv(T_map_camera)
        centers = np.stack([tr.center for tr in others]) @ T_cm[:3, :3].T + T_cm[:3, 3]
        for tr, missed in zip(others, view(centers, np.stack([tr.size for tr in others]))):
            tr.misses += bool(missed)

    def _set_pose(self, kf: int, T: np.ndarray) -> None:
        """Store a keyframe pose; a pose with other values is a new version (cached boxes in map redone)."""
        old = self.T_map_keyframe.get(kf)
        self.T_map_keyframe[kf] = T
        if old is None or (old is not T and not np.array_equal(old, T)):
            self._ver_counter += 1
            self._kf_ver[kf] = self._ver_counter

    def _box_in_map(self, o: Obs) -> np.ndarray:
        """T_map_box of an observation at its keyframe's current pose."""
        v = self._kf_ver.get(o.keyframe_id, 0)
        if o._ver != v or o._T_map is None:
            o._T_map, o._ver = self.T_map_keyframe[o.keyframe_id] @ o.T_kf_box, v
        return o._T_map

    def _observation(self, d: Detection, kf: int, T_mk: np.ndarray, T_kc: np.ndarray, stamp_ns: int,
                     per_msg: tuple[np.ndarray, np.ndarray] | None = None) -> Obs | None:
        """One usable box as an observation (stood upright in `map`, stored in the keyframe frame), or None.
        `per_msg`: (T_mk @ T_kc, inv(T_mk)) when the caller has them."""
        self.stats["detections"] += 1
        T_cb = np.asarray(d.T_frame_box, dtype=float)
        size = np.asarray(d.size_xyz, dtype=float).reshape(-1)
        hyps = [(self.table.group(n), normalize_label(n), float(s)) for n, s in d.hypotheses
                if isinstance(n, str) and n.strip() and math.isfinite(float(s)) and float(s) >= self.cfg.min_score]
        rng = float(np.linalg.norm(T_cb[:3, 3])) if T_cb.shape == (4, 4) else math.inf
        if (not hyps or T_cb.shape != (4, 4) or not np.all(np.isfinite(T_cb)) or size.size != 3
                or not np.all(np.isfinite(size)) or np.any(size <= 0) or rng > self.cfg.max_range_m):
            self.stats["ignored"] += 1
            return None
        hyps.sort(key=lambda h: -h[2])
        cov_c = np.asarray(d.pose_cov, dtype=float).reshape(6, 6)[:3, :3] if np.size(d.pose_cov) == 36 else None
        if cov_c is None or not np.all(np.isfinite(cov_c)) or np.trace(cov_c) <= 0:
            cov_c = np.eye(3) * (self.cfg.position_sigma_m + self.cfg.position_sigma_per_m * rng) ** 2
        cov_c = 0.5 * (cov_c + cov_c.T) + np.eye(3) * 1e-6
        T_mc, T_km = per_msg if per_msg is not None else (T_mk @ T_kc, np.linalg.inv(T_mk))
        T_mb = T_mc @ T_cb
        yaw, size = assoc.upright_box(T_mb[:3, :3], size)
        T_kb = T_km @ se2_matrix(T_mb[0, 3], T_mb[1, 3], yaw, T_mb[2, 3])
        R = T_kc[:3, :3]
        return Obs(kf, T_kb, size, hyps, R @ cov_c @ R.T, stamp_ns, view_kf=T_kc[:3, 3].copy())

    def _thin(self, tr: Track) -> None:
        """Bound a track's memory: drop the oldest observations of its best-covered keyframes."""
        while len(tr.obs) > self.cfg.max_observations_per_object:
            per_kf: dict[int, int] = {}
            for o in tr.obs:
                per_kf[o.keyframe_id] = per_kf.get(o.keyframe_id, 0) + 1
            crowded = max(per_kf, key=lambda k: (per_kf[k], -k))
            tr.obs.remove(next(o for o in tr.obs if o.keyframe_id == crowded))

    def _gate_cov(self, size_a: np.ndarray, size_b: np.ndarray) -> np.ndarray:
        ext = self.cfg.extent_sigma_rel * 0.5 * np.maximum(size_a, size_b)
        return np.diag(ext ** 2)

    def _match(self, o: Obs, T_map_box: np.ndarray, cov: np.ndarray, tr: Track) -> tuple[bool, float]:
        c = T_map_box[:3, 3]
        compat = assoc.label_compat([(g, s) for g, _, s in o.hyps], tr.votes, self.table, self.cfg)
        if compat < self.cfg.min_label_compat:
            return False, 0.0
        d2 = assoc.mahalanobis2(c - tr.center, cov + tr.cov + self._gate_cov(o.size, tr.size))
        iou = assoc.box_iou_3d(c, math.atan2(T_map_box[1, 0], T_map_box[0, 0]), o.size,
                               tr.center, tr.axis_yaw, tr.size)
        ok = d2 <= self.cfg.gate_chi2 or iou >= self.cfg.min_iou
        young = self.cfg.young_track_cost / len(tr.obs)  # prefer established tracks over fresh (often false) ones
        return ok, min(d2, self.cfg.gate_chi2) / self.cfg.gate_chi2 + (1.0 - compat) + (1.0 - iou) + young

    # ---------------------------------------------------------------- fusion
    def _rows(self, obs: list[Obs]) -> tuple[np.ndarray, ...]:
        """(T_map_box (n, 4, 4), cov (n, 3, 3), inverse cov, score (n,), size (n, 3)) in `map`."""
        T = np.stack([self._box_in_map(o) for o in obs])
        Rk = np.stack([self.T_map_keyframe[o.keyframe_id][:3, :3] for o in obs])
        covs = np.einsum("nij,njk,nlk->nil", Rk, np.stack([o.cov_kf for o in obs]), Rk)
        return (T, covs, np.linalg.inv(covs), np.array([o.score for o in obs]), np.stack([o.size for o in obs]))

    def _track_rows(self, tr: Track) -> tuple[np.ndarray, ...]:
        """`_rows(tr.obs)`, reusing those of the observations it already had (row by row the same numbers)."""
        obs = tr.obs
        vers = [self._kf_ver.get(o.keyframe_id, 0) for o in obs]
        k = len(tr._c_obs)
        if (tr._c_rows is not None and k <= len(obs) and tr._c_ver == vers[:k]
                and all(a is b for a, b in zip(tr._c_obs, obs))):
            if k < len(obs):
                new = self._rows(obs[k:])
                tr._c_rows = tuple(np.concatenate([a, b]) for a, b in zip(tr._c_rows, new))
        else:
            tr._c_rows = self._rows(obs)
        tr._c_obs, tr._c_ver = list(obs), vers
        return tr._c_rows

    def _fuse(self, tr: Track) -> None:
        cfg = self.cfg
        T, covs, icovs, s, sizes = self._track_rows(tr)
        tr.center, tr.cov = fuse_center(T[:, :3, 3], covs, icovs, s, cfg.huber_k, cfg.track_sigma_floor_m)
        tr.axis_yaw, tr.size, tr.bins = fuse_axes(np.arctan2(T[:, 1, 0], T[:, 0, 0]), s, sizes, cfg.yaw_outlier_deg)
        tally_votes(tr)

    def _merge(self, touched: list[Track]) -> None:
        """Merge touched tracks into overlapping (IoU) or coinciding (Mahalanobis) label-compatible tracks.

        Tracks seen together in more than one message (or in over 20 % of the smaller one's
        messages) are distinct objects and never merge; one shared message is allowed, since a
        false positive on an object's surface shares the object's message."""
        around = None  # (centers, radii) of all tracks; they change only when tracks merge
        for a in touched:
            if a not in self._tracks:
                continue
            if around is None:
                around = (np.stack([t.center[:2] for t in self._tracks]),
                          np.array([0.5 * math.hypot(t.size[0], t.size[1]) for t in self._tracks]))
            centers, radii = around
            near = np.hypot(*(centers - a.center[:2]).T) <= radii + 0.5 * math.hypot(a.size[0], a.size[1])
            for b in [self._tracks[j] for j in np.flatnonzero(near)]:
                if b is a or b not in self._tracks:
                    continue
                if len(a.stamps & b.stamps) > max(1, int(0.2 * min(len(a.stamps), len(b.stamps)))):
                    continue
                ga, gb = max(a.votes, key=a.votes.get), max(b.votes, key=b.votes.get)
                if self.table.compat(ga, gb, self.cfg) < self.cfg.min_label_compat:
                    continue
                iou = assoc.box_iou_3d(a.center, a.axis_yaw, a.size, b.center, b.axis_yaw, b.size)
                d2 = assoc.mahalanobis2(a.center - b.center, a.cov + b.cov + self._gate_cov(a.size, b.size))
                if iou >= self.cfg.merge_iou or d2 <= self.cfg.merge_chi2:
                    keep, drop = (a, b) if len(a.obs) >= len(b.obs) else (b, a)
                    keep.obs += drop.obs
                    keep.seen += drop.seen
                    keep.misses = min(keep.misses, drop.misses)  # each was "missed" where the other was seen
                    keep.first_ns, keep.last_ns = min(keep.first_ns, drop.first_ns), max(keep.last_ns, drop.last_ns)
                    keep.stamps |= drop.stamps
                    self._thin(keep)
                    keep.node_id = keep.node_id or drop.node_id
                    self._tracks.remove(drop)
                    self._fuse(keep)
                    self.stats["merged"] += 1
                    around = None
                    a = keep

    def relocate(self, T_map_keyframe: Mapping[int, np.ndarray]) -> list[str]:
        """New keyframe poses (after pose-graph optimisation): objects move with their observations,
        and tracks that now coincide merge (the larger keeps its id). Returns the ids of output
        objects that moved and still exist."""
        changed = set()
        for k, T in T_map_keyframe.items():
            self._set_pose(int(k), _as_pose(T, f"T_map_keyframe[{k}]"))
            changed.add(int(k))
        touched = [tr for tr in self._tracks if any(o.keyframe_id in changed for o in tr.obs)]
        for tr in touched:
            self._fuse(tr)
        self._merge(touched)  # duplicates made under drift coincide now
        return [tr.node_id for tr in touched if tr.node_id is not None and tr in self._tracks]

    # ---------------------------------------------------------------- output
    def __len__(self) -> int:
        return len(self._tracks)

    def _confirmed(self, tr: Track) -> bool:
        if tr.seen < self.cfg.min_detection_rate * (tr.seen + tr.misses):
            return False  # looked at again and again, detected in too few of the views: not there
        return tr.seen >= self.cfg.min_observations or max(o.score for o in tr.obs) >= self.cfg.single_view_min_score

    def free_cells_by_side(self, center: np.ndarray, axis_yaw: float, size: np.ndarray, view: GridView) -> np.ndarray:
        """(4,) free cells in front of each box side k (outward normal at axis_yaw + k * 90 deg)."""
        return free_cells_by_side(center, axis_yaw, size, view, self.cfg)

    def objects(self, occupancy: OccupancyGridMap | GridView | None = None,
                reserved_ids: Iterable[str] = ()) -> list[ObjectNode]:
        """The confirmed objects. Ids ("<label>_<n>") are assigned when an object is first output,
        avoiding `reserved_ids`, and then kept."""
        view = occupancy.view() if isinstance(occupancy, OccupancyGridMap) else occupancy
        reserved = set(reserved_ids)
        out = []
        for tr in self._tracks:
            if not self._confirmed(tr):
                continue
            labels, synonyms, group = track_labels(tr, self.table, self.cfg)
            k, has_front, conf = track_front(tr, group, view, self.table, self.cfg)
            yaw = float(wrap(tr.axis_yaw + k * HALF_PI))
            size = tr.size[[1, 0, 2]] if k % 2 else tr.size.copy()
            if tr.node_id is None:
                stem = max(labels, key=labels.get).replace(" ", "_")
                n = 0
                while f"{stem}_{n}" in self._used_ids or f"{stem}_{n}" in reserved:
                    n += 1
                tr.node_id = f"{stem}_{n}"
                self._used_ids.add(tr.node_id)
            refs = observation_refs(tr, yaw, self.T_map_keyframe, self._kf_ver)
            out.append(ObjectNode(
                id=tr.node_id, labels=labels, center=tr.center.copy(), size=size, yaw=yaw, has_front=has_front,
                front_confidence=float(np.clip(conf, 0.0, 1.0)), synonyms=synonyms, observations=tr.seen,
                first_seen_ns=tr.first_ns, last_seen_ns=tr.last_ns, observation_refs=refs,
                attributes=colour_attributes(tr.colours, self.colour_min_confidence)))
        return out

    def viewpoints(self, node_id: str) -> np.ndarray | None:
        """(K, 2) map positions of the camera when it detected output object `node_id` (at the
        keyframes' current poses), or None for an object this fusion did not make."""
        tr = next((t for t in self._tracks if t.node_id == node_id), None)
        obs = [] if tr is None else [o for o in tr.obs if o.view_kf is not None]
        if not obs:
            return None
        T = np.stack([self.T_map_keyframe[o.keyframe_id][:2] for o in obs])  # (K, 2, 4)
        v = np.stack([o.view_kf for o in obs])
        return np.einsum("kij,kj->ki", T[:, :, :3], v) + T[:, :, 3]

    def to_scene_graph(self, rooms: Iterable[RoomNode] | None = None,
                       occupancy: OccupancyGridMap | GridView | None = None, graph: SceneGraph | None = None,
                       near_m: float = 1.0, label_rooms: bool = True) -> SceneGraph:
        """Fill `graph` (or a new one) with the confirmed objects and the given rooms (replacing
        same-id rooms), assign rooms (an object outside every outline to the nearby room it was seen
        from, mapping/object_rooms.py), optionally label rooms from their objects
        (rooms.label_rooms), and derive edges. Objects already in `graph` that this fusion did not
        make (a resumed map) stay, and new ids avoid theirs."""
        g = graph if graph is not None else SceneGraph(metadata={"source": "mapping"})
        for room in rooms or ():
            g.add_room(room, replace=True)
        ours = {tr.node_id for tr in self._tracks if tr.node_id is not None}
        for obj in self.objects(occupancy, reserved_ids=(set(g.objects) | set(g.rooms)) - ours):
            g.add_object(obj, replace=True)
        g.assign_rooms()
        reassign_outside_objects(g, self.viewpoints)  # furniture against a wall: not the room behind it
        if label_rooms and g.rooms:
            from mapg_robot.mapping.rooms import label_rooms as _label

            _label(g)
        g.derive_edges(near_m=near_m)
        return g
