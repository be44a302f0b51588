"""Per-robot calibration (extrinsics and intrinsics) as typed data: `calibration/<robot_id>.yaml`."""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np
import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError
from scipy.spatial.transform import Rotation

from mapg_robot.errors import CalibrationError

REPO_ROOT = Path(__file__).resolve().parent.parent


class Extrinsic(BaseModel):
    """T_parent_child: the child frame's pose in the parent frame (xyz in m, roll/pitch/yaw in degrees)."""

    model_config = ConfigDict(extra="forbid")

    parent: str
    xyz: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rpy_deg: tuple[float, float, float] = (0.0, 0.0, 0.0)
    urdf_link: str | None = None  # the URDF link this frame is, when its name differs (zed_camera_link: zedm_camera_link)

    def matrix(self) -> np.ndarray:
        T = np.eye(4)
        T[:3, :3] = Rotation.from_euler("xyz", [math.radians(a) for a in self.rpy_deg]).as_matrix()
        T[:3, 3] = self.xyz
        return T


class Calibration(BaseModel):
    """A robot's static frame tree: `frames[child] = Extrinsic(parent=..., ...)`."""

    model_config = ConfigDict(extra="forbid")

    robot_id: str
    # the robot's URDF (relative to this file's folder) and the joint positions the head/lift frames were
    # taken at: `mapg calibration from-urdf` writes them, `mapg config check` compares the frames with them
    urdf: str | None = None
    reference_joints: dict[str, float] = Field(default_factory=dict)
    frames: dict[str, Extrinsic] = Field(default_factory=dict)

    def aliases(self) -> dict[str, str]:
        """URDF link -> our frame name, for frames named differently from the URDF."""
        return {e.urdf_link: name for name, e in self.frames.items() if e.urdf_link and e.urdf_link != name}

    def T(self, parent: str, child: str) -> np.ndarray:
        """4x4 T_parent_child by walking the tree; raises CalibrationError if not connected."""
        up_p, up_c = self._chain_to_root(parent), self._chain_to_root(child)
        common = next((f for f in up_c if f in up_p), None)
        if common is None:
            raise CalibrationError(
                f"calibration of '{self.robot_id}' does not connect frame '{parent}' to frame '{child}'"
            )
        return np.linalg.inv(self._T_root(parent, common)) @ self._T_root(child, common)

    def _chain_to_root(self, frame: str) -> list[str]:
        chain = [frame]
        while chain[-1] in self.frames:
            nxt = self.frames[chain[-1]].parent
            if nxt in chain:
                raise CalibrationError(f"calibration of '{self.robot_id}' has a cycle at frame '{nxt}'")
            chain.append(nxt)
        return chain

    def _T_root(self, frame: str, root: str) -> np.ndarray:
        T = np.eye(4)
        while frame != root:
            ext = self.frames[frame]
            T = ext.matrix() @ T
            frame = ext.parent
        return T

    def edges(self) -> list[tuple[str, str, np.ndarray]]:
        """(parent, child, T_parent_child) for every frame, for /tf_static."""
        return [(e.parent, child, e.matrix()) for child, e in sorted(self.frames.items())]


def calibration_dir() -> Path:
    return Path(os.environ.get("MAPG_CALIBRATION_DIR", REPO_ROOT / "calibration"))


def load_calibration(robot_id: str, directory: str | Path | None = None) -> Calibration:
    """The one way to load a robot's calibration; raises CalibrationError with one sentence."""
    path = Path(directory or calibration_dir()) / f"{robot_id}.yaml"
    if not path.is_file():
        raise CalibrationError(f"no calibration for robot '{robot_id}': {path} does not exist")
    from mapg_robot.config import strict_yaml, value_checks

    try:
        data = strict_yaml.load(path.read_text()) or {}
        cal = Calibration.model_validate(data)
        value_checks.check(cal, data)
    except yaml.YAMLError as exc:
        raise CalibrationError(f"calibration file {path} is not valid YAML ({exc.__class__.__name__})") from None
    except ValidationError as exc:
        err = exc.errors()[0]
        key = ".".join(str(p) for p in err["loc"])
        msg = err["msg"][len("Input "):] if err["msg"].startswith("Input should") else err["msg"].lower()
        raise CalibrationError(f"calibration file {path}: '{key}' {msg}") from None
    except ValueError as exc:  # duplicate key, too deep, a non-finite number
        raise CalibrationError(f"calibration file {path}: {exc}") from None
    if cal.robot_id != robot_id:
        raise CalibrationError(f"calibration file {path} is for robot '{cal.robot_id}', not '{robot_id}'")
    return cal


def save_calibration(cal: Calibration, directory: str | Path | None = None) -> Path:
    path = Path(directory or calibration_dir()) / f"{cal.robot_id}.yaml"
    from mapg_robot.fsutil import atomic_write_text

    return atomic_write_text(path, yaml.safe_dump(cal.model_dump(mode="json", exclude_defaults=True), sort_keys=False))


def urdf_path(cal: Calibration, directory: str | Path | None = None) -> Path | None:
    """The robot's URDF named by its calibration, or None when it names none."""
    if not cal.urdf:
        return None
    p = Path(cal.urdf)
    return p if p.is_absolute() else Path(directory or calibration_dir()) / p
