"""`mapg record` on a real loopback Zenoh bus: publishers in the test, the recorder on the hub session,
the bag directory read back with rosbags' rosbag2 reader and the channels with the mcap reader.
Every wait is on an event or a condition (counts reached), never a wall-clock margin."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
import yaml

from mapg_robot.errors import MapgError
from tests.conftest import REPO, free_port, loopback_bus_config

DOMAIN = 61
WAIT_S = 20.0


@pytest.fixture
def hub_and_talker():
    from mapg_robot.bus.session import Bus

    endpoint = f"tcp/127.0.0.1:{free_port()}"
    hub = Bus(loopback_bus_config(endpoint, "recorder", True, DOMAIN))
    talker = Bus(loopback_bus_config(endpoint, "talker", False, DOMAIN))
    yield hub, talker, endpoint
    talker.close()
    hub.close()


class Run:
    """`record()` in a thread, stopped when `until(stats)` holds (checked on every progress tick)."""

    def __init__(self, bus, sink, until, topics=None, duration_s=None):
        from mapg_robot.logio.recorder import record

        self.stop = threading.Event()
        self.done = threading.Event()
        self.result = None
        self.error: BaseException | None = None

        def progress(stats, _elapsed):
            if until(stats):
                self.stop.set()

        def body():
            try:
                self.result = record(bus, sink, self.stop, topics, duration_s, progress, tick_s=0.02)
            except BaseException as exc:  # handed to the test thread
                self.error = exc
            finally:
                self.done.set()

        self.thread = threading.Thread(target=body, daemon=True)
        self.thread.start()

    def join(self):
        assert self.done.wait(WAIT_S), "the recording did not stop"
        return self.result


def _publish(pubs_and_msgs, n):
    for i in range(n):
        for pub, make in pubs_and_msgs:
            pub.publish(make(i))


def test_records_live_topics_to_a_bag_directory_rosbags_reads(hub_and_talker, tmp_path: Path):
    from mcap.reader import make_reader
    from rosbags.rosbag2 import Reader

    from mapg_robot.bus.keys import DURABILITY_TRANSIENT_LOCAL, EVENT_QOS, QosProfile
    from mapg_robot.logio.bagdir import BagDirSink
    from mapg_robot.msgs.nav import string_msg, tf_message, twist_msg
    from mapg_robot.msgs.typestore import deserialize, rihs01

    hub, talker, _ = hub_and_talker
    cmd = talker.publisher("/cmd_vel", "geometry_msgs/msg/Twist")
    events = talker.publisher("/mapg/events", "std_msgs/msg/String", EVENT_QOS)
    static = talker.publisher("/tf_static", "tf2_msgs/msg/TFMessage", QosProfile(durability=DURABILITY_TRANSIENT_LOCAL, depth=1))
    dest = tmp_path / "run1"
    n = 25
    run = Run(hub, BagDirSink(dest), until=lambda s: s.messages >= 2 * n + 1)
    assert cmd.wait_for_subscribers(WAIT_S) and events.wait_for_subscribers(WAIT_S)
    assert static.wait_for_subscribers(WAIT_S)
    static.publish(tf_message([]))
    _publish([(cmd, lambda i: twist_msg(0.01 * i, 0.0, 0.0)), (events, lambda i: string_msg(f"event {i}"))], n)
    path, stats = run.join()
    assert run.error is None and path == dest
    assert stats.per_topic == {"/cmd_vel": n, "/mapg/events": n, "/tf_static": 1} and stats.skipped == {}
    assert sorted(p.name for p in dest.iterdir()) == ["metadata.yaml", "run1_0.mcap"]

    with Reader(dest) as reader:
        assert reader.message_count == 2 * n + 1 and reader.ros_distro == "jazzy"
        conns = {c.topic: c for c in reader.connections}
        assert {t: (c.msgtype, c.msgcount) for t, c in conns.items()} == {
            "/cmd_vel": ("geometry_msgs/msg/Twist", n), "/mapg/events": ("std_msgs/msg/String", n),
            "/tf_static": ("tf2_msgs/msg/TFMessage", 1)}
        assert all(c.digest == rihs01(c.msgtype) for c in conns.values())
        # the publishers' QoS from their rmw_zenoh liveliness tokens
        q = {t: c.ext.offered_qos_profiles for t, c in conns.items()}
        assert [(p.history.name, p.depth, p.durability.name) for p in q["/cmd_vel"]] == [("KEEP_LAST", 10, "VOLATILE")]
        assert [p.history.name for p in q["/mapg/events"]] == ["KEEP_ALL"]
        assert [(p.durability.name, p.depth) for p in q["/tf_static"]] == [("TRANSIENT_LOCAL", 1)]
        texts = [deserialize(raw, c.msgtype).data for c, _, raw in reader.messages([conns["/mapg/events"]])]
        speeds = [deserialize(raw, c.msgtype).linear.x for c, _, raw in reader.messages([conns["/cmd_vel"]])]
    assert texts == [f"event {i}" for i in range(n)]
    assert speeds == pytest.approx([0.01 * i for i in range(n)])
    with open(dest / "run1_0.mcap", "rb") as fh:
        reader = make_reader(fh)
        summary = reader.get_summary()
        sent = {m.publish_time for _, ch, m in reader.iter_messages() if ch.topic == "/cmd_vel"}
    for ch in summary.channels.values():
        assert ch.metadata["topic_type_hash"] == rihs01(summary.schemas[ch.schema_id].name)
        assert yaml.safe_load(ch.metadata["offered_qos_profiles"])[0]["reliability"] == "reliable"
    assert cmd.last_sent.attachment.source_timestamp_ns in sent, "publish time = the attachment's source stamp"
    meta = yaml.safe_load((dest / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["version"] == 9 and meta["relative_file_paths"] == ["run1_0.mcap"]


def test_latched_topics_published_before_the_recording_are_recorded(hub_and_talker, tmp_path: Path):
    """/tf_static sent once, before `mapg record` starts (tf2's static broadcaster): the recorder
    subscribes transient_local because every publisher offers it, and gets it from the cache."""
    from rosbags.rosbag2 import Reader

    from mapg_robot.bus.keys import DURABILITY_TRANSIENT_LOCAL, QosProfile
    from mapg_robot.logio.bagdir import BagDirSink
    from mapg_robot.msgs.nav import tf_message, transform_stamped_msg

    if not hasattr(QosProfile, "transient_local"):
        pytest.skip("needs the bus's transient_local publisher cache (issue 13, item 3)")
    import numpy as np

    hub, talker, _ = hub_and_talker
    static = talker.publisher("/tf_static", "tf2_msgs/msg/TFMessage", QosProfile(durability=DURABILITY_TRANSIENT_LOCAL, depth=1))

    static.publish(tf_message([transform_stamped_msg(np.eye(4), "base_link", "laser", 5)]))
    dest = tmp_path / "late"
    run = Run(hub, BagDirSink(dest), until=lambda s: s.per_topic.get("/tf_static", 0) >= 1)
    path, stats = run.join()
    assert run.error is None and stats.per_topic == {"/tf_static": 1}
    with Reader(path) as reader:
        (conn,) = reader.connections
        assert conn.ext.offered_qos_profiles[0].durability.name == "TRANSIENT_LOCAL"


def test_only_the_requested_topics(hub_and_talker, tmp_path: Path):
    from rosbags.rosbag2 import Reader

    from mapg_robot.logio.bagdir import McapFileSink
    from mapg_robot.msgs.nav import string_msg, twist_msg

    hub, talker, _ = hub_and_talker
    cmd = talker.publisher("/cmd_vel", "geometry_msgs/msg/Twist")
    chatter = talker.publisher("/chatter", "std_msgs/msg/String")
    out = tmp_path / "only.mcap"
    run = Run(hub, McapFileSink(out), topics={"/chatter"}, until=lambda s: s.messages >= 5)
    assert chatter.wait_for_subscribers(WAIT_S)
    _publish([(cmd, lambda i: twist_msg(0.1, 0.0, 0.0)), (chatter, lambda i: string_msg(str(i)))], 5)
    path, stats = run.join()
    assert run.error is None and path == out and stats.per_topic == {"/chatter": 5}
    with Reader(out) as reader:
        assert [c.topic for c in reader.connections] == ["/chatter"]


def test_empty_bus_is_one_sentence_and_leaves_nothing(hub_and_talker, tmp_path: Path):
    from mapg_robot.logio.bagdir import BagDirSink

    hub, _, _ = hub_and_talker
    run = Run(hub, BagDirSink(tmp_path / "empty"), until=lambda s: False, duration_s=0.2)
    run.join()
    assert isinstance(run.error, MapgError)
    assert f"no messages arrived in domain {DOMAIN}" in str(run.error) and "nothing was written" in str(run.error)
    assert list(tmp_path.iterdir()) == []


def _put_foreign(bus, topic: str, dds_type: str, type_hash: str, payload: bytes) -> None:
    """A sample as another rmw_zenoh node would send it, on a type we may not know."""
    from mapg_robot.bus.keys import Attachment

    key = f"{DOMAIN}/{topic.strip('/')}/{dds_type}/{type_hash}"
    bus.session.put(key, payload, attachment=Attachment(1, time.time_ns(), b"\x01" * 16).to_bytes())


def test_undecodable_topics_are_left_out_and_reported(hub_and_talker, tmp_path: Path):
    from rosbags.rosbag2 import Reader

    from mapg_robot.logio.bagdir import BagDirSink
    from mapg_robot.msgs.nav import string_msg

    from mapg_robot.msgs.nav import twist_msg

    hub, talker, _ = hub_and_talker
    chatter = talker.publisher("/chatter", "std_msgs/msg/String")
    impostor = talker.publisher("/chatter", "geometry_msgs/msg/Twist")
    dest = tmp_path / "partial_types"
    strings_in = threading.Event()

    def until(stats) -> bool:
        if stats.per_topic.get("/chatter", 0) >= 3:
            strings_in.set()
        return stats.messages >= 3 and len(stats.skipped) == 3

    run = Run(hub, BagDirSink(dest), until=until)
    assert chatter.wait_for_subscribers(WAIT_S) and impostor.wait_for_subscribers(WAIT_S)
    _publish([(chatter, lambda i: string_msg(str(i)))], 3)
    assert strings_in.wait(WAIT_S)  # the topic's type is fixed by what it was first recorded as
    impostor.publish(twist_msg(1.0, 0.0, 0.0))
    _put_foreign(talker, "/gadget", "acme_record_msgs::msg::dds_::Widget_", "RIHS01_" + "ab" * 32, b"\x00\x01\x00\x00")
    _put_foreign(talker, "/old_string", "std_msgs::msg::dds_::String_", "RIHS01_" + "cd" * 32, b"\x00\x01\x00\x00")
    run.join()
    assert isinstance(run.error, MapgError)
    text = str(run.error)
    assert text.startswith(f"recorded 3 messages to {dest}, but left out ")
    assert "/gadget: its type acme_record_msgs/msg/Widget is not a ROS 2 Jazzy type" in text
    assert "/old_string: its type std_msgs/msg/String has hash RIHS01_cdcd" in text
    assert "/chatter (geometry_msgs/msg/Twist): the topic is recorded as std_msgs/msg/String" in text
    with Reader(dest) as reader:  # complete and readable, without the undecodable topics
        assert [(c.topic, c.msgcount) for c in reader.connections] == [("/chatter", 3)]


def test_a_requested_topic_of_unknown_type_is_refused_before_recording(hub_and_talker, tmp_path: Path):
    from mapg_robot.bus import keys
    from mapg_robot.logio.bagdir import BagDirSink
    from mapg_robot.logio.recorder import BusRecorder

    hub, talker, _ = hub_and_talker
    token_key = keys.endpoint_liveliness_key(DOMAIN, talker.zid, 0, 77, keys.EntityKind.PUBLISHER, "/", "acme",
                                             "/gadget", "acme_record_msgs/msg/Widget", type_hash="RIHS01_" + "ab" * 32)
    token = talker.session.liveliness().declare_token(token_key)
    try:
        from mapg_robot.logio.recorder import Graph

        seen = Graph(hub)  # the recorder checks the graph as it is when it starts: wait until the hub has the token
        deadline = time.monotonic() + WAIT_S
        while not seen.publishers("/gadget") and time.monotonic() < deadline:
            time.sleep(0.02)
        seen.close()
        assert seen.publishers("/gadget"), "the hub never saw the talker's token"
        sink = BagDirSink(tmp_path / "never")
        rec = BusRecorder(hub, sink, topics={"/gadget"})
        with pytest.raises(MapgError, match="cannot record /gadget: its type acme_record_msgs/msg/Widget is not"):
            rec.start()
        sink.abort()
    finally:
        token.undeclare()
    assert list(tmp_path.iterdir()) == []


def _cli(*args: str, env: dict | None = None, **kw) -> subprocess.Popen:
    full_env = {**os.environ, **(env or {})}
    return subprocess.Popen([sys.executable, "-m", "mapg_robot", *args], cwd=REPO, env=full_env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **kw)


def test_cli_refuses_an_existing_destination_and_needs_one_output(tmp_path: Path):
    (tmp_path / "bag").mkdir()
    proc = _cli("record", "--bag-dir", str(tmp_path / "bag"))
    out, err = proc.communicate(timeout=WAIT_S)
    assert proc.returncode == 1 and out == ""
    assert err.strip() == f"error: {tmp_path / 'bag'} already exists; choose a new bag directory name (a recording never overwrites one)"
    proc = _cli("record")
    proc.communicate(timeout=WAIT_S)
    assert proc.returncode == 2
    lonely = {"MAPG_BUS__LISTEN": f'["tcp/127.0.0.1:{free_port()}"]', "MAPG_BUS__CONNECT": "[]",
              "MAPG_BUS__MULTICAST_SCOUTING": "false", "MAPG_BUS__DOMAIN_ID": str(DOMAIN)}
    proc = _cli("record", "-b", str(tmp_path / "quiet"), "-d", "0.3", env=lonely)
    out, err = proc.communicate(timeout=WAIT_S)
    assert proc.returncode == 1 and out == ""
    assert err.startswith(f"error: no messages arrived in domain {DOMAIN} in 0.") and err.rstrip().endswith("nothing was written")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bag"]


def test_cli_stops_cleanly_on_sigint(hub_and_talker, tmp_path: Path):
    """SIGINT mid-recording: exit 0, a complete bag. The signal is sent once the recorder has
    written data to disk (its staged MCAP grew past two 1 MB chunks)."""
    from rosbags.rosbag2 import Reader

    from mapg_robot.msgs.sensors import image_msg
    import numpy as np

    hub, _, endpoint = hub_and_talker
    cam = hub.publisher("/camera/image", "sensor_msgs/msg/Image")  # peers meet only the session they connect to
    dest = tmp_path / "live"
    env = {"MAPG_BUS__CONNECT": f'["{endpoint}"]', "MAPG_BUS__LISTEN": "[]", "MAPG_BUS__DOMAIN_ID": str(DOMAIN),
           "MAPG_BUS__MULTICAST_SCOUTING": "false"}
    proc = _cli("record", "-b", str(dest), env=env)
    staged = tmp_path / "live.partial" / "live_0.mcap.tmp"
    frame = np.random.default_rng(0).integers(0, 255, (480, 640, 3), dtype=np.uint8)
    stop = threading.Event()

    def stream():
        while not stop.is_set() and proc.poll() is None:
            if cam.has_subscribers():
                cam.publish(image_msg(frame, 0, "camera", "rgb8"))
            time.sleep(0.01)

    pub = threading.Thread(target=stream, daemon=True)
    pub.start()
    try:
        deadline = time.monotonic() + 60
        while not (staged.exists() and staged.stat().st_size > 2_100_000):
            assert proc.poll() is None, proc.communicate()
            assert time.monotonic() < deadline, "the recorder wrote nothing"
            time.sleep(0.05)
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=60)
    finally:
        stop.set()
        pub.join()
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, err
    assert out.startswith("recorded ") and f"to {dest}" in out
    with Reader(dest) as reader:
        (conn,) = reader.connections
        assert conn.topic == "/camera/image" and conn.msgcount >= 3
    assert not (tmp_path / "live.partial").exists()


def test_a_disk_error_ends_the_recording_in_one_sentence_and_removes_it(hub_and_talker, tmp_path: Path):
    from mapg_robot.logio.bagdir import BagDirSink
    from mapg_robot.msgs.nav import string_msg

    hub, talker, _ = hub_and_talker
    chatter = talker.publisher("/chatter", "std_msgs/msg/String")
    sink = BagDirSink(tmp_path / "full")

    def no_space(*_args, **_kw):
        raise OSError(28, "No space left on device")

    sink.writer.write_cdr = no_space
    run = Run(hub, sink, until=lambda s: False)  # only the failure can end it
    assert chatter.wait_for_subscribers(WAIT_S)
    chatter.publish(string_msg("x"))
    run.join()
    assert isinstance(run.error, MapgError)
    assert str(run.error) == (f"writing {tmp_path / 'full'} failed (No space left on device); "
                              "the partial recording was removed")
    assert list(tmp_path.iterdir()) == []
