"""What `mapg sim --live` reports on `live.status_key`: counters, pose, contacts (sim/live.py)."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any


@dataclass
class Stat:
    """Running count / mean / max of a latency (s)."""

    n: int = 0
    total: float = 0.0
    max: float = 0.0

    def add(self, v: float) -> None:
        self.n, self.total, self.max = self.n + 1, self.total + v, max(self.max, v)

    def as_dict(self) -> dict[str, float]:
        return {"n": self.n, "mean_ms": round(1e3 * self.total / self.n, 3) if self.n else 0.0,
                "max_ms": round(1e3 * self.max, 3)}


@dataclass
class LiveStatus:
    """A snapshot of the live run (sim time s, map pose x, y, yaw in (-pi, pi], body twist)."""

    sim_time_s: float = 0.0
    stamp_ns: int = 0
    pose: tuple[float, float, float] = (0.0, 0.0, 0.0)
    velocity: tuple[float, float, float] = (0.0, 0.0, 0.0)
    commands: int = 0
    last_cmd_stamp_ns: int | None = None
    last_cmd_age_s: float | None = None
    collisions: int = 0
    # each of the newest collisions at its start: [sim t, x, y, yaw, commanded vx, vy, wz, body speed before]
    contacts: list[list[float]] = field(default_factory=list)
    in_contact: bool = False
    dropped: int = 0
    published: dict[str, int] = field(default_factory=dict)
    latency: dict[str, dict[str, float]] = field(default_factory=dict)
    wall_s: float = 0.0
    cpu_s: float = 0.0
    clearance_m: float | None = None  # true distance from the footprint to the nearest obstacle now
    min_clearance_m: float | None = None  # ... the least since the start or the last `mark` edit
    boxes: int = 0
    muted: list[str] = field(default_factory=list)

    @property
    def speed(self) -> float:
        return math.hypot(self.velocity[0], self.velocity[1])

    @property
    def cpu_fraction(self) -> float:
        """Process CPU time per wall second (1.0 = one full core)."""
        return self.cpu_s / self.wall_s if self.wall_s > 0 else 0.0

    def to_json(self) -> dict[str, Any]:
        return {**asdict(self), "speed": self.speed, "cpu_fraction": self.cpu_fraction}
