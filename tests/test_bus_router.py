"""`mapg bus router` (bus/router.py): a Zenoh router from Python, on loopback.

Two clients that only connect to it talk through it (a router routes between clients); a second
router on the same port is one sentence; Ctrl-C (SIGINT) stops it cleanly with exit 0.
"""

from __future__ import annotations

import signal
import subprocess
import sys
import threading
import time

import pytest

from mapg_robot.bus import Bus
from mapg_robot.bus.router import Router
from mapg_robot.config.bus import BusConfig
from mapg_robot.errors import MapgError
from mapg_robot.msgs.nav import string_msg
from tests.conftest import REPO, free_port


def test_clients_talk_through_the_router_and_a_taken_port_is_one_sentence():
    ep = f"tcp/127.0.0.1:{free_port()}"
    with Router(BusConfig(domain_id=44), listen=[ep]) as r:
        client = BusConfig(mode="client", connect=[ep], domain_id=44)
        with Bus(client) as a, Bus(client) as b:
            got = threading.Event()
            b.subscribe("/chatter", "std_msgs/msg/String", lambda m, _i: m.data == "hi" and got.set())
            pub = a.publisher("/chatter", "std_msgs/msg/String")
            end = time.monotonic() + 15
            while not got.is_set() and time.monotonic() < end:
                pub.publish(string_msg("hi"))
                got.wait(0.05)
            assert got.is_set()
            assert len(r.transports()) >= 2
        with pytest.raises(MapgError, match="already listens on") as err:
            Router(BusConfig(), listen=[ep])
        assert "\n" not in str(err.value)
    with pytest.raises(MapgError, match="needs an endpoint to listen on"):
        Router(BusConfig())


def test_router_cli_port_in_use_and_ctrl_c():
    ep = f"tcp/127.0.0.1:{free_port()}"
    cmd = [sys.executable, "-m", "mapg_robot", "bus", "router", "--listen", ep]
    first = subprocess.Popen(cmd, cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert "listening on " + ep in first.stdout.readline()
        second = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True, timeout=120)
        assert second.returncode == 1 and second.stderr.strip().count("\n") == 0, second.stderr
        assert "already listens on" in second.stderr and "--listen" in second.stderr
        first.send_signal(signal.SIGINT)
        out, err = first.communicate(timeout=60)
        assert first.returncode == 0 and "router stopped" in out, err
    finally:
        if first.poll() is None:
            first.kill()
            first.wait()


def test_robotis_ros2_client_and_ours_talk_through_the_router(tmp_path):
    """zenohd-compatible: ROBOTIS's zenoh-ros2-sdk (a separate rmw_zenoh implementation) and our client,
    both only connected to `mapg bus router`'s session, hear each other in both directions."""
    from zenoh_ros2_sdk import ROS2Publisher, ROS2Subscriber

    from tests.ros2_sdk_support import offline_sdk, sdk_session, write_msg_dir
    from tests.test_bus_loopback import Inbox, wait_until

    offline_sdk(write_msg_dir(["std_msgs/msg/String"], tmp_path / "msgs"))
    port = free_port()
    with Router(BusConfig(domain_id=30), listen=[f"tcp/127.0.0.1:{port}"]), \
            Bus(BusConfig(mode="client", connect=[f"tcp/127.0.0.1:{port}"], domain_id=30)) as ours:
        sm = sdk_session(port)
        closers = []
        try:
            sdk_in, ours_in = Inbox(), Inbox()
            closers.append(ROS2Subscriber("/via_router", "std_msgs/msg/String", sdk_in, domain_id=30, router_port=port))
            pub = ours.publisher("/via_router", "std_msgs/msg/String")
            assert pub.wait_for_subscribers(20.0)
            pub.publish(string_msg("ours"))
            assert sdk_in.wait(1, 20.0)[0].data == "ours"
            ours.subscribe("/via_router_back", "std_msgs/msg/String", ours_in)
            sdk_pub = ROS2Publisher("/via_router_back", "std_msgs/msg/String", domain_id=30, router_port=port)
            closers.append(sdk_pub)
            assert wait_until(lambda: sdk_pub.pub.matching_status.matching, 20.0)
            for _ in range(200):  # the SDK's publisher has no settle wait: again until one arrives (bounded)
                sdk_pub.publish(data="sdk")
                if wait_until(lambda: len(ours_in.items) > 0, 0.1):
                    break
            assert ours_in.items and ours_in.items[0][0].data == "sdk"
        finally:
            for c in reversed(closers):
                c.close()
            sm.close()


def _link_log():
    """(links seen, their condition, the on_router callback that records them)."""
    seen: list = []
    changed = threading.Condition()

    def on_router(link) -> None:
        with changed:
            seen.append(link)
            changed.notify_all()

    return seen, changed, on_router


def test_a_router_reports_the_router_it_connects_to_and_loses():
    """Two routers on loopback: the one that connects sees the other come up, and go when it closes."""
    from mapg_robot.bus.router import RouterLink

    ep = f"tcp/127.0.0.1:{free_port()}"
    seen, changed, on_router = _link_log()

    def wait(n: int) -> list[RouterLink]:
        with changed:
            assert changed.wait_for(lambda: len(seen) >= n, 30.0), seen
            return list(seen)

    robot = Router(BusConfig(domain_id=45), listen=[ep])
    with Router(BusConfig(domain_id=45), listen=[f"tcp/127.0.0.1:{free_port()}"], connect=[ep],
                on_router=on_router) as edge:
        up = wait(1)[0]
        assert up.up and up.zid == robot.zid and abs(up.t - time.time()) < 30, up
        assert edge.close_note is None
        robot.close()
        down = wait(2)[1]
        assert not down.up and down.zid == robot.zid and down.t >= up.t, down
    assert robot.close_note is None  # nothing in the way: the goodbye was delivered


def _silent_router_lost_after(timing_args: list[str], edge_timing, give_up_s: float) -> float | None:
    """Seconds from freezing (SIGSTOP) a `mapg bus router` with `timing_args` until the router connected to it
    (in this process, `edge_timing`) closes their transport for silence, or None within `give_up_s`. A frozen
    process's sockets stay open and the kernel acknowledges what it is sent: only the lease ends the transport."""
    ep = f"tcp/127.0.0.1:{free_port()}"
    cmd = [sys.executable, "-m", "mapg_robot", "bus", "router", "--listen", ep, *timing_args]
    robot = subprocess.Popen(cmd, cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    seen, changed, on_router = _link_log()
    try:
        assert "listening on" in robot.stdout.readline()
        with Router(BusConfig(domain_id=46), listen=[f"tcp/127.0.0.1:{free_port()}"], connect=[ep],
                    on_router=on_router, timing=edge_timing):
            with changed:
                assert changed.wait_for(lambda: any(s.up for s in seen), 30.0), seen
            robot.send_signal(signal.SIGSTOP)
            t0 = time.time()
            with changed:
                changed.wait_for(lambda: any(not s.up for s in seen), give_up_s)
            lost = next((s.t for s in seen if not s.up), None)
            robot.send_signal(signal.SIGCONT)
    finally:
        robot.send_signal(signal.SIGCONT)
        robot.send_signal(signal.SIGINT)
        robot.wait(30)
    return None if lost is None else lost - t0


def test_a_silent_router_is_given_up_after_the_short_lease_and_not_after_zenohs():
    """LinkTiming's lease (2 s by default, Zenoh's 10 s in ZENOH_DEFAULTS) is what ends a transport to a router
    that went silent (a Wi-Fi outage): the default gives it up within a few seconds, Zenoh's own not then."""
    from mapg_robot.bus.router import ZENOH_DEFAULTS, LinkTiming

    lost = _silent_router_lost_after([], LinkTiming(), give_up_s=20.0)
    print(f"default lease: lost {lost} s after the other router went silent")
    assert lost is not None and 0.5 <= lost < 6.0, lost
    kept = _silent_router_lost_after(["--lease-ms", str(ZENOH_DEFAULTS.lease_ms)], ZENOH_DEFAULTS, give_up_s=6.0)
    assert kept is None, kept  # with Zenoh's 10 s lease the transport was still there


def test_router_link_timing_is_checked_in_one_sentence():
    from mapg_robot.bus.router import LinkTiming

    settings = dict(LinkTiming().settings())
    assert settings["transport/link/tx/lease"] == 2000
    assert settings["transport/link/tx/queue/congestion_control/block/wait_before_close"] == 1_000_000  # us
    for bad in (dict(lease_ms=100), dict(lease_ms=1000, keep_alive=20), dict(retry_init_ms=5000),
                dict(retry_factor=0.5), dict(block_close_ms=10)):
        with pytest.raises(MapgError) as err:
            LinkTiming(**bad)
        assert "\n" not in str(err.value)
    p = subprocess.run([sys.executable, "-m", "mapg_robot", "bus", "router", "--listen",
                        f"tcp/127.0.0.1:{free_port()}", "--lease-ms", "100"], cwd=REPO, capture_output=True,
                       text=True, timeout=60)
    assert p.returncode != 0 and "too short" in (p.stderr + p.stdout) and "Traceback" not in p.stderr, p


def test_zenoh_config_of_a_router_carries_the_link_timing():
    """`mapg bus zenoh-config` with bus.mode router (the rmw_zenohd file) has the lease `mapg bus router` uses."""
    import json
    import os

    def doc(mode: str) -> dict:
        p = subprocess.run([sys.executable, "-m", "mapg_robot", "bus", "zenoh-config"], cwd=REPO, capture_output=True,
                           text=True, timeout=60, env=dict(os.environ, MAPG_BUS__MODE=mode,
                                                           MAPG_BUS__LISTEN='["tcp/0.0.0.0:7447"]'))
        assert p.returncode == 0, p
        return json.loads(p.stdout)

    router = doc("router")
    assert router["transport"]["link"]["tx"]["lease"] == 2000, router
    assert router["connect"]["retry"]["period_init_ms"] == 1000, router
    assert "retry" not in doc("peer").get("connect", {})  # the router's own timing; the lease is every session's
