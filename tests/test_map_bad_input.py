"""`mapg map` under bad real-log input (design §9): every case is one sentence (exit 1, no traceback) or a
counted note in the summary, never a crash and never a wrong loop closure. The logs are written here:
one base laser in the 10 x 6 m room of test_map_autoconfig, wheel odometry at 50 Hz, scans at 10 Hz."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from mapg_robot.msgs.geometry import se2_matrix
from tests.conftest import REPO, T0_NS
from tests.test_map_autoconfig import LASER, ODOM, TF, _ranges

MAPG = [sys.executable, "-m", "mapg_robot"]
_N, _FOV, _RMAX = 360, np.radians(270.0), 12.0
_MOUNT = se2_matrix(0.2, 0.0, 0.0)


def _drive(t: float) -> tuple[float, float, float]:
    """The base pose at true time t: along the room at 0.8 m/s with a gentle weave."""
    return 1.5 + 0.8 * t, 0.3 * np.sin(0.5 * t), 0.15 * np.cos(0.5 * t) - 0.15


def _messages(duration_s=6.0, *, pose=_drive, scan=None, clock=None, log_clock=None, odom_hz=50, scan_every=5,
              frame="base_laser"):
    """(topic, msgtype, msg, log_time_ns) of a /base_scan + /odom (+ /tf_static) log of `duration_s` true seconds,
    in the order recorded.

    pose(t) -> (x, y, yaw) of the base; clock(t) -> the header stamp (s after T0) of true time t (default t);
    log_clock(t) -> the log time (default: the stamp); scan(i, t, ranges) -> (ranges, frame_id) or (ranges, frame_id,
    seconds added to the header stamp), or None to leave scan i out (default: the ray-cast ranges in `frame`)."""
    from mapg_robot.msgs.nav import odometry_msg, tf_message, transform_stamped_msg
    from mapg_robot.msgs.sensors import laserscan_msg

    clock = clock or (lambda t: t)
    log_clock = log_clock or clock

    def ns(s: float) -> int:
        return T0_NS + int(round(s * 1e9))

    yield "/tf_static", TF, tf_message([transform_stamped_msg(_MOUNT, "base_link", "base_laser", T0_NS)]), T0_NS
    i = 0
    for k in range(int(duration_s * odom_hz) + 1):
        t = k / odom_hz
        T = se2_matrix(*pose(t))
        yield "/odom", ODOM, odometry_msg(T, np.array([0.8, 0.0, 0.0]), ns(clock(t))), ns(log_clock(t))
        if k % scan_every:
            continue
        L = T @ _MOUNT
        r = _ranges(L[0, 3], L[1, 3], np.arctan2(L[1, 0], L[0, 0]), _N, _FOV, _RMAX)
        got = (r, frame) if scan is None else scan(i, t, r)
        i += 1
        if got is not None:
            stamp = ns(clock(t) + (got[2] if len(got) > 2 else 0.0))
            yield "/base_scan", LASER, laserscan_msg(got[0], stamp, got[1], -_FOV / 2, _FOV / _N, 0.1, _RMAX), \
                ns(log_clock(t))


def _write_log(path, duration_s=6.0, **kw):
    """The log of `_messages` as an MCAP file."""
    from mapg_robot.logio.writer import McapLogWriter

    with McapLogWriter(path) as w:
        for topic, msgtype, msg, log_ns in _messages(duration_s, **kw):
            w.write(topic, msgtype, msg, log_ns)


def _map(log, out, *extra):
    return subprocess.run([*MAPG, "map", str(log), "--out", str(out), *extra], capture_output=True, text=True, cwd=REPO,
                          timeout=300)


def _summary(out) -> dict:
    return json.loads((out / "summary.json").read_text())


def _ok(p, out) -> dict:
    assert p.returncode == 0, p.stderr
    assert "Traceback" not in p.stderr
    return _summary(out)


def _one_sentence(p, out, sentence: str) -> None:
    assert p.returncode == 1 and "Traceback" not in p.stderr, p.stderr
    assert sentence in p.stderr, p.stderr
    assert not out.exists()


def _keyframe_x(out) -> np.ndarray:
    return np.loadtxt(out / "keyframes.tum", ndmin=2)[:, 1]


def _keyframe_error(out, back_s: float = 0.0) -> float:
    """Largest distance (m) of a keyframe from where the robot was at its stamp (the map starts at the wheel pose);
    keyframes after the stamps went back (in the order they were made) are `back_s` later than their stamps say."""
    kf = np.loadtxt(out / "keyframes.tum", ndmin=2)
    t = kf[:, 0] - T0_NS * 1e-9
    t = t + back_s * (np.cumsum(np.diff(t, prepend=t[0]) < -1.0) > 0)
    truth = np.array([_drive(ti)[:2] for ti in t])
    return float(np.linalg.norm(kf[:, 1:3] - truth, axis=1).max())


def _walls_span(out) -> list[float]:
    from mapg_robot.mapping.occupancy import load_map

    view = load_map(out / "map.yaml")
    occ = np.argwhere(view.grid == 100)
    return sorted((occ.max(axis=0) - occ.min(axis=0)) * view.resolution)


# ----------------------------------------------------------------------------------- 1. no range data
def test_log_without_range_data_is_one_sentence(tmp_path):
    from mapg_robot.logio.writer import McapLogWriter
    from mapg_robot.msgs.nav import odometry_msg

    log, out = tmp_path / "odom.mcap", tmp_path / "m"
    with McapLogWriter(log) as w:
        for k in range(50):
            ns = T0_NS + k * 20_000_000
            w.write("/odom", ODOM, odometry_msg(se2_matrix(0.01 * k, 0.0, 0.0), np.array([0.5, 0.0, 0.0]), ns), ns)
    _one_sentence(_map(log, out), out, "topics: /odom (Odometry): no range sensor")


# ----------------------------------------------------------------------------------- 2. all-inf / all-NaN scans
def test_a_stretch_of_all_inf_scans_is_bridged_on_the_wheels_and_noted(tmp_path):
    log, out = tmp_path / "gap.mcap", tmp_path / "m"
    _write_log(log, 8.0, scan=lambda i, t, r: (np.full_like(r, np.inf) if 3.0 <= t < 5.0 else r, "base_laser"))
    p = _map(log, out)
    s = _ok(p, out)
    fs = s["frontend_stats"]
    assert fs["scans"] == 81 and fs["empty_scans"] == 20 and fs["registered"] == 61 and fs["fallback"] == 20
    note = ("20 of 81 scans on /base_scan had no valid range (all inf/NaN) in 1 stretch, the longest 20 scans from "
            "3.0 s to 4.9 s after its first scan; their frames were dead-reckoned on the wheel odometry")
    assert s["notes"] == [note] and f"note: {note}" in p.stderr
    # the robot went on through the blind stretch: keyframes to the end of the drive where it was, walls in place
    assert _keyframe_x(out)[-1] > 7.5 and _keyframe_error(out) < 0.05 and s["loop_closures_accepted"] == 0
    assert _walls_span(out) == pytest.approx([6.0, 10.0], abs=0.3)


def test_a_log_whose_every_scan_is_inf_or_nan_is_one_sentence(tmp_path):
    log, out = tmp_path / "inf.mcap", tmp_path / "m"
    _write_log(log, 11.9, scan=lambda i, t, r: (np.full_like(r, np.inf), "base_laser"))
    _one_sentence(_map(log, out), out,
                  "error: all 120 scans on /base_scan have no valid ranges (all inf/NaN): there is nothing to map")
    _write_log(log, 3.0, scan=lambda i, t, r: (np.where(np.arange(len(r)) % 2, np.nan, np.inf), "base_laser"))
    _one_sentence(_map(log, out), out, "all 31 scans on /base_scan have no valid ranges (all inf/NaN)")


# ----------------------------------------------------------------------------------- 3. a frame with no TF
def test_a_laser_frame_without_a_mount_at_the_start_is_assumed_at_the_base_with_a_note(tmp_path):
    log, out = tmp_path / "bare.mcap", tmp_path / "m"
    _write_log(log, 4.0, frame="mystery_laser")
    p = _map(log, out)
    s = _ok(p, out)
    assert "frame mystery_laser mounted at the base (assumed)" in p.stderr
    auto = s["autoconfig"]
    assert auto["assumed_mounts"] == {"mystery_laser": "base_link"}
    assert any("'mystery_laser'" in n and "identity" in n for n in auto["notes"])
    assert s["frontend_stats"]["registered"] == 41 and s["frontend_stats"]["unknown_frame"] == 0
    # without the guess (--no-auto, topics given) nothing reaches base_link: one sentence, not "no keyframes"
    env = {"MAPG_MAPPING__ODOM__SCAN2D__TOPICS": '["/base_scan"]'}
    q = subprocess.run([*MAPG, "map", str(log), "--out", str(tmp_path / "n"), "--no-auto"], capture_output=True,
                       text=True, cwd=REPO, timeout=300, env={**__import__("os").environ, **env})
    _one_sentence(q, tmp_path / "n", "all 41 scans on /base_scan are in frame 'mystery_laser', with no transform to "
                                     "'base_link' in /tf_static or the calibration")


def test_a_frame_id_that_changes_mid_log_to_an_unknown_frame_is_counted_and_skipped(tmp_path):
    log, out = tmp_path / "frames.mcap", tmp_path / "m"
    _write_log(log, 8.0, scan=lambda i, t, r: (r, "mystery_laser" if 3.0 <= t < 5.0 else "base_laser"))
    p = _map(log, out)
    s = _ok(p, out)
    fs = s["frontend_stats"]
    assert fs["unknown_frame"] == 20 and fs["registered"] == 61 and fs["frames"] == 61
    note = ("20 scans on /base_scan were skipped: their frame 'mystery_laser' had no transform to 'base_link' "
            "(in /tf_static or the calibration) when they came")
    assert s["notes"] == [note] and f"note: {note}" in p.stderr
    assert _keyframe_x(out)[-1] > 7.5 and _keyframe_error(out) < 0.05 and s["loop_closures_accepted"] == 0
    assert _walls_span(out) == pytest.approx([6.0, 10.0], abs=0.3)


# ----------------------------------------------------------------------------------- 4. time going back
def _late(i, t, r):
    """Three scans stamped 0.25 s early: each is behind the scan before it."""
    return (r, "base_laser", -0.25) if i in (7, 23, 71) else (r, "base_laser")


def test_a_clock_reset_starts_a_new_segment_and_late_scans_are_dropped(tmp_path):
    """Header stamps go back 5 s at 4 s (the sensors' clock reset; the recorder's log time runs on): before, the
    front end dropped every scan until the stamps passed the old ones (half this log)."""
    log, out = tmp_path / "reset.mcap", tmp_path / "m"
    _write_log(log, 10.0, scan=_late, clock=lambda t: t if t < 4.0 else t - 5.0, log_clock=lambda t: t)
    p = _map(log, out)
    s = _ok(p, out)
    fs = s["frontend_stats"]
    assert s["mapper"]["time_jumps"] == 1 and fs["segments"] == 2
    assert fs["out_of_order"] == 3 and fs["registered"] == 101 - 3 and fs["odom_out_of_order"] == 0
    jump = ("the clock went back 5.0 s (header stamps 1700000003.980 -> 1699999999.000 s), as after a clock reset: a new "
            "segment started there (stamp order and odometry buffers restarted; keyframes, poses and the map carried on)")
    late = "scans dropped: 3 with a stamp before the previous one on their topic"
    assert sorted(s["notes"]) == sorted([jump, late]) and f"note: {jump}" in p.stderr
    # the drive after the reset is mapped where it happened: keyframes in the order driven, the walls in place
    x = _keyframe_x(out)
    assert x.max() > 9.0 and s["loop_closures_accepted"] == 0
    assert _keyframe_error(out, back_s=5.0) < 0.05
    assert _walls_span(out) == pytest.approx([6.0, 10.0], abs=0.3)


def test_log_times_going_back_too_never_crash_nor_close_a_wrong_loop(tmp_path):
    """Log times go back with the stamps (the recorder's clock reset as well): the MCAP reader hands the messages over
    in log-time order, so the two stretches arrive merged; whatever was dropped is counted and the map stays right."""
    log, out = tmp_path / "reset_all.mcap", tmp_path / "m"
    _write_log(log, 10.0, clock=lambda t: t if t < 4.0 else t - 5.0)
    p = _map(log, out)
    s = _ok(p, out)
    assert s["notes"] and s["loop_closures_accepted"] == 0
    fs = s["frontend_stats"]
    dropped = fs["out_of_order"] + fs["duplicates"] + fs["unknown_frame"]
    assert fs["registered"] + dropped == 101
    assert _walls_span(out) == pytest.approx([6.0, 10.0], abs=0.3)


def test_a_clock_reset_in_arrival_order_is_one_new_segment_for_the_mapper():
    """The live node feeds the mapper in arrival order, log times (receipt) going back with the stamps: one new
    segment, every scan registered, the drive mapped to its end."""
    from mapg_robot.config.app import load_config
    from mapg_robot.mapping.pipeline import Mapper

    cfg = load_config(None, environ={})
    cfg.mapping.odom.scan2d.topics = ["/base_scan"]
    mapper = Mapper(cfg)
    for topic, _, msg, log_ns in _messages(10.0, clock=lambda t: t if t < 4.0 else t - 5.0):
        mapper.feed(topic, msg, log_ns)
    mapper.finish()
    fs = mapper.frontend.stats
    assert mapper.stats.time_jumps == 1 and fs.segments == 2 and fs.registered == 101
    assert fs.out_of_order == fs.duplicates == fs.odom_out_of_order == 0 and len(mapper.wheel) > 0
    assert max(kf.T_map_base[0, 3] for kf in mapper.keyframes) > 9.0
    assert sum(lc.accepted for lc in mapper.pose_graph.loop_closures) == 0
    assert any(n.startswith("the clock went back 5.0 s") for n in mapper.notes())


# ----------------------------------------------------------------------------------- 5. standing still
def test_minutes_standing_still_add_no_keyframes_and_no_loop_closures(tmp_path):
    """3 s of driving, 3 minutes of identical scans and a constant /odom, 3 s of driving."""
    log, out = tmp_path / "still.mcap", tmp_path / "m"
    _write_log(log, 186.0, pose=lambda t: _drive(min(t, 3.0) + max(0.0, t - 183.0)), odom_hz=20, scan_every=2)
    s = _ok(_map(log, out), out)
    assert s["frontend_stats"]["scans"] == 1861 and s["frontend_stats"]["registered"] == 1861
    kf = np.loadtxt(out / "keyframes.tum", ndmin=2)
    t = kf[:, 0] - T0_NS * 1e-9
    still = (t > 3.05) & (t < 183.0)
    assert len(kf) <= 16 and still.sum() <= 1, t  # a keyframe per 0.5 m driven, none for the wait
    assert s["loop_closures_accepted"] == 0 and s["notes"] == []
    assert _walls_span(out) == pytest.approx([6.0, 10.0], abs=0.3)


# ----------------------------------------------------------------------------------- the clock guard itself
def test_clock_guard_confirms_a_reset_and_releases_a_straggler():
    from mapg_robot.mapping.time_jumps import ClockGuard

    g = ClockGuard({"/odom", "/scan"})
    s = 1_000_000_000
    assert g.push("/odom", 10 * s, "a") == (False, ["a"])
    assert g.push("/scan", 10 * s, "b") == (False, ["b"])
    # one stale /odom (5 s old), then the old time base goes on: released as it was, no segment
    assert g.push("/odom", 5 * s, "stale") == (False, [])
    assert g.push("/tf_static", None, "tf") == (False, [])  # held behind it, order kept
    assert g.push("/odom", 10 * s + 20_000_000, "c") == (False, ["stale", "tf", "c"])
    assert g.jumps == []
    # a reset: three clock messages in a row far behind, the detections between them wait with them
    assert g.push("/odom", 1 * s, "d") == (False, [])
    assert g.push("/detections", 1 * s, "e") == (False, [])
    assert g.push("/scan", 1 * s + 5_000_000, "f") == (False, [])
    assert g.push("/odom", 1 * s + 20_000_000, "g") == (True, ["d", "e", "f", "g"])
    assert g.jumps == [(10 * s + 20_000_000, 1 * s)]
    # the new time base is the reference now: a message on it passes straight through
    assert g.push("/scan", 1 * s + 100_000_000, "h") == (False, ["h"])
    assert g.push("/odom", 30 * s, "i") == (False, ["i"])  # a gap forward is no reset
    assert g.push("/odom", 20 * s, "j") == (False, [])  # held ... until the end of the stream, as it was
    assert g.flush() == ["j"] and len(g.jumps) == 1


def test_scans_too_sparse_to_register_are_one_sentence_naming_why():
    from mapg_robot.config.mapping_odom import MappingOdomConfig
    from mapg_robot.mapping.scan2d import Scan2DFrontEnd
    from mapg_robot.mapping.tf_buffer import StaticTf
    from mapg_robot.msgs.nav import odometry_msg
    from mapg_robot.msgs.sensors import laserscan_msg

    cfg = MappingOdomConfig()
    cfg.scan2d.topics = ["/scan"]
    tf = StaticTf()
    tf.add("base_link", "laser", _MOUNT)
    fe = Scan2DFrontEnd(cfg, tf)
    r = np.full(_N, np.inf)
    r[:5] = 2.0  # five returns a sweep: fewer than min_points
    for k in range(20):
        ns = T0_NS + k * 100_000_000
        fe.process("/odom", odometry_msg(se2_matrix(0.05 * k, 0.0, 0.0), np.zeros(3), ns), ns)
        frame = "laser" if k % 2 else "elsewhere"
        fe.process("/scan", laserscan_msg(r, ns, frame, -_FOV / 2, _FOV / _N, 0.1, _RMAX), ns)
    fe.finish()
    assert fe.stats.registered == 0 and fe.stats.unknown_frame == 10 and fe.stats.too_few_points == 10
    assert fe.guard.unusable(fe.stats) == (
        "none of the 20 scans on /scan could be registered: 10 on /scan in a frame with no transform to 'base_link', "
        "10 frames with fewer than 40 valid points (mapping.odom.scan2d.min_points)")
    assert fe.guard.notes(fe.stats) == ["10 scans on /scan were skipped: their frame 'elsewhere' had no transform to "
                                        "'base_link' (in /tf_static or the calibration) when they came"]
