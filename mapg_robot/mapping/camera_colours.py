"""Colour names for detections from the head camera's RGB image of the same stamp.

    cam = CameraColours(static_tf, stats)
    cam.add_image(stamp_ns, rgb_image) / cam.add_depth(stamp_ns, depth_image) / cam.add_info(camera_info)
    view = cam.view(stamp_ns, T_base_det, fusion_cfg)  # what that exposure could see (camera_view.py), or None
    names = cam.colours(stamp_ns, T_base_det, dets)   # one name (or None) per detection, or None

Images are kept undecoded (the newest `_MAX_IMAGES` of each kind) until the detections of their
stamp are anchored; only then is one decoded and the detection boxes projected into it
(colour.detection_colours, with the registered depth image where there is one). Detections arrive
in stamp order, so older images are dropped as soon as a newer stamp is asked for.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from mapg_robot.errors import MapgError
from mapg_robot.mapping.camera_view import CameraView
from mapg_robot.mapping.colour import ColourConfig, detection_colours
from mapg_robot.mapping.tf_buffer import StaticTf
from mapg_robot.msgs.geometry import ns_from_stamp

_MAX_IMAGES = 64  # RGB images kept (undecoded) while their detections wait for a keyframe


class CameraColours:
    """The camera's images, depth and intrinsics as they arrive; colour names for detections on demand."""

    def __init__(self, static_tf: StaticTf, stats: Any):
        self.static_tf = static_tf
        self.stats = stats  # the Mapper's counters: detections_coloured, colour_s, bad_messages
        self.colour_cfg = ColourConfig()
        self.images: dict[int, Any] = {}  # header stamp -> undecoded RGB Image (decoded only for detections)
        self.depths: dict[int, Any] = {}  # header stamp -> undecoded depth Image registered to the RGB one
        self.K: np.ndarray | None = None  # (3, 3) of the RGB camera, from its CameraInfo
        self.K_size = (0, 0)  # (height, width) that CameraInfo gives
        self._depth: tuple[int, np.ndarray] | None = None  # (stamp, metres) decoded by view(), reused by colours()

    def add_image(self, msg: Any) -> None:
        self.images[ns_from_stamp(msg.header.stamp)] = msg
        while len(self.images) > _MAX_IMAGES:
            self.images.pop(next(iter(self.images)))

    def add_depth(self, msg: Any) -> None:
        self.depths[ns_from_stamp(msg.header.stamp)] = msg  # registered to the RGB image: colours
        while len(self.depths) > _MAX_IMAGES:
            self.depths.pop(next(iter(self.depths)))

    def add_info(self, msg: Any) -> None:
        from mapg_robot.msgs.sensors import camera_info_K

        self.K = camera_info_K(msg)
        self.K_size = (int(msg.height), int(msg.width))

    def view(self, stamp_ns: int, T_base_det: np.ndarray, cfg) -> CameraView | None:
        """The depth image of `stamp_ns` as a CameraView in the detections' frame (None without one);
        `cfg`: the ObjectFusionConfig (range, pixel extent). Call before `colours`, which drops the images."""
        depth_msg = self.depths.get(stamp_ns)
        if depth_msg is None or self.K is None:
            return None
        from mapg_robot.msgs.sensors import depth_to_metres

        try:
            depth = depth_to_metres(depth_msg)
            T_base_depth = self.static_tf.T_base(depth_msg.header.frame_id, stamp_ns)
        except MapgError:
            return None  # colours() counts the bad message
        if depth.shape != self.K_size:
            return None  # not registered to the camera whose intrinsics we have
        self._depth = (stamp_ns, depth)
        return CameraView(self.K, depth, np.linalg.inv(T_base_depth) @ T_base_det, cfg.max_range_m,
                          cfg.miss_min_extent_px)

    def colours(self, stamp_ns: int, T_base_det: np.ndarray, dets: list) -> list[str | None] | None:
        """Colour names of one message's detections from the RGB image of the same stamp (None without one)."""
        msg = self.images.pop(stamp_ns, None)
        depth_msg = self.depths.pop(stamp_ns, None)
        for store in (self.images, self.depths):
            for old in [t for t in store if t < stamp_ns]:  # detections arrive in stamp order
                del store[old]
        if msg is None or self.K is None or not dets:
            return None
        from mapg_robot.msgs.sensors import depth_to_metres, image_to_numpy

        t0 = time.perf_counter()
        try:
            img = image_to_numpy(msg)
            T_base_image = self.static_tf.T_base(msg.header.frame_id, ns_from_stamp(msg.header.stamp))
            T_image_det = np.linalg.inv(T_base_image) @ T_base_det
        except MapgError:
            self.stats.bad_messages += 1
            return None
        if img.ndim != 3 or img.dtype != np.uint8:
            return None
        depth = None
        if depth_msg is not None and depth_msg.header.frame_id == msg.header.frame_id:
            if self._depth is not None and self._depth[0] == stamp_ns:
                depth = self._depth[1]  # decoded by view()
            else:
                try:
                    depth = depth_to_metres(depth_msg)
                except MapgError:
                    self.stats.bad_messages += 1
        up = T_base_image[2, :3]  # base +z in the image frame (the rows of R_base_image are its axes in base)
        out = detection_colours(img, self.K, T_image_det, dets, self.colour_cfg, depth, up)
        self.stats.detections_coloured += sum(c is not None for c in out)
        self.stats.colour_s += time.perf_counter() - t0
        return out
