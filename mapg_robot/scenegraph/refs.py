"""What a scene graph points at outside itself: the pose-graph keyframe an object was observed from
(ObservationRef, so objects move with re-optimised keyframes) and the files of its 2D occupancy
map (OccupancyRef). Pure data, validated on construction.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mapg_robot.msgs.geometry import matrix_from_xyz_quat, quaternion_xyzw
from mapg_robot.scenegraph.validate import SceneGraphError, as_vec, finite, nonneg_int


@dataclass(frozen=True)
class ObservationRef:
    """One observation of an object, anchored to a pose-graph keyframe.

    `t_xyz` / `q_xyzw` are T_keyframe_object (translation m, unit quaternion x, y, z, w); when
    the keyframe is re-optimised the object moves with it (SceneGraph.reanchor)."""

    keyframe_id: int
    t_xyz: tuple[float, float, float]
    q_xyzw: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 1.0)
    stamp_ns: int = 0

    def __post_init__(self) -> None:
        object.__setattr__(self, "keyframe_id", nonneg_int(self.keyframe_id, "observation keyframe_id"))
        object.__setattr__(self, "t_xyz", tuple(float(v) for v in as_vec(self.t_xyz, 3, "observation t_xyz")))
        q = as_vec(self.q_xyzw, 4, "observation q_xyzw")
        if np.linalg.norm(q) < 1e-9:
            raise SceneGraphError("observation q_xyzw must not be the zero quaternion")
        object.__setattr__(self, "q_xyzw", tuple(float(v) for v in q))
        object.__setattr__(self, "stamp_ns", nonneg_int(self.stamp_ns, "observation stamp_ns"))

    @classmethod
    def from_matrix(cls, keyframe_id: int, T_keyframe_object: np.ndarray, stamp_ns: int = 0) -> "ObservationRef":
        T = np.asarray(T_keyframe_object, dtype=float)
        return cls(keyframe_id, tuple(T[:3, 3]), tuple(quaternion_xyzw(T[:3, :3])), stamp_ns)

    @property
    def T_keyframe_object(self) -> np.ndarray:
        """4x4 pose of the object in the keyframe's frame."""
        return matrix_from_xyz_quat(self.t_xyz, self.q_xyzw)


@dataclass(frozen=True)
class OccupancyRef:
    """Where the 2D occupancy map of this graph lives (Nav2 map_server conventions).

    `pgm` is relative to the directory of the file that holds the reference."""

    resolution: float
    origin_xy: tuple[float, float]
    pgm: str

    def __post_init__(self) -> None:
        res = finite(self.resolution, "occupancy resolution")
        if res <= 0:
            raise SceneGraphError(f"occupancy resolution must be positive, got {res}")
        object.__setattr__(self, "resolution", res)
        object.__setattr__(self, "origin_xy", tuple(float(v) for v in as_vec(self.origin_xy, 2, "occupancy origin")))
        if not isinstance(self.pgm, str) or not self.pgm:
            raise SceneGraphError(f"occupancy pgm must be a non-empty path string, got {self.pgm!r}")
