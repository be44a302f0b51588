"""Threads of a bus node: a bounded hand-off queue for Zenoh callbacks and periodic timers.

Zenoh runs subscriber callbacks on its own threads; a slow callback stalls the session (and,
with reliable keep-all publishers, the sender). So callbacks only `put` raw samples into a
`WorkQueue`, and one worker thread of the node decodes and processes them in arrival order.
"""

from __future__ import annotations

import logging
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

log = logging.getLogger(__name__)


@dataclass
class QueueStats:
    """Counters of a WorkQueue (read them under no lock: single ints are atomic enough for status)."""

    pushed: int = 0
    popped: int = 0
    dropped: int = 0
    max_depth: int = 0
    dropped_per_key: dict[str, int] = field(default_factory=dict)


class WorkQueue:
    """FIFO from callbacks (any thread) to one consumer; `put` never blocks.

    Bounded by item count and payload bytes: when either bound is exceeded the OLDEST items are
    dropped and counted (ROS keep-last semantics: fresh sensor data wins). `get` returns the
    item and how long it waited (s), the node's lag behind the data.
    """

    def __init__(self, max_items: int, max_bytes: int | None = None):
        if max_items < 1:
            raise ValueError("a WorkQueue needs room for at least one item")
        self.max_items = int(max_items)
        self.max_bytes = None if max_bytes is None else int(max_bytes)
        self.stats = QueueStats()
        self._items: deque[tuple[float, int, str, Any]] = deque()
        self._bytes = 0
        self._cond = threading.Condition()
        self.last_put_s = 0.0  # time.monotonic() of the newest put (0 = never)
        self.last_put_by_key: dict[str, float] = {}  # the same per key: which inputs still deliver
        self.waiting_by_key: dict[str, int] = {}

    def __len__(self) -> int:
        return len(self._items)

    @property
    def bytes(self) -> int:
        return self._bytes

    def put(self, item: Any, size_bytes: int = 0, key: str = "") -> None:
        """Enqueue `item` (`key` names it in the drop counts, e.g. its topic)."""
        now = time.monotonic()
        with self._cond:
            self._items.append((now, int(size_bytes), key, item))
            self._bytes += int(size_bytes)
            self.waiting_by_key[key] = self.waiting_by_key.get(key, 0) + 1
            st = self.stats
            st.pushed += 1
            while len(self._items) > self.max_items or (
                    self.max_bytes is not None and self._bytes > self.max_bytes and len(self._items) > 1):
                _, size, k, _ = self._items.popleft()
                self._bytes -= size
                self.waiting_by_key[k] -= 1
                st.dropped += 1
                st.dropped_per_key[k] = st.dropped_per_key.get(k, 0) + 1
            st.max_depth = max(st.max_depth, len(self._items))
            self.last_put_s = self.last_put_by_key[key] = now
            self._cond.notify()

    def get(self, timeout_s: float) -> tuple[Any, float] | None:
        """(item, seconds it waited), or None when nothing arrived within `timeout_s`."""
        with self._cond:
            if not self._items and not self._cond.wait_for(lambda: bool(self._items), timeout_s):
                return None
            t_put, size, key, item = self._items.popleft()
            self._bytes -= size
            self.waiting_by_key[key] -= 1
            self.stats.popped += 1
        return item, time.monotonic() - t_put

    def keys_active(self, within_s: float) -> set[str]:
        """Keys with items still waiting here or a put within the last `within_s` seconds."""
        now = time.monotonic()
        with self._cond:
            return {k for k, t in self.last_put_by_key.items() if now - t < within_s or self.waiting_by_key.get(k)}

    def oldest_age_s(self) -> float:
        """How long the oldest waiting item has waited (0 when empty)."""
        with self._cond:
            return time.monotonic() - self._items[0][0] if self._items else 0.0


class PeriodicTimer:
    """Calls `fn()` every 1/hz s on its own thread until `stop` is set.

    Ticks are on a fixed grid from the start time (no drift). A call that overruns its period
    skips the ticks it covered and counts them in `missed` (the next call is on the grid again);
    an exception in `fn` is logged and counted in `errors`, and the timer keeps running.
    """

    def __init__(self, hz: float, fn: Callable[[], Any], stop: threading.Event, name: str = "timer"):
        if not hz > 0:
            raise ValueError(f"timer '{name}' needs a positive rate, got {hz}")
        self.period_s = 1.0 / hz
        self.fn, self.name, self._stop = fn, name, stop
        self.runs = self.missed = self.errors = 0
        self.max_run_s = 0.0
        self._thread = threading.Thread(target=self._loop, name=name, daemon=True)

    def start(self) -> None:
        self._thread.start()

    def join(self, timeout_s: float | None = None) -> None:
        if self._thread.is_alive():
            self._thread.join(timeout_s)

    def _loop(self) -> None:
        due = time.monotonic()
        while not self._stop.wait(max(0.0, due - time.monotonic())):
            t0 = time.monotonic()
            try:
                self.fn()
            except Exception:  # a bug in one tick must not end the node's timer
                self.errors += 1
                log.exception("timer %s raised", self.name)
            t1 = time.monotonic()
            self.runs += 1
            self.max_run_s = max(self.max_run_s, t1 - t0)
            due += self.period_s
            if t1 > due:
                skipped = int((t1 - due) / self.period_s) + 1
                self.missed += skipped
                due += skipped * self.period_s
