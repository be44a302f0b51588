"""The AI Worker's base (or any base taking Twist on /cmd_vel) over rmw_zenoh."""

from __future__ import annotations

import threading
import time

from drivers.base import BaseCommand
from drivers.config import ZenohBaseConfig
from drivers.safety import clamp_command
from mapg_robot.config.robot import BaseConfig
from mapg_robot.msgs.nav import twist_msg


class ZenohBaseDriver:
    """Publishes clamped geometry_msgs/Twist on the base's command topic.

    The robot's own command timeout (0.5-1.0 s) stops it when we go quiet; `close` sends
    an explicit zero first.
    """

    def __init__(self, config: ZenohBaseConfig, base: BaseConfig, bus):
        self.config = config
        self.base = base
        self._pub = bus.publisher(config.topic, "geometry_msgs/msg/Twist")
        self._lock = threading.Lock()
        self._last = BaseCommand()
        self._last_t: float | None = None

    def send(self, cmd: BaseCommand, t_s: float | None = None) -> BaseCommand:
        t = time.monotonic() if t_s is None else t_s
        with self._lock:
            dt = None if self._last_t is None else t - self._last_t
            sent = clamp_command(BaseCommand(*cmd), self._last, dt, self.base)
            self._pub.publish(twist_msg(*sent))
            self._last, self._last_t = sent, t
        return sent

    def stop(self) -> BaseCommand:
        return self.send(BaseCommand())

    @property
    def last_sent(self) -> BaseCommand:
        return self._last

    def close(self) -> None:
        if not self._pub.closed:
            self.stop()
            self._pub.close()
