"""ROS 1 / ROS 2 bags -> MCAP: exact copies for ROS 2, Jazzy CDR rebuilt from ROS 1, skips and errors."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from mapg_robot.convert import convert, detect_input
from mapg_robot.errors import MapgError
from mapg_robot.logio.reader import read_messages
from mapg_robot.msgs import deserialize, serialize
from mapg_robot.msgs.geometry import se2_matrix
from mapg_robot.msgs.nav import odometry_msg, string_msg
from mapg_robot.msgs.sensors import laserscan_msg

T0 = 1_700_000_000_123_456_789


def _ros2_messages() -> list[tuple[str, str, bytes, int]]:
    out = []
    for i in range(20):
        t = T0 + i * 50_000_000
        scan = laserscan_msg(np.linspace(1.0, 2.0, 90) + i, t, "laser", -1.0, 2.0 / 89, 0.05, 30.0, 0.1)
        out.append(("/base_scan", "sensor_msgs/msg/LaserScan", serialize(scan, "sensor_msgs/msg/LaserScan"), t))
        odom = odometry_msg(se2_matrix(0.1 * i, 0.0, 0.01 * i), np.array([0.5, 0.0, 0.1]), t + 1)
        out.append(("/odom", "nav_msgs/msg/Odometry", serialize(odom, "nav_msgs/msg/Odometry"), t + 1))
        out.append(("/chatter", "std_msgs/msg/String", serialize(string_msg(f"hi {i}"), "std_msgs/msg/String"), t + 2))
    return out


def _write_ros2(path: Path, plugin, messages, store=None) -> None:
    from rosbags.rosbag2 import Writer

    from mapg_robot.msgs.typestore import typestore

    store = store or typestore()
    with Writer(path, version=9, storage_plugin=plugin) as w:
        conns = {}
        for topic, msgtype, cdr, t in messages:
            if topic not in conns:
                conns[topic] = w.add_connection(topic, msgtype, typestore=store)
            w.write(conns[topic], t, cdr)


def _storage_plugins():
    from rosbags.rosbag2 import StoragePlugin

    return [StoragePlugin.SQLITE3, StoragePlugin.MCAP]


@pytest.mark.parametrize("plugin", _storage_plugins(), ids=lambda p: p.name.lower())
def test_ros2_bag_is_copied_exactly(tmp_path: Path, plugin) -> None:
    msgs = _ros2_messages()
    bag = tmp_path / "bag2"
    _write_ros2(bag, plugin, msgs)
    assert detect_input(bag).kind == "ros2"
    s = convert(bag, tmp_path / "out.mcap")
    got = [(m.topic, m.msgtype, m.cdr, m.log_time_ns) for m in read_messages(tmp_path / "out.mcap")]
    assert got == msgs
    assert {t: st.count for t, st in s.topics.items()} == {"/base_scan": 20, "/odom": 20, "/chatter": 20}
    assert s.kind == "ros2" and not s.skipped_types
    # the storage file alone, found next to its metadata.yaml, converts the same way
    (storage,) = [p for p in bag.iterdir() if p.suffix in (".db3", ".mcap")]
    s2 = convert(storage, tmp_path / "out2.mcap", topics={"/base_scan"}, renames={"/base_scan": "/scan"})
    got2 = [(m.topic, m.cdr) for m in read_messages(tmp_path / "out2.mcap")]
    assert got2 == [("/scan", cdr) for topic, _, cdr, _ in msgs if topic == "/base_scan"]
    assert set(s2.topics) == {"/scan"}


def test_ros2_custom_and_foreign_definitions(tmp_path: Path) -> None:
    from rosbags.rosbag2 import StoragePlugin
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)  # a private store: the bag's own view of the types
    store.register(get_types_from_msg("std_msgs/Header header\nfloat64[] values\nstring label",
                                      "mapg_convtest/msg/Reading"))
    other = get_typestore(Stores.EMPTY)  # 'std_msgs/String' as another distro might define it
    other.register(get_types_from_msg("string data\nint32 extra", "std_msgs/msg/String"))
    Reading = store.types["mapg_convtest/msg/Reading"]
    H, Time = store.types["std_msgs/msg/Header"], store.types["builtin_interfaces/msg/Time"]
    reading = Reading(header=H(stamp=Time(sec=5, nanosec=7), frame_id="base_link"),
                      values=np.array([1.5, 2.5]), label="ok")
    custom_cdr = bytes(store.serialize_cdr(reading, "mapg_convtest/msg/Reading"))
    odd = other.types["std_msgs/msg/String"](data="hello", extra=3)
    odd_cdr = bytes(other.serialize_cdr(odd, "std_msgs/msg/String"))
    bag = tmp_path / "bag"
    from rosbags.rosbag2 import Writer

    with Writer(bag, version=9, storage_plugin=StoragePlugin.SQLITE3) as w:
        c1 = w.add_connection("/reading", "mapg_convtest/msg/Reading", typestore=store)
        c2 = w.add_connection("/chatter", "std_msgs/msg/String", typestore=other)
        w.write(c1, T0, custom_cdr)
        w.write(c2, T0 + 1, odd_cdr)
    s = convert(bag, tmp_path / "out.mcap")
    got = {m.topic: m for m in read_messages(tmp_path / "out.mcap")}
    assert got["/reading"].cdr == custom_cdr  # unknown to Jazzy: registered from the bag, copied
    assert deserialize(got["/chatter"].cdr, "std_msgs/msg/String").data == "hello"  # rebuilt as Jazzy's
    assert any("dropped std_msgs/msg/String.extra" in n for n in s.notes)


def _ros1_bag(path: Path, with_good: bool = True) -> dict:
    from rosbags.rosbag1 import Writer
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    noetic = get_typestore(Stores.ROS1_NOETIC)
    noetic.register(get_types_from_msg("Header header\nfloat32[] values\ngeometry_msgs/Point where",
                                       "mapg_convtest1/msg/Probe"))
    bad = get_typestore(Stores.EMPTY)
    bad.register(get_types_from_msg("int32 data", "std_msgs/msg/String"))  # Jazzy's data is a string
    LS, H, Time = (noetic.types[n] for n in ("sensor_msgs/msg/LaserScan", "std_msgs/msg/Header",
                                             "builtin_interfaces/msg/Time"))
    ranges = np.array([1.0, 2.5, np.inf, 4.0], dtype=np.float32)
    expect = {"ranges": ranges, "stamps": []}
    with Writer(path) as w:
        c_bad = w.add_connection("/count", "std_msgs/msg/String", typestore=bad)
        if with_good:
            c_scan = w.add_connection("/base_scan", "sensor_msgs/msg/LaserScan", typestore=noetic)
            c_probe = w.add_connection("/probe", "mapg_convtest1/msg/Probe", typestore=noetic)
        for i in range(5):
            t = T0 + i * 100_000_000
            stamp = Time(sec=1_700_000_000 + i, nanosec=123 + i)
            expect["stamps"].append((stamp.sec, stamp.nanosec))
            w.write(c_bad, t, bytes(bad.serialize_ros1(bad.types["std_msgs/msg/String"](data=i), "std_msgs/msg/String")))
            if not with_good:
                continue
            scan = LS(header=H(seq=40 + i, stamp=stamp, frame_id="base_laser"), angle_min=-1.0, angle_max=1.0,
                      angle_increment=0.5, time_increment=0.0, scan_time=0.1, range_min=0.1, range_max=30.0,
                      ranges=ranges + i, intensities=np.zeros(0, dtype=np.float32))
            w.write(c_scan, t, bytes(noetic.serialize_ros1(scan, "sensor_msgs/msg/LaserScan")))
            probe = noetic.types["mapg_convtest1/msg/Probe"](
                header=H(seq=i, stamp=stamp, frame_id="probe"), values=np.array([i, 2.0 * i], dtype=np.float32),
                where=noetic.types["geometry_msgs/msg/Point"](x=1.0, y=2.0, z=float(i)))
            w.write(c_probe, t + 1, bytes(noetic.serialize_ros1(probe, "mapg_convtest1/msg/Probe")))
    return expect


def test_ros1_bag_becomes_jazzy_cdr(tmp_path: Path) -> None:
    bag = tmp_path / "run.bag"
    expect = _ros1_bag(bag)
    assert detect_input(bag).kind == "ros1"
    s = convert(bag, tmp_path / "out.mcap", renames={"/base_scan": "/scan"})
    scans = [m for m in read_messages(tmp_path / "out.mcap") if m.topic == "/scan"]
    assert len(scans) == 5 and scans[0].msgtype == "sensor_msgs/msg/LaserScan"
    for i, m in enumerate(scans):
        msg = deserialize(m.cdr, "sensor_msgs/msg/LaserScan")  # plain Jazzy CDR: no seq in the header
        assert not hasattr(msg.header, "seq")
        assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == expect["stamps"][i]
        assert msg.header.frame_id == "base_laser"
        np.testing.assert_array_equal(msg.ranges, expect["ranges"] + i)
        assert (msg.angle_increment, msg.range_max) == (0.5, 30.0)
        assert m.log_time_ns == T0 + i * 100_000_000
    probes = [deserialize(m.cdr, m.msgtype) for m in read_messages(tmp_path / "out.mcap") if m.topic == "/probe"]
    assert [p.where.z for p in probes] == [0.0, 1.0, 2.0, 3.0, 4.0]
    assert probes[2].values.tolist() == [2.0, 4.0] and probes[2].header.frame_id == "probe"
    assert s.skipped_types == {"std_msgs/msg/String": 5}
    assert "cannot become a string" in s.skipped_type_reasons["std_msgs/msg/String"]
    assert any("dropped std_msgs/msg/Header.seq" in n for n in s.notes)
    assert set(s.topics) == {"/scan", "/probe"}


def test_ros1_topic_selection_and_errors(tmp_path: Path) -> None:
    bag = tmp_path / "run.bag"
    _ros1_bag(bag)
    s = convert(bag, tmp_path / "sel.mcap", topics={"/probe", "/nope"})
    assert set(s.topics) == {"/probe"} and any("/nope" in n for n in s.notes)
    with pytest.raises(MapgError, match="none of the requested topics"):
        convert(bag, tmp_path / "x.mcap", topics={"/nope"})
    with pytest.raises(MapgError, match="would both be written to /scan"):
        convert(bag, tmp_path / "x.mcap", renames={"/base_scan": "/scan", "/probe": "/scan"})
    only_bad = tmp_path / "bad.bag"
    _ros1_bag(only_bad, with_good=False)
    with pytest.raises(MapgError, match="no message type that can be converted"):
        convert(only_bad, tmp_path / "x.mcap")
    fake = tmp_path / "fake.bag"
    fake.write_bytes(b"#ROSBAG V2.0\n" + b"\x00" * 64)
    with pytest.raises(MapgError, match="cannot be read as a ROS 1 bag"):
        convert(fake, tmp_path / "x.mcap")
    assert not (tmp_path / "x.mcap").exists()
