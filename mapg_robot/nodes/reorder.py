"""Put samples of several topics back into sensor-stamp order before a stateful consumer sees them.

Zenoh (like DDS) keeps order per topic only: each subscriber's callback runs on its own Python
thread, so on a loaded machine one topic can arrive well behind another (measured on the
default log at 8x replay: /odom up to 3.5 s of log time behind the scans, the callback threads
queueing for the GIL). The mapping front end pairs left/right scans and needs /odom covering each
sweep, so the node releases samples in header-stamp order once every live ordered stream has
passed their stamp (a watermark). The caller says which streams are live (still delivering, by
their arrival times): a stream that stopped (a dead lidar) no longer holds the others back, one
that merely lags is waited for. As a bound on memory and latency, a stream more than `window_s`
of sensor time behind the newest stamp is not waited for either, and a sample that old is
released at once (counted in `late` if it is out of order by then).
"""

from __future__ import annotations

import heapq
import itertools
import math
from collections.abc import Collection, Iterable
from typing import Any


class StampReorder:
    """A min-heap on (stamp_ns, arrival) with a watermark over `streams` (e.g. the scan and /odom topics).

    Samples of other topics (detections, /tf_static) are ordered too but never hold anything back.
    `late` counts samples of the ordered streams released after a newer one had already gone out
    (arrived too late to fix; detections are late by the detector's latency and are not counted).
    """

    def __init__(self, streams: Iterable[str], window_s: float):
        self.streams = set(streams)
        self.window_ns = int(window_s * 1e9)
        self.latest_ns: dict[str, int] = {}
        self.released_ns = -math.inf
        self.late = 0
        self.late_per_stream: dict[str, int] = {}
        self._heap: list[tuple[int, int, str, Any]] = []
        self._seq = itertools.count()

    def __len__(self) -> int:
        return len(self._heap)

    def push(self, stream: str, stamp_ns: int | None, item: Any) -> None:
        """Add a sample; `stamp_ns` None or 0 (no header) sorts it at the current release point."""
        stamp = int(stamp_ns) if stamp_ns else int(max(self.released_ns, 0))
        if stream in self.streams:
            self.latest_ns[stream] = max(self.latest_ns.get(stream, stamp), stamp)
        heapq.heappush(self._heap, (stamp, next(self._seq), stream, item))

    def watermark_ns(self, live: Collection[str] | None = None) -> float:
        """Samples stamped at or before this may go out: the oldest newest-stamp of the `live`
        ordered streams (None = all seen) within the window; inf when there is none, -inf while
        a live stream has not delivered its first sample."""
        if live is not None and any(s in live and s not in self.latest_ns for s in self.streams):
            return -math.inf  # a live stream whose first sample has not reached us yet
        if not self.latest_ns:
            return math.inf
        newest = max(self.latest_ns.values())
        held = [t for s, t in self.latest_ns.items() if newest - t <= self.window_ns and (live is None or s in live)]
        return min(held) if held else math.inf

    def pop_ready(self, live: Collection[str] | None = None) -> list[Any]:
        """The samples that may go out now, in stamp order (`live`: see watermark_ns)."""
        wm = self.watermark_ns(live)
        floor = max(self.latest_ns.values()) - self.window_ns if self.latest_ns else -math.inf
        out = []
        while self._heap and (self._heap[0][0] <= wm or self._heap[0][0] < floor):
            out.append(self._release())
        return out

    def late_counts(self) -> dict[str, int]:
        """Late samples per ordered stream (safe to call from another thread)."""
        return dict(self.late_per_stream)

    def flush(self) -> list[Any]:
        """Everything still held, in stamp order (the input went idle or the node stops)."""
        return [self._release() for _ in range(len(self._heap))]

    def _release(self) -> Any:
        stamp, _, stream, item = heapq.heappop(self._heap)
        if stamp < self.released_ns and stream in self.streams:
            self.late += 1
            # copy-on-write: the status timer reads the counters from another thread
            self.late_per_stream = {**self.late_per_stream, stream: self.late_per_stream.get(stream, 0) + 1}
        self.released_ns = max(self.released_ns, stamp)
        return item
