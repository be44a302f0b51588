"""The live mapping node: bus sensor topics in, map / TF / pose / scene graph out.

Inputs (per `mapping.odom.frontend`): the 2D scans (`robot.lidars_2d` or
`mapping.odom.scan2d.topics`), the 3D lidar (`robot.lidar_3d.topic`) or the RGB-D camera
(`robot.camera`), plus /odom, /tf_static and the detections. Zenoh callbacks only enqueue raw
CDR; ONE worker thread decodes and feeds `Mapper` (which is not thread-safe) in arrival order.
The input queue (`InputQueue`) is bounded: when the mapper falls behind, the OLDEST sensor samples
(scans, clouds, images, detections) are dropped (count, bytes, `queue_max_lag_s` of sensor time),
/odom is bounded apart (`queue_max_odom_messages`) and /tf_static never dropped; drops are counted
per topic. Before that, while samples wait longer than `shed_after_s` of wall time, the worker
sheds load (`input_queue.Shedder`): a scan, cloud, depth image or CameraInfo with a newer one of
its stream already waiting is skipped undecoded (the scans of several lidars as a pair), counted
per topic (`skipped`); /odom, detections and RGB images are never skipped. Snapshots and room
segmentation then get at most `snapshot_cpu_share` of the mapping CPU (`input_queue.CpuShare`), and
rooms are segmented only when the grid changed. A node that keeps up skips nothing and maps as
`mapg map` does. The status reports the lag (newest received header stamp - newest mapped
stamp, in sensor time) and turns WARN above `lag_warn_s`, ERROR above `lag_error_s`.

Outputs (`mapping_node` config):
- `/map` nav_msgs/OccupancyGrid (frame `map`) at `map_hz`, republished even when unchanged so
  late subscribers get it within a period (the bus has no transient-local cache yet);
- `map -> odom` tf2_msgs/TFMessage on `robot.topics.tf` at `tf_hz`, stamped with the newest
  /odom stamp: T_map_odom = T_map_base(newest keyframe) * T_odom_base(wheel, same stamp)^-1;
- `/mapg/pose` geometry_msgs/PoseStamped of base_link in `map` = T_map_odom * /odom, one per /odom;
- `/mapg/scene_graph/updates` std_msgs/String JSON deltas (`mapg-scene-graph-delta/1`) and the
  Zenoh queryable `mapg/scene_graph` answering the whole `mapg-scene-graph/1` document.
Stamps are sensor time (header stamps), never the wall clock, so replayed logs map exactly as
offline. Rooms are re-segmented at most every `rooms_period_s`, and once the input goes idle.
"""

from __future__ import annotations

import json
import logging
import math
import threading
import time
from collections import deque
from typing import Any

import numpy as np

from mapg_robot.bus.keys import DEFAULT_QOS, GRAPH_DELTA_QOS, LATCHED_QOS
from mapg_robot.errors import MapgError
from mapg_robot.mapping.pipeline import Mapper
from mapg_robot.mapping.planar_odom import PlanarOdomBuffer
from mapg_robot.mapping.scan_guard import BadOdom, planar_odom_pose
from mapg_robot.msgs.geometry import ns_from_stamp
from mapg_robot.msgs.nav import string_msg, tf_message, transform_stamped_msg
from mapg_robot.msgs.typestore import deserialize, serialize
from mapg_robot.nodes.base import Node, NodeStatus, QueuedSample
from mapg_robot.nodes.graph_delta import make_delta
from mapg_robot.nodes.input_queue import DETECTIONS, HEADER_FIRST, ODOM, TF, CpuShare, InputQueue, Shedder, superseding_groups
from mapg_robot.nodes.mapping_topics import header_stamp_ns, input_topics, planar_pose_in_map
from mapg_robot.nodes.reorder import StampReorder
from mapg_robot.scenegraph import io as sg_io
from mapg_robot.scenegraph.model import SceneGraph

log = logging.getLogger(__name__)

OCCUPANCY_GRID = "nav_msgs/msg/OccupancyGrid"


class MappingNode(Node):
    """See the module docstring. `start()` it, feed the bus, read `status()`; `close()` ends it."""

    def __init__(self, cfg, bus=None, calibration=None, mapper: Mapper | None = None, auto: bool | None = None,
                 auto_wait_s: float | None = None):
        """`auto` (without a given `mapper`; None = `mapping_node.auto_sensors`): at start-up, the sensors the
        bus carries choose the front end and its topics when the configured ones are not advertised
        (mapping/autoconfig/, as `mapg map` does with a log's); waits at most `auto_wait_s`
        (None = `mapping_node.auto_wait_s`) for publishers and as long for first samples."""
        nc = cfg.mapping_node
        auto = (nc.auto_sensors if auto is None else auto) and mapper is None
        auto_wait_s = nc.auto_wait_s if auto_wait_s is None else auto_wait_s
        if mapper is None:  # before the bus opens: a bad calibration or config leaves nothing behind
            from mapg_robot.calibration import load_calibration

            mapper = Mapper(cfg, calibration if calibration is not None else load_calibration(cfg.robot.id))
        self.mapper = mapper
        if cfg.mapping.pose_graph.loop_closure.enabled:
            # Loop-closure checks register with Open3D, imported on first use: 1.9-3 s holding the GIL on a
            # busy box, which stalled this process's pose publishing mid-drive (control stopped on a stale
            # pose). Paid here, at start-up, instead.
            import importlib

            importlib.import_module("open3d")
        self.inputs = input_topics(cfg, mapper)
        super().__init__("mapping", bus=bus, bus_config=cfg.bus, status_topic=nc.status_topic, status_hz=nc.status_hz)
        self.autoconfig = None  # the SensorChoice made at start-up (its one-line summary is logged)
        if auto:
            from mapg_robot.mapping.autoconfig import configure_live

            cfg, chosen, self.autoconfig = configure_live(cfg, self.bus, calibration, auto_wait_s)
            if chosen is not None:
                self.mapper, self.inputs = chosen, input_topics(cfg, chosen)
        self.cfg, self.nc, self.frames = cfg, nc, cfg.robot.frames
        self.odom_topic = cfg.robot.topics.odom
        self.queue = InputQueue(nc.queue_max_messages, int(nc.queue_max_mb * 1e6), nc.queue_max_odom_messages,
                                nc.queue_max_lag_s, odom={t for t, m in self.inputs.items() if m == ODOM},
                                keep={t for t, m in self.inputs.items() if m == TF})
        ordered = [t for t, m in self.inputs.items()  # the streams the front end pairs (joint states: TF, any order)
                   if m not in (TF, DETECTIONS, "sensor_msgs/msg/JointState")]
        self.reorder = StampReorder(ordered, nc.reorder_window_s)
        kc = cfg.mapping.pose_graph.keyframes  # while behind, scans about half a keyframe step apart are mapped
        self._wheel = PlanarOdomBuffer(max_extrapolation_s=0.2)  # /odom as it arrives (the callback's), for that
        self.shedder = Shedder(nc.shed_after_s, superseding_groups(cfg, self.mapper, self.inputs),
                               getattr(getattr(self.mapper.frontend, "merger", None), "tolerance_ns", 0),
                               motion=self._motion, min_motion=(0.5 * kc.distance_m, 0.5 * math.radians(kc.angle_deg)))
        self._budget = CpuShare(nc.snapshot_cpu_share)
        self.last_skip_s = 0.0
        self.rooms_cpu_s = 0.0
        self._rooms_version: tuple[int, int, int] | None = None  # Mapper.live.version of the last rooms handed over
        self.processed = self.decode_errors = self.errors = 0
        self.per_topic: dict[str, int] = {}
        self.last_error: str | None = None
        self.last_error_s = 0.0
        self.wait_s = self.max_wait_s = 0.0  # wall time from receipt to the mapper, of the newest fed sample
        self.lags_s: deque[float] = deque(maxlen=200_000)  # the same per message (for report())
        self.max_lag_s = 0.0  # the largest lag (sensor time) a status saw
        self.clock_ns = 0  # newest sensor stamp seen
        self._mapped_ns: dict[str, int] = {}  # newest header stamp fed to the mapper, per stamped input
        self.version = 0
        self._rebuild_after = 0.0  # monotonic time from which the next grid re-integration may run
        self.snapshot_s: deque[float] = deque(maxlen=200_000)  # wall time of each published snapshot (bounded)
        self._lock = threading.Lock()
        self._tf: tuple[np.ndarray, int] | None = None  # (T_map_odom, newest /odom stamp)
        self._odom_stamp_ns = 0
        self._rooms_view = None  # GridView waiting for the rooms thread
        self._rooms_path: np.ndarray | None = None  # its keyframe positions (rooms need the robot's path)
        self._rooms_ready: list | None = None  # its result, for the next snapshot
        self._rooms_wake = threading.Event()
        self._doc: dict[str, Any] | None = None
        self._graph_text: str | None = sg_io.dumps(SceneGraph(metadata={"source": "mapg node mapping", "version": 0}))
        self._graph_src: SceneGraph | None = None  # the newest graph; its text is made when first queried
        self._snap_token: tuple | None = None  # what the last snapshot was made of (_map_token)
        self._full_pending = False  # data arrived since the last snapshot with rooms
        self._first_input_s: float | None = None
        self._rates = (time.monotonic(), 0, 0)
        self.rate_in = self.rate_done = 0.0
        self.cpu0_s = time.process_time()
        self.feed_cpu_s = self.snapshot_cpu_s = 0.0  # mapping thread CPU: decoding + mapping, snapshots
        self._fed = 0  # messages fed since the last snapshot
        self._map_cdr: bytes | None = None  # the last /map, republished while nothing changes

        self.map_pub = self.bus.publisher(nc.map_topic, OCCUPANCY_GRID, LATCHED_QOS)  # late joiners get the map
        self.tf_pub = self.bus.publisher(cfg.robot.topics.tf, TF)
        self.pose_pub = self.bus.publisher(nc.pose_topic, "geometry_msgs/msg/PoseStamped")
        # a lost delta breaks the chain: never dropped, and the last ones cached for recovery
        self.updates_pub = self.bus.publisher(nc.graph_updates_topic, "std_msgs/msg/String", GRAPH_DELTA_QOS)
        self._subs.append(self.bus.queryable(nc.graph_key, lambda _key, _payload: self.graph_text()))
        for topic, msgtype in self.inputs.items():
            if topic == self.odom_topic:  # the pose goes out from the callback: no wait behind the mapping thread
                self._subs.append(self.bus.subscribe_cdr(topic, msgtype, self._on_odom))
            else:  # TF inputs are the /tf_static topics: latched, fetched from the publishers' caches
                self.queue_topic(topic, msgtype, self.queue, LATCHED_QOS if msgtype == TF else DEFAULT_QOS)
        self.thread(self._work, "worker")
        self.thread(self._segment_rooms, "rooms")
        self.every(nc.tf_hz, self._publish_tf, "tf")
        self.every(1.0, self._sample_rates, "rates")

    # ---------------------------------------------------------------- worker thread
    def _work(self) -> None:
        nc = self.nc
        next_map = time.monotonic() + 1.0 / nc.map_hz
        next_rooms = 0.0
        while not self.stop_event.is_set():
            got = self.queue.get(timeout_s=0.05)
            now = time.monotonic()
            cpu0 = time.thread_time()
            if got is not None:
                s, wait_s = got
                if self.shedder.skip(s.topic, s.cdr, s.msgtype, wait_s, self.queue):
                    self.last_skip_s = now  # superseded while behind: the newer sample is mapped instead
                else:
                    self._decode(s)
            idle = (got is None and (self._full_pending or len(self.reorder) > 0)
                    and now - self.queue.last_put_s >= nc.idle_snapshot_s)
            for sample, msg in self.reorder.flush() if idle else self.reorder.pop_ready(self._live_inputs(now)):
                self._feed(sample, msg)
            self.feed_cpu_s += time.thread_time() - cpu0
            if not (idle or now >= next_map):
                continue
            behind = self.shedder.behind(self.queue.oldest_wait_s())
            if not idle and behind and not self._budget.due("snapshot", self.feed_cpu_s):
                continue  # behind: the scans first, snapshots get their share of the CPU (mapping_node.snapshot_cpu_share)
            next_map = max(next_map + 1.0 / nc.map_hz, now)
            if (not idle and self._rooms_ready is None and self._map_cdr is not None
                    and (self._fed == 0 or self._map_token() == self._snap_token)):
                self.map_pub.publish_cdr(self._map_cdr)  # nothing new: the same grid again, for late joiners
                continue
            if (not idle and now >= next_rooms and self._rooms_view is None and self.mapper.keyframes
                    and self.mapper.live.version != self._rooms_version
                    and (not behind or self._budget.due("rooms", self.feed_cpu_s))):
                self._rooms_path = self.mapper.path_xy()
                self._rooms_view = self.mapper.occupancy.view(depth=False)  # walls: segmented on the rooms thread
                self._rooms_version = self.mapper.live.version  # the same grid gives the same rooms
                self._rooms_wake.set()
                next_rooms = now + nc.rooms_period_s
            with self._lock:
                rooms, self._rooms_ready = (True if idle else self._rooms_ready or False), None
            cpu0 = time.thread_time()
            try:
                self._snapshot(rooms)
            except MapgError as exc:  # e.g. a grid grown past max_cells by a wrong pose
                self._error(str(exc))
            spent = time.thread_time() - cpu0
            self.snapshot_cpu_s += spent
            self._budget.spent("snapshot", spent, self.feed_cpu_s)

    def _live_inputs(self, now: float) -> set[str]:
        """Inputs worth waiting for: still delivering, or (for `input_silent_s` after the first
        sample) not heard from yet, so start-up does not race the first /odom."""
        live = self.queue.keys_active(self.nc.input_silent_s)
        if self._first_input_s is None and self.queue.stats.pushed:
            self._first_input_s = now
        if self._first_input_s is not None and now - self._first_input_s < self.nc.input_silent_s:
            live |= self.reorder.streams
        return live

    def _segment_rooms(self) -> None:
        """Rooms thread: segments the grid the worker handed over (~0.5 s) while mapping goes on."""
        from mapg_robot.mapping.rooms import segment_rooms

        while not self.stop_event.is_set():
            if not self._rooms_wake.wait(0.1):
                continue
            self._rooms_wake.clear()
            view = self._rooms_view
            cpu0 = time.thread_time()
            try:
                rooms = segment_rooms(view.grid, view.resolution, view.origin_xy, self.cfg.mapping.maps.rooms,
                                      path_xy=self._rooms_path)
            except Exception as exc:  # MapgError (grid too large) or a bug: the previous rooms stay
                if not isinstance(exc, MapgError):
                    log.exception("mapping node: room segmentation raised")
                self._error(f"room segmentation failed: {exc}")
                rooms = None
            spent = time.thread_time() - cpu0
            self.rooms_cpu_s += spent
            self._budget.spent("rooms", spent, self.feed_cpu_s)
            with self._lock:
                self._rooms_ready, self._rooms_view = rooms, None

    def _decode(self, s: QueuedSample) -> None:
        try:
            msg = deserialize(s.cdr, s.msgtype)
        except Exception as exc:  # rosbags raises several types for bad CDR
            self.decode_errors += 1
            self._error(f"a message on {s.topic} does not decode as {s.msgtype}: {exc}")
            return
        self.reorder.push(s.topic, header_stamp_ns(msg), (s, msg))

    def _feed(self, s: QueuedSample, msg: Any) -> None:
        self.wait_s = max(0.0, (time.time_ns() - s.info.recv_time_ns) * 1e-9)  # receipt -> mapper
        self.max_wait_s = max(self.max_wait_s, self.wait_s)
        self.lags_s.append(self.wait_s)
        stamp = header_stamp_ns(msg)
        if stamp:
            self.clock_ns = max(self.clock_ns, stamp)
            if s.msgtype in HEADER_FIRST:
                self._mapped_ns = {**self._mapped_ns, s.topic: max(self._mapped_ns.get(s.topic, stamp), stamp)}
        try:
            new = self.mapper.feed(s.topic, msg, self.clock_ns)
        except MapgError as exc:  # e.g. a missing calibration frame: say it on the status topic
            self._error(str(exc))
            return
        except Exception as exc:  # a bug on one message must not end the map: count it, say it, go on
            log.exception("mapping node: a %s message on %s raised", s.msgtype, s.topic)
            self._error(f"a message on {s.topic} raised {type(exc).__name__}: {exc}")
            return
        self.processed += 1
        self._fed += 1
        self.per_topic[s.topic] = self.per_topic.get(s.topic, 0) + 1
        self._full_pending = True
        if new or (self._tf is None and self.mapper.keyframes):
            self._update_map_odom()

    def _update_map_odom(self) -> None:
        kf = self.mapper.keyframes[-1]
        if kf.T_odom_base_wheel is not None:
            T_map_odom = kf.T_map_base @ np.linalg.inv(kf.T_odom_base_wheel)
        else:  # no wheel odometry: the front end's own odom frame
            T_map_odom = self.mapper.pose_graph.T_map_odom
        with self._lock:
            self._tf = (T_map_odom, max(self._odom_stamp_ns, kf.stamp_ns))

    def _snapshot(self, rooms: bool | list) -> None:
        t0, cpu0, rebuilds = time.perf_counter(), time.thread_time(), self.mapper.live.rebuilds
        # a re-integration redoes every keyframe (seconds of CPU on a long tour with closures): rationed
        # by its own cost, except when idle (rooms=True: the settled map is the whole, consistent one)
        graph = self.mapper.snapshot(rooms=rooms, rebuild_tol_m=self.nc.rebuild_tol_m,
                                     rebuild_tol_rad=math.radians(self.nc.rebuild_tol_deg),
                                     rebuild=rooms is True or time.monotonic() >= self._rebuild_after)
        if self.mapper.live.rebuilds > rebuilds:
            self._rebuild_after = time.monotonic() + (time.thread_time() - cpu0) / self.nc.rebuild_cpu_share
        if graph is None:
            return
        stamp, self._fed, self._snap_token = self.clock_ns, 0, self._map_token()
        self._map_cdr = serialize(self.mapper.occupancy.view().to_msg(stamp, self.frames.map), OCCUPANCY_GRID)
        self.map_pub.publish_cdr(self._map_cdr)
        graph.metadata.update({"version": self.version + 1, "stamp_ns": stamp, "occupancy_topic": self.nc.map_topic})
        doc = sg_io.to_dict(graph)
        delta = make_delta(self._doc, doc, self.version + 1, stamp)
        if delta is not None:
            with self._lock:
                self.version += 1
                self._doc, self._graph_src, self._graph_text = doc, graph, None
            self.updates_pub.publish(string_msg(json.dumps(delta, separators=(",", ":"))))
        if rooms is True:
            self._full_pending = False
        self.snapshot_s.append(time.perf_counter() - t0)

    def _error(self, message: str) -> None:
        self.errors += 1
        self.last_error, self.last_error_s = message, time.monotonic()

    # ---------------------------------------------------------------- other threads
    @property
    def settled(self) -> bool:
        """True once every received sample is in the map and a snapshot with fresh rooms covers it."""
        return len(self.queue) == 0 and len(self.reorder) == 0 and not self._full_pending

    def graph_text(self) -> str:
        """The newest whole graph (mapg-scene-graph/1 JSON); what the queryable answers."""
        with self._lock:
            text, src = self._graph_text, self._graph_src
        if text is None:  # made here, not per snapshot: most snapshots are never queried whole
            text = sg_io.dumps(src)
            with self._lock:
                if self._graph_src is src:
                    self._graph_text = text
        return text

    def _motion(self, from_ns: int, to_ns: int) -> tuple[float, float] | None:
        """(m, rad) the wheels moved between two stamps (None: /odom does not cover them), for the Shedder."""
        with self._lock:
            v = self._wheel.xy_yaw(np.array([from_ns, to_ns], dtype=np.int64))
        if v is None:
            return None
        return math.hypot(v[1, 0] - v[0, 0], v[1, 1] - v[0, 1]), abs(v[1, 2] - v[0, 2])

    def _map_token(self) -> tuple:
        """What the grid and the graph are made of: keyframes (their poses change only when one is added,
        with the pose-graph update), the looks between them and the detections anchored to them. The
        same token, the same map."""
        st = self.mapper.stats
        return len(self.mapper.keyframes), st.looks, st.detections_anchored, st.detections_dropped

    def _on_odom(self, cdr: bytes, info) -> None:
        """Zenoh callback for /odom: enqueue it for the mapper, publish the map pose (light: one decode)."""
        self.queue.put(QueuedSample(self.odom_topic, ODOM, cdr, info), len(cdr), self.odom_topic)
        try:
            msg = deserialize(cdr, ODOM)
        except Exception:  # the worker counts and reports the same bad sample
            return
        stamp = ns_from_stamp(msg.header.stamp)
        try:
            T_odom_base = planar_odom_pose(msg)
        except BadOdom:  # the worker counts it too
            T_odom_base = None
        with self._lock:
            if T_odom_base is not None:
                self._wheel.add(stamp, T_odom_base)
            self._odom_stamp_ns = max(self._odom_stamp_ns, stamp)
            tf = self._tf = None if self._tf is None else (self._tf[0], max(self._tf[1], stamp))
        if tf is not None:
            self.pose_pub.publish(planar_pose_in_map(tf[0], msg.pose.pose, stamp, self.frames.map))

    def _publish_tf(self) -> None:
        with self._lock:
            tf = self._tf
        if tf is not None:
            T, stamp = tf
            self.tf_pub.publish(tf_message([transform_stamped_msg(T, self.frames.map, self.frames.odom, stamp)]))

    def _sample_rates(self) -> None:
        t, n_in, n_done = self._rates
        now, pushed, done = time.monotonic(), self.queue.stats.pushed, self.processed
        dt = max(now - t, 1e-6)
        self.rate_in, self.rate_done = (pushed - n_in) / dt, (done - n_done) / dt
        self._rates = (now, pushed, done)

    def report(self) -> dict[str, Any]:
        """Status values plus lag and snapshot-time percentiles and CPU per message (for benchmarks)."""
        from mapg_robot.nodes.mapping_status import mapping_report

        return mapping_report(self)

    def lag(self) -> tuple[float, dict[str, float]]:
        """(lag, {topic: lag}) in seconds of sensor time: newest header stamp received - newest fed
        to the mapper (overall, and per stamped input). What was not mapped yet counts from the
        first stamp received."""
        received, mapped, first = self.queue.received(), self._mapped_ns, self.queue.first_ns
        if not received or first is None:
            return 0.0, {}
        per = {t: round(max(0.0, (r - mapped.get(t, first)) * 1e-9), 3) for t, r in received.items()}
        return max(0.0, (max(received.values()) - max(mapped.values(), default=first)) * 1e-9), per

    def status(self) -> NodeStatus:
        from mapg_robot.nodes.mapping_status import mapping_status

        return mapping_status(self)
