"""The scene graph of a mapping run that has not ended (`Mapper.snapshot`, what the live node publishes).

Objects follow the current keyframe poses (only re-optimised keyframes are relocated). The
occupancy grid is the incrementally built one, re-integrated from the stored keyframe scans only
once a keyframe has moved more than a tolerance since its scan went in (after a loop closure).
Rooms are segmented again only when asked (the heavy part), else the last ones are reused.
`version` counts what changed the grid (new keyframes, re-integrations), so a caller can tell
whether rooms are worth segmenting again.
"""

from __future__ import annotations

import numpy as np

from mapg_robot.mapping.rooms import segment_rooms
from mapg_robot.scenegraph.model import RoomNode, SceneGraph


def _moved(T_old: np.ndarray | None, T_new: np.ndarray, tol_m: float, tol_rad: float) -> bool:
    """Whether a planar pose changed by more than tol_m (translation) or tol_rad (yaw); None counts as moved."""
    if T_old is None:
        return True
    d = np.linalg.inv(T_old) @ T_new
    return bool(np.hypot(d[0, 3], d[1, 3]) > tol_m or abs(np.arctan2(d[1, 0], d[0, 0])) > tol_rad)


class LiveSnapshots:
    """The state snapshots keep between calls: the poses the grid was built with, the last rooms."""

    def __init__(self) -> None:
        self.occ_poses: dict[int, np.ndarray] = {}  # keyframe poses the occupancy grid was built with
        self.rooms: list[RoomNode] | None = None  # the last room segmentation (reused between runs)
        self.rebuilds = 0  # occupancy re-integrations done by snapshots
        self.looks = 0  # scans between keyframes the grid took in (new_space.py)

    def index(self, kf) -> None:
        """A new keyframe went into the grid at its current pose."""
        self.occ_poses[kf.id] = kf.T_map_base.copy()

    @property
    def version(self) -> tuple[int, int, int]:
        """(keyframes in the grid, re-integrations, looks): equal values mean the same lidar structure."""
        return len(self.occ_poses), self.rebuilds, self.looks

    def snapshot(self, mapper, rooms: bool | list[RoomNode], rebuild_tol_m: float,
                 rebuild_tol_rad: float, rebuild: bool = True) -> SceneGraph | None:
        """See Mapper.snapshot."""
        kfs = mapper.pose_graph.keyframes
        if not kfs:
            return None
        poses = {kf.id: kf.T_map_base for kf in kfs}
        known = mapper.fusion.T_map_keyframe
        moved = {k: T for k, T in poses.items() if k in known and not np.array_equal(known[k], T)}
        if moved:
            mapper.fusion.relocate(moved)
        if rebuild and any(_moved(self.occ_poses.get(k), T, rebuild_tol_m, rebuild_tol_rad) for k, T in poses.items()):
            mapper.occupancy.rebuild(poses)
            self.occ_poses = {k: T.copy() for k, T in poses.items()}
            self.rebuilds += 1
        view = mapper.occupancy.view()
        if isinstance(rooms, list):
            self.rooms = rooms
        elif rooms or self.rooms is None:
            self.rooms = segment_rooms(*mapper._structure(), mapper.cfg.mapping.maps.rooms, path_xy=mapper.path_xy())
        base = mapper.base_graph.copy() if mapper.base_graph is not None else None
        rooms_now = [RoomNode(r.id, r.label, r.polygon.copy()) for r in self.rooms]  # labelling edits them
        graph = mapper.fusion.to_scene_graph(rooms_now, view, graph=base, near_m=mapper.cfg.mapping.near_m)
        graph.metadata.update({"source": "mapg node mapping", "keyframes": len(kfs)})
        return graph
