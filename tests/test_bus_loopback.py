"""Integration: real Zenoh sessions on loopback (multicast scouting off), bounded polling waits."""

from __future__ import annotations

import json
import socket
import struct
import threading
import time
from collections.abc import Callable

import numpy as np
import pytest
import zenoh

from mapg_robot.bus import Bus, parse_liveliness_key
from mapg_robot.bus.keys import HISTORY_KEEP_ALL, QosProfile
from mapg_robot.config.bus import BusConfig
from mapg_robot.errors import MapgError
from mapg_robot.msgs.typestore import msg_class, serialize

DOMAIN = 30
STRING_KEY = "30/chatter/std_msgs::msg::dds_::String_/RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18"
TWIST_KEY = "30/cmd_vel/geometry_msgs::msg::dds_::Twist_/RIHS01_9c45bf16fe0983d80e3cfe750d6835843d265a9a6c46bd2e609fcddde6fb8d2a"
KEEP_ALL = QosProfile(history=HISTORY_KEEP_ALL)
WAIT_S = 10.0

String = msg_class("std_msgs/msg/String")
Twist = msg_class("geometry_msgs/msg/Twist")
Vector3 = msg_class("geometry_msgs/msg/Vector3")


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def wait_until(pred: Callable[[], bool], timeout_s: float = WAIT_S) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if pred():
            return True
        time.sleep(0.005)
    return pred()


class Inbox:
    """Thread-safe collector for callbacks."""

    def __init__(self) -> None:
        self.items: list = []
        self._lock = threading.Lock()

    def __call__(self, *args) -> None:
        with self._lock:
            self.items.append(args if len(args) > 1 else args[0])

    def wait(self, n: int, timeout_s: float = WAIT_S) -> list:
        assert wait_until(lambda: len(self.items) >= n, timeout_s), f"got {len(self.items)} of {n}"
        return list(self.items)


@pytest.fixture()
def endpoint() -> str:
    return f"tcp/127.0.0.1:{free_port()}"


@pytest.fixture()
def buses(endpoint):
    a = Bus(BusConfig(listen=[endpoint], multicast_scouting=False, domain_id=DOMAIN, node_name="talker"))
    b = Bus(BusConfig(connect=[endpoint], multicast_scouting=False, domain_id=DOMAIN, node_name="listener"))
    yield a, b
    b.close()
    a.close()


def twist(i: int):
    return Twist(linear=Vector3(x=0.1 * i, y=0.0, z=0.0), angular=Vector3(x=0.0, y=0.0, z=-0.01 * i))


def test_streams_arrive_in_order_with_keys_and_attachments(buses):
    a, b = buses
    n = 200
    strings, twists = Inbox(), Inbox()
    b.subscribe("/chatter", "std_msgs/msg/String", strings, qos=KEEP_ALL)
    b.subscribe("/cmd_vel", "geometry_msgs/msg/Twist", twists, qos=KEEP_ALL)
    pub_s = a.publisher("/chatter", "std_msgs/msg/String", qos=KEEP_ALL)
    pub_t = a.publisher("/cmd_vel", "geometry_msgs/msg/Twist", qos=KEEP_ALL)
    assert pub_s.key == STRING_KEY and pub_t.key == TWIST_KEY
    assert pub_s.wait_for_subscribers() and pub_t.wait_for_subscribers()
    for i in range(n):
        sent = pub_s.publish(String(data=f"hello {i}"), stamp_ns=1_000 + i)
        pub_t.publish(twist(i))
    assert sent.attachment.sequence_number == n == pub_s.sequence_number
    for inbox, pub, key in [(strings, pub_s, STRING_KEY), (twists, pub_t, TWIST_KEY)]:
        got = inbox.wait(n)
        assert len(got) == n
        assert [info.attachment.sequence_number for _, info in got] == list(range(1, n + 1))
        assert all(info.key == key and info.attachment.source_gid == pub.gid for _, info in got)
        assert all(len(info.attachment.to_bytes()) == 33 for _, info in got)
    assert [m.data for m, _ in strings.items] == [f"hello {i}" for i in range(n)]
    assert [info.attachment.source_timestamp_ns for _, info in strings.items] == [1_000 + i for i in range(n)]
    assert [round(m.linear.x, 6) for m, _ in twists.items] == [round(0.1 * i, 6) for i in range(n)]
    assert b.stats.received == 2 * n and b.stats.decode_errors == 0 and a.stats.published == 2 * n


def test_plain_zenoh_subscriber_sees_rmw_zenoh_wire_format(buses, endpoint):
    """A ROS-2-conformant subscriber: plain zenoh + rosbags, exact key, 33-byte attachment."""
    from rosbags.typesys import Stores, get_typestore

    a, _ = buses
    conf = zenoh.Config()
    conf.insert_json5("connect/endpoints", json.dumps([endpoint]))
    conf.insert_json5("scouting/multicast/enabled", "false")
    raw = Inbox()
    with zenoh.open(conf) as session:
        sub = session.declare_subscriber(
            STRING_KEY, lambda s: raw((str(s.key_expr), s.payload.to_bytes(), s.attachment.to_bytes())))
        pub = a.publisher("/chatter", "std_msgs/msg/String")
        assert pub.wait_for_subscribers()
        for i in range(5):
            pub.publish(String(data=f"ros {i}"), stamp_ns=1_700_000_000_000_000_000 + i)
        got = raw.wait(5)
        sub.undeclare()
    store = get_typestore(Stores.ROS2_JAZZY)
    for i, (key, cdr, att) in enumerate(got):
        assert key == STRING_KEY
        assert store.deserialize_cdr(cdr, "std_msgs/msg/String").data == f"ros {i}"
        assert cdr[:4] == b"\x00\x01\x00\x00"  # CDR little-endian encapsulation header
        assert len(att) == 33
        seq, stamp, gid_len, gid = struct.unpack("<qqB16s", att)
        assert (seq, stamp, gid_len, gid) == (i + 1, 1_700_000_000_000_000_000 + i, 16, pub.gid)


def test_one_megabyte_image(buses):
    a, b = buses
    Image = msg_class("sensor_msgs/msg/Image")
    Header = msg_class("std_msgs/msg/Header")
    Time = msg_class("builtin_interfaces/msg/Time")
    data = np.random.default_rng(0).integers(0, 256, size=1024 * 1024, dtype=np.uint8)
    img = Image(header=Header(stamp=Time(sec=1, nanosec=2), frame_id="zed_left_camera_optical_frame"),
                height=1024, width=1024, encoding="mono8", is_bigendian=0, step=1024, data=data)
    inbox = Inbox()
    b.subscribe("/zed/zed_node/left/image_rect", "sensor_msgs/msg/Image", inbox)
    pub = a.publisher("/zed/zed_node/left/image_rect", "sensor_msgs/msg/Image")
    assert pub.wait_for_subscribers()
    # an image is best-effort sensor data (dropped, not queued, when the link is congested): on a loaded box
    # one of its fragments can be dropped, so it is sent as a camera would, again until one arrives
    deadline = time.monotonic() + WAIT_S
    while True:
        sent = pub.publish(img)
        if wait_until(lambda: len(inbox.items) >= 1, 1.0) or time.monotonic() > deadline:
            break
    msg, info = inbox.wait(1)[0]
    assert sent.size_bytes > 1024 * 1024 and len(info.cdr) == sent.size_bytes
    assert np.array_equal(msg.data, data) and msg.header.frame_id == "zed_left_camera_optical_frame"
    assert info.key.startswith("30/zed/zed_node/left/image_rect/sensor_msgs::msg::dds_::Image_/RIHS01_")


def test_publish_cdr_is_passed_through_unchanged(buses):
    a, b = buses
    cdr = serialize(String(data="from an mcap log"), "std_msgs/msg/String")
    inbox = Inbox()
    b.subscribe_cdr("/chatter", "std_msgs/msg/String", inbox)
    pub = a.publisher("/chatter", "std_msgs/msg/String")
    assert pub.wait_for_subscribers()
    pub.publish_cdr(cdr, stamp_ns=123)
    got_cdr, info = inbox.wait(1)[0]
    assert got_cdr == cdr and info.cdr == cdr and info.attachment.source_timestamp_ns == 123


def test_decode_and_callback_failures_do_not_kill_the_session(buses):
    a, b = buses
    inbox = Inbox()
    b.subscribe("/chatter", "std_msgs/msg/String", inbox)
    boom = Inbox()

    def explode(msg, info):
        boom(msg)
        raise RuntimeError("user bug")

    b.subscribe("/cmd_vel", "geometry_msgs/msg/Twist", explode)
    pub = a.publisher("/chatter", "std_msgs/msg/String")
    pub_t = a.publisher("/cmd_vel", "geometry_msgs/msg/Twist")
    assert pub.wait_for_subscribers() and pub_t.wait_for_subscribers()
    pub.publish_cdr(b"\x00\x01\x00\x00\xff\xff\xff\x7f")  # a String claiming 2 GB
    pub_t.publish(twist(1))
    pub.publish(String(data="still alive"))
    msg, info = inbox.wait(1)[0]
    assert msg.data == "still alive" and info.attachment.sequence_number == 2
    boom.wait(1)
    assert wait_until(lambda: b.stats.decode_errors == 1 and b.stats.callback_errors == 1)


def test_subscribe_any_parses_keys(buses):
    a, b = buses
    inbox = Inbox()
    b.subscribe_any("**", inbox)
    pub_s = a.publisher("/chatter", "std_msgs/msg/String")
    pub_t = a.publisher("/robot/cmd_vel", "geometry_msgs/msg/Twist")
    assert pub_s.wait_for_subscribers() and pub_t.wait_for_subscribers()
    pub_s.publish(String(data="x"))
    pub_t.publish(twist(2))
    got = {tk.topic: (tk, info) for tk, info in inbox.wait(2)}
    assert got["/chatter"][0] == (30, "/chatter", "std_msgs/msg/String", STRING_KEY.rsplit("/", 1)[1])
    tk, info = got["/robot/cmd_vel"]
    assert tk.msgtype == "geometry_msgs/msg/Twist" and info.attachment.source_gid == pub_t.gid


def test_liveliness_tokens_visible_and_withdrawn(buses):
    a, b = buses
    seen = Inbox()
    live: set[str] = set()

    def on_token(sample: zenoh.Sample) -> None:
        key = str(sample.key_expr)
        (live.add if sample.kind == zenoh.SampleKind.PUT else live.discard)(key)
        seen(key)

    tap = b.session.liveliness().declare_subscriber("@ros2_lv/30/**", on_token, history=True)
    pub = a.publisher("/chatter", "std_msgs/msg/String")
    sub = b.subscribe("/chatter", "std_msgs/msg/String", Inbox())
    assert wait_until(lambda: pub.liveliness_key in live and sub.liveliness_key in live)
    info = parse_liveliness_key(pub.liveliness_key)
    assert (info.zid, info.kind.value, info.node_name, info.topic) == (a.zid, "MP", "talker", "/chatter")
    assert pub.liveliness_key.endswith("/%/%/talker/%chatter/std_msgs::msg::dds_::String_/" + STRING_KEY.rsplit("/", 1)[1]
                                       + "/::,10:,:,:,,")
    assert any(k.endswith("/NN/%/%/talker") and a.zid in k for k in live)
    pub.close()
    assert wait_until(lambda: pub.liveliness_key not in live)
    with pytest.raises(MapgError):
        pub.publish(String(data="closed"))
    tap.undeclare()


def test_raw_channels_and_json_queryable(buses):
    a, b = buses
    inbox = Inbox()
    b.subscribe_raw("mapg/status/**", inbox)
    b.queryable("mapg/grounding/query", lambda key, payload: {"key": key, "echo": json.loads(payload or b"null")})

    def failing(key, payload):
        raise ValueError("no map loaded")

    b.queryable("mapg/grounding/fail", failing)
    assert a.query_json("mapg/grounding/query", {"text": "the red cup"}) == {
        "key": "mapg/grounding/query", "echo": {"text": "the red cup"}}
    with pytest.raises(MapgError, match="no map loaded"):
        a.query("mapg/grounding/fail", b"")
    with pytest.raises(MapgError, match="no reply"):
        a.query("mapg/nobody/home", timeout_s=0.2)
    assert wait_until(lambda: (a.put_raw("mapg/status/nav", b"ok"), len(inbox.items) > 0)[1])
    assert inbox.items[0] == ("mapg/status/nav", b"ok")
    with pytest.raises(MapgError):
        a.put_raw("30/chatter", b"not ours")


def test_bad_endpoint_and_lifecycle(endpoint):
    with pytest.raises(ValueError, match="has no valid port"):  # the config refuses it first
        BusConfig(listen=["tcp/not an endpoint"], multicast_scouting=False)
    with pytest.raises(ValueError, match="does not start with a Zenoh protocol"):
        BusConfig(connect=["foo/127.0.0.1:7447"], multicast_scouting=False)
    with pytest.raises(MapgError, match="not a Zenoh endpoint"):  # and the bus, if one gets past it
        Bus(BusConfig.model_construct(listen=["tcp/not an endpoint"], multicast_scouting=False))
    with Bus(BusConfig(listen=[endpoint], multicast_scouting=False)) as bus:
        pub = bus.publisher("chatter", "std_msgs/msg/String")
        assert pub.key.startswith("0/chatter/")
        with pytest.raises(MapgError):
            bus.publisher("/x", "no_such_pkg/msg/Nope")
    assert bus.closed and pub.closed
    bus.close()  # idempotent
    with pytest.raises(MapgError, match="closed"):
        bus.publisher("/chatter", "std_msgs/msg/String")


def test_a_process_that_dies_with_an_open_session_still_exits():
    """zenoh-python's callback threads are non-daemon: without the pre-join hook this hangs forever."""
    import subprocess
    import sys

    from tests.conftest import REPO

    script = (
        "from mapg_robot.bus.session import Bus\n"
        "from mapg_robot.config.app import load_config\n"
        "bus = Bus(load_config('configs/loopback.yaml', environ={}).bus)\n"
        "bus.subscribe('/x', 'std_msgs/msg/String', lambda m, i: None)\n"
        "raise SystemExit('boom')\n")
    try:
        done = subprocess.run([sys.executable, "-c", script], cwd=REPO, capture_output=True, text=True, timeout=60)
    except subprocess.TimeoutExpired:
        pytest.fail("the process hung at exit with an unclosed Zenoh session")
    assert done.returncode == 1 and "boom" in done.stderr


def test_event_topics_block_on_congestion_and_streams_drop(buses):
    """EVENT_QOS (stop, commands, results, trajectories, graph deltas) must never be dropped by a
    congested link; sensor-like streams keep rmw_zenoh's default (drop: the newest sample wins)."""
    from mapg_robot.bus.keys import EVENT_QOS

    a, _ = buses
    event = a.publisher("/mapg/stop", "std_msgs/msg/Empty", EVENT_QOS)
    stream = a.publisher("/scan", "sensor_msgs/msg/LaserScan")
    assert event._pub.congestion_control == zenoh.CongestionControl.BLOCK
    assert stream._pub.congestion_control == zenoh.CongestionControl.DROP
    assert event._pub.reliability == stream._pub.reliability == zenoh.Reliability.RELIABLE
