"""bench/slam_drift.py: corrupted wheel odometry on a tiny synthetic MCAP, known answers."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mapg_robot.bench.slam_drift import DriftModel, OdomCorruptor, corrupt_log
from mapg_robot.errors import MapgError
from mapg_robot.logio.reader import read_messages
from mapg_robot.logio.writer import McapLogWriter
from mapg_robot.msgs.geometry import ns_from_stamp, pose_to_matrix, se2_matrix, transform_to_matrix, yaw_of
from mapg_robot.msgs.nav import odometry_msg, string_msg, tf_message, transform_stamped_msg
from mapg_robot.msgs.typestore import deserialize

RATE_HZ = 10
T0_NS = 1_000_000_000


def _pose(t: float, v: float, w: float) -> np.ndarray:
    """Exact pose after t s of constant forward speed v and yaw rate w from the origin."""
    if w == 0:
        return se2_matrix(v * t, 0.0, 0.0)
    return se2_matrix(v / w * math.sin(w * t), v / w * (1 - math.cos(w * t)), w * t)


def _write_log(path, seconds: float, v: float = 0.0, w: float = 0.0, other_tf: bool = True) -> None:
    """/odom + /tf (odom -> base_link, same stamps and poses) at 10 Hz, plus a /chatter string and a
    /tf transform between other frames that must pass unchanged."""
    with McapLogWriter(path) as out:
        for k in range(int(seconds * RATE_HZ) + 1):
            t = k / RATE_HZ
            ns = T0_NS + k * 1_000_000_000 // RATE_HZ
            T = _pose(t, v, w)
            out.write("/odom", "nav_msgs/msg/Odometry", odometry_msg(T, np.array([v, 0.0, w]), ns), ns)
            tfs = [transform_stamped_msg(T, "odom", "base_link", ns)]
            if other_tf:
                tfs.append(transform_stamped_msg(se2_matrix(1.0, 2.0, 0.3), "map", "odom", ns))
            out.write("/tf", "tf2_msgs/msg/TFMessage", tf_message(tfs), ns)
            if k % 10 == 0:
                out.write("/chatter", "std_msgs/msg/String", string_msg(f"tick {k}"), ns)


def _read(path):
    odom, tf, other = [], [], []
    for m in read_messages(path):
        msg = deserialize(m.cdr, m.msgtype)
        if m.topic == "/odom":
            odom.append((ns_from_stamp(msg.header.stamp), pose_to_matrix(msg.pose.pose), msg.twist.twist))
        elif m.topic == "/tf":
            for ts in msg.transforms:
                tf.append((ts.header.frame_id, ts.child_frame_id, transform_to_matrix(ts.transform)))
        else:
            other.append((m.topic, m.cdr, m.log_time_ns))
    return odom, tf, other


def test_yaw_bias_turns_a_standing_robot_by_bias_times_t(tmp_path):
    src, dst = tmp_path / "still.mcap", tmp_path / "still_drift.mcap"
    _write_log(src, seconds=20.0)
    rep = corrupt_log(src, dst, DriftModel(yaw_bias_deg_s=0.5, scale_error=0.03))
    odom, tf, _ = _read(dst)
    assert rep.odom_topic == "/odom" and rep.frames == ("odom", "base_link")
    assert rep.odom_messages == 201 and rep.tf_transforms == 201
    assert rep.duration_s == pytest.approx(20.0)
    for ns, T, tw in odom:
        t = (ns - T0_NS) * 1e-9
        assert math.degrees(yaw_of(T)) == pytest.approx(0.5 * t, abs=1e-6)
        assert np.hypot(T[0, 3], T[1, 3]) == pytest.approx(0.0, abs=1e-9)  # a scale error moves nothing that stands
        assert tw.angular.z == pytest.approx(math.radians(0.5))
    assert math.degrees(yaw_of(odom[-1][1])) == pytest.approx(10.0, abs=1e-6)
    assert rep.final_offset_yaw_deg == pytest.approx(10.0, abs=1e-6)


def test_scale_error_stretches_a_straight_line(tmp_path):
    src, dst = tmp_path / "line.mcap", tmp_path / "line_drift.mcap"
    _write_log(src, seconds=10.0, v=1.0)
    corrupt_log(src, dst, DriftModel(yaw_bias_deg_s=0.0, scale_error=0.03))
    odom, _, _ = _read(dst)
    T = odom[-1][1]
    assert T[0, 3] == pytest.approx(10.3, abs=1e-6) and T[1, 3] == pytest.approx(0.0, abs=1e-9)
    assert odom[-1][2].linear.x == pytest.approx(1.03)


def test_bias_on_a_moving_robot_integrates_to_the_arc(tmp_path):
    """Driving straight at 1 m/s with a 2 deg/s bias: the corrupted path is the arc of w = 2 deg/s,
    to well under a centimetre over 10 m at 10 Hz (midpoint rule)."""
    src, dst = tmp_path / "line.mcap", tmp_path / "arc.mcap"
    _write_log(src, seconds=10.0, v=1.0)
    rep = corrupt_log(src, dst, DriftModel(yaw_bias_deg_s=2.0, scale_error=0.0))
    odom, _, _ = _read(dst)
    expect = _pose(10.0, 1.0, math.radians(2.0))
    T = odom[-1][1]
    assert math.degrees(yaw_of(T)) == pytest.approx(20.0, abs=1e-6)
    assert np.hypot(*(T[:2, 3] - expect[:2, 3])) < 0.002
    assert rep.final_offset_m == pytest.approx(np.hypot(*(expect[:2, 3] - [10.0, 0.0])), abs=0.01)


def test_tf_matches_odom_and_everything_else_passes_unchanged(tmp_path):
    src, dst = tmp_path / "arc.mcap", tmp_path / "arc_drift.mcap"
    _write_log(src, seconds=5.0, v=0.5, w=0.2)
    corrupt_log(src, dst, DriftModel(yaw_bias_deg_s=1.0, scale_error=-0.05))
    odom, tf, other = _read(dst)
    _, tf_src, other_src = _read(src)
    base = [T for parent, child, T in tf if (parent, child) == ("odom", "base_link")]
    assert len(base) == len(odom)
    for (_, T_odom, _), T_tf in zip(odom, base):
        np.testing.assert_allclose(T_tf, T_odom, atol=1e-9)
    kept = [T for parent, child, T in tf if (parent, child) == ("map", "odom")]
    kept_src = [T for parent, child, T in tf_src if (parent, child) == ("map", "odom")]
    np.testing.assert_allclose(np.array(kept), np.array(kept_src), atol=1e-12)
    assert other == other_src and len(other) == 6


def test_noise_is_deterministic_from_the_seed(tmp_path):
    src = tmp_path / "still.mcap"
    _write_log(src, seconds=5.0)
    outs = []
    for name, seed in (("a", 1), ("b", 1), ("c", 2)):
        dst = tmp_path / f"{name}.mcap"
        corrupt_log(src, dst, DriftModel(yaw_bias_deg_s=0.0, scale_error=0.0, yaw_noise_deg_sqrt_s=1.0, seed=seed))
        outs.append([yaw_of(T) for _, T, _ in _read(dst)[0]])
    assert outs[0] == outs[1]
    assert outs[0] != outs[2]
    assert any(abs(y) > 1e-4 for y in outs[0])


def test_corruptor_same_pose_twice_adds_nothing():
    fx = OdomCorruptor(DriftModel(yaw_bias_deg_s=3.0, scale_error=0.1))
    a = fx.apply(0, se2_matrix(0, 0, 0))
    b = fx.apply(2_000_000_000, se2_matrix(1.0, 0, 0))
    c = fx.apply(2_000_000_000, se2_matrix(1.0, 0, 0))  # the /tf copy of the same odometry
    np.testing.assert_allclose(b, c)
    assert math.degrees(yaw_of(b)) == pytest.approx(6.0)  # 3 deg/s for 2 s
    np.testing.assert_allclose(b[:2, 3], 1.1 * np.array([math.cos(math.radians(3)), math.sin(math.radians(3))]))
    assert a[0, 3] == 0.0


def test_bad_input_raises_one_sentence(tmp_path):
    src = tmp_path / "chatter.mcap"
    with McapLogWriter(src) as out:
        out.write("/chatter", "std_msgs/msg/String", string_msg("hi"), T0_NS)
    with pytest.raises(MapgError, match="no nav_msgs/Odometry"):
        corrupt_log(src, tmp_path / "out.mcap", DriftModel())
    with pytest.raises(MapgError, match="scale error"):
        DriftModel(scale_error=-1.0)
    with pytest.raises(MapgError, match="overwrite"):
        corrupt_log(src, src, DriftModel())
