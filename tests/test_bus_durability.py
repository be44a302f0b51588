"""Integration: transient_local (publisher cache + history on join) and rmw_zenoh gids, on loopback.

Every wait is on an event (a message, a token) with a generous bound, never a sleep.
"""

from __future__ import annotations

import zenoh
import zenoh.ext as zext

from mapg_robot.bus import Bus, parse_liveliness_key
from mapg_robot.bus.keys import DURABILITY_TRANSIENT_LOCAL, LATCHED_QOS, QosProfile, entity_gid
from mapg_robot.config.bus import BusConfig
from mapg_robot.msgs.typestore import msg_class
from tests.test_bus_loopback import DOMAIN, Inbox, wait_until

String = msg_class("std_msgs/msg/String")


def _bus(name: str, **kw) -> Bus:
    return Bus(BusConfig(multicast_scouting=False, domain_id=DOMAIN, node_name=name, **kw))


def _tokens(bus: Bus) -> set[str]:
    return {str(r.ok.key_expr) for r in bus.session.liveliness().get("@ros2_lv/30/**", timeout=5.0) if r.ok is not None}


def test_late_subscriber_gets_the_cached_sample_with_its_attachment(loopback_endpoint):
    endpoint = loopback_endpoint
    with _bus("talker", listen=[endpoint]) as a:
        pub = a.publisher("/latched", "std_msgs/msg/String", LATCHED_QOS)
        for i in range(3):
            pub.publish(String(data=f"v{i}"), stamp_ns=100 + i)
        assert parse_liveliness_key(pub.liveliness_key).qos == ":1:,1:,:,:,,"  # transient_local, depth 1
        with _bus("late", connect=[endpoint]) as b:
            inbox = Inbox()
            sub = b.subscribe("/latched", "std_msgs/msg/String", inbox, LATCHED_QOS)
            msg, info = inbox.wait(1)[0]
            assert msg.data == "v2" and info.attachment.sequence_number == 3
            assert info.attachment.source_timestamp_ns == 102 and info.attachment.source_gid == pub.gid
            assert parse_liveliness_key(sub.liveliness_key).qos == ":1:,1:,:,:,,"
            pub.publish(String(data="live"))
            assert [m.data for m, _ in inbox.wait(2)] == ["v2", "live"]


def test_a_volatile_publisher_serves_no_history(loopback_endpoint):
    endpoint = loopback_endpoint
    with _bus("talker", listen=[endpoint]) as a, _bus("late", connect=[endpoint]) as b:
        pub = a.publisher("/plain", "std_msgs/msg/String")
        marker_pub = a.publisher("/marker", "std_msgs/msg/String")
        markers = Inbox()
        b.subscribe("/marker", "std_msgs/msg/String", markers)
        assert marker_pub.wait_for_subscribers()
        pub.publish(String(data="gone"))
        # "gone" may still be on its way to b (a loaded box): the marker behind it on the same link and
        # priority arrives after it, so once b has the marker, "gone" has come and found no subscriber
        marker_pub.publish(String(data="after gone"))
        assert [m.data for m, _ in markers.wait(1)] == ["after gone"]
        inbox = Inbox()
        b.subscribe("/plain", "std_msgs/msg/String", inbox, LATCHED_QOS)
        assert pub.wait_for_subscribers()
        pub.publish(String(data="now"))
        assert [m.data for m, _ in inbox.wait(1)] == ["now"]


def test_configured_topics_are_latched_whoever_declares_them(loopback_endpoint):
    endpoint = loopback_endpoint
    """/tf_static and /map are transient_local by bus config, even when declared with the default QoS."""
    with _bus("talker", listen=[endpoint]) as a:
        tf_pub = a.publisher("/tf_static", "tf2_msgs/msg/TFMessage")
        other = a.publisher("/tf", "tf2_msgs/msg/TFMessage")
        assert tf_pub.qos.durability == DURABILITY_TRANSIENT_LOCAL and tf_pub.qos.depth == 1
        assert not other.qos.transient_local
        tf_pub.publish(msg_class("tf2_msgs/msg/TFMessage")(transforms=[]))
        with _bus("late", connect=[endpoint]) as b:
            inbox = Inbox()
            sub = b.subscribe("/tf_static", "tf2_msgs/msg/TFMessage", inbox)  # default QoS, upgraded
            assert sub.qos.transient_local
            assert inbox.wait(1)[0][1].attachment.source_gid == tf_pub.gid


def test_the_cache_serves_depth_samples_to_a_subscriber_declared_as_rmw_zenoh_does(loopback_endpoint):
    endpoint = loopback_endpoint
    """Reliable + transient_local: the cache answers queries of a zenoh-ext subscriber as rmw_zenoh's does."""
    qos = QosProfile(durability=DURABILITY_TRANSIENT_LOCAL, depth=5)
    with _bus("talker", listen=[endpoint]) as a:
        pub = a.publisher("/five", "std_msgs/msg/String", qos)
        for i in range(7):
            pub.publish(String(data=f"m{i}"))
        conf = zenoh.Config()
        conf.insert_json5("connect/endpoints", f'["{endpoint}"]')
        conf.insert_json5("scouting/multicast/enabled", "false")
        got = Inbox()
        with zenoh.open(conf) as s:
            sub = zext.declare_advanced_subscriber(  # what rmw_zenoh's SubscriptionData::init declares
                s, pub.key, lambda smp: got(smp.attachment.to_bytes()),
                history=zext.HistoryConfig(detect_late_publishers=True, max_samples=5),
                recovery=zext.RecoveryConfig(periodic_queries=None, heartbeat=True), subscriber_detection=True)
            seqs = [int.from_bytes(att[:8], "little") for att in got.wait(5)]
            sub.undeclare()
        assert seqs == [3, 4, 5, 6, 7]


def test_gids_are_rmw_zenoh_hashes_of_the_tokens_in_the_graph(loopback_endpoint):
    endpoint = loopback_endpoint
    with _bus("talker", listen=[endpoint]) as a, _bus("listener", connect=[endpoint]) as b:
        pub = a.publisher("/chatter", "std_msgs/msg/String")
        inbox = Inbox()
        sub = b.subscribe("/chatter", "std_msgs/msg/String", inbox)
        assert pub.gid == entity_gid(pub.liveliness_key) and sub.gid == entity_gid(sub.liveliness_key)
        assert wait_until(lambda: pub.liveliness_key in _tokens(b))
        assert pub.wait_for_subscribers()
        pub.publish(String(data="x"))
        gid = inbox.wait(1)[0][1].attachment.source_gid
        graph = {entity_gid(k): k for k in _tokens(b) if "/MP/" in k}
        assert graph[gid] == pub.liveliness_key
        again = a.publisher("/chatter", "std_msgs/msg/String")  # another entity id: another gid
        assert again.gid != pub.gid
