"""Is the robot side reachable right now, and how far is its clock from ours (issue 17; docs/decisions.md).

    link = RobotLink(bus, cfg)             # pings the grounding node's command_key every console.link_ping_s
    link.reachable(wait_s=1.0)             # answered within console.link_fresh_s, else one ping now
    link.stamp()                           # {"sent_s": ..., "clock_offset_s": ...} for a command's payload
    link.close()

A ping is `{"schema": "mapg-ping/1"}` on the command queryable; the grounding node answers it in its
Zenoh callback with its wall clock (nodes/command_age.pong), through the same router and link the
command would take. Zenoh's liveliness tokens show an outage only once the session lease has run out
(`bus.lease_ms`, 2 s); a ping that goes unanswered shows it sooner.

Clock offset: for each answered ping, offset = node clock - (our clock at send + at receipt) / 2,
wrong by at most half the round trip; the estimate is the offset of the fastest of the recent pings
(NTP's minimum filter: a ping delayed on the way in or out only widens its own error bound). A
command carries our send time and this offset, and the grounding node judges its age on its own
clock (nodes/command_age.py), so the hosts' clocks need not agree.
"""

from __future__ import annotations

import json
import logging
import threading
import time
from collections import deque
from collections.abc import Callable
from typing import Any

from mapg_robot.nodes.command_age import PING_SCHEMA, PONG_SCHEMA

log = logging.getLogger(__name__)
PING = json.dumps({"schema": PING_SCHEMA}).encode()
WINDOW = 32  # pings the offset estimate looks back over


class RobotLink:
    """See the module docstring. `clock`: this host's wall clock in seconds (time.time)."""

    def __init__(self, bus: Any, cfg: Any, clock: Callable[[], float] = time.time):
        self.bus, self.key, self.clock = bus, bus.raw_key(cfg.grounding_node.command_key), clock
        c = cfg.console
        self.period_s, self.fresh_s = c.link_ping_s, c.link_fresh_s
        self._lock = threading.Lock()
        self._samples: deque[tuple[float, float]] = deque(maxlen=WINDOW)  # (round trip s, offset s)
        self._last_ok: float | None = None  # monotonic time of the newest answer
        self.pings = self.answers = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="console-link", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.is_set() and not getattr(self.bus, "closed", False):
            self.ping(max(self.fresh_s, self.period_s))
            self._stop.wait(self.period_s)

    def ping(self, timeout_s: float) -> bool:
        """One ping, waiting up to `timeout_s`; True when the grounding node answered."""
        t0, w0 = time.monotonic(), self.clock()
        with self._lock:
            self.pings += 1
        try:
            replies = list(self.bus.session.get(self.key, payload=PING, timeout=timeout_s))
        except Exception as exc:  # the session is closing
            log.debug("link ping failed: %s", exc)
            return False
        t1, w1 = time.monotonic(), self.clock()
        for r in replies:
            try:
                doc = json.loads(r.ok.payload.to_bytes()) if r.ok is not None else {}
            except ValueError:
                continue
            if doc.get("schema") == PONG_SCHEMA and isinstance(doc.get("now_s"), (int, float)):
                with self._lock:
                    self.answers += 1
                    self._samples.append((t1 - t0, float(doc["now_s"]) - 0.5 * (w0 + w1)))
                    self._last_ok = t1 if self._last_ok is None else max(self._last_ok, t1)
                return True
        return False

    def last_answer_age_s(self) -> float | None:
        """Seconds since the grounding node last answered a ping (None: never)."""
        with self._lock:
            return None if self._last_ok is None else time.monotonic() - self._last_ok

    def reachable(self, wait_s: float) -> bool:
        """Answered within `link_fresh_s`; else one ping now, waiting up to `wait_s`."""
        age = self.last_answer_age_s()
        return (age is not None and age <= self.fresh_s) or self.ping(wait_s)

    def offset(self) -> tuple[float, float] | None:
        """(offset s = node clock - ours, its error bound s = half the round trip) of the fastest recent ping."""
        with self._lock:
            if not self._samples:
                return None
            rtt, off = min(self._samples)
        return off, 0.5 * rtt

    def stamp(self) -> dict[str, Any]:
        """The age fields of a command sent now (nodes/commands.parse_stamp)."""
        est = self.offset()
        return {"sent_s": self.clock(), "clock_offset_s": None if est is None else round(est[0], 6)}

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=max(2.0, self.fresh_s + self.period_s + 1.0))
