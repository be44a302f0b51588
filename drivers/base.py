"""Device families. A remote device (over the bus) has the same interface as a local one."""

from __future__ import annotations

from typing import NamedTuple, Protocol


class BaseCommand(NamedTuple):
    """A planar base velocity in base_link: vx, vy (m/s), wz (rad/s)."""

    vx: float = 0.0
    vy: float = 0.0
    wz: float = 0.0

    def is_zero(self) -> bool:
        return self.vx == 0.0 and self.vy == 0.0 and self.wz == 0.0


class BaseDriver(Protocol):
    """A mobile base. `send` returns the command actually sent after safety clamping."""

    def send(self, cmd: BaseCommand, t_s: float | None = None) -> BaseCommand: ...

    def stop(self, t_s: float | None = None) -> BaseCommand: ...

    def close(self) -> None: ...


class SensorSource(Protocol):
    """Something that makes sensor topics appear on the bus (a robot's drivers, a log replay)."""

    def start(self) -> None: ...

    def running(self) -> bool: ...

    def close(self) -> None: ...
