"""Shared pieces of the converters: the summary, stamp re-ordering and topic renaming."""

from __future__ import annotations

import heapq
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mapg_robot.errors import LogError, MapgError

Progress = Callable[[int, int], None]
"""progress(done, total): bytes read of the input (CARMEN) or messages read (bags)."""

MAX_LINE_NUMBERS = 20  # line numbers kept per skip reason; the count is always exact


@dataclass
class TopicStats:
    msgtype: str
    count: int = 0
    first_ns: int | None = None
    last_ns: int | None = None
    reordered: int = 0  # arrived with a stamp older than an earlier line's and were put back in order
    dropped_late: int = 0  # arrived too late for the re-order window: older than what was already written
    dropped_duplicate: int = 0  # same stamp as the message written before on this topic


@dataclass
class ConvertSummary:
    """What a conversion wrote and what it skipped, and why."""

    source: Path
    output: Path
    kind: str  # "carmen", "ros1" or "ros2"
    topics: dict[str, TopicStats] = field(default_factory=dict)
    skipped_lines: dict[str, list[int]] = field(default_factory=dict)  # reason -> first line numbers (1-based)
    skipped_line_counts: dict[str, int] = field(default_factory=dict)  # reason -> number of lines
    ignored_records: dict[str, int] = field(default_factory=dict)  # CARMEN record types not converted
    skipped_types: dict[str, int] = field(default_factory=dict)  # bag message type -> messages skipped
    skipped_type_reasons: dict[str, str] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)
    bytes_in: int = 0
    bytes_out: int = 0
    lines: int = 0
    wall_s: float = 0.0
    truncated: str | None = None  # why the input ended early (what came before it was converted)

    def stats(self, topic: str, msgtype: str) -> TopicStats:
        st = self.topics.get(topic)
        if st is None:
            st = self.topics[topic] = TopicStats(msgtype)
        return st

    def count(self, topic: str, msgtype: str, t_ns: int) -> None:
        st = self.stats(topic, msgtype)
        st.count += 1
        st.first_ns = t_ns if st.first_ns is None else min(st.first_ns, t_ns)
        st.last_ns = t_ns if st.last_ns is None else max(st.last_ns, t_ns)

    def skip_line(self, reason: str, line_no: int) -> None:
        self.skipped_line_counts[reason] = self.skipped_line_counts.get(reason, 0) + 1
        kept = self.skipped_lines.setdefault(reason, [])
        if len(kept) < MAX_LINE_NUMBERS:
            kept.append(line_no)

    def skip_type(self, msgtype: str, reason: str, n: int = 1) -> None:
        self.skipped_types[msgtype] = self.skipped_types.get(msgtype, 0) + n
        self.skipped_type_reasons.setdefault(msgtype, reason)

    @property
    def messages(self) -> int:
        return sum(s.count for s in self.topics.values())

    @property
    def start_ns(self) -> int | None:
        firsts = [s.first_ns for s in self.topics.values() if s.first_ns is not None]
        return min(firsts) if firsts else None

    @property
    def end_ns(self) -> int | None:
        lasts = [s.last_ns for s in self.topics.values() if s.last_ns is not None]
        return max(lasts) if lasts else None

    @property
    def duration_s(self) -> float:
        s, e = self.start_ns, self.end_ns
        return 0.0 if s is None or e is None else (e - s) * 1e-9

    @property
    def skipped_lines_total(self) -> int:
        return sum(self.skipped_line_counts.values())

    @property
    def dropped(self) -> int:
        return sum(s.dropped_late + s.dropped_duplicate for s in self.topics.values())


class TruncatedInputError(LogError):
    """The input ended early or is corrupt part-way; everything before was converted and written."""

    def __init__(self, message: str, summary: ConvertSummary):
        super().__init__(message)
        self.summary = summary


class StampOrderer:
    """Writes messages in stamp order although the input holds them slightly out of order.

    Messages wait in a heap until the newest stamp seen is `window_ns` past theirs. A
    message older than (or as old as) the last one written on its topic cannot be put in
    order any more: it is dropped and counted, so every topic is strictly monotonic.
    """

    def __init__(self, window_ns: int, emit: Callable[[str, str, Any, int], None], summary: ConvertSummary,
                 route: Callable[[str], str | None] | None = None):
        self._route = route
        self._window = int(window_ns)
        self._emit = emit
        self._summary = summary
        self._heap: list[tuple[int, int, str, str, Any, bool]] = []
        self._seq = 0
        self._newest: int | None = None
        self._last_in: dict[str, int] = {}
        self._last_out: dict[str, int] = {}

    def push(self, topic: str, msgtype: str, msg: Any, t_ns: int) -> None:
        """Queue a message; `route` (if given) renames its topic or drops it (None)."""
        if self._route is not None:
            routed = self._route(topic)
            if routed is None:
                return
            topic = routed
        last_in = self._last_in.get(topic)
        out_of_order = last_in is not None and t_ns < last_in
        self._last_in[topic] = t_ns if last_in is None else max(last_in, t_ns)
        heapq.heappush(self._heap, (t_ns, self._seq, topic, msgtype, msg, out_of_order))
        self._seq += 1
        self._newest = t_ns if self._newest is None else max(self._newest, t_ns)
        horizon = self._newest - self._window
        while self._heap and self._heap[0][0] < horizon:
            self._pop()

    def flush(self) -> None:
        while self._heap:
            self._pop()

    def _pop(self) -> None:
        t_ns, _, topic, msgtype, msg, out_of_order = heapq.heappop(self._heap)
        last = self._last_out.get(topic)
        st = self._summary.stats(topic, msgtype)
        if last is not None and t_ns <= last:
            if t_ns == last:
                st.dropped_duplicate += 1
            else:
                st.dropped_late += 1
            return
        self._last_out[topic] = t_ns
        if out_of_order:
            st.reordered += 1
        self._emit(topic, msgtype, msg, t_ns)


def parse_renames(items: list[str] | None) -> dict[str, str]:
    """{'old': 'new'} from 'OLD:NEW' items (comma-separated lists allowed); MapgError if malformed."""
    out: dict[str, str] = {}
    for item in items or []:
        for pair in (p.strip() for p in item.split(",")):
            if not pair:
                continue
            old, sep, new = pair.partition(":")
            old, new = old.strip(), new.strip()
            if not sep or not old or not new:
                raise MapgError(f"topic rename '{pair}' is not of the form OLD:NEW (e.g. /base_scan:/scan)")
            if not new.startswith("/") or not old.startswith("/"):
                raise MapgError(f"topic rename '{pair}' must use absolute topic names starting with '/'")
            if old in out and out[old] != new:
                raise MapgError(f"topic {old} is renamed twice ({out[old]} and {new})")
            out[old] = new
    return out


def router(topics: set[str] | None, renames: dict[str, str] | None) -> Callable[[str], str | None] | None:
    """Topic selection (by input name) and renaming as one function; None when neither is asked for."""
    if not topics and not renames:
        return None
    names = dict(renames or {})

    def route(topic: str) -> str | None:
        if topics and topic not in topics:
            return None
        return names.get(topic, topic)

    return route

