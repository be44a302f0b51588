"""Per-robot namespaces (bus/namespace.py): names, config, and the keys real loopback sessions use."""

from __future__ import annotations

import threading

import pytest

from mapg_robot.bus import Bus
from mapg_robot.bus.namespace import namespace_of_raw_key, normalize_namespace, raw_key, resolve_topic, topic_pattern
from mapg_robot.config.app import load_config
from mapg_robot.errors import ConfigError, MapgError
from mapg_robot.msgs.nav import string_msg
from tests.conftest import REPO, free_port, loopback_bus_config, wait_for

STRING = "std_msgs/msg/String"


def test_config_names_move_under_the_namespace_absolute_ones_too():
    assert resolve_topic("/scan_left", "/robot1") == "/robot1/scan_left"
    assert resolve_topic("scan_left", "/robot1") == "/robot1/scan_left"  # what ROS's __ns does to a relative name
    assert resolve_topic("/robot1/scan_left", "/robot1") == "/robot1/scan_left"  # already under it
    assert resolve_topic("/robot10/x", "/robot1") == "/robot1/robot10/x"  # a prefix of the name is not the namespace
    assert resolve_topic("/clock", "/robot1", ["/clock"]) == "/clock"  # global: ROS's absolute-name rule
    assert resolve_topic("/mapg/stop", "/site/robot2") == "/site/robot2/mapg/stop"
    for ns in ("/", "", "//"):  # no namespace: every name exactly as before
        assert resolve_topic("/scan_left", ns) == "/scan_left" and raw_key("mapg/command", ns) == "mapg/command"
        assert topic_pattern("mapg/*/status/**", ns) == "mapg/*/status/**"


def test_raw_keys_carry_the_namespace_in_one_mangled_chunk():
    assert raw_key("mapg/command", "/robot1") == "mapg/%robot1/command"
    assert raw_key("mapg/sim/scene_graph", "/site/r2") == "mapg/%site%r2/sim/scene_graph"
    assert raw_key("mapg/%robot1/command", "/robot1") == "mapg/%robot1/command"
    assert namespace_of_raw_key("mapg/%site%r2/sim/status") == "/site/r2"
    assert namespace_of_raw_key("mapg/sim/status") == "/"
    assert topic_pattern("mapg/*/status/**", "/robot1") == "robot1/mapg/*/status/**"
    with pytest.raises(MapgError, match="raw key"):
        raw_key("30/cmd_vel", "/robot1")


@pytest.mark.parametrize("bad", ["/1robot", "/robot-1", "/a b", "/mapg", "/robot*"])
def test_a_bad_namespace_is_one_sentence(bad):
    with pytest.raises(MapgError, match="namespace") as err:
        normalize_namespace(bad)
    assert "\n" not in str(err.value)
    with pytest.raises(ConfigError, match="namespace"):
        load_config(environ={"MAPG_ROBOT__NAMESPACE": bad})


def test_robot_namespace_sets_the_bus_namespace_from_config_and_env():
    cfg = load_config(REPO / "configs" / "loopback.yaml", environ={"MAPG_ROBOT__NAMESPACE": "robot1/"})
    assert (cfg.robot.namespace, cfg.bus.namespace) == ("/robot1", "/robot1")
    assert load_config(environ={"MAPG_BUS__NAMESPACE": "/r2"}).robot.namespace == "/r2"
    plain = load_config(REPO / "configs" / "loopback.yaml", environ={})
    assert (plain.robot.namespace, plain.bus.namespace) == ("/", "/")
    with pytest.raises(ConfigError, match="differ"):
        load_config(environ={"MAPG_ROBOT__NAMESPACE": "/r1", "MAPG_BUS__NAMESPACE": "/r2"})


class Keys:
    def __init__(self) -> None:
        self.keys: list[str] = []
        self._lock = threading.Lock()

    def __call__(self, sample) -> None:
        with self._lock:
            self.keys.append(str(sample.key_expr))

    def snapshot(self) -> list[str]:
        with self._lock:
            return list(self.keys)


def test_namespaced_sessions_use_rmw_zenoh_keys_and_stay_apart():
    ep = f"tcp/127.0.0.1:{free_port()}"
    hub_cfg = loopback_bus_config(ep, "hub", True, 30)
    r1_cfg = loopback_bus_config(ep, "r1", False, 30).model_copy(update={"namespace": "/robot1"})
    with Bus(hub_cfg) as hub, Bus(r1_cfg) as r1:
        r2 = hub.in_namespace("/robot2")  # a view: the hub's session as a node of /robot2
        raw, tokens = Keys(), Keys()
        hub.session.declare_subscriber("30/**", raw)
        hub.session.liveliness().declare_subscriber("@ros2_lv/30/**", tokens, history=True)
        got: dict[str, list[str]] = {"/": [], "/robot1": [], "/robot2": []}
        hub.subscribe("/mapg/stop", STRING, lambda m, _i: got["/"].append(m.data))
        r1.subscribe("/mapg/stop", STRING, lambda m, _i: got["/robot1"].append(m.data))
        r2.subscribe("/mapg/stop", STRING, lambda m, _i: got["/robot2"].append(m.data))
        pub = r1.publisher("/mapg/stop", STRING)
        wait_for(lambda: (pub.publish(string_msg("r1")), got["/robot1"])[1], 10.0, "robot1's own stop")
        assert got["/"] == [] and got["/robot2"] == []
        assert any(k.startswith("30/robot1/mapg/stop/std_msgs::msg::dds_::String_/RIHS01_") for k in raw.snapshot())
        r2_pub = r2.publisher("mapg/stop", STRING)  # a relative name: ROS's rule, the same key
        wait_for(lambda: (r2_pub.publish(string_msg("r2")), got["/robot2"])[1], 10.0, "robot2's stop")
        assert "r2" not in got["/robot1"] and got["/"] == []
        lv = tokens.snapshot()
        assert any("/NN/%/%robot1/r1" in k for k in lv) and any("/%robot1/r1/%robot1%mapg%stop/" in k for k in lv)
        assert any("/NN/%/%robot2/hub" in k for k in lv)
        # raw channels: the queryable of one robot answers under its namespace only
        r1.queryable("mapg/command", lambda _k, _p: {"robot": 1})
        assert wait_for(lambda: _try(lambda: hub.query_json("mapg/%robot1/command", timeout_s=0.5)), 10.0,
                        "robot1's queryable") == {"robot": 1}
        with pytest.raises(MapgError, match="no reply"):
            r2.query("mapg/command", timeout_s=0.5)
        r2.close()
        assert not hub.closed and r2.closed
        with pytest.raises(MapgError, match="closed"):
            r2.publisher("/x", STRING)


def _try(fn):
    try:
        return fn()
    except MapgError:
        return None


def test_latched_topics_are_latched_under_the_namespace():
    ep = f"tcp/127.0.0.1:{free_port()}"
    cfg = loopback_bus_config(ep, "mapper", True, 31).model_copy(update={"namespace": "/robot1"})
    with Bus(cfg) as bus:
        assert bus.resolve("/map") == "/robot1/map"
        pub = bus.publisher("/map", STRING)
        assert pub.qos.transient_local  # /map of bus.transient_local_topics, wherever the robot lives
        assert bus.resolve("/clock") == "/robot1/clock"
        g = bus.config.model_copy(update={"global_topics": ["/clock"]})
    with Bus(g) as bus:
        assert bus.resolve("/clock") == "/clock" and bus.resolve("/odom") == "/robot1/odom"


def test_sensor_discovery_sees_only_its_robots_topics_named_as_in_its_config():
    from mapg_robot.mapping.autoconfig.live import _Advertised

    ep = f"tcp/127.0.0.1:{free_port()}"
    with Bus(loopback_bus_config(ep, "hub", True, 32)) as hub:
        r1 = Bus(loopback_bus_config(ep, "mapper", False, 32).model_copy(update={"namespace": "/robot1"}))
        for ns in ("/robot1", "/robot2"):
            hub.in_namespace(ns).publisher("/scan_left", "sensor_msgs/msg/LaserScan")
        hub.publisher("/odom", "nav_msgs/msg/Odometry")  # a robot without a namespace
        seen = _Advertised(r1)
        try:
            wait_for(lambda: seen.topics(), 10.0, "robot1's scan advertised")
            assert seen.topics() == {"/scan_left": "sensor_msgs/msg/LaserScan"}
        finally:
            seen.close()
            r1.close()
