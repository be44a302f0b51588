"""The lease every session of the bus announces (bus.lease_ms, 2 s) and the router process's receive threads.

A client's lease is what its router waits before giving up a client it no longer hears (a console across a
Wi-Fi link in an outage): with Zenoh's 10 s the router still held the console's dead session when the link came
back and the console's return waited (1.4-4.8 s after the link; tests/test_deploy_netns_link.py measures it
across the shaped link). `mapg bus router` runs 8 Zenoh receive threads (bus/router.py LinkTiming.rx_threads):
closing a session that died with data unsent holds one thread in close() for seconds.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
import zenoh

from mapg_robot.bus import Bus
from mapg_robot.bus.router import Router
from mapg_robot.bus.zconfig import zenoh_settings
from mapg_robot.config.bus import LEASE_MS, BusConfig
from tests.conftest import REPO, free_port

CLIENT = ("import sys, time\nfrom mapg_robot.bus import Bus\nfrom mapg_robot.config.app import load_config\n"
          "b = Bus(load_config(None).bus)\nprint('up', flush=True)\ntime.sleep(120)\n")


def test_every_session_announces_the_bus_lease():
    settings = dict(zenoh_settings(BusConfig(mode="client", connect=["tcp/127.0.0.1:7447"])))
    assert settings["transport/link/tx/lease"] == LEASE_MS == 2000 and settings["transport/link/tx/keep_alive"] == 4
    assert dict(zenoh_settings(BusConfig(lease_ms=10000)))["transport/link/tx/lease"] == 10000
    with pytest.raises(ValueError, match="less than 100 ms apart"):
        BusConfig(lease_ms=500, keep_alive=10)
    with pytest.raises(ValueError):
        BusConfig(lease_ms=100)

    def doc(**env: str) -> dict:  # the file a ROS node (ZENOH_SESSION_CONFIG_URI) or rmw_zenohd is given
        p = subprocess.run([sys.executable, "-m", "mapg_robot", "bus", "zenoh-config"], cwd=REPO, capture_output=True,
                           text=True, timeout=60, env=dict(os.environ, **env))
        assert p.returncode == 0, p
        return json.loads(p.stdout)["transport"]["link"]["tx"]

    assert doc(MAPG_BUS__MODE="peer")["lease"] == 2000
    assert doc(MAPG_BUS__MODE="peer", MAPG_BUS__LEASE_MS="10000")["lease"] == 10000


def _frozen_client_lost_after(env: dict[str, str], give_up_s: float) -> float | None:
    """Seconds from freezing (SIGSTOP) a client process (its sockets stay open, the kernel acknowledges what it is
    sent: only its lease ends the session) until its router closes the session, or None within `give_up_s`."""
    ep = f"tcp/127.0.0.1:{free_port()}"
    events: list[tuple[float, bool]] = []
    cond = threading.Condition()

    def on_event(ev: zenoh.TransportEvent) -> None:
        if str(ev.transport.whatami).split(".")[-1].lower() == "client":
            with cond:
                events.append((time.monotonic(), ev.kind == zenoh.SampleKind.PUT))
                cond.notify_all()

    with Router(BusConfig(domain_id=47), listen=[ep]) as r:
        listener = r.session.info.declare_transport_events_listener(on_event, history=False)
        client = subprocess.Popen([sys.executable, "-c", CLIENT], cwd=REPO, stdout=subprocess.PIPE, text=True,
                                  env=dict(os.environ, MAPG_BUS__MODE="client", MAPG_BUS__CONNECT=json.dumps([ep]),
                                           MAPG_BUS__DOMAIN_ID="47", MAPG_BUS__LISTEN="[]", **env))
        try:
            assert client.stdout.readline().strip() == "up"
            with cond:
                assert cond.wait_for(lambda: any(up for _t, up in events), 30.0), events
            client.send_signal(signal.SIGSTOP)
            t0 = time.monotonic()
            with cond:
                cond.wait_for(lambda: any(not up for _t, up in events), give_up_s)
            lost = next((t for t, up in events if not up), None)
        finally:
            client.send_signal(signal.SIGCONT)
            client.kill()
            client.wait(30)
            listener.undeclare()
    return None if lost is None else lost - t0


def test_a_router_gives_up_a_silent_client_after_the_bus_lease_not_after_zenohs():
    lost = _frozen_client_lost_after({}, give_up_s=20.0)
    print(f"bus lease: the client's session closed {lost} s after it went silent")
    assert lost is not None and 0.5 <= lost < 6.0, lost
    kept = _frozen_client_lost_after({"MAPG_BUS__LEASE_MS": "10000"}, give_up_s=6.0)
    assert kept is None, kept  # Zenoh's 10 s: the router still held the session


def _rx_threads(extra: list[str], env: dict[str, str]) -> int:
    """Zenoh receive threads (rx-N) in a `mapg bus router` process once a client has a session with it."""
    ep = f"tcp/127.0.0.1:{free_port()}"
    base = {k: v for k, v in os.environ.items() if k != "ZENOH_RUNTIME"}  # only the case's own setting
    p = subprocess.Popen([sys.executable, "-m", "mapg_robot", "bus", "router", "--listen", ep, *extra], cwd=REPO,
                         stdout=subprocess.PIPE, text=True, env={**base, **env})

    def count() -> int:
        return sum((t / "comm").read_text().startswith("rx-") for t in Path(f"/proc/{p.pid}/task").iterdir())

    try:
        assert "listening on" in p.stdout.readline()
        with Bus(BusConfig(mode="client", connect=[ep], domain_id=48)):  # the rx runtime starts with a transport
            seen, end = [0], time.monotonic() + 30.0
            while time.monotonic() < end and (seen[-1] == 0 or len(set(seen[-4:])) > 1 or len(seen) < 4):
                time.sleep(0.05)  # until the runtime's workers are all there: the same count 4 times running
                seen.append(count())
            return seen[-1]
    finally:
        p.send_signal(signal.SIGINT)
        p.wait(30)


@pytest.mark.skipif(not Path("/proc/self/task").is_dir(), reason="needs /proc to count a process's threads")
def test_the_router_process_runs_its_receive_threads():
    assert _rx_threads([], {}) == 8
    assert _rx_threads(["--rx-threads", "3"], {}) == 3
    assert _rx_threads([], {"ZENOH_RUNTIME": "(rx: (worker_threads: 4))"}) == 4  # the caller's setting wins
