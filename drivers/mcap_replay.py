"""A field log as the robot's sensors: replays an MCAP file onto the bus in a thread."""

from __future__ import annotations

import threading

from drivers.config import McapReplayConfig
from mapg_robot.logio.replay import ReplayStats, replay


class McapReplaySource:
    """Start it and the log's topics appear on the bus as if the robot were running."""

    def __init__(self, config: McapReplayConfig, bus):
        self.config = config
        self._bus = bus
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.stats: ReplayStats | None = None
        self.error: BaseException | None = None

    def start(self) -> None:
        if self._thread is not None:
            return
        self._thread = threading.Thread(target=self._run, name="mcap-replay", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        try:
            self.stats = replay(self.config.path, self._bus, rate=self.config.rate, loop=self.config.loop,
                                clock_hz=self.config.clock_hz, should_stop=self._stop.is_set)
        except Exception as exc:  # kept for the owner to report; a thread must not die silently
            self.error = exc

    def running(self) -> bool:
        return self._thread is not None and self._thread.is_alive()

    def wait(self, timeout_s: float | None = None) -> bool:
        """Wait for the replay to end; True if it did."""
        if self._thread is None:
            return True
        self._thread.join(timeout_s)
        return not self._thread.is_alive()

    def close(self) -> None:
        self._stop.set()
        self.wait(5.0)
