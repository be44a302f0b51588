"""Commands that arrive late are refused, never queued and driven (issue 17; docs/decisions.md).

A link outage does not lose a command: Zenoh's reliable channel (TCP underneath) keeps it and
delivers it when the link is back, seconds after the operator typed it, when the robot has stopped
and the operator has moved on. The consoles stamp each command (nodes/commands.Stamp: its send time
on the receiver's clock, from the sender's clock and its ping-measured offset; its sender and
sequence number), and the grounding node asks this guard before anything is grounded:

    guard = CommandAge(max_age_s=1.0)
    why = guard.refusal(cmd, time.time_ns())   # None: go on; else one sentence, nothing moves

Refused: a command older than `max_age_s`, one from further than `max_age_s` in the future (the
sender's clock or offset is wrong: its age means nothing), and one whose sequence number is not
above the last seen from the same sender (a duplicate or a reordered replay). A command without a
stamp (plain text on the topic, other tools) has no age and is not judged. Stops are never judged:
stopping late is still stopping (the node checks that before calling this).
"""

from __future__ import annotations

import threading
from collections import OrderedDict

from mapg_robot.nodes.commands import Command

MAX_SENDERS = 256


class CommandAge:
    """See the module docstring; thread-safe (the Zenoh callbacks call it)."""

    def __init__(self, max_age_s: float):
        self.max_age_s = float(max_age_s)
        self._last_seq: OrderedDict[str, int] = OrderedDict()
        self._lock = threading.Lock()
        self.refused = 0

    def age_s(self, cmd: Command, now_ns: int) -> float | None:
        """Seconds since the command was sent (receiver's clock), None without a stamp."""
        return None if cmd.stamp is None else (now_ns - cmd.stamp.sent_ns) * 1e-9

    def refusal(self, cmd: Command, now_ns: int) -> str | None:
        """None when `cmd` may be grounded now, else why not (one sentence)."""
        st = cmd.stamp
        if st is None:
            return None
        age = (now_ns - st.sent_ns) * 1e-9
        why = None
        if age > self.max_age_s:
            why = (f"the command '{_short(cmd.text)}' was sent {age:.1f} s ago (the limit is {self.max_age_s:g} s): "
                   "it was held up on the way, probably by a link outage, and is not executed; send it again")
        elif age < -self.max_age_s:
            why = (f"the command '{_short(cmd.text)}' is stamped {-age:.1f} s in the future: the sender's clock "
                   "offset is unknown or wrong, so its age cannot be judged and it is not executed")
        with self._lock:
            if why is None and st.origin is not None and st.seq is not None:
                last = self._last_seq.get(st.origin)
                if last is not None and st.seq <= last:
                    why = (f"the command '{_short(cmd.text)}' (number {st.seq} from its console) came after number "
                           f"{last}: a repeated or reordered command is not executed")
                else:
                    self._last_seq[st.origin] = st.seq
                    self._last_seq.move_to_end(st.origin)
                    while len(self._last_seq) > MAX_SENDERS:
                        self._last_seq.popitem(last=False)
            if why is not None:
                self.refused += 1
        return why


def _short(text: str, n: int = 60) -> str:
    return text if len(text) <= n else text[: n - 1] + "…"


PING_SCHEMA, PONG_SCHEMA = "mapg-ping/1", "mapg-pong/1"


def is_ping(payload: bytes | None) -> bool:
    """A console's `{"schema": "mapg-ping/1"}` (console/link.py); a command that merely says it is not one."""
    import json

    if payload is None or len(payload) > 200 or not payload.lstrip().startswith(b"{") \
            or PING_SCHEMA.encode() not in payload:
        return False
    try:
        doc = json.loads(payload)
    except ValueError:
        return False
    return isinstance(doc, dict) and doc.get("schema") == PING_SCHEMA


def pong(node: str, max_age_s: float) -> str:
    """The answer to a ping: this node's wall clock now (the console's offset estimate) and its age limit."""
    import json
    import time

    return json.dumps({"schema": PONG_SCHEMA, "node": node, "now_s": time.time(), "max_command_age_s": max_age_s})
