"""Teleop in the control node: operator velocity intent executed through the base driver chain.

Consoles publish geometry_msgs/Twist on `control_node.teleop_topic` (base_link: m/s along x, y,
rad/s about z; bounded by the console's `console.teleop_*` speeds) while a key or the on-screen
joystick is held, and a zero Twist on release. The control node never lets a console reach
/cmd_vel directly: every tick with a fresh intent sends it through the same driver as the
follower (`make_driver`: the collision monitor, then the base's velocity / acceleration clamp),
after clamping it again to `control_node.teleop_max_linear_mps` / `teleop_max_angular_rps`.

Safety rules (each refusal or end is one sentence in the control state's `teleop.message`):

* deadman: an intent older than `control_node.teleop_deadman_s` is no intent (the key was
  released and its zero lost, the console froze or disconnected): the node sends its
  `zero_repeats` zeros and goes quiet;
* a trajectory running: by `control_node.teleop_during_trajectory`, 'refuse' (the intent is
  dropped and counted) or 'preempt' (the trajectory is cancelled with that reason first);
* a stop or cancel latches teleop off until the console sends a zero (keys released) or the
  deadman expires: a held key does not restart the robot after STOP;
* a console that disconnects while teleop drives ends it at once (its presence token).
"""

from __future__ import annotations

import math
import threading
import time
from typing import Any

from drivers.base import BaseCommand
from mapg_robot.msgs.typestore import deserialize

TWIST = "geometry_msgs/msg/Twist"


def bounded(v: float, limit: float) -> float:
    """`v` clamped to +-limit; not-a-number is 0 (a malformed intent never moves the base)."""
    return 0.0 if not math.isfinite(v) else max(-limit, min(limit, float(v)))


class Teleop:
    """The latest operator intent of one control node (thread-safe; the node's lock guards its use)."""

    def __init__(self, cn: Any, node: Any):
        self.cn, self.node = cn, node
        self._lock = threading.Lock()
        self.intent = BaseCommand()
        self.recv_s: float | None = None  # monotonic receipt of the last intent
        self.latched = False  # after a stop / cancel: until a zero intent or the deadman
        self.active = False  # the last tick drove from teleop
        self.received = self.refused = self.preempted = 0
        self.message = ""
        self.message_ns = 0
        self._dirty = False

    def _say(self, text: str, again_after_s: float | None = None) -> bool:
        """Set the message (True when it changed, or when it is `again_after_s` old: a repeated refusal)."""
        now = time.time_ns()
        changed = text != self.message or (again_after_s is not None and now - self.message_ns > again_after_s * 1e9)
        if changed:
            self.message, self.message_ns, self._dirty = text, now, True
        return changed

    def dirty(self) -> bool:
        """True once after a new message (the node then publishes its state at once)."""
        with self._lock:
            was, self._dirty = self._dirty, False
            return was

    def on_cdr(self, cdr: bytes, _info: Any) -> None:
        """A Twist on the teleop topic (a Zenoh thread)."""
        try:
            m = deserialize(cdr, TWIST)
            lin, ang = self.cn.teleop_max_linear_mps, self.cn.teleop_max_angular_rps
            cmd = BaseCommand(bounded(m.linear.x, lin), bounded(m.linear.y, lin), bounded(m.angular.z, ang))
        except Exception:  # a foreign sample: not an intent
            return
        node, say = self.node, None
        if not cmd.is_zero() and node.follower.active:
            if self.cn.teleop_during_trajectory == "refuse":
                with self._lock:
                    self.refused += 1
                    if self._say("teleop refused: a trajectory is running (press STOP first, or set "
                                 "control_node.teleop_during_trajectory: preempt)", again_after_s=2.0):
                        say = True
                if say:
                    node.publish_state()
                return
            self.preempted += 1
            node._halt("cancel", "teleop pre-empted the trajectory (control_node.teleop_during_trajectory: preempt)")
            with self._lock:
                self.latched = False
        with self._lock:
            self.received += 1
            if cmd.is_zero():
                self.latched = False
            self.intent, self.recv_s = cmd, time.monotonic()

    def halt(self) -> None:
        """A stop or cancel: teleop stays off until the keys are released (see the module docstring)."""
        with self._lock:
            if self.active or (not self.intent.is_zero() and self._fresh(time.monotonic())):
                self.latched = True
                self._say("teleop stopped: release the keys to drive again")
            self.active = False

    def console_lost(self) -> bool:
        """A console went away: end teleop at once; True when it was driving."""
        with self._lock:
            was = self.active
            self.intent, self.recv_s, self.active = BaseCommand(), None, False
            if was:
                self._say("teleop ended: the console disconnected")
            return was

    def _fresh(self, now_mono: float) -> bool:
        return self.recv_s is not None and now_mono - self.recv_s <= self.cn.teleop_deadman_s

    def command(self, now_mono: float) -> BaseCommand | None:
        """The intent to send this tick (the follower is idle), or None: nothing to drive."""
        with self._lock:
            fresh = self._fresh(now_mono)
            if not fresh:
                self.latched = False
            drive = fresh and not self.latched and not self.intent.is_zero()
            if drive and not self.active:
                self._say("teleop driving")
            elif self.active and not drive:
                self._say("teleop released" if fresh else
                          f"teleop stopped: no intent for {self.cn.teleop_deadman_s:g} s (deadman)")
            self.active = drive
            return self.intent if drive else None

    def state(self) -> dict[str, Any]:
        """The `teleop` record of mapg-control-state/1."""
        with self._lock:
            return {"active": self.active, "intent": [round(v, 4) for v in self.intent], "latched": self.latched,
                    "received": self.received, "refused": self.refused, "preempted": self.preempted,
                    "message": self.message, "message_ns": self.message_ns}
