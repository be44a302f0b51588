"""CARMEN logs (.clf / .log, plain, bzip2 or gzip) -> ROS 2 MCAP in our conventions.

CARMEN is 2D: poses are (x, y, theta) in the odometry frame, ranges in metres. It is
converted here, at the border, once (design §2):

- `FLASER` / `ROBOTLASER1` -> `/scan` (sensor_msgs/LaserScan, frame `laser`),
  `RLASER` / `ROBOTLASER2` -> `/scan_rear` (frame `laser_rear`, mounted looking backwards).
- `ODOM` -> `/odom` (nav_msgs/Odometry odom -> base_link, twist = tv, 0, rv) and `/tf`.
  The odometry pose carried by every scan line is written to `/odom` and `/tf` too (at
  the scan's stamp; twist = that of the latest ODOM line, FLASER carries none).
- `TRUEPOS` -> `/ground_truth/pose` (geometry_msgs/PoseStamped, frame `map`).
- `PARAM robot_{front,rear}laser_{offset,side_offset,angular_offset}` -> `/tf_static`
  base_link -> laser frames; each /tf_static message holds every static transform so far.

Stamps: header stamp = log time = the line's ipc_timestamp (seconds, parsed exactly to
ns). Lines slightly out of order (Intel has ODOM/FLASER stamps up to 0.9 s backwards) are
put back in order within a window; older ones and exact duplicates are dropped and counted.

Beams: angle_min / increment from PARAM `laser_<side>_laser_fov` / `_resolution`
(degrees), else CARMEN's own guess from the beam count (180/181: -90 deg, 1 deg;
360/361: -90 deg, 0.5 deg; 400/401: centred, 0.25 deg; otherwise 180 deg spread).
range_max = option, else PARAM `laser_<side>_laser_max_range` (or `_maxrange`), else the
line's own maximum for ROBOTLASER (at most 50 m), else 50 m. Readings >= range_max (CARMEN
writes ~80-82 m for no return) become +inf, readings <= 0 become NaN (REP-117).
"""

from __future__ import annotations

import bz2
import gzip
import io
import math
import re
import time
import zlib
from dataclasses import dataclass
from decimal import Decimal, InvalidOperation
from pathlib import Path
from typing import Any, BinaryIO

import numpy as np

from mapg_robot.convert.common import ConvertSummary, Progress, StampOrderer, TruncatedInputError, router
from mapg_robot.convert.planar import PlanarMsgs
from mapg_robot.errors import MapgError

DEFAULT_MAX_RANGE_M = 50.0
DEFAULT_REORDER_WINDOW_S = 2.0
SCAN_TYPE = "sensor_msgs/msg/LaserScan"
ODOM_TYPE = "nav_msgs/msg/Odometry"
TF_TYPE = "tf2_msgs/msg/TFMessage"
POSE_TYPE = "geometry_msgs/msg/PoseStamped"
CARMEN_TOPICS = ("/scan", "/scan_rear", "/odom", "/tf", "/tf_static", "/ground_truth/pose")
_RECORD_NAME = re.compile(r"^[A-Z][A-Z0-9_-]*$")


@dataclass(frozen=True)
class _Laser:
    side: str  # "front" | "rear"
    topic: str
    frame: str


_FRONT = _Laser("front", "/scan", "laser")
_REAR = _Laser("rear", "/scan_rear", "laser_rear")


class _Malformed(Exception):
    def __init__(self, reason: str):
        super().__init__(reason)
        self.reason = reason


def stamp_ns(token: str) -> int:
    """Exact integer nanoseconds of a decimal seconds string ('976052857.337284')."""
    whole, dot, frac = token.partition(".")
    if whole.isdigit() and (not dot or frac.isdigit() or frac == ""):
        t = int(whole) * 1_000_000_000 + int((frac + "000000000")[:9])
    else:
        try:
            value = Decimal(token)
        except InvalidOperation:
            raise _Malformed("bad timestamp") from None
        if not value.is_finite() or value < 0:
            raise _Malformed("bad timestamp")
        t = int(value * 1_000_000_000)
    if t >= 1 << 63:
        raise _Malformed("bad timestamp")
    return t


def _floats(tokens: list[str]) -> np.ndarray:
    try:
        return np.array([float(t) for t in tokens], dtype=np.float64)
    except ValueError:
        raise _Malformed("not a number") from None


def _int(token: str) -> int:
    try:
        return int(token)
    except ValueError:
        raise _Malformed("not a number") from None


def _pose(tokens: list[str]) -> np.ndarray:
    v = _floats(tokens)
    if not np.all(np.isfinite(v)):
        raise _Malformed("non-finite pose")
    return v


class _Converter:
    """Turns CARMEN lines into messages pushed to a StampOrderer."""

    def __init__(self, summary: ConvertSummary, orderer: StampOrderer, scan_odom: bool, max_range: float | None):
        self.s = summary
        self.out = orderer
        self.scan_odom = scan_odom
        self.max_range = max_range
        self.params: dict[str, str] = {}
        self.velocity = (0.0, 0.0)
        self.static_tfs: dict[str, Any] = {}
        self.last_static_ns = -1
        self.geometry: dict[tuple[str, int], tuple[float, float]] = {}
        self.no_return = 0
        self.invalid = 0
        self.msgs = PlanarMsgs()
        self.scans = 0
        self.handlers = {"FLASER": self._flaser, "RLASER": self._flaser, "ROBOTLASER1": self._robotlaser,
                         "ROBOTLASER2": self._robotlaser, "ODOM": self._odom_line, "TRUEPOS": self._truepos,
                         "PARAM": self._param}

    def line(self, no: int, text: str) -> None:
        p = text.split()
        if not p or p[0].startswith("#"):
            return
        handler = self.handlers.get(p[0])
        if handler is None:
            if _RECORD_NAME.match(p[0]):
                self.s.ignored_records[p[0]] = self.s.ignored_records.get(p[0], 0) + 1
            else:
                self.s.skip_line("unrecognised line", no)
            return
        try:
            handler(p)
        except _Malformed as exc:
            self.s.skip_line(f"malformed {p[0]} ({exc.reason})", no)

    # -- records ---------------------------------------------------------------------------

    def _param(self, p: list[str]) -> None:
        if len(p) < 3:
            raise _Malformed("wrong number of fields")
        self.params[p[1]] = p[2]
        self.geometry.clear()
        late = [f for side, f in (("front", "laser"), ("rear", "laser_rear"))
                if f in self.static_tfs and p[1].startswith(f"robot_{side}laser_")]
        if late:
            self.s.notes.append(f"PARAM {p[1]} comes after the first {late[0]} scan; "
                                "/tf_static keeps the earlier mount")

    def _odom_line(self, p: list[str]) -> None:
        if len(p) not in (9, 10):
            raise _Malformed("wrong number of fields")
        v = _pose(p[1:7])
        t = stamp_ns(p[7])
        self.velocity = (float(v[3]), float(v[4]))
        self._odom(t, v[:3], self.velocity)

    def _truepos(self, p: list[str]) -> None:
        from mapg_robot.msgs.geometry import se2_matrix
        from mapg_robot.msgs.nav import pose_stamped_msg

        if len(p) not in (9, 10):
            raise _Malformed("wrong number of fields")
        v = _pose(p[1:7])
        t = stamp_ns(p[7])
        self.out.push("/ground_truth/pose", POSE_TYPE, pose_stamped_msg(se2_matrix(v[0], v[1], v[2]), t, "map"), t)

    def _flaser(self, p: list[str]) -> None:
        n = _int(p[1]) if len(p) > 1 else -1
        if n < 1 or len(p) not in (n + 10, n + 11):
            raise _Malformed("wrong number of fields")
        ranges = _floats(p[2:2 + n])
        poses = _pose(p[2 + n:8 + n])
        t = stamp_ns(p[8 + n])
        laser = _FRONT if p[0] == "FLASER" else _REAR
        angle_min, inc = self._beam_geometry(laser.side, n)
        self._scan(laser, ranges, None, t, angle_min, inc, None)
        if self.scan_odom:
            self._odom(t, poses[3:6], self.velocity)

    def _robotlaser(self, p: list[str]) -> None:
        # ROBOTLASERi type start fov res max_range accuracy remission_mode n r.. m rem.. laser(3) robot(3)
        # tv rv forward_safety side_safety turn_axis timestamp host [logger_timestamp]
        if len(p) < 10:
            raise _Malformed("wrong number of fields")
        head = _floats(p[2:6])
        n = _int(p[8])
        m = _int(p[9 + n]) if 0 <= n and 9 + n < len(p) else -1
        if n < 1 or m < 0 or len(p) not in (n + m + 23, n + m + 24):
            raise _Malformed("wrong number of fields")
        ranges = _floats(p[9:9 + n])
        rem = _floats(p[10 + n:10 + n + m])
        tail = _pose(p[10 + n + m:18 + n + m])
        t = stamp_ns(p[21 + n + m])
        laser = _FRONT if p[0] == "ROBOTLASER1" else _REAR
        if self._param_float(f"laser_{laser.side}_laser_fov") is not None:
            angle_min, inc = self._beam_geometry(laser.side, n)
        else:
            angle_min, inc = float(head[0]), float(head[2])
        self._scan(laser, ranges, rem if m == n else None, t, angle_min, inc, float(head[3]))
        if self.scan_odom:
            self._odom(t, tail[3:6], (float(tail[6]), float(tail[7])))

    # -- messages --------------------------------------------------------------------------

    def _odom(self, t: int, xyt: np.ndarray, vel: tuple[float, float]) -> None:
        m = self.msgs
        x, y, yaw = float(xyt[0]), float(xyt[1]), float(xyt[2])
        self.out.push("/odom", ODOM_TYPE, m.odometry(x, y, yaw, vel[0], vel[1], t), t)
        self.out.push("/tf", TF_TYPE, m.tf(x, y, yaw, t), t)

    def _scan(self, laser: _Laser, ranges: np.ndarray, intensities: np.ndarray | None, t: int,
              angle_min: float, inc: float, declared_max: float | None) -> None:
        from mapg_robot.msgs.sensors import laserscan_msg

        range_max = self._range_max(laser.side, declared_max)
        note = f"{laser.side} laser: range_max {range_max:g} m"
        if note not in self.s.notes:
            self.s.notes.append(note)
        r = ranges.copy()
        far = r >= range_max
        bad = ~(r > 0) & ~far
        r[far] = np.inf
        r[bad] = np.nan
        self.no_return += int(far.sum())
        self.invalid += int(bad.sum())
        if self.params.get(f"laser_{laser.side}_laser_flipped", "off").lower() in ("on", "1", "true", "yes"):
            r = r[::-1]
            intensities = intensities[::-1] if intensities is not None else None
        if laser.frame not in self.static_tfs:
            self._static_tf(laser, t)
        self.scans += 1
        self.out.push(laser.topic, SCAN_TYPE,
                      laserscan_msg(r, t, laser.frame, angle_min, inc, 0.0, range_max, 0.0, intensities), t)

    def _static_tf(self, laser: _Laser, t: int) -> None:
        from mapg_robot.msgs.geometry import se2_matrix
        from mapg_robot.msgs.nav import tf_message, transform_stamped_msg

        prefix = f"robot_{laser.side}laser_"
        off = self._param_float(prefix + "offset") or 0.0
        side = self._param_float(prefix + "side_offset") or 0.0
        yaw = self._param_float(prefix + "angular_offset") or 0.0
        if laser.side == "rear":  # CARMEN: rear laser at offset along its own (backward) heading
            off, side, yaw = -off, -side, yaw + math.pi
        T = se2_matrix(off, side, yaw)
        t_static = max(t, self.last_static_ns + 1)
        self.last_static_ns = t_static
        self.static_tfs[laser.frame] = transform_stamped_msg(T, "base_link", laser.frame, t_static)
        self.s.notes.append(f"{laser.frame}: base_link -> {laser.frame} x {off:.3f} m, y {side:.3f} m, "
                            f"yaw {math.degrees(yaw):.1f} deg (PARAM {prefix}*)")
        self.out.push("/tf_static", TF_TYPE, tf_message(list(self.static_tfs.values())), t_static)

    # -- configuration ---------------------------------------------------------------------

    def _param_float(self, name: str) -> float | None:
        value = self.params.get(name)
        if value is None:
            return None
        try:
            f = float(value)
        except ValueError:
            return None
        return f if math.isfinite(f) else None

    def _range_max(self, side: str, declared: float | None) -> float:
        if self.max_range is not None:
            return self.max_range
        for name in (f"laser_{side}_laser_max_range", f"laser_{side}_laser_maxrange"):
            value = self._param_float(name)
            if value is not None and value > 0:
                return value
        if declared is not None and 0 < declared < DEFAULT_MAX_RANGE_M:
            return declared
        return DEFAULT_MAX_RANGE_M

    def _beam_geometry(self, side: str, n: int) -> tuple[float, float]:
        key = (side, n)
        if key in self.geometry:
            return self.geometry[key]
        fov = self._param_float(f"laser_{side}_laser_fov")
        res = self._param_float(f"laser_{side}_laser_resolution")
        if fov is not None and fov > 0:  # CARMEN ini values are in degrees
            inc = math.radians(res) if res else math.radians(fov) / max(n - 1, 1)
            start, how = -math.radians(fov) / 2, f"PARAM laser_{side}_laser_fov {fov:g}"
        elif n in (180, 181, 360, 361):
            inc = math.pi / (180 if n in (180, 181) else 360)
            start, how = -math.pi / 2, f"CARMEN convention for {n} beams"
        elif n in (400, 401):
            inc = math.pi / 720
            start, how = -inc * (n - 1) / 2, f"CARMEN convention for {n} beams, centred"
        else:
            inc = math.pi / max(n - 1, 1)
            start, how = -math.pi / 2, "CARMEN default: 180 deg field of view"
        self.geometry[key] = (start, inc)
        note = (f"{side} laser, {n} beams: angle_min {math.degrees(start):.3f} deg, "
                f"increment {math.degrees(inc):.4f} deg ({how})")
        if note not in self.s.notes:
            self.s.notes.append(note)
        return start, inc


def _open_stream(raw: BinaryIO) -> tuple[BinaryIO, str]:
    head = raw.read(4)
    raw.seek(0)
    if head[:3] == b"BZh":
        return bz2.BZ2File(raw), "bzip2"  # type: ignore[return-value]
    if head[:2] == b"\x1f\x8b":
        return gzip.GzipFile(fileobj=raw), "gzip"  # type: ignore[return-value]
    return raw, "text"


def convert_carmen(src: str | Path, out: str | Path, *, scan_odom: bool = True, max_range: float | None = None,
                   reorder_window_s: float = DEFAULT_REORDER_WINDOW_S, progress: Progress | None = None,
                   topics: set[str] | None = None, renames: dict[str, str] | None = None) -> ConvertSummary:
    """Convert a CARMEN log to a ROS 2 MCAP log at `out` (written atomically), streaming.

    `topics` keeps only these output topics and `renames` renames them ({'/scan': '/scan_front'}).

    Raises MapgError when the file cannot be read or holds no scans, and
    TruncatedInputError (after writing what came before) when a compressed stream breaks.
    """
    from mapg_robot.logio.writer import McapLogWriter
    from mapg_robot.msgs.typestore import typestore

    src, out = Path(src), Path(out)
    if max_range is not None and not (max_range > 0 and math.isfinite(max_range)):
        raise MapgError(f"max range must be a positive number of metres (got {max_range})")
    if not reorder_window_s >= 0:
        raise MapgError(f"re-order window must be >= 0 s (got {reorder_window_s})")
    t0 = time.monotonic()
    summary = ConvertSummary(src, out, "carmen")
    total = src.stat().st_size
    summary.bytes_in = total
    with open(src, "rb") as raw, McapLogWriter(out) as writer:
        stream, compression = _open_stream(raw)

        store = typestore()

        def emit(topic: str, msgtype: str, msg: Any, t_ns: int) -> None:
            writer.write_cdr(topic, msgtype, bytes(store.serialize_cdr(msg, msgtype)), t_ns)
            summary.count(topic, msgtype, t_ns)

        if topics and not topics & set(CARMEN_TOPICS):
            raise MapgError(f"none of the requested topics ({', '.join(sorted(topics))}) is written for a CARMEN "
                            f"log (it gives {', '.join(CARMEN_TOPICS)})")
        orderer = StampOrderer(int(reorder_window_s * 1e9), emit, summary, router(topics, renames))
        conv = _Converter(summary, orderer, scan_odom, max_range)
        text = io.TextIOWrapper(stream, encoding="utf-8", errors="replace")  # type: ignore[arg-type]
        no = 0
        try:
            for no, line in enumerate(text, start=1):
                conv.line(no, line)
                if progress is not None and no % 1000 == 0:
                    progress(raw.tell(), total)
        except (OSError, EOFError, zlib.error) as exc:
            if no == 0:
                raise MapgError(f"{src} is not a valid {compression} file ({exc})") from None
            summary.truncated = f"its {compression} stream is corrupt or truncated after line {no} ({exc})"
        orderer.flush()
        summary.lines = no
        if conv.scans == 0:
            where = f" before {summary.truncated}" if summary.truncated else f" ({no} lines read)"
            raise MapgError(f"{src} has no FLASER/RLASER scans{where}")
        if summary.messages == 0:
            raise MapgError(f"{src} gives no messages on the selected topics ({', '.join(sorted(topics or []))})")
        _finish_notes(summary, conv, reorder_window_s)
    summary.bytes_out = out.stat().st_size
    summary.wall_s = time.monotonic() - t0
    if progress is not None:
        progress(total, total)
    if summary.truncated:
        raise TruncatedInputError(f"{src}: {summary.truncated}; the {summary.messages} messages before it "
                                  f"were written to {out}", summary)
    return summary


def _finish_notes(summary: ConvertSummary, conv: _Converter, window_s: float) -> None:
    summary.notes.append("stamps: header stamp = log time = the line's ipc_timestamp; "
                         f"out-of-order lines re-ordered within {window_s:g} s")
    summary.notes.append(f"{conv.no_return} beams at or beyond range_max written as +inf (no return), "
                         f"{conv.invalid} beams <= 0 written as NaN")
