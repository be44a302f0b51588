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
