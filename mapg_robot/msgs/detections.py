"""vision_msgs/Detection3DArray <-> plain detections (class hypotheses + oriented 3D box)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from mapg_robot.errors import MapgError
from mapg_robot.msgs.geometry import header, ns_from_stamp, pose_msg, pose_to_matrix, vector3
from mapg_robot.msgs.typestore import msg_class


@dataclass
class Detection:
    """One detected object in the message's frame.

    `hypotheses`: (class_id, score) pairs, best first. `T_frame_box`: 4x4 pose of the box
    center, box +x is the object's front when the detector knows it. `size_xyz`: (3,)
    extents along the box axes in metres. `id`: tracker/detector id, may be empty.
    """

    hypotheses: list[tuple[str, float]]
    T_frame_box: np.ndarray
    size_xyz: np.ndarray
    id: str = ""
    pose_cov: np.ndarray = field(default_factory=lambda: np.zeros((6, 6)))

    @property
    def label(self) -> str:
        return self.hypotheses[0][0] if self.hypotheses else ""


def detection3d_array_msg(detections: list[Detection], t_ns: int, frame_id: str) -> Any:
    H = msg_class("vision_msgs/msg/ObjectHypothesis")
    HWP = msg_class("vision_msgs/msg/ObjectHypothesisWithPose")
    PWC = msg_class("geometry_msgs/msg/PoseWithCovariance")
    Box = msg_class("vision_msgs/msg/BoundingBox3D")
    D3 = msg_class("vision_msgs/msg/Detection3D")
    hdr = header(t_ns, frame_id)
    out = []
    for d in detections:
        pose = pose_msg(d.T_frame_box)
        cov = np.asarray(d.pose_cov, dtype=np.float64).reshape(-1)
        if cov.size != 36:
            raise MapgError(f"detection pose_cov must be 6x6, got {np.shape(d.pose_cov)}")
        results = [
            HWP(hypothesis=H(class_id=str(c), score=float(s)), pose=PWC(pose=pose, covariance=cov))
            for c, s in d.hypotheses
        ]
        out.append(D3(header=hdr, results=results, bbox=Box(center=pose, size=vector3(d.size_xyz)), id=d.id))
    return msg_class("vision_msgs/msg/Detection3DArray")(header=hdr, detections=out)


def detection3d_array_to_list(msg: Any) -> tuple[int, str, list[Detection]]:
    """(stamp_ns, frame_id, detections) with hypotheses sorted best first."""
    dets = []
    for d in msg.detections:
        hyps = sorted(((r.hypothesis.class_id, float(r.hypothesis.score)) for r in d.results),
                      key=lambda h: -h[1])
        cov = np.asarray(d.results[0].pose.covariance).reshape(6, 6) if d.results else np.zeros((6, 6))
        s = d.bbox.size
        dets.append(Detection(hyps, pose_to_matrix(d.bbox.center), np.array([s.x, s.y, s.z]), d.id, cov))
    return ns_from_stamp(msg.header.stamp), msg.header.frame_id, dets
