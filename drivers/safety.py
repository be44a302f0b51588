"""Safety clamping of base commands to velocity and acceleration limits (pure, no I/O)."""

from __future__ import annotations

import math

from drivers.base import BaseCommand
from mapg_robot.config.robot import BaseConfig


def clamp_command(cmd: BaseCommand, prev: BaseCommand, dt_s: float, base: BaseConfig) -> BaseCommand:
    """The closest command to `cmd` that the base may execute `dt_s` after `prev`.

    Non-finite components become 0. A differential base gets vy = 0. The planar speed
    is limited to linear.velocity (direction kept) and |wz| to angular.velocity; the
    change from `prev` is limited by the acceleration limits over `dt_s` (no change at
    all for dt_s <= 0). A zero command (stop) is never slowed down: stopping always wins
    at once. Jerk limits are the trajectory generator's job (ruckig), not this clamp's.
    """
    vx, vy, wz = (c if math.isfinite(c) else 0.0 for c in cmd)
    if base.kind == "diff":
        vy = 0.0
    if vx == 0.0 and vy == 0.0 and wz == 0.0:
        return BaseCommand()
    speed = math.hypot(vx, vy)
    if speed > base.linear.velocity:
        s = base.linear.velocity / speed
        vx, vy = vx * s, vy * s
    wz = max(-base.angular.velocity, min(base.angular.velocity, wz))
    dt_s = max(0.0, dt_s) if math.isfinite(dt_s) else 0.0
    dvx, dvy = vx - prev.vx, vy - prev.vy
    dv = math.hypot(dvx, dvy)
    max_dv = base.linear.acceleration * dt_s
    if dv > max_dv:
        s = max_dv / dv
        vx, vy = prev.vx + dvx * s, prev.vy + dvy * s
    max_dw = base.angular.acceleration * dt_s
    wz = prev.wz + max(-max_dw, min(max_dw, wz - prev.wz))
    return BaseCommand(vx, vy, wz)
