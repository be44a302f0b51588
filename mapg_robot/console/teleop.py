"""Teleop from the consoles: operator intent as geometry_msgs/Twist on `control_node.teleop_topic`.

The consoles never publish on /cmd_vel: the control node executes the intent through its driver
chain (collision monitor, base clamp) with a deadman (nodes/teleop.py). What a console sends is a
fraction of full speed per axis in [-1, 1] (forward, left, turn left), scaled here by
`console.teleop_linear_mps` / `teleop_angular_rps`, so a page cannot ask for more.

`TerminalDrive` is the terminal's key mode (`:drive`): terminals report key presses only, so a
press drives for `console.teleop_key_hold_s` (auto-repeat extends it), Space stops at once.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable
from typing import Any

from mapg_robot.errors import MapgError

TWIST = "geometry_msgs/msg/Twist"
#: key -> (forward, left, turn left) fractions of full speed, the same keys in both consoles
KEYS: dict[str, tuple[float, float, float]] = {
    "w": (1, 0, 0), "up": (1, 0, 0), "s": (-1, 0, 0), "down": (-1, 0, 0),
    "a": (0, 0, 1), "left": (0, 0, 1), "d": (0, 0, -1), "right": (0, 0, -1),
    "q": (0, 1, 0), "e": (0, -1, 0),
}


def fraction(v: Any) -> float:
    """A console's axis value as a fraction in [-1, 1]; MapgError when it is not a number."""
    try:
        f = float(v)
    except (TypeError, ValueError):
        raise MapgError(f"a teleop axis must be a number between -1 and 1, not {v!r}") from None
    return 0.0 if not math.isfinite(f) else max(-1.0, min(1.0, f))


class TeleopSender:
    """Publishes a console's teleop intent (scaled, bounded) on the control node's teleop topic."""

    def __init__(self, bus: Any, cfg: Any):
        self.c = cfg.console
        self.topic = cfg.control_node.teleop_topic
        self._pub = bus.publisher(self.topic, TWIST)
        self.last: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def send(self, forward: Any = 0.0, left: Any = 0.0, turn: Any = 0.0) -> tuple[float, float, float]:
        """Publish one intent (fractions of full speed); returns (vx, vy, wz) sent."""
        from mapg_robot.msgs.nav import twist_msg

        lin, ang = self.c.teleop_linear_mps, self.c.teleop_angular_rps
        v = (fraction(forward) * lin, fraction(left) * lin, fraction(turn) * ang)
        self._pub.publish(twist_msg(*v))
        self.last = v
        return v

    def from_message(self, msg: dict[str, Any]) -> bool:
        """A web page's {"type": "teleop", "forward", "left", "turn"}; True when it asks to move."""
        v = self.send(msg.get("forward", 0.0), msg.get("left", 0.0), msg.get("turn", 0.0))
        return any(x != 0.0 for x in v)

    def close(self) -> None:
        if not self._pub.closed:
            self._pub.close()


class TerminalDrive:
    """The terminal console's key mode, a prompt_toolkit application on the console's input.

    Arrows / WASD drive and turn, Q / E strafe, Space stops (intent zero and stop on the bus),
    Esc or X leaves the mode (zero sent). `out` gets one line per change."""

    def __init__(self, client: Any, cfg: Any, out: Callable[[str], None], input: Any = None, output: Any = None):
        self.client, self.c, self.out = client, cfg.console, out
        self.input, self.output = input, output
        self._lock = threading.Lock()
        self._vec: tuple[float, float, float] = (0.0, 0.0, 0.0)
        self._until = 0.0
        self._done = threading.Event()

    def press(self, key: str) -> None:
        with self._lock:
            self._vec, self._until = KEYS[key], time.monotonic() + self.c.teleop_key_hold_s

    def halt(self) -> None:
        with self._lock:
            self._vec, self._until = (0.0, 0.0, 0.0), 0.0
        self.client.teleop.send(0, 0, 0)
        self.client.stop("operator pressed Space in the terminal's drive mode")
        self.out("drive: stopped (Space); keys drive again")

    def _pump(self) -> None:
        """Repeat the held intent at console.teleop_hz; one zero when the hold ends."""
        moving = False
        while not self._done.wait(1.0 / self.c.teleop_hz):
            with self._lock:
                vec = self._vec if time.monotonic() < self._until else None
            if vec is not None:
                self.client.teleop.send(*vec)
                moving = True
            elif moving:
                self.client.teleop.send(0, 0, 0)
                moving = False

    def run(self) -> None:
        from prompt_toolkit.application import Application
        from prompt_toolkit.key_binding import KeyBindings
        from prompt_toolkit.layout import FormattedTextControl, Layout, Window

        kb = KeyBindings()
        for key in KEYS:
            kb.add(key)(lambda _e, k=key: self.press(k))
        kb.add(" ")(lambda _e: self.halt())
        kb.add("escape", eager=True)(lambda e: e.app.exit())
        kb.add("x")(lambda e: e.app.exit())
        kb.add("c-c")(lambda e: e.app.exit())
        help_text = "drive: arrows/WASD drive and turn, Q/E strafe, Space stops, Esc or X leaves"
        app: Application = Application(layout=Layout(Window(FormattedTextControl(help_text), height=1)),
                                       key_bindings=kb, input=self.input, output=self.output, full_screen=False)
        self.out(help_text + f" (up to {self.c.teleop_linear_mps:g} m/s, {self.c.teleop_angular_rps:g} rad/s)")
        pump = threading.Thread(target=self._pump, daemon=True, name="console-drive")
        pump.start()
        try:
            app.run()
        finally:
            self._done.set()
            pump.join(2.0)
            self.client.teleop.send(0, 0, 0)
            self.out("drive: left the drive mode (zero sent)")
