"""The control node's timing and degradation policies (pure: no I/O, no threads, times passed in).

`DeadlinePolicy` decides what a late control tick does. Safety argument (keep it true when changing
the numbers): the base executes the last Twist it got until `robot.base.cmd_timeout_s` passes
without a new one, then stops by itself. A tick later than `late_s` (`control_node.deadline_s`) is
counted and reported, and the follower is re-timed (`Follower.retime`): its reference resumes at the
trajectory time nearest the measured pose, between where it was (a base that stopped) and where the
wall clock puts it (a base that kept executing the last command), so it never jumps ahead of the
robot, and the next command is clamped against the previous one with the nominal period, so a late
tick never produces a jump in the command. Only a gap above
`hard_s` (`control_node.deadline_hard_s`, < `cmd_timeout_s`, checked by the config) or `misses`
consecutive late ticks (`control_node.deadline_misses`: the loop is not keeping its rate, not one
hiccup) cancel the motion with zero velocity. So between two of our commands the base never
coasts longer than `hard_s` on a stale command without us cancelling, and the base's own timeout
stays the backstop for a loop that stops entirely (the process hangs or dies). Stop and cancel
requests never wait for the loop: the control node sends zero from the subscriber callback.

`LocalisationWatch` flags a pose that jumps between ticks further than the base can move
(`control_node.pose_jump_m` / `pose_jump_deg` beyond what it can drive in the `dt` between the
pose stamps: the speed it was commanded plus the acceleration limit, at most `v_max`): a large
map -> odom correction. The control node then stops the base and asks the planner to replan
from the new pose (the same after stale localisation comes back), at most `max_replans` times
in a row.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass

from mapg_robot.scenegraph.geometry import wrap_angle

OK, LATE, CANCEL = "ok", "late", "cancel"


@dataclass
class DeadlinePolicy:
    """Classifies each tick's gap: OK, LATE (count, report, re-time) or CANCEL (see the module doc)."""

    period_s: float
    late_s: float
    hard_s: float
    misses: int
    missed: int = 0  # late ticks while driving, ever
    consecutive: int = 0
    max_gap_s: float = 0.0
    last_gap_s: float = 0.0

    def check(self, gap_s: float, driving: bool) -> str:
        """The verdict for a tick `gap_s` after the previous one; `driving` = a trajectory runs."""
        self.last_gap_s = gap_s
        if not driving:
            self.consecutive = 0
            return OK
        self.max_gap_s = max(self.max_gap_s, gap_s)
        if gap_s <= self.late_s:
            self.consecutive = 0
            return OK
        self.missed += 1
        self.consecutive += 1
        if gap_s > self.hard_s or self.consecutive >= self.misses:
            return CANCEL
        return LATE

    def late_message(self, gap_s: float) -> str:
        """The log line of a late tick."""
        return (f"missed deadline: {1e3 * gap_s:.0f} ms between ticks (limit {1e3 * self.late_s:.0f} ms); "
                f"{self.missed} missed, {self.consecutive} in a row; the follower is re-timed")

    def reason(self, gap_s: float) -> str:
        """Why a CANCEL verdict cancelled (one sentence)."""
        if gap_s > self.hard_s:
            return (f"the control loop missed its deadline: {1e3 * gap_s:.0f} ms between ticks (hard limit "
                    f"{1e3 * self.hard_s:.0f} ms, below the base's command timeout)")
        return (f"the control loop missed its deadline {self.consecutive} ticks in a row (over "
                f"{1e3 * self.late_s:.0f} ms each, the last {1e3 * gap_s:.0f} ms)")


class LocalisationWatch:
    """Flags localisation jumps between ticks; `check` returns the reason or None."""

    def __init__(self, jump_m: float, jump_deg: float, max_speed: float, max_yaw_rate: float,
                 max_accel: float = math.inf, max_yaw_accel: float = math.inf):
        self.jump_m, self.jump_rad = jump_m, math.radians(jump_deg)
        self.max_speed, self.max_yaw_rate = max_speed, max_yaw_rate
        self.max_accel, self.max_yaw_accel = max_accel, max_yaw_accel
        self._prev: tuple[float, tuple[float, float, float]] | None = None
        self.jumps = 0

    def reset(self) -> None:
        self._prev = None

    def check(self, stamp_s: float, xyyaw: tuple[float, float, float], speed: float = math.inf,
              yaw_rate: float = math.inf) -> str | None:
        """Compare a pose (stamp s, x, y, yaw) with the one of the previous call; `speed` / `yaw_rate`:
        what the base was commanded (m/s, rad/s), else its limits bound the motion."""
        prev, self._prev = self._prev, (stamp_s, xyyaw)
        if prev is None:
            return None
        dt = max(0.0, stamp_s - prev[0])
        (x0, y0, a0), (x1, y1, a1) = prev[1], xyyaw
        d, da = math.hypot(x1 - x0, y1 - y0), abs(wrap_angle(a1 - a0))
        v = min(self.max_speed, abs(speed) + self.max_accel * dt)
        w = min(self.max_yaw_rate, abs(yaw_rate) + self.max_yaw_accel * dt)
        if d > self.jump_m + v * dt or da > self.jump_rad + w * dt:
            self.jumps += 1
            return (f"localisation jumped {d:.2f} m, {math.degrees(da):.0f} deg in {1e3 * dt:.0f} ms (limit "
                    f"{self.jump_m:.2f} m, {math.degrees(self.jump_rad):.0f} deg beyond the base's motion)")
        return None


def replan_request(reason: str, trajectory_stamp_ns: int | None, replans: int) -> str:
    """The mapg-replan-request/1 JSON the control node sends the planner (nodes/replan.py)."""
    return json.dumps({"schema": "mapg-replan-request/1", "stamp_ns": time.time_ns(), "reason": reason,
                       "trajectory_stamp_ns": trajectory_stamp_ns, "replans": replans}, separators=(",", ":"))
