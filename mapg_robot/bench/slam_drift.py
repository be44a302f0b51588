"""Large-drift SLAM benchmark: a copy of a real log with corrupted wheel odometry, and how far the
map made from it is from the map of the clean log.

    model = DriftModel(yaw_bias_deg_s=0.5, scale_error=0.03, seed=0)
    report = corrupt_log("intel.mcap", "intel_drift.mcap", model)   # DriftReport
    err = compare_to_clean("maps/drift/keyframes.tum", "maps/clean/trajectory.tum")

Why: on the real logs we have, the wheel odometry drifts less than the loop-closure search radius,
so closures by place recognition over the whole map (mapping/global_closure.py) are never needed
there. Corrupting the odometry of the same real scans makes drift as large as one likes while the
laser data stays real; the clean log's map stands in for ground truth.

Odometry model (planar, SE(2)): every odom -> base pose of the log (nav_msgs/Odometry on the
odometry topics, and the /tf transforms with the same parent and child frames), in log order, is
turned into its increment from the previous one in the previous pose's frame, d = (dx, dy, dyaw),
and integrated again from the first pose as
    d' = ((1 + scale_error) R(e / 2) (dx, dy), dyaw + e),   e = yaw_bias dt + n,
with dt the header-stamp difference (a negative dt counts 0), n ~ N(0, yaw_noise^2 dt) from `seed`
(an angle random walk, 0 by default), and the added turn e taken at mid-increment (midpoint rule:
a straight drive with a bias becomes the bias's arc to O(dt^2)). The bias acts per second of log time, as a gyro's does,
so it also turns a standing robot. Odometry and /tf share one integrator: the same pose at the same
stamp on both comes out the same, and the second copy adds no time. z is kept, roll and pitch
dropped; the twist becomes ((1 + s) vx, (1 + s) vy, wz + bias). Every other message is copied byte
for byte with its log and publish times and its channel's recorded QoS.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from mapg_robot.errors import MapgError

ODOM_TYPE = "nav_msgs/msg/Odometry"
TF_TYPE = "tf2_msgs/msg/TFMessage"


@dataclass(frozen=True)
class DriftModel:
    yaw_bias_deg_s: float = 0.5   # added yaw rate (deg per second of log time)
    scale_error: float = 0.03     # translation increments x (1 + scale_error)
    yaw_noise_deg_sqrt_s: float = 0.0  # angle random walk (deg / sqrt(s)); 0 = none
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ("yaw_bias_deg_s", "scale_error", "yaw_noise_deg_sqrt_s"):
            if not math.isfinite(getattr(self, name)):
                raise MapgError(f"drift model {name} must be finite, got {getattr(self, name)}")
        if self.scale_error <= -1.0:
            raise MapgError(f"drift scale error must be > -1 (got {self.scale_error}): it would reverse or stop motion")
        if self.yaw_noise_deg_sqrt_s < 0:
            raise MapgError(f"drift yaw noise must be >= 0, got {self.yaw_noise_deg_sqrt_s}")


def _se2(T: np.ndarray) -> tuple[float, float, float]:
    return float(T[0, 3]), float(T[1, 3]), math.atan2(T[1, 0], T[0, 0])


class OdomCorruptor:
    """The drift model's integrator: `apply(stamp_ns, T_odom_base)` -> the corrupted 4x4 pose."""

    def __init__(self, model: DriftModel):
        self.model = model
        self._rng = np.random.default_rng(model.seed)
        self._prev: tuple[int, tuple[float, float, float]] | None = None  # (stamp, original x, y, yaw)
        self._out = (0.0, 0.0, 0.0)  # corrupted x, y, yaw of the previous pose
        self.first_ns: int | None = None
        self.last_ns: int | None = None

    def apply(self, stamp_ns: int, T: np.ndarray) -> np.ndarray:
        x, y, yaw = _se2(T)
        m = self.model
        if self._prev is None:
            self._out, self.first_ns = (x, y, yaw), stamp_ns
        else:
            t0, (x0, y0, yaw0) = self._prev
            c, s = math.cos(yaw0), math.sin(yaw0)
            dx, dy = c * (x - x0) + s * (y - y0), -s * (x - x0) + c * (y - y0)
            dyaw = math.atan2(math.sin(yaw - yaw0), math.cos(yaw - yaw0))
            dt = max(0.0, (stamp_ns - t0) * 1e-9)
            extra = math.radians(m.yaw_bias_deg_s) * dt
            if m.yaw_noise_deg_sqrt_s > 0 and dt > 0:
                extra += math.radians(m.yaw_noise_deg_sqrt_s) * math.sqrt(dt) * float(self._rng.standard_normal())
            k = 1.0 + m.scale_error
            ox, oy, oyaw = self._out
            c, s = math.cos(oyaw + extra / 2), math.sin(oyaw + extra / 2)  # the added turn at mid-increment
            self._out = (ox + k * (c * dx - s * dy), oy + k * (s * dx + c * dy), oyaw + dyaw + extra)
        self._prev = (max(stamp_ns, self._prev[0]) if self._prev else stamp_ns, (x, y, yaw))
        self.last_ns = stamp_ns if self.last_ns is None else max(self.last_ns, stamp_ns)
        ox, oy, oyaw = self._out
        out = np.eye(4)
        c, s = math.cos(oyaw), math.sin(oyaw)
        out[:2, :2] = [[c, -s], [s, c]]
        out[:3, 3] = (ox, oy, T[2, 3])
        return out

    def offset(self, T_original: np.ndarray, T_corrupted: np.ndarray) -> tuple[float, float]:
        """(translation m, yaw deg) of the corrupted pose from the original one."""
        e = np.linalg.inv(T_original) @ T_corrupted
        return float(np.hypot(e[0, 3], e[1, 3])), math.degrees(math.atan2(e[1, 0], e[0, 0]))


@dataclass(frozen=True)
class DriftReport:
    source: str
    output: str
    model: DriftModel
    odom_topic: str
    frames: tuple[str, str]       # (odom, base) frame ids corrupted
    odom_messages: int
    tf_transforms: int            # odom -> base transforms corrupted inside /tf messages
    copied: int                   # other messages copied unchanged
    other_odometry: tuple[str, ...]  # Odometry topics left as they were (only `odom_topic` is corrupted)
    duration_s: float             # first to last corrupted stamp
    final_offset_m: float         # corrupted vs original pose at the last odometry stamp
    final_offset_yaw_deg: float


def _first_odometry(path: Path, odom_topic: str | None) -> tuple[str, tuple[str, str]]:
    """(topic, (frame_id, child_frame_id)) of the log's first nav_msgs/Odometry (on `odom_topic` if given)."""
    from mapg_robot.logio.reader import read_messages
    from mapg_robot.msgs.typestore import deserialize

    for m in read_messages(path, {odom_topic} if odom_topic else None):
        if m.msgtype == ODOM_TYPE:
            msg = deserialize(m.cdr, m.msgtype)
            return m.topic, (msg.header.frame_id.lstrip("/"), msg.child_frame_id.lstrip("/"))
    where = f"on {odom_topic}" if odom_topic else "on any topic"
    raise MapgError(f"log {path} has no nav_msgs/Odometry {where}, so there is no wheel odometry to corrupt")


def corrupt_log(src: str | Path, dst: str | Path, model: DriftModel, odom_topic: str | None = None,
                progress: Callable[[int], None] | None = None) -> DriftReport:
    """Write `dst`, a copy of the MCAP log `src` whose wheel odometry (`odom_topic`, default the first
    Odometry topic, and the /tf transforms between its frames) carries `model`'s drift (module doc).
    `progress` is called with the number of messages written every 10,000."""
    from mapg_robot.logio.reader import channel_metadata, read_messages
    from mapg_robot.logio.rosbag2 import qos_from_yaml
    from mapg_robot.logio.writer import McapLogWriter
    from mapg_robot.msgs.geometry import ns_from_stamp, pose_msg, pose_to_matrix, transform_msg, transform_to_matrix

    src, dst = Path(src), Path(dst)
    if src.resolve() == dst.resolve():
        raise MapgError(f"the drifted copy must not overwrite its source {src}")
    topic, (frame, child) = _first_odometry(src, odom_topic)
    meta = channel_metadata(src)
    fx = OdomCorruptor(model)
    n_odom = n_tf = n_copy = 0
    others: set[str] = set()
    registered: set[tuple[str, str]] = set()
    last: tuple[np.ndarray, np.ndarray] | None = None
    bias, k = math.radians(model.yaw_bias_deg_s), 1.0 + model.scale_error
    with McapLogWriter(dst) as out:
        for m in read_messages(src):
            if (m.topic, m.msgtype) not in registered:  # the channel as recorded: its QoS and type hash
                md = meta.get(m.topic, {})
                out.channel(m.topic, m.msgtype, qos=qos_from_yaml(md.get("offered_qos_profiles", "")) or None,
                            type_hash=md.get("topic_type_hash") or None)
                registered.add((m.topic, m.msgtype))
            cdr = m.cdr
            if m.topic == topic and m.msgtype == ODOM_TYPE:
                msg = _deser(m)
                T = pose_to_matrix(msg.pose.pose)
                Tc = fx.apply(ns_from_stamp(msg.header.stamp), T)
                last = (T, Tc)
                tw = msg.twist.twist
                twist = replace(tw, linear=replace(tw.linear, x=k * tw.linear.x, y=k * tw.linear.y),
                                angular=replace(tw.angular, z=tw.angular.z + bias))
                msg = replace(msg, pose=replace(msg.pose, pose=pose_msg(Tc)), twist=replace(msg.twist, twist=twist))
                cdr = _ser(msg, m.msgtype)
                n_odom += 1
            elif m.msgtype == TF_TYPE:
                msg = _deser(m)
                changed, hit = [], False
                for ts in msg.transforms:
                    if ts.header.frame_id.lstrip("/") == frame and ts.child_frame_id.lstrip("/") == child:
                        Tc = fx.apply(ns_from_stamp(ts.header.stamp), transform_to_matrix(ts.transform))
                        ts = replace(ts, transform=transform_msg(Tc))
                        n_tf, hit = n_tf + 1, True
                    changed.append(ts)
                if hit:
                    cdr = _ser(replace(msg, transforms=changed), m.msgtype)
                else:
                    n_copy += 1
            else:
                if m.msgtype == ODOM_TYPE:
                    others.add(m.topic)
                n_copy += 1
            out.write_cdr(m.topic, m.msgtype, cdr, m.log_time_ns, m.publish_time_ns)
            if progress is not None and out.count % 10000 == 0:
                progress(out.count)
    off_m, off_deg = fx.offset(*last) if last is not None else (0.0, 0.0)
    span = 0.0 if fx.first_ns is None else (fx.last_ns - fx.first_ns) * 1e-9
    return DriftReport(str(src), str(dst), model, topic, (frame, child), n_odom, n_tf, n_copy, tuple(sorted(others)),
                       span, off_m, off_deg)


def _deser(m):
    from mapg_robot.msgs.typestore import deserialize

    return deserialize(m.cdr, m.msgtype)


def _ser(msg, msgtype: str) -> bytes:
    from mapg_robot.msgs.typestore import serialize

    return serialize(msg, msgtype)


def drift_tag(model: DriftModel) -> str:
    """The model in a file name: drift-yaw0.5-scale0.03 (plus -noiseN-seedS when there is noise)."""
    tag = f"drift-yaw{model.yaw_bias_deg_s:g}-scale{model.scale_error:g}"
    if model.yaw_noise_deg_sqrt_s > 0:
        tag += f"-noise{model.yaw_noise_deg_sqrt_s:g}-seed{model.seed}"
    return tag


def drifted_copy(mcap: str | Path, cache_dir: str | Path, model: DriftModel,
                 progress: Callable[[int], None] | None = None) -> tuple[Path, dict]:
    """(CACHE/NAME.TAG.mcap, its DriftReport as a dict): `corrupt_log` of `mcap`, made again only
    when the copy is not newer than its source (the report is kept beside it as NAME.TAG.json)."""
    import json
    from dataclasses import asdict

    mcap = Path(mcap)
    out = Path(cache_dir) / f"{mcap.stem}.{drift_tag(model)}.mcap"
    meta = out.with_suffix(".json")
    if out.is_file() and meta.is_file() and out.stat().st_mtime > mcap.stat().st_mtime:
        try:
            return out, json.loads(meta.read_text())
        except json.JSONDecodeError:
            pass  # a torn report: make the copy again
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(f".{out.name}.tmp")
    report = json.loads(json.dumps(asdict(corrupt_log(mcap, tmp, model, progress=progress))))  # as read back later
    report["output"] = str(out)
    tmp.replace(out)
    meta.write_text(json.dumps(report))
    return out, report


def compare_to_clean(drifted_tum: str | Path, clean_tum: str | Path, max_dt_s: float = 0.02):
    """`eval.trajectory.TrajectoryErrors` of the drifted run's trajectory (its keyframes.tum, say)
    against the clean run's (trajectory.tum: a pose per scan, so every keyframe stamp has one),
    matched by stamp and rigidly aligned (evo's Umeyama, no scale): ate_max_m / ate_mean_m are the
    max / mean distance between the two after alignment."""
    from mapg_robot.eval.trajectory import load_tum, trajectory_errors

    return trajectory_errors(load_tum(drifted_tum), load_tum(clean_tum), max_dt_s=max_dt_s)
