"""The link's two nodes over real loopback Zenoh sessions: raw Image -> compress -> republish -> raw Image."""

from __future__ import annotations

import logging
import threading

import numpy as np
import pytest

from tests.conftest import loopback_bus_config, wait_for, wait_until

T0_NS = 1_700_000_000_000_000_000
FRAME = "cam_optical"
DOMAIN = 47


def _bus_config(endpoint: str, name: str):
    """A client of the test's router, as every process of a deployment is of its host's router."""
    return loopback_bus_config(endpoint, name, False, DOMAIN).model_copy(update={"mode": "client"})


def _cfg(endpoint: str, name: str):
    from mapg_robot.config.app import AppConfig

    return AppConfig.model_validate({
        "bus": _bus_config(endpoint, name).model_dump(),
        "compress": {"colour_topics": ["/cam/rgb"], "depth_topics": ["/cam/depth"], "jpeg_quality": 90,
                     "depth_max_m": 10.0, "decimate": {"/cam/depth": 2, "/chatter": 3}, "edge_prefix": "/edge"}})


class Inbox:
    """Messages of one topic as a subscriber on the hub receives them."""

    def __init__(self, bus, topic: str, msgtype: str):
        self.items: list = []
        self._lock = threading.Lock()
        bus.subscribe(topic, msgtype, self._on)

    def _on(self, msg, _info) -> None:
        with self._lock:
            self.items.append(msg)

    def __len__(self) -> int:
        with self._lock:
            return len(self.items)


@pytest.fixture
def link(loopback_endpoint):
    from mapg_robot.bus.router import Router
    from mapg_robot.bus.session import Bus
    from mapg_robot.nodes.compress_node import CompressNode, RepublishNode

    router = Router(loopback_bus_config(loopback_endpoint, "router", True, DOMAIN))
    hub = Bus(_bus_config(loopback_endpoint, "test"))
    robot = CompressNode(_cfg(loopback_endpoint, "compress"))
    edge = RepublishNode(_cfg(loopback_endpoint, "republish"))
    robot.start()
    edge.start()
    try:
        yield hub, robot, edge
    finally:
        edge.close()
        robot.close()
        hub.close()
        router.close()


def _stream(node, source):
    return next(s for s in node.streams if s.source == source)


def test_raw_images_cross_compressed_and_come_back_raw_within_tolerance(link):
    from mapg_robot.msgs.nav import string_msg
    from mapg_robot.msgs.sensors import image_msg, image_to_numpy

    hub, robot, edge = link
    rgb_in, depth_in = Inbox(hub, "/edge/cam/rgb", "sensor_msgs/msg/Image"), Inbox(hub, "/edge/cam/depth", "sensor_msgs/msg/Image")
    chat_in = Inbox(hub, "/edge/chatter", "std_msgs/msg/String")
    on_link = Inbox(hub, "/cam/depth/compressedDepth", "sensor_msgs/msg/CompressedImage")
    rgb_pub, depth_pub = hub.publisher("/cam/rgb", "sensor_msgs/msg/Image"), hub.publisher("/cam/depth", "sensor_msgs/msg/Image")
    chat_pub = hub.publisher("/chatter", "std_msgs/msg/String")
    for pub in (rgb_pub, depth_pub, chat_pub):
        assert pub.wait_for_subscribers(10.0), f"the compressor did not subscribe to {pub.topic}"
    for node in (robot, edge):
        for s in node.streams:
            if s.publisher is not None:
                assert s.publisher.wait_for_subscribers(10.0), f"nobody subscribed to {s.target}"

    y, x = np.mgrid[0:60, 0:80]
    frames = []
    for i in range(4):
        rgb = np.stack([x * 3 + i, y * 4, np.full_like(x, 120)], axis=2).astype(np.uint8)
        depth = (0.5 + 0.05 * x + 0.05 * y + 0.2 * i).astype(np.float32)  # 0.5 .. 8 m
        depth[0, :4] = np.nan
        depth[1, :2] = 12.0  # beyond depth_max 10 m: no return
        frames.append((rgb, depth))
        t = T0_NS + i * 100_000_000
        # one frame at a time: a burst of reliable keep-last samples may be dropped by Zenoh's congestion control
        # (DROP, as rmw_zenoh does for keep_last) on a busy box, which is not what this test is about
        for pub, msg, source in ((rgb_pub, image_msg(rgb, t, FRAME, "rgb8"), "/cam/rgb"),
                                 (depth_pub, image_msg(depth, t, FRAME, "32FC1"), "/cam/depth"),
                                 (chat_pub, string_msg(f"hello {i}"), "/chatter")):
            pub.publish(msg)
            wait_for(lambda: _stream(robot, source).received == i + 1, 10.0, f"frame {i} on {source}")

    arrived = wait_until(lambda: len(rgb_in) == 4 and len(depth_in) == 2 and len(chat_in) == 2, 20.0)
    assert arrived, ("not 4 colour, 2 depth (1 in 2) and 2 relayed (1 in 3) messages on the edge's topics: "
                     f"{len(rgb_in)}, {len(depth_in)}, {len(chat_in)}; streams "
                     f"{[(s.source, s.values(), s.last_error) for n in (robot, edge) for s in n.streams]}")
    for i, msg in enumerate(rgb_in.items):
        assert msg.encoding == "rgb8" and msg.header.stamp.nanosec == (i * 100_000_000) % 10**9
        err = np.abs(image_to_numpy(msg).astype(int) - frames[i][0].astype(int))
        assert err.mean() < 2.0, f"frame {i}: JPEG error {err.mean():.2f} levels"
    for msg, i in zip(depth_in.items, (0, 2)):  # decimation keeps the 1st and 3rd frame
        assert msg.encoding == "32FC1" and msg.header.stamp.nanosec == (i * 100_000_000) % 10**9
        got, want = image_to_numpy(msg), frames[i][1]
        assert np.isnan(got[0, :4]).all() and np.isnan(got[1, :2]).all()
        ok = np.isfinite(want) & (want < 10.0)
        err = got[ok].astype(np.float64) - want[ok]
        assert np.all(err >= -1e-5) and np.all(err <= got[ok].astype(np.float64) ** 2 / 10100.0 + 1e-5)
    assert [m.data for m in chat_in.items] == ["hello 0", "hello 3"]
    assert all(m.format == "32FC1; compressedDepth png" for m in on_link.items)
    s = _stream(robot, "/cam/depth")
    assert (s.received, s.skipped, s.sent, s.errors) == (4, 2, 2, 0)
    assert s.bytes_out < s.bytes_in / 2 / 2  # two of four frames sent, each well under half its raw size
    st = robot.status()
    assert st.level == 0 and st.values["errors"] == 0


def test_bad_samples_are_one_logged_sentence_each_and_the_nodes_keep_running(link, caplog):
    from mapg_robot.msgs.geometry import header
    from mapg_robot.msgs.sensors import image_msg
    from mapg_robot.msgs.typestore import msg_class
    from mapg_robot.transport.codecs import compress_image

    hub, robot, edge = link
    out = Inbox(hub, "/edge/cam/rgb", "sensor_msgs/msg/Image")
    link_pub = hub.publisher("/cam/rgb/compressed", "sensor_msgs/msg/CompressedImage")
    raw_pub = hub.publisher("/cam/rgb", "sensor_msgs/msg/Image")
    assert link_pub.wait_for_subscribers(10.0) and raw_pub.wait_for_subscribers(10.0)
    assert _stream(edge, "/cam/rgb/compressed").publisher.wait_for_subscribers(10.0)
    CI = msg_class("sensor_msgs/msg/CompressedImage")
    good = compress_image(image_msg(np.full((8, 8, 3), 77, np.uint8), T0_NS, FRAME, "rgb8"))

    caplog.set_level(logging.WARNING, logger="mapg_robot.nodes.compress_node")
    edge_s, robot_s = _stream(edge, "/cam/rgb/compressed"), _stream(robot, "/cam/rgb")
    link_pub.publish(CI(header=header(T0_NS, FRAME), format="rgb8; jpeg compressed bgr8",
                        data=np.frombuffer(b"\xff\xd8\xff\xe0 corrupt", np.uint8)))
    wait_for(lambda: edge_s.received == 1, 10.0, "the corrupt JPEG")
    link_pub.publish(CI(header=header(T0_NS, FRAME), format="rgb8; webp compressed bgr8", data=good.data))
    raw_pub.publish(image_msg(np.ones((4, 4), np.float32), T0_NS, FRAME, "32FC1"))  # depth on the colour topic
    wait_for(lambda: edge_s.errors == 2 and robot_s.errors == 1, 20.0, "the three bad samples to be dropped")
    link_pub.publish(good)  # and the next good frame still goes through
    wait_for(lambda: len(out) == 1, 20.0, "the good frame after the bad ones")

    lines = [r.getMessage() for r in caplog.records if r.name == "mapg_robot.nodes.compress_node"]
    assert len(lines) == 3, lines
    assert any("does not decode (corrupt or truncated)" in m for m in lines)
    assert any("unknown CompressedImage format 'rgb8; webp compressed bgr8'" in m for m in lines)
    assert any("JPEG compression takes rgb8, bgr8, mono8" in m and "'32FC1'" in m for m in lines)
    assert all("\n" not in m for m in lines)
    assert edge.failure is None and robot.failure is None
    assert edge.status().level == 1 and "dropped bad samples on /cam/rgb/compressed" in edge.status().message
    assert wait_until(lambda: not edge.stop_event.is_set(), 0.1)


def test_decimating_scans_or_odometry_is_refused_by_the_config():
    from mapg_robot.config.app import load_config
    from mapg_robot.errors import ConfigError

    for topic in ("/scan_left", "/odom"):
        with pytest.raises(ConfigError, match=f"compress.decimate names {topic}: scans, odometry and TF"):
            load_config(None, environ={"MAPG_COMPRESS__DECIMATE": f'{{"{topic}": 2}}'})
    with pytest.raises(ConfigError, match="edge_prefix"):
        load_config(None, environ={"MAPG_COMPRESS__EDGE_PREFIX": "edge"})


def test_colour_and_depth_of_one_capture_are_kept_or_left_out_together():
    """Decimation decides per header stamp, shared by the camera streams with the same N: the mapper pairs
    colour and depth by stamp, and a compressor that starts between the two topics must not offset them."""
    from mapg_robot.config.app import AppConfig
    from mapg_robot.msgs.sensors import image_msg
    from mapg_robot.msgs.typestore import serialize
    from mapg_robot.nodes.compress_node import cdr_header_stamp_ns, robot_streams

    cfg = AppConfig.model_validate({"compress": {"colour_topics": ["/cam/rgb"], "depth_topics": ["/cam/depth"],
                                                 "decimate": {"/cam/rgb": 3, "/cam/depth": 3}}})
    rgb, depth = robot_streams(cfg)
    assert rgb.decimator is depth.decimator

    def cdr(i, enc):
        arr = np.zeros((2, 2, 3), np.uint8) if enc == "rgb8" else np.zeros((2, 2), np.uint16)
        return serialize(image_msg(arr, T0_NS + i * 66_666_667, FRAME, enc), "sensor_msgs/msg/Image")

    assert cdr_header_stamp_ns(cdr(5, "rgb8")) == T0_NS + 5 * 66_666_667
    kept = {"rgb": [], "depth": []}
    order = [("depth", 1)] + [(k, i) for i in range(2, 12) for k in (("rgb", "depth") if i % 2 else ("depth", "rgb"))]
    counts = {"rgb": 0, "depth": 0}
    for kind, i in order:  # depth's frame 1 first, colour from frame 2 on, in alternating order
        s, enc = (rgb, "rgb8") if kind == "rgb" else (depth, "16UC1")
        if s.keeps(counts[kind], cdr(i, enc)):
            kept[kind].append(i)
        counts[kind] += 1
    assert kept["depth"] == [1, 4, 7, 10] and kept["rgb"] == [4, 7, 10]


def test_the_deploy_configs_pair_up_and_the_edge_maps_from_the_republished_camera():
    """configs/deploy: what the robot sends is what the edge reads back, and the edge's mapping node asks for
    the republished /edge/... camera only (never the raw topics, which would cross the link)."""
    from mapg_robot.calibration import load_calibration
    from mapg_robot.config.app import load_config
    from mapg_robot.mapping.pipeline import Mapper
    from mapg_robot.nodes.compress_node import edge_streams, robot_streams
    from mapg_robot.nodes.mapping_topics import input_topics
    from tests.conftest import REPO

    robot = load_config(REPO / "configs" / "deploy" / "robot.yaml", environ={})
    edge = load_config(REPO / "configs" / "deploy" / "edge.yaml", environ={})
    sent = [(s.target, s.out_type) for s in robot_streams(robot)]
    read = [(s.source, s.in_type) for s in edge_streams(edge)]
    assert sent == read and len(sent) == 2
    assert {s.every for s in robot_streams(robot)} == {3}
    wanted = input_topics(edge, Mapper(edge, load_calibration(edge.robot.id)))
    out = {s.target for s in edge_streams(edge)}
    cams = {t for t, m in wanted.items() if m == "sensor_msgs/msg/Image"}
    assert cams == out == {"/edge/zed/zed_node/rgb/image_rect_color", "/edge/zed/zed_node/depth/depth_registered"}
    assert not set(wanted) & (set(robot.compress.colour_topics) | set(robot.compress.depth_topics))
