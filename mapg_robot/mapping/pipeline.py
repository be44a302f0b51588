"""The mapping stack as one streaming object: messages in, keyframes + scene graph out.

Used offline (`mapg map` feeds it a log) and live (the mapping node feeds it the bus).
Detections are anchored to the newest keyframe at or before their stamp through wheel
odometry (T_keyframe_camera), so re-optimised keyframes carry their objects along.
Given a saved pose graph (`mapg map --resume`), the run is a new session: relocalize.py places
it in the saved map first, resume_objects.py fuses the saved objects with the new detections.
A clock reset in the input (stamps going back by seconds) starts a new segment (time_jumps.py);
`notes()` says in words what the input lacked or what was skipped, for summary.json. What a keyframe
adds to the occupancy grid is keyframe_grid.py's; detection colours from the camera image are
camera_colours.py's.
"""

from __future__ import annotations

import bisect
import math
from collections import deque
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from mapg_robot.errors import MapgError
from mapg_robot.mapping.camera_colours import CameraColours
from mapg_robot.mapping.frontends import make_frontend
from mapg_robot.mapping.keyframe_grid import KeyframeGrid
from mapg_robot.mapping.live_snapshot import LiveSnapshots
from mapg_robot.mapping.loop_closure import LoopCloser
from mapg_robot.mapping.new_space import NewSpace, wheels_agree
from mapg_robot.mapping.objects import ObjectFusion
from mapg_robot.mapping.occupancy import OccupancyGridMap
from mapg_robot.mapping.odometry_kiss import project_se2
from mapg_robot.mapping.pose_graph import Keyframe, PoseGraph2D
from mapg_robot.mapping.rooms import segment_rooms
from mapg_robot.mapping.tf_buffer import PoseBuffer, StaticTf
from mapg_robot.mapping.time_jumps import ClockGuard
from mapg_robot.msgs.detections import detection3d_array_to_list
from mapg_robot.msgs.geometry import ns_from_stamp, transform_to_matrix
from mapg_robot.msgs.nav import odometry_to_matrix
from mapg_robot.scenegraph.model import RoomNode, SceneGraph


def _wheel_motion(kf: Keyframe, s) -> np.ndarray | None:
    """The wheels' motion from keyframe `kf` to step `s` (calibrated when both have it; None without wheels
    at either stamp)."""
    a, b = kf.T_odom_base_wheel_cal, s.T_odom_base_wheel_cal
    if a is None or b is None:
        a, b = kf.T_odom_base_wheel, s.T_odom_base_wheel
    return None if a is None or b is None else np.linalg.inv(project_se2(a)) @ project_se2(b)


@dataclass
class MapperStats:
    messages: int = 0
    steps: int = 0
    detection_messages: int = 0
    detections_anchored: int = 0
    detections_dropped: int = 0
    detections_coloured: int = 0  # detections that got a colour name from the camera image
    colour_s: float = 0.0  # wall time spent naming colours (image decode + projection + naming)
    bad_messages: int = 0
    depth_images_bad: int = 0  # depth images the obstacle layer could not use (frame, size, decoding)
    time_jumps: int = 0  # clock resets: each started a new segment (time_jumps.py)
    looks: int = 0  # scans between keyframes that went into the grid for the new floor they saw (new_space.py)
    looks_refused: int = 0  # ... that would have, but the wheels did not confirm the front end's motion
    per_topic: dict[str, int] = field(default_factory=dict)


class Mapper:
    """Feed every message with `feed`; call `finish` once; read `graph`, `keyframes`, `occupancy`."""

    def __init__(self, cfg, calibration=None, pose_graph: PoseGraph2D | None = None,
                 scene_graph: SceneGraph | None = None, relocalize=None, T_map_base_guess: np.ndarray | None = None,
                 depth_scans: dict | None = None):
        """A `pose_graph` with keyframes (a resumed map) makes this run a new session: its steps wait
        until `relocalize.SessionRelocalizer` places them in that map (`relocalize`: a RelocalizeConfig,
        `T_map_base_guess`: the robot's map pose at the first step, if known), the objects of
        `scene_graph` are fused again with the new detections (resume_objects.SavedObjects), and
        `depth_scans` (map_store.load_depth_scans) give its keyframes their depth obstacles back."""
        self.cfg = cfg
        m = cfg.mapping
        tf_cfg = m.tf
        self.static_tf = StaticTf(calibration, base_frame=cfg.robot.frames.base, tolerance_s=tf_cfg.tolerance_s,
                                  dynamic=tf_cfg.dynamic, keep_s=tf_cfg.keep_s)
        from mapg_robot.mapping.tf_input import TfInput

        self.tf_in = TfInput(cfg, self.static_tf, calibration)  # /tf and /joint_states: the moving frames
        self.wheel = PoseBuffer(max_extrapolation_s=0.5)
        self.frontend = make_frontend(cfg, self.static_tf, self.wheel)
        self.pose_graph = pose_graph or PoseGraph2D(m.pose_graph, LoopCloser(m.pose_graph.loop_closure))
        self.fusion = ObjectFusion(m.maps.objects)
        self.occupancy = OccupancyGridMap(config=m.maps.occupancy)
        self.base_graph = scene_graph  # objects from a resumed map are kept
        self.stats = MapperStats()
        self._pending: deque[tuple[int, str, list]] = deque()
        self._kf_stamps: list[int] = []
        self.last_stamp_ns = 0
        self.graph: SceneGraph | None = None
        self.live = LiveSnapshots()  # what snapshots keep between calls (grid poses, the last rooms)
        from mapg_robot.mapping.full_trajectory import StepRecorder

        self.steps = StepRecorder()  # every front-end step of this run, for the full-rate trajectory
        self.camera = CameraColours(self.static_tf, self.stats)  # RGB, depth, intrinsics: detection colours
        self.grid_in = KeyframeGrid(cfg, self.occupancy, self.frontend, self.static_tf, self.wheel, self.stats,
                                    self.tf_in.failed)  # what each keyframe puts into the grid
        self.new_space = NewSpace(m.pose_graph.keyframes)  # floor the grid's rays covered: which steps are looks
        for kf in self.pose_graph.keyframes:  # a resumed map: its scans rebuild the occupancy
            self._index_keyframe(kf)
            for origin, points in (depth_scans or {}).get(kf.id, []):
                self.occupancy.add_depth(kf.id, kf.T_map_base, points, origin)
        self.session_first_keyframe = len(self._kf_stamps)  # detections anchor to this session's keyframes only
        self._clock_first_keyframe = self.session_first_keyframe  # ... and to those of the current time base
        fe_topics = getattr(self.frontend, "topics", None) or [getattr(self.frontend, "topic", None)]
        odom = {cfg.robot.topics.odom, getattr(self.frontend, "odom_topic", None)}  # the clock: wheels and sensors
        self.clock = ClockGuard({t for t in (*odom, *fe_topics) if t})
        self.relocalizer = None
        self.saved_objects = None
        if m.start_pose is not None:
            if self.pose_graph.keyframes:
                raise MapgError("mapping.start_pose places a fresh map; a resumed map keeps its own frame (give the "
                                "robot's pose in it with --initial-pose instead)")
            from mapg_robot.msgs.geometry import se2_matrix

            noise = m.pose_graph.noise  # the first keyframe's prior, as without a start pose
            self.pose_graph.begin_session(se2_matrix(*m.start_pose), noise.prior_xy, noise.prior_yaw)
        if self.pose_graph.keyframes:
            from mapg_robot.mapping.relocalize import MapMatcher, RelocalizeConfig, SessionRelocalizer

            matcher = MapMatcher(self.pose_graph.keyframes, relocalize or RelocalizeConfig(),
                                 m.pose_graph.loop_closure, self.occupancy.view())
            self.relocalizer = SessionRelocalizer(matcher, T_map_base_guess)
        if scene_graph is not None and self.pose_graph.keyframes:
            from mapg_robot.mapping.resume_objects import SavedObjects

            poses = {kf.id: kf.T_map_base for kf in self.pose_graph.keyframes}
            self.saved_objects = SavedObjects(scene_graph, self.fusion, poses)
            self.base_graph = self.saved_objects.base

    @property
    def keyframes(self) -> list[Keyframe]:
        return self.pose_graph.keyframes

    def ignores(self, topic: str) -> bool:
        """Topics this stack never reads (the depth image unless the front end is RGB-D or the depth
        obstacle layer is on; the RGB image is read for object colours; dynamic /tf and /clock never: the
        extrinsics come from /tf_static, the motion from /odom), so callers can skip decoding them."""
        topics = self.cfg.robot.topics
        if topic == topics.clock or (topic in (topics.tf, self.cfg.mapping.tf.joint_states_topic)
                                     and not self.cfg.mapping.tf.dynamic):
            return True
        cam = self.cfg.robot.camera
        if cam is None or self.cfg.mapping.odom.frontend == "rgbd" or self.grid_in.depth_in is not None:
            return False
        return topic == cam.depth_topic

    # ---------------------------------------------------------------- input
    def feed(self, topic: str, msg: Any, log_time_ns: int) -> list[Keyframe]:
        """One message of any topic; returns the keyframes it created. A few messages may wait inside
        while a clock reset is confirmed (ClockGuard); `finish` feeds what still waits."""
        try:
            stamp = ns_from_stamp(msg.header.stamp)
        except (AttributeError, TypeError, ValueError):  # no header (TFMessage) or a broken one
            stamp = None
        new_segment, ready = self.clock.push(topic, stamp, (topic, msg, log_time_ns))
        new = self._new_segment() if new_segment else []
        for item in ready:
            new += self._feed(*item)
        return new

    def _new_segment(self) -> list[Keyframe]:
        """The clock went back (time_jumps.py): what came before is settled on the old time base, then
        every stamp-ordered buffer starts again; keyframes, poses and the map carry on."""
        self.stats.time_jumps += 1
        new = self._steps(self.frontend.new_segment())
        self._anchor_detections(final=True)
        self.wheel.clear()
        self.static_tf.clear_moving()
        self.grid_in.clear_scans()
        self.camera.images.clear()
        self._clock_first_keyframe = len(self._kf_stamps)
        return new

    def _feed(self, topic: str, msg: Any, log_time_ns: int) -> list[Keyframe]:
        st = self.stats
        st.messages += 1
        st.per_topic[topic] = st.per_topic.get(topic, 0) + 1
        self.last_stamp_ns = max(self.last_stamp_ns, log_time_ns)
        topics = self.cfg.robot.topics
        try:
            if topic == topics.tf_static:
                for tf in msg.transforms:
                    self.static_tf.add(tf.header.frame_id, tf.child_frame_id, transform_to_matrix(tf.transform))
            elif topic == topics.odom:
                self.wheel.add(ns_from_stamp(msg.header.stamp), odometry_to_matrix(msg))
            elif topic == topics.tf:
                if self.cfg.mapping.tf.dynamic:
                    self.tf_in.tf(msg)
            elif topic == self.cfg.mapping.tf.joint_states_topic:
                if self.cfg.mapping.tf.dynamic:
                    self.tf_in.joint_states(msg)
            elif topic == (self.cfg.mapping.detections_topic or topics.detections):
                stamp, frame_id, dets = detection3d_array_to_list(msg)
                self._pending.append((stamp, frame_id, dets))
                st.detection_messages += 1
            elif self.grid_in.takes_scan(topic):
                self.grid_in.push_scan(topic, msg)
            elif self.cfg.robot.camera is not None and topic == self.cfg.robot.camera.depth_topic:
                if self.grid_in.depth_in is not None:
                    self.grid_in.depth_in.push(ns_from_stamp(msg.header.stamp), msg)
                self.camera.add_depth(msg)
            elif self.cfg.robot.camera is not None and topic == self.cfg.robot.camera.rgb_topic:
                self.camera.add_image(msg)
            elif self.cfg.robot.camera is not None and topic == self.cfg.robot.camera.info_topic:
                self.camera.add_info(msg)
        except (MapgError, ValueError, AttributeError):
            st.bad_messages += 1
            return []
        new = self._steps(self.frontend.process(topic, msg, log_time_ns))
        self._anchor_detections(final=False)
        return new

    def _steps(self, steps) -> list[Keyframe]:
        new = []
        for step in steps:
            ready = [step]
            if self.relocalizer is not None and not self.relocalizer.done:
                ready = self.relocalizer.push(step)  # RelocalizationError after the last probe
                if ready is None:
                    continue
                self.pose_graph.begin_session(self.relocalizer.T_map_odom, *self.relocalizer.prior_sigmas)
            for s in ready:
                self.stats.steps += 1
                kf = self.pose_graph.add_step(s)
                if kf is not None:
                    self._index_keyframe(kf)
                    if self.new_space.enabled and self.grid_in.takes_looks:
                        self.new_space.mark(kf.T_odom_base, kf.points_base)
                    new.append(kf)
                if len(self.pose_graph.keyframes) > self.session_first_keyframe:
                    self._record_step(s, len(self.pose_graph.keyframes) - 1)
                    if kf is None:
                        self._look(s)
        return new

    def _look(self, s) -> None:
        """A step between keyframes whose scans cross much floor no keyframe's did goes into the grid
        too, as more rays of the newest keyframe (new_space.py); the pose graph never sees it."""
        space = self.new_space
        if not (space.enabled and self.grid_in.takes_looks and s.ok):
            return
        T = project_se2(s.T_odom_base)
        if not space.due(T) or space.new_area_m2(T, s.points_base) < space.cfg.look_new_area_m2:
            return
        kf = self.pose_graph.keyframes[-1]
        T_kf_base = np.linalg.inv(kf.T_odom_base) @ T
        has_wheels = kf.T_odom_base_wheel is not None or s.T_odom_base_wheel is not None or len(self.wheel) > 0
        if not wheels_agree(T_kf_base, _wheel_motion(kf, s), has_wheels):
            self.stats.looks_refused += 1
            return
        if self.grid_in.add_look(kf, T_kf_base, s.stamp_ns):
            space.mark(T, s.points_base)
            self.stats.looks += 1
            self.live.looks += 1

    def _record_step(self, s, kf_index: int) -> None:
        """The step's pose at each of its scans' header stamps (what a scan's pose means to an
        evaluator, e.g. the Freiburg relations), moved from the step's reference time (its latest
        beam) by the wheel motion in between; at the step's own stamp without scan stamps or wheels."""
        T = project_se2(s.T_odom_base)
        wheel = getattr(self.frontend, "wheel", None)  # the 2D front end's planar odometry buffer
        W_ref = wheel.at(s.stamp_ns) if s.scan_stamps_ns and wheel is not None else None
        T_W = T @ np.linalg.inv(W_ref) if W_ref is not None else None
        for h in s.scan_stamps_ns or (s.stamp_ns,):
            W_h = wheel.at(h) if T_W is not None and h != s.stamp_ns else None
            self.steps.add(h, T if W_h is None else T_W @ W_h, kf_index)

    def _index_keyframe(self, kf: Keyframe) -> None:
        self._kf_stamps.append(kf.stamp_ns)
        self.live.index(kf)
        self.grid_in.add(kf, self.pose_graph.keyframes, self.camera.K, self.camera.K_size)

    def _anchor_detections(self, final: bool) -> None:
        """Attach each detection to the newest keyframe at or before its stamp.

        That keyframe is certain once a later keyframe exists, or once the log has moved on
        by `detection_max_age_s` without one (the robot stands still).
        """
        max_age = int(self.cfg.mapping.detection_max_age_s * 1e9)
        kfs = self.pose_graph.keyframes
        while self._pending:
            stamp, frame_id, dets = self._pending[0]
            s0 = self._clock_first_keyframe  # a resumed map's keyframes (or before a clock reset): another clock
            settled = len(self._kf_stamps) > s0 and (self._kf_stamps[-1] > stamp
                                                     or self.last_stamp_ns - stamp > max_age)
            if not (settled or final):
                return
            self._pending.popleft()
            k = max(s0, bisect.bisect_right(self._kf_stamps, stamp, lo=s0) - 1)
            if len(kfs) <= s0:
                self.stats.detections_dropped += len(dets)
                continue
            kf = kfs[k]
            T_K, T_S = self.wheel.at(kf.stamp_ns), self.wheel.at(stamp)
            T_base_cam = self.tf_in.lookup(frame_id, stamp)  # at the detection's stamp (a moving head)
            if T_K is None or T_S is None or T_base_cam is None:
                self.stats.detections_dropped += len(dets)
                continue
            T_K_base = np.linalg.inv(T_K) @ T_S
            fcfg = self.fusion.cfg
            view = self.camera.view(stamp, T_base_cam, fcfg) if fcfg.min_detection_rate > 0 else None
            self.stats.detections_anchored += self.fusion.add_detections(
                stamp, kf.id, kf.T_map_base, T_K_base @ T_base_cam, dets, self.camera.colours(stamp, T_base_cam, dets),
                view)

    # ---------------------------------------------------------------- output
    def finish(self) -> SceneGraph:
        """Flush the front end, re-anchor everything to the final poses, build the scene graph."""
        for item in self.clock.flush():
            self._feed(*item)
        self._steps(self.frontend.finish())
        if self.relocalizer is not None and not self.relocalizer.done:
            self.relocalizer.fail(ended=True)
        self._anchor_detections(final=True)
        guard = self.frontend.guard  # the 2D front end: all scans empty / unmounted is a sentence
        reason = guard.unusable(self.frontend.stats) if guard is not None else None
        if reason:
            raise MapgError(reason)
        if not self.pose_graph.keyframes:
            raise MapgError("the log produced no keyframes: no usable scans reached the odometry front end")
        self.pose_graph.optimize()  # converged, inconsistent closures out (GNC): objects and grid follow it
        poses = {kf.id: kf.T_map_base for kf in self.pose_graph.keyframes}
        self.fusion.relocate(poses)
        self.occupancy.rebuild(poses)
        view = self.occupancy.view()
        rooms = segment_rooms(*self._structure(), self.cfg.mapping.maps.rooms, path_xy=self.path_xy())
        if self.saved_objects is not None:
            graph = self.saved_objects.scene_graph(self.fusion, rooms, view, self.cfg.mapping.near_m)
        else:
            graph = self.fusion.to_scene_graph(rooms, view, graph=self.base_graph, near_m=self.cfg.mapping.near_m)
        graph.metadata.update({"source": "mapg map", "keyframes": len(poses)})
        self.graph = graph
        return graph

    def notes(self) -> list[str]:
        """Sentences on what the input lacked or what was skipped (summary.json "notes"; empty when all was well)."""
        guard = self.frontend.guard
        out = guard.notes(self.frontend.stats) if guard is not None else []
        for before, after in self.clock.jumps[:5]:
            out.append(f"the clock went back {(before - after) * 1e-9:.1f} s (header stamps {before * 1e-9:.3f} -> "
                       f"{after * 1e-9:.3f} s), as after a clock reset: a new segment started there (stamp order and "
                       "odometry buffers restarted; keyframes, poses and the map carried on)")
        if len(self.clock.jumps) > 5:
            out.append(f"... and {len(self.clock.jumps) - 5} more clock resets")
        if self.stats.bad_messages:
            out.append(f"{self.stats.bad_messages} messages could not be read and were skipped")
        return out + self.tf_in.notes()

    def path_xy(self) -> np.ndarray:
        """(K, 2) map positions of the keyframes: the path rooms need (rooms.segment_rooms)."""
        return np.array([kf.T_map_base[:2, 3] for kf in self.pose_graph.keyframes]).reshape(-1, 2)

    def _structure(self) -> tuple[np.ndarray, float, tuple[float, float]]:
        """(grid, resolution, origin) rooms are segmented on: the lidar's grid without the depth
        camera's obstacles (furniture tops would split rooms; walls are what bound them)."""
        v = self.occupancy.view(depth=False)
        return v.grid, v.resolution, v.origin_xy

    def snapshot(self, rooms: bool | list[RoomNode] = True, rebuild_tol_m: float = 0.02,
                 rebuild_tol_rad: float = 0.005, rebuild: bool = True) -> SceneGraph | None:
        """The scene graph so far, without ending the stream (the live node calls this at its map rate;
        mapping/live_snapshot.py). The occupancy grid is re-integrated only once a keyframe has moved
        more than `rebuild_tol_m` / `rebuild_tol_rad` since its scan went in (and `rebuild` allows it:
        False keeps the grid as it is until a later call). Rooms are segmented again
        only when `rooms` is True; False reuses the last rooms, and a list of RoomNodes (from
        `segment_rooms` run elsewhere, e.g. on another thread) replaces them. Detections still waiting
        for their keyframe stay pending. Returns None before the first keyframe; each call returns a
        new graph (a resumed map's objects are copied, not mutated)."""
        return self.live.snapshot(self, rooms, rebuild_tol_m, rebuild_tol_rad, rebuild)

    def trajectory_tum(self) -> np.ndarray:
        """(N, 8) TUM rows of a pose for every front-end step of this run (full_trajectory.py), after
        the keyframes of the sessions before it (a resumed map keeps only their keyframes)."""
        old = self.keyframes_tum()[: self.session_first_keyframe]
        return np.vstack([old, self.steps.tum(self.pose_graph.keyframes)])

    def keyframes_tum(self) -> np.ndarray:
        """(K, 8) TUM rows of the optimised keyframe poses."""
        from mapg_robot.mapping.full_trajectory import tum_rows

        kfs = self.pose_graph.keyframes
        xyt = np.array([[k.T_map_base[0, 3], k.T_map_base[1, 3], math.atan2(k.T_map_base[1, 0], k.T_map_base[0, 0])]
                        for k in kfs]).reshape(-1, 3)
        return tum_rows(np.array([k.stamp_ns for k in kfs], dtype=np.int64), xyt)

