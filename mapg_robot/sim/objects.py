"""A placed object of the simulated world: catalog category + pose + size + colour."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mapg_robot.msgs.geometry import se2_matrix
from mapg_robot.sim.catalog import Category, parts
from mapg_robot.sim.occupancy import obb_corners


@dataclass(frozen=True)
class SimObject:
    """Object frame: origin at the box center, +x the object's front, yaw about +z in `map`."""

    id: str
    category: Category
    color: str
    center: tuple[float, float, float]
    size: tuple[float, float, float]
    yaw: float
    room: str

    @property
    def label(self) -> str:
        return self.category.label

    @property
    def T_map_obj(self) -> np.ndarray:
        return se2_matrix(self.center[0], self.center[1], self.yaw, self.center[2])

    def part_boxes(self) -> list[np.ndarray]:
        """Boxes (2, 3) [[min], [max]] in the object frame."""
        return parts(self.category.shape, np.asarray(self.size))

    def footprint(self) -> np.ndarray:
        """(4, 2) corners of the object's oriented box in `map`."""
        return obb_corners(self.center[0], self.center[1], self.yaw, self.size[0], self.size[1])

    def part_footprints(self) -> list[np.ndarray]:
        """(4, 2) map corners of each part (what blocks the robot)."""
        out = []
        c, s = np.cos(self.yaw), np.sin(self.yaw)
        for box in self.part_boxes():
            mid = (box[0, :2] + box[1, :2]) / 2
            ext = box[1, :2] - box[0, :2]
            cx = self.center[0] + c * mid[0] - s * mid[1]
            cy = self.center[1] + s * mid[0] + c * mid[1]
            out.append(obb_corners(cx, cy, self.yaw, ext[0], ext[1]))
        return out

    def gt_dict(self) -> dict:
        """The design.md section 6 record of this object."""
        return {
            "id": self.id, "label": self.label, "synonyms": list(self.category.synonyms),
            "attributes": {"color": self.color},
            "center": [round(float(v), 4) for v in self.center],
            "size": [round(float(v), 4) for v in self.size],
            "yaw": round(float(self.yaw), 6), "has_front": bool(self.category.has_front), "room": self.room,
        }
