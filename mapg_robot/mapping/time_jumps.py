"""Clock resets: header stamps that go back by seconds start a new segment instead of stalling the mapper.

Every stage orders its input by header stamp and drops what is not newer than the last sample of
its stream (a late scan, a duplicate). After a clock reset (NTP stepping the robot's clock back,
a driver restarted on another time base) that rule would drop everything until the new stamps
pass the old ones: possibly the rest of the log. `ClockGuard` watches the streams that carry the
mapper's time (wheel odometry and the front end's sensors): one of them more than `jump_s` behind
its own newest stamp is held as a candidate, and when `confirm` such messages come in a row the
reset is real: the caller starts a new segment (resets the stamp ordering and the odometry
buffers, keeps the poses) and then gets the held messages back to feed. A stale straggler
followed by a message on the old time base is released as it was (the stages drop and count it).

    guard = ClockGuard({"/odom", "/scan"})
    new_segment, ready = guard.push(topic, stamp_ns, item)   # ready: items to feed now, in order
"""

from __future__ import annotations

from typing import Any

JUMP_BACK_S = 2.0  # a stamp this far behind its stream's newest is a clock reset, not a late message
CONFIRM = 3  # ... once this many clock messages in a row say so
MAX_HELD = 512  # messages held while a reset is being confirmed, at most


class ClockGuard:
    def __init__(self, clock_topics: set[str], jump_s: float = JUMP_BACK_S, confirm: int = CONFIRM,
                 max_held: int = MAX_HELD):
        self.clock_topics = set(clock_topics)
        self.jump_ns = int(jump_s * 1e9)
        self.confirm = confirm
        self.max_held = max_held
        self.jumps: list[tuple[int, int]] = []  # (newest stamp before, first stamp after) of each reset
        self._newest: dict[str, int] = {}
        self._held: list[tuple[str, int | None, Any]] = []
        self._votes = 0
        self._before = 0

    def push(self, topic: str, stamp_ns: int | None, item: Any) -> tuple[bool, list[Any]]:
        """(a new segment starts before `ready`, ready): the items to feed now, `item` among them or held."""
        clock = topic in self.clock_topics and stamp_ns is not None and stamp_ns > 0
        back = clock and topic in self._newest and stamp_ns < self._newest[topic] - self.jump_ns
        if not self._held:
            if back:
                self._held, self._votes, self._before = [(topic, stamp_ns, item)], 1, self._newest[topic]
                return False, []
            if clock:
                self._newest[topic] = max(self._newest.get(topic, stamp_ns), stamp_ns)
            return False, [item]
        self._held.append((topic, stamp_ns, item))
        if back:
            self._votes += 1
            if self._votes < self.confirm:
                return False, []
            first = next(s for t, s, _ in self._held if t in self.clock_topics and s is not None and s > 0)
            self.jumps.append((self._before, first))
            self._newest.clear()
            return True, self._release()
        if clock or len(self._held) > self.max_held:  # the old time base goes on: a stale burst, not a reset
            return False, self._release()
        return False, []

    def flush(self) -> list[Any]:
        """End of stream: whatever is still held, as it was."""
        return self._release() if self._held else []

    def _release(self) -> list[Any]:
        held, self._held, self._votes = self._held, [], 0
        for t, s, _ in held:
            if t in self.clock_topics and s is not None and s > 0 and not (
                    t in self._newest and s < self._newest[t] - self.jump_ns):
                self._newest[t] = max(self._newest.get(t, s), s)
        return [item for _, _, item in held]
