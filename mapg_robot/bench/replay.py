"""Replay throughput: a log at --max over loopback Zenoh into a second session."""

from __future__ import annotations

import socket
import time
from pathlib import Path

from mapg_robot.config.bus import BusConfig
from mapg_robot.logio.info import summarize
from mapg_robot.logio.replay import replay
from mapg_robot.monitor import BusMonitor


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def bench_replay(log: str | Path, drain_timeout_s: float = 5.0) -> dict:
    """Replay `log` as fast as possible; count what a separate session received."""
    from mapg_robot.bus.session import Bus

    summary = summarize(log)
    endpoint = f"tcp/127.0.0.1:{_free_port()}"
    rx_cfg = BusConfig(listen=[endpoint], multicast_scouting=False, domain_id=30, node_name="bench_rx")
    tx_cfg = BusConfig(connect=[endpoint], multicast_scouting=False, domain_id=30, node_name="bench_tx")
    mon = BusMonitor(decode=False)
    with Bus(rx_cfg) as rx, Bus(tx_cfg) as tx:
        mon.attach(rx)
        time.sleep(0.5)  # let the two sessions finish connecting before timing starts
        stats = replay(log, tx, rate=None, clock_hz=None)
        deadline = time.monotonic() + drain_timeout_s
        while mon.total < stats.messages and time.monotonic() < deadline:
            time.sleep(0.01)
    return {
        "log": str(log),
        "log_size_mb": summary.size_bytes / 1e6,
        "log_duration_s": summary.duration_s,
        "messages": stats.messages,
        "mb": stats.bytes / 1e6,
        "wall_s": stats.wall_s,
        "messages_per_s": stats.messages_per_s,
        "mb_per_s": stats.mb_per_s,
        "received": mon.total,
    }
