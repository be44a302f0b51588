"""What `choose_sensors` decided: `SensorChoice` (the front end, its topics, the new config, the
one-line summary and the notes), the calibration it implies and its record for summary.json."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from mapg_robot.mapping.autoconfig.sensors import LogSensors


@dataclass
class SensorChoice:
    """What `choose_sensors` decided. `config` is a new AppConfig (the caller's when `kept`)."""

    kept: bool
    frontend: str
    topics: list[str]
    odometry: str | None
    config: Any
    overrides: dict[str, Any]
    summary: str
    notes: list[str] = field(default_factory=list)
    assumed_mounts: dict[str, str] = field(default_factory=dict)  # sensor frame -> base frame, identity
    heard_mounts: dict[str, tuple[str, np.ndarray]] = field(default_factory=dict)  # live: /tf_static heard early
    sensors: LogSensors | None = None

    def calibration(self, calibration: Any) -> Any:
        """`calibration` with the assumed identity mounts (and, live, the /tf_static heard while
        choosing) added where it has no frame of that name; the same object when nothing is added."""
        if not self.assumed_mounts and not self.heard_mounts:
            return calibration
        from scipy.spatial.transform import Rotation

        from mapg_robot.calibration import Calibration, Extrinsic

        frames = dict(calibration.frames) if calibration is not None else {}
        for child, (parent, T) in self.heard_mounts.items():
            if child not in frames:
                rpy = Rotation.from_matrix(T[:3, :3]).as_euler("xyz", degrees=True)
                frames[child] = Extrinsic(parent=parent, xyz=tuple(float(v) for v in T[:3, 3]),
                                          rpy_deg=tuple(float(v) for v in rpy))
        for child, parent in self.assumed_mounts.items():
            frames.setdefault(child, Extrinsic(parent=parent))
        robot_id = calibration.robot_id if calibration is not None else self.config.robot.id
        return Calibration(robot_id=robot_id, frames=frames)

    def as_dict(self) -> dict[str, Any]:
        """JSON-able record for summary.json."""
        return {"enabled": True, "kept_config": self.kept, "frontend": self.frontend, "topics": list(self.topics),
                "odometry": self.odometry, "summary": self.summary, "notes": list(self.notes),
                "overrides": _jsonable(self.overrides), "assumed_mounts": dict(self.assumed_mounts),
                "sensors": self.sensors.as_dict() if self.sensors is not None else None}


def _jsonable(v: Any) -> Any:
    if isinstance(v, dict):
        return {k: _jsonable(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_jsonable(x) for x in v]
    if isinstance(v, (np.floating, np.integer)):
        return v.item()
    return v
