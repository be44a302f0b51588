"""CARMEN -> MCAP: exact values from a hand-written log, the real Intel log, bad input."""

from __future__ import annotations

import bz2
import gzip
import math
from pathlib import Path

import numpy as np
import pytest

from mapg_robot.convert import TruncatedInputError, convert, default_output, detect_input
from mapg_robot.convert.carmen import convert_carmen, stamp_ns
from mapg_robot.errors import MapgError
from mapg_robot.logio.reader import read_messages
from mapg_robot.msgs import deserialize

INTEL = Path("/work/shared/data/radish/intel.clf.bz2")


def _flaser(ranges: list[float], pose: tuple[float, float, float], stamp: str) -> str:
    x, y, th = pose
    return (f"FLASER {len(ranges)} " + " ".join(f"{r:.2f}" for r in ranges)
            + f" {x} {y} {th} {x} {y} {th} {stamp} nohost 0.0")


def _ranges(at_zero: float, n: int = 180) -> list[float]:
    r = [2.0 + 0.01 * i for i in range(n)]
    r[90] = at_zero  # beam 90 of 180 looks straight ahead (angle -90 deg + 90 * 1 deg)
    r[0] = 81.83  # CARMEN's no-return reading
    return r


TINY = "\n".join([
    "# CARMEN Logfile",
    "PARAM robot_frontlaser_offset 0.1 nohost 0",
    "ODOM 1.0 2.0 0.5 0.3 0.1 0.0 976052857.337284 nohost 0.0",                 # line 3
    _flaser(_ranges(3.25), (1.0, 2.0, 0.5), "976052857.437530"),               # line 4
    "ODOM 1.2 2.0 0.5 0.3 0.1 0.0 976052857.737284 nohost 0.4",                 # line 5
    "ODOM 1.1 2.0 0.5 0.3 0.1 0.0 976052857.537284 nohost 0.2",                 # line 6: out of order
    "ODOM 1.3 2.x 0.5 0.3 0.1 0.0 976052857.837284 nohost 0.5",                 # line 7: malformed number
    "FLASER 180 1.0 2.0 3.0 nohost",                                            # line 8: too few fields
    "ODOM 1.2 2.0 0.5 0.3 0.1 0.0 976052857.737284 nohost 0.4",                 # line 9: duplicate stamp
    "SYNC tag nohost 0",                                                        # line 10: not converted
    "ODOM 5.0 2.0 0.5 0.3 0.1 0.0 976052867.000000 nohost 9.7",                 # line 11: 10 s later
    "ODOM 6.0 2.0 0.5 0.3 0.1 0.0 976052870.000000 nohost 12.7",                # line 12
    "ODOM 4.0 2.0 0.5 0.3 0.1 0.0 976052860.000000 nohost 12.8",                # line 13: 7 s late: dropped
    "@@@ binary junk",                                                          # line 14
    "",
])


@pytest.fixture
def tiny(tmp_path: Path) -> Path:
    path = tmp_path / "tiny.clf"
    path.write_text(TINY)
    return path


def _read(path: Path) -> dict[str, list]:
    out: dict[str, list] = {}
    for m in read_messages(path):
        out.setdefault(m.topic, []).append((m.log_time_ns, deserialize(m.cdr, m.msgtype)))
    return out


def _ns(stamp) -> int:
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def test_stamp_parsing_is_exact() -> None:
    assert stamp_ns("976052857.337284") == 976052857_337284000
    assert stamp_ns("12") == 12_000_000_000
    assert stamp_ns("0.000000001") == 1
    assert stamp_ns("1.5e3") == 1500_000_000_000


def test_tiny_log_exact_values(tiny: Path, tmp_path: Path) -> None:
    s = convert_carmen(tiny, tmp_path / "tiny.mcap")
    got = _read(tmp_path / "tiny.mcap")
    # the scan: geometry, ranges, stamp, frame, max-range handling
    ((t_scan, scan),) = got["/scan"]
    assert t_scan == _ns(scan.header.stamp) == 976052857_437530000
    assert scan.header.frame_id == "laser"
    assert scan.angle_min == np.float32(-math.pi / 2)
    assert scan.angle_increment == np.float32(math.pi / 180)
    assert len(scan.ranges) == 180
    assert abs(float(scan.angle_min) + 90 * float(scan.angle_increment)) < 1e-6
    assert scan.ranges[90] == np.float32(3.25)
    assert scan.ranges[1] == np.float32(2.01)
    assert math.isinf(scan.ranges[0]) and scan.ranges[0] > 0
    assert scan.range_max == 50.0
    # odometry: ODOM lines plus the pose of the scan line, in stamp order, one per stamp
    odom = got["/odom"]
    stamps = [t for t, _ in odom]
    assert stamps == [976052857_337284000, 976052857_437530000, 976052857_537284000,
                      976052857_737284000, 976052867_000000000, 976052870_000000000]
    assert [_ns(m.header.stamp) for _, m in odom] == stamps
    first = odom[0][1]
    assert (first.header.frame_id, first.child_frame_id) == ("odom", "base_link")
    p, q = first.pose.pose.position, first.pose.pose.orientation
    assert (p.x, p.y, p.z) == (1.0, 2.0, 0.0)
    assert 2 * math.atan2(q.z, q.w) == pytest.approx(0.5, abs=1e-12)
    assert (first.twist.twist.linear.x, first.twist.twist.angular.z) == (0.3, 0.1)
    assert odom[2][1].pose.pose.position.x == 1.1  # the out-of-order line, put back in place
    tf = got["/tf"]
    assert [t for t, _ in tf] == stamps
    assert tf[0][1].transforms[0].child_frame_id == "base_link"
    ((_, static),) = got["/tf_static"]
    assert static.transforms[0].header.frame_id == "base_link"
    assert static.transforms[0].child_frame_id == "laser"
    assert static.transforms[0].transform.translation.x == 0.1
    # what was skipped, with line numbers
    assert s.skipped_lines == {"malformed ODOM (not a number)": [7], "malformed FLASER (wrong number of fields)": [8],
                               "unrecognised line": [14]}
    assert s.ignored_records == {"SYNC": 1}
    assert s.topics["/odom"].reordered == 1
    assert s.topics["/odom"].dropped_duplicate == 1
    assert s.topics["/odom"].dropped_late == 1
    assert s.topics["/scan"].count == 1
    assert s.start_ns == 976052857_337284000 and s.end_ns == 976052870_000000000
    assert any("+inf" in n for n in s.notes)


def test_options_and_renames(tiny: Path, tmp_path: Path) -> None:
    out = tmp_path / "sel.mcap"
    s = convert(tiny, out, topics={"/scan", "/odom"}, renames={"/scan": "/scan_front"},
                scan_odom=False, max_range=3.0)
    got = _read(out)
    assert set(got) == {"/scan_front", "/odom"}
    scan = got["/scan_front"][0][1]
    assert scan.range_max == 3.0 and math.isinf(scan.ranges[90])  # 3.25 m >= 3 m: no return
    assert len(got["/odom"]) == 5  # without the scan line's pose
    assert s.topics["/scan_front"].count == 1


def test_rear_laser_and_params(tmp_path: Path) -> None:
    text = "\n".join([
        "PARAM robot_rearlaser_offset 0.2 nohost 0",
        "PARAM laser_rear_laser_max_range 20 nohost 0",
        "RLASER 361 " + " ".join(["5.0"] * 180 + ["25.0"] + ["0.0"] * 180) + " 0 0 0 0 0 0 100.5 nohost 0",
        "TRUEPOS 3.0 4.0 1.0 0 0 0 100.6 nohost 0",
    ])
    (tmp_path / "rear.clf").write_text(text)
    s = convert_carmen(tmp_path / "rear.clf", tmp_path / "rear.mcap")
    got = _read(tmp_path / "rear.mcap")
    scan = got["/scan_rear"][0][1]
    assert scan.header.frame_id == "laser_rear"
    assert scan.angle_increment == np.float32(math.pi / 360) and scan.range_max == 20.0
    assert math.isinf(scan.ranges[180]) and math.isnan(scan.ranges[181])
    tf = got["/tf_static"][0][1].transforms[0].transform
    assert tf.translation.x == pytest.approx(-0.2) and abs(tf.rotation.z) == pytest.approx(1.0)
    pose = got["/ground_truth/pose"][0][1]
    assert (pose.header.frame_id, pose.pose.position.x, pose.pose.position.y) == ("map", 3.0, 4.0)
    assert s.kind == "carmen"


def _intel_head(tmp_path: Path, n_lines: int) -> Path:
    lines = []
    with bz2.open(INTEL, "rt") as fh:
        for _, line in zip(range(n_lines), fh):
            lines.append(line)
    path = tmp_path / "intel_head.clf"
    path.write_text("".join(lines))
    return path


@pytest.mark.skipif(not INTEL.exists(), reason="Intel Research Lab log not available")
def test_intel_head_converts_with_monotonic_stamps(tmp_path: Path) -> None:
    src = _intel_head(tmp_path, 2000)
    n_flaser = sum(1 for line in src.read_text().splitlines() if line.startswith("FLASER"))
    gz = tmp_path / "intel_head.clf.gz"
    gz.write_bytes(gzip.compress(src.read_bytes()))
    assert detect_input(gz).kind == "carmen"
    s = convert(gz, tmp_path / "intel.mcap")
    assert s.topics["/scan"].count == n_flaser
    assert s.skipped_lines_total == 0 and s.dropped == 0
    assert s.topics["/odom"].reordered > 0  # Intel has ODOM lines whose stamps go backwards
    last: dict[str, int] = {}
    counts: dict[str, int] = {}
    for m in read_messages(tmp_path / "intel.mcap"):
        assert m.log_time_ns > last.get(m.topic, -1), m.topic
        last[m.topic] = m.log_time_ns
        counts[m.topic] = counts.get(m.topic, 0) + 1
        if m.topic == "/scan" and counts[m.topic] == 1:
            scan = deserialize(m.cdr, m.msgtype)
            assert len(scan.ranges) == 180 and _ns(scan.header.stamp) == m.log_time_ns
    assert counts == {t: st.count for t, st in s.topics.items()}


@pytest.mark.skipif(not INTEL.exists(), reason="Intel Research Lab log not available")
def test_truncated_bz2_keeps_what_came_before(tmp_path: Path) -> None:
    data = bz2.compress(_intel_head(tmp_path, 3000).read_bytes(), compresslevel=1)
    src = tmp_path / "cut.clf.bz2"
    src.write_bytes(data[: len(data) * 2 // 3])
    with pytest.raises(TruncatedInputError, match="truncated after line") as info:
        convert(src, tmp_path / "cut.mcap")
    assert info.value.summary.topics["/scan"].count > 100
    assert sum(1 for _ in read_messages(tmp_path / "cut.mcap")) == info.value.summary.messages


def test_bad_input(tmp_path: Path) -> None:
    with pytest.raises(MapgError, match="does not exist"):
        convert(tmp_path / "missing.clf", tmp_path / "o.mcap")
    junk = tmp_path / "junk.bin"
    junk.write_bytes(bytes(range(256)) * 8)
    with pytest.raises(MapgError, match="not a CARMEN log, a ROS 1 bag or a ROS 2 bag"):
        convert(junk, tmp_path / "o.mcap")
    text = tmp_path / "notes.clf"
    text.write_text("hello world\nthis is not a log\n")
    with pytest.raises(MapgError, match="has no FLASER/RLASER scans"):
        convert(text, tmp_path / "o.mcap")
    odom_only = tmp_path / "odom.clf"
    odom_only.write_text("ODOM 0 0 0 0 0 0 1.0 nohost 0\n")
    with pytest.raises(MapgError, match="has no FLASER/RLASER scans"):
        convert(odom_only, tmp_path / "o.mcap")
    bad_bz2 = tmp_path / "bad.clf.bz2"
    bad_bz2.write_bytes(b"BZh9" + b"\x00garbage" * 100)
    with pytest.raises(MapgError, match="not a valid bzip2 file"):
        convert(bad_bz2, tmp_path / "o.mcap")
    empty = tmp_path / "empty.clf"
    empty.write_bytes(b"")
    with pytest.raises(MapgError, match="empty"):
        convert(empty, tmp_path / "o.mcap")
    assert not (tmp_path / "o.mcap").exists() and not list(tmp_path.glob("*.tmp"))


def test_default_output_names() -> None:
    assert default_output("data/intel.clf.bz2") == Path("cache/logs/intel.mcap")
    assert default_output("x/run1.bag") == Path("cache/logs/run1.mcap")
    assert default_output("x/bag_dir/metadata.yaml") == Path("cache/logs/bag_dir.mcap")
