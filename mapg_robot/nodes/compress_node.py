"""The robot -> edge link's two ends (issue 17 item 2; config section `compress`, README "Deployment").

`CompressNode` (robot, `mapg node compress`): each raw camera Image topic -> image_transport's
`<topic>/compressed` (colour, JPEG / PNG) or `<topic>/compressedDepth` (depth; `<topic>/compressed` with
`depth_format: png`), one frame in `decimate[topic]`; each other topic named in `decimate` -> the same
message, one in N, on `<topic><throttle_suffix>` (its type read off the rmw_zenoh key). Scans, odometry and
TF are refused in `decimate` by the config: they cross at full rate, untouched.

`RepublishNode` (edge, `mapg node republish`, image_transport's `republish compressed raw`): those back into
sensor_msgs/Image (and the throttled topics as they are) on `<edge_prefix><topic>`, which the edge's nodes
read instead of the raw names.

Zenoh callbacks only count, decimate and enqueue the CDR; one worker thread decodes, runs the codec and
publishes, in arrival order. A sample that does not decode or does not compress (a corrupt JPEG, an unknown
format string, an encoding the codec does not take) is dropped with one logged sentence and counted in the
status (`errors`); the node keeps running. The oldest frames are dropped when the worker falls behind
(`queue_max_messages` per stream, counted as `dropped`).
"""

from __future__ import annotations

import logging
import struct
import threading
import time
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from mapg_robot.bus.types import SampleInfo
from mapg_robot.errors import MapgError
from mapg_robot.msgs.typestore import deserialize, serialize
from mapg_robot.nodes.base import OK, WARN, Node, NodeStatus
from mapg_robot.nodes.work import WorkQueue

log = logging.getLogger(__name__)

IMAGE = "sensor_msgs/msg/Image"
COMPRESSED_IMAGE = "sensor_msgs/msg/CompressedImage"
ERROR_HOLD_S = 10.0  # the status stays WARN this long after the newest bad sample
RELAY_MATCH_WAIT_S = 1.0  # a relayed topic's publisher, declared on its first sample, waits for its routes


def cdr_header_stamp_ns(cdr: bytes) -> int | None:
    """The header stamp of a CDR message that starts with std_msgs/Header (sensor_msgs/Image does), or None."""
    if len(cdr) < 12:
        return None
    sec, nsec = struct.unpack_from("<iI" if cdr[1] & 1 else ">iI", cdr, 4)  # encapsulation: CDR_LE = 0x0001
    return sec * 1_000_000_000 + nsec


class StampDecimator:
    """Keeps one header stamp in `every`, deciding each stamp once for all the streams that share it: colour
    and depth frames of one capture (the same stamp; the mapper pairs them by it) are kept or left out together,
    whichever topic delivers first."""

    def __init__(self, every: int, memory: int = 256):
        self.every, self.memory = every, memory
        self._n = 0
        self._seen: OrderedDict[int, bool] = OrderedDict()
        self._lock = threading.Lock()

    def keep(self, stamp_ns: int) -> bool:
        with self._lock:
            d = self._seen.get(stamp_ns)
            if d is None:
                d = self._seen[stamp_ns] = self._n % self.every == 0
                self._n += 1
                while len(self._seen) > self.memory:
                    self._seen.popitem(last=False)
            return d


@dataclass
class Stream:
    """One topic across the link: `source` (type `in_type`, None = read off the key) -> `target`."""

    source: str
    target: str
    in_type: str | None
    out_type: str | None
    convert: Callable[[Any], Any] | None  # decoded message -> message to publish; None: relay the CDR as it is
    every: int = 1  # send one message in `every`
    decimator: StampDecimator | None = None  # shared by header stamp (camera streams); None: by count
    received: int = 0
    skipped: int = 0  # left out by decimation
    sent: int = 0
    errors: int = 0
    bytes_in: int = 0
    bytes_out: int = 0
    last_error: str = ""
    publisher: Any = None
    lock: threading.Lock = field(default_factory=threading.Lock)

    def keeps(self, n: int, cdr: bytes) -> bool:
        """Whether the `n`-th sample (0-based), `cdr`, is sent: one stamp (or, without a header, one sample) in N."""
        if self.every == 1:
            return True
        stamp = cdr_header_stamp_ns(cdr) if self.decimator is not None else None
        return self.decimator.keep(stamp) if stamp is not None else n % self.every == 0

    def values(self) -> dict[str, Any]:
        ratio = self.bytes_in / self.bytes_out if self.bytes_out else None
        return {"received": self.received, "skipped": self.skipped, "sent": self.sent, "errors": self.errors,
                "bytes_in": self.bytes_in, "bytes_out": self.bytes_out,
                "ratio": None if ratio is None else round(ratio, 2)}


def _prefixed(prefix: str, topic: str) -> str:
    return f"{prefix}{topic}" if prefix else topic


def robot_streams(cfg) -> list[Stream]:
    """The compressor's streams for `cfg` (AppConfig)."""
    from mapg_robot.transport import codecs

    c = cfg.compress
    cam = cfg.robot.camera
    depth_max = c.depth_max_m if c.depth_max_m is not None else (cam.depth_max if cam is not None else
                                                                 codecs.ROS_DEPTH_MAX_M)
    out: list[Stream] = []
    for t in c.colour_topics:
        out.append(Stream(t, f"{t}/compressed", IMAGE, COMPRESSED_IMAGE,
                          lambda m: codecs.compress_image(m, c.colour_format, c.jpeg_quality, c.colour_png_level,
                                                           c.jpeg_chroma),
                          c.decimate.get(t, 1)))
    for t in c.depth_topics:
        if c.depth_format == "compressedDepth":
            conv = lambda m: codecs.compress_depth(m, depth_max, c.depth_quantization, c.depth_png_level)  # noqa: E731
            target = f"{t}/compressedDepth"
        else:
            conv = lambda m: codecs.compress_depth_png(m, c.depth_png_level)  # noqa: E731
            target = f"{t}/compressed"
        out.append(Stream(t, target, IMAGE, COMPRESSED_IMAGE, conv, c.decimate.get(t, 1)))
    shared: dict[int, StampDecimator] = {}
    for s in out:
        if s.every > 1:
            s.decimator = shared.setdefault(s.every, StampDecimator(s.every))
    cams = set(c.colour_topics) | set(c.depth_topics)
    out += [Stream(t, f"{t}{c.throttle_suffix}", None, None, None, n) for t, n in c.decimate.items() if t not in cams]
    return out


def edge_streams(cfg) -> list[Stream]:
    """The republisher's streams for `cfg`: what `robot_streams` sends, back to raw on the edge's names."""
    from mapg_robot.transport import codecs

    c = cfg.compress
    out = [Stream(f"{t}/compressed", _prefixed(c.edge_prefix, t), COMPRESSED_IMAGE, IMAGE, codecs.decompress_image)
           for t in c.colour_topics]
    for t in c.depth_topics:
        if c.depth_format == "compressedDepth":
            out.append(Stream(f"{t}/compressedDepth", _prefixed(c.edge_prefix, t), COMPRESSED_IMAGE, IMAGE,
                              codecs.decompress_depth))
        else:
            out.append(Stream(f"{t}/compressed", _prefixed(c.edge_prefix, t), COMPRESSED_IMAGE, IMAGE,
                              codecs.decompress_image))
    cams = set(c.colour_topics) | set(c.depth_topics)
    out += [Stream(f"{t}{c.throttle_suffix}", _prefixed(c.edge_prefix, t), None, None, None)
            for t in c.decimate if t not in cams]
    return out


class LinkNode(Node):
    """Streams in, converted (or relayed) streams out; see the module docstring."""

    def __init__(self, name: str, cfg, streams: list[Stream], status_topic: str, bus=None):
        c = cfg.compress
        for s in streams:
            if s.source == s.target:
                raise MapgError(f"{name}: {s.source} would be republished on its own name (set compress.edge_prefix)")
        super().__init__(name, bus=bus, bus_config=cfg.bus, status_topic=status_topic, status_hz=c.status_hz)
        self.streams = streams
        self.queue = WorkQueue(c.queue_max_messages * max(1, len(streams)))
        self._last_error_s = 0.0
        for s in streams:
            if s.in_type is None:  # any type: a passive tap on '<domain>/<topic>/<type>/<hash>'
                pattern = f"{s.source.strip('/')}/*/*"
                sub = self.bus.subscribe_any(pattern, lambda key, info, s=s: self._arrived(s, info, key.msgtype))
            else:
                sub = self.bus.subscribe_cdr(s.source, s.in_type, lambda cdr, info, s=s: self._arrived(s, info))
                s.publisher = self.bus.publisher(s.target, s.out_type)
            self._subs.append(sub)
        self.thread(self._work, "codec")

    # -- Zenoh callbacks: count, decimate, enqueue ----------------------------------------------
    def _arrived(self, s: Stream, info: SampleInfo, msgtype: str | None = None) -> None:
        with s.lock:
            n = s.received
            s.received += 1
            s.bytes_in += len(info.cdr)
            if not s.keeps(n, info.cdr):
                s.skipped += 1
                return
        self.queue.put((s, info.cdr, msgtype), len(info.cdr), s.source)

    # -- the worker --------------------------------------------------------------------------------
    def _work(self) -> None:
        while not self.stop_event.is_set():
            got = self.queue.get(0.1)
            if got is not None:
                (s, cdr, msgtype), _wait = got
                self.handle(s, cdr, msgtype)

    def handle(self, s: Stream, cdr: bytes, msgtype: str | None = None) -> bool:
        """Convert (or relay) one sample and publish it; a bad one is one logged sentence, counted, dropped."""
        try:
            if s.convert is None:
                if s.publisher is None:  # the type is known from the first sample's key
                    s.out_type = msgtype
                    s.publisher = self.bus.publisher(s.target, msgtype)
                    # a new publisher's first puts go nowhere until its subscribers' routes are known (once)
                    s.publisher.wait_for_subscribers(RELAY_MATCH_WAIT_S)
                out = cdr
            else:
                try:
                    msg = deserialize(cdr, s.in_type)
                except Exception as exc:  # rosbags raises several types for bad CDR
                    raise MapgError(f"the sample does not decode as {s.in_type} ({type(exc).__name__})") from None
                out = serialize(s.convert(msg), s.out_type)
            s.publisher.publish_cdr(out)
        except Exception as exc:  # noqa: BLE001 - whatever a sample does to a codec, the node keeps running
            why = str(exc) if isinstance(exc, MapgError) else f"{type(exc).__name__}: {exc}"
            s.errors += 1
            s.last_error = why
            self._last_error_s = time.monotonic()
            log.warning("%s: dropped a sample on %s: %s", self.name, s.source, why)
            return False
        s.sent += 1
        s.bytes_out += len(out)
        return True

    # -- status ------------------------------------------------------------------------------------
    def status(self) -> NodeStatus:
        q = self.queue.stats
        values: dict[str, Any] = {"streams": len(self.streams), "queue_depth": len(self.queue), "dropped": q.dropped,
                                  "errors": sum(s.errors for s in self.streams),
                                  "sent": sum(s.sent for s in self.streams),
                                  "bytes_in": sum(s.bytes_in for s in self.streams),
                                  "bytes_out": sum(s.bytes_out for s in self.streams)}
        for s in self.streams:
            for k, v in s.values().items():
                values[f"{s.source}.{k}"] = v
        if self.failure:
            return NodeStatus(WARN, self.failure, values)
        recent = [s for s in self.streams if s.errors and time.monotonic() - self._last_error_s < ERROR_HOLD_S]
        if recent:
            return NodeStatus(WARN, f"dropped bad samples on {', '.join(s.source for s in recent)}: "
                              f"{recent[-1].last_error}", values)
        return NodeStatus(OK, f"{len(self.streams)} streams, {values['sent']} sent", values)


class CompressNode(LinkNode):
    """The robot's end (module docstring)."""

    def __init__(self, cfg, bus=None):
        super().__init__("compress", cfg, robot_streams(cfg), cfg.compress.status_topic, bus)


class RepublishNode(LinkNode):
    """The edge's end (module docstring)."""

    def __init__(self, cfg, bus=None):
        super().__init__("republish", cfg, edge_streams(cfg), cfg.compress.republish_status_topic, bus)
