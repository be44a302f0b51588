"""Shared fixtures: loopback Zenoh endpoints, small MCAP logs written with the real writer."""

from __future__ import annotations

import socket
import time
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
T0_NS = 1_700_000_000_000_000_000


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def wait_until(pred, timeout_s: float, step_s: float = 0.02) -> bool:
    """Whether `pred()` holds by the deadline (polled every `step_s`: a condition, not a fixed wait)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if pred():
            return True
        time.sleep(step_s)
    return bool(pred())


def wait_for(pred, timeout_s: float, what: str, step_s: float = 0.02):
    """`pred()`'s first truthy value, polled until the deadline; AssertionError naming `what` after it."""
    deadline = time.monotonic() + timeout_s
    while not (got := pred()):
        assert time.monotonic() < deadline, f"timed out after {timeout_s:g} s waiting for {what}"
        time.sleep(step_s)
    return got


def loopback_bus_config(endpoint: str, name: str, listen: bool, domain_id: int):
    """BusConfig of a test session on `endpoint`: listening on it (the hub) or connecting to it."""
    from mapg_robot.config.bus import BusConfig

    return BusConfig(listen=[endpoint] if listen else [], connect=[] if listen else [endpoint],
                     multicast_scouting=False, domain_id=domain_id, node_name=name)


def self_signed(tmp: Path) -> tuple[Path, Path]:
    """(cert, key) PEM files of a one-day self-signed certificate for 127.0.0.1 (openssl)."""
    import subprocess

    cert, key = tmp / "cert.pem", tmp / "key.pem"
    subprocess.run(["openssl", "req", "-x509", "-newkey", "rsa:2048", "-nodes", "-days", "1", "-subj",
                    "/CN=127.0.0.1", "-keyout", str(key), "-out", str(cert)], check=True, capture_output=True)
    return cert, key


def page_up(url: str) -> bool:
    """True when `url` answers 200 now (a served console page)."""
    import urllib.request

    try:
        with urllib.request.urlopen(url, timeout=1) as r:
            return r.status == 200
    except OSError:
        return False


@pytest.fixture
def loopback_endpoint() -> str:
    return f"tcp/127.0.0.1:{free_port()}"


def write_small_log(path: Path, n: int = 200, chunk_size: int = 4096) -> list[tuple[str, int]]:
    """A log with interleaved String, Twist and Odometry topics; returns (topic, stamp) in order."""
    import numpy as np

    from mapg_robot.logio.writer import McapLogWriter
    from mapg_robot.msgs.geometry import se2_matrix
    from mapg_robot.msgs.nav import odometry_msg, string_msg, twist_msg

    order = []
    with McapLogWriter(path, chunk_size=chunk_size) as w:
        for i in range(n):
            t = T0_NS + i * 10_000_000  # 100 Hz
            if i % 3 == 0:
                w.write("/chatter", "std_msgs/msg/String", string_msg(f"msg {i}"), t)
                order.append(("/chatter", t))
            elif i % 3 == 1:
                w.write("/cmd_vel", "geometry_msgs/msg/Twist", twist_msg(0.01 * i, 0.0, -0.01 * i), t)
                order.append(("/cmd_vel", t))
            else:
                T = se2_matrix(0.01 * i, 0.0, 0.001 * i)
                w.write("/odom", "nav_msgs/msg/Odometry", odometry_msg(T, np.array([1.0, 0.0, 0.1]), t), t)
                order.append(("/odom", t))
    return order


@pytest.fixture
def small_log(tmp_path: Path) -> tuple[Path, list[tuple[str, int]]]:
    path = tmp_path / "small.mcap"
    order = write_small_log(path)
    return path, order
