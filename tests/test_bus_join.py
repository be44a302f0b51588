"""One machine, one hub (issue 15 item 1): processes given the same loopback `listen` endpoint (the README's
live recipe: sim, run and console all with configs/loopback.yaml) join the first one instead of failing with
'address in use'; joiners reach each other (and keep doing so when the hub goes); a port held by something
that is not Zenoh, and joining switched off, are one sentence each."""

from __future__ import annotations

import socket
import subprocess
import sys
import threading

import pytest

from mapg_robot.bus.session import Bus
from mapg_robot.config.bus import BusConfig
from mapg_robot.errors import MapgError
from mapg_robot.msgs.nav import string_msg
from tests.conftest import REPO, free_port


def _cfg(port: int, name: str, **kw) -> BusConfig:
    return BusConfig(listen=[f"tcp/127.0.0.1:{port}"], multicast_scouting=False, domain_id=41, node_name=name, **kw)


def _delivers(pub_bus: Bus, sub_bus: Bus, topic: str) -> bool:
    got = threading.Event()
    sub_bus.subscribe(topic, "std_msgs/msg/String", lambda _m, _i: got.set())
    pub = pub_bus.publisher(topic, "std_msgs/msg/String")
    if not pub.wait_for_subscribers(10.0):
        return False
    pub.publish(string_msg("hi"))
    return got.wait(10.0)


def test_processes_on_a_taken_loopback_port_join_it_and_reach_each_other():
    port = free_port()
    hub = Bus(_cfg(port, "hub"))
    a, b = Bus(_cfg(port, "a")), Bus(_cfg(port, "b"))
    try:
        assert a.config.connect == [f"tcp/127.0.0.1:{port}"] and a.config.listen == ["tcp/127.0.0.1:0"]
        assert _delivers(hub, a, "/from_hub") and _delivers(a, b, "/a_to_b") and _delivers(b, hub, "/b_to_hub")
        hub.close()  # the joiners are connected to each other directly (the hub's gossip told them)
        assert _delivers(a, b, "/after_the_hub")
    finally:
        for bus in (a, b, hub):
            bus.close()


def test_a_joining_process_in_another_python_reaches_the_hub():
    port = free_port()
    with Bus(_cfg(port, "hub")) as hub:
        got = threading.Event()
        hub.subscribe("/from_child", "std_msgs/msg/String", lambda _m, _i: got.set())
        code = ("import sys; from mapg_robot.bus.session import Bus; from mapg_robot.config.bus import BusConfig; "
                "from mapg_robot.msgs.nav import string_msg\n"
                f"b = Bus(BusConfig(listen=['tcp/127.0.0.1:{port}'], domain_id=41, node_name='child'))\n"
                "p = b.publisher('/from_child', 'std_msgs/msg/String')\n"
                "assert p.wait_for_subscribers(20.0)\n"
                "p.publish(string_msg('hi')); sys.stdin.read(); b.close()\n")
        child = subprocess.Popen([sys.executable, "-c", code], cwd=REPO, stdin=subprocess.PIPE, text=True)
        try:
            assert got.wait(30.0)
        finally:
            child.communicate("", timeout=30)
        assert child.returncode == 0


def test_a_port_held_by_something_else_and_joining_off_are_one_sentence():
    srv = socket.socket()
    srv.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    srv.bind(("127.0.0.1", 0))
    srv.listen()
    port = srv.getsockname()[1]
    try:
        with pytest.raises(MapgError, match=f"listens on tcp/127.0.0.1:{port} but does not answer as a Zenoh peer"):
            Bus(_cfg(port, "x"))
        with pytest.raises(MapgError) as e:
            Bus(_cfg(port, "y", join_taken_loopback=False))
        msg = str(e.value)
        assert f"another process already listens on tcp/127.0.0.1:{port} (address in use)" in msg
        assert "MAPG_BUS__LISTEN" in msg and ".rs:" not in msg and "\n" not in msg
    finally:
        srv.close()
