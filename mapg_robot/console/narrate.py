"""What is happening, in one sentence each: the status line of both consoles (pure, no I/O).

`Narrator.update(kind, value)` takes ConsoleClient updates and returns the notices they imply,
each `{"level": "info" | "warn" | "error", "text": one sentence, "status": chip or None}`:
arrival, every cancel / stop with its reason, refusals (a refused trajectory or teleop), control
deadline misses, stale localisation, the collision monitor stopping or slowing, failed plans,
failed commands, a missing anchor ("there is no X in the map"), and every node whose health turns
WARN / ERROR (mapping lag, dropped sensor data, waiting for sensors) or back to OK.
`Narrator.silent(now_ns)` names nodes whose status stopped arriving (stuck or gone).
The web console sends them as `notice` events; the terminal prints them.
"""

from __future__ import annotations

import threading
import time
from typing import Any

LEVELS = {0: "info", 1: "warn", 2: "error", 3: "warn"}
MOVING = ("following", "moving", "replanning", "rotating", "starting")  # a cancel of nothing moving is no news


def _sentence(text: str) -> str:
    text = " ".join(str(text).split())
    return text if not text or text[-1] in ".!?" else text + "."


def notice(level: str, text: str, status: str | None = None) -> dict[str, Any]:
    return {"level": level, "text": _sentence(text), "status": status}


class Narrator:
    """Change detection over the streams (thread-safe: hooks run on bus threads)."""

    def __init__(self, silent_after_s: float = 5.0):
        self.silent_after_s = silent_after_s
        self._lock = threading.Lock()
        self._control: dict[str, Any] = {}
        self._levels: dict[str, int] = {}
        self._seen_ns: dict[str, int] = {}
        self._silent: set[str] = set()
        self.closed = threading.Event()
        self.repeat_s = 5.0  # deadline misses: said at most this often (they come in bursts under load)
        self._deadline_said_s = -1e9

    def update(self, kind: str, value: Any) -> list[dict[str, Any]]:
        with self._lock:
            if kind == "reset":
                return [notice("warn", f"Map view reset: {value}", "idle")]
            if kind == "control_state" and isinstance(value, dict):
                return self._control_state(value)
            if kind == "status":
                return self._status(*value)
            if kind == "plan_result" and isinstance(value, dict):
                return self._plan(value)
            if kind == "grounding_result" and isinstance(value, dict):
                return self._result(value)
        return []

    # ------------------------------------------------------------------ control
    def _control_state(self, st: dict[str, Any]) -> list[dict[str, Any]]:
        prev, self._control = self._control, st
        out: list[dict[str, Any]] = []
        status, reason = str(st.get("status") or ""), str(st.get("reason") or "")
        if status != prev.get("status"):  # a stale reason that only counts the age up is no news
            if status == "arrived":
                out.append(notice("info", "Arrived at the goal", "arrived"))
            elif status in ("cancelled", "stopped") and (prev.get("status") in MOVING or not prev):
                out.append(notice("warn", f"Motion {status}: {reason or 'no reason given'}", "stopped"))
            elif status == "stale" and prev:
                out.append(notice("error", f"Stopped, localisation is stale: {reason or 'no recent pose'}", "error"))
            elif status in ("diverged", "error", "timeout"):
                out.append(notice("error", f"Follower {status}: {reason}", "error"))
        missed, before = int(st.get("missed_deadlines") or 0), int(prev.get("missed_deadlines") or 0)
        if prev and missed > before and time.monotonic() - self._deadline_said_s >= self.repeat_s:
            self._deadline_said_s = time.monotonic()
            out.append(notice("warn", f"The control loop missed its deadline ({missed} late ticks so far, longest gap "
                                      f"{st.get('max_gap_ms')} ms)"))
        lost, lost_before = st.get("peers_lost") or [], prev.get("peers_lost") or []
        if lost and lost != lost_before:
            out.append(notice("error", f"Node(s) {', '.join(lost)} gone: the base is stopped and new trajectories "
                                       "are refused", "error"))
        elif lost_before and not lost:
            out.append(notice("info", f"Node(s) {', '.join(lost_before)} are back"))
        out += self._collision(st.get("collision") or {}, prev.get("collision") or {})
        tele, tele_before = st.get("teleop") or {}, prev.get("teleop") or {}
        if tele.get("message") and tele.get("message_ns") != tele_before.get("message_ns"):
            refused = "refused" in tele["message"] or "stopped" in tele["message"]
            chip = "moving" if tele.get("active") else (None if "refused" in tele["message"] else "idle")
            out.append(notice("warn" if refused else "info", str(tele["message"]).capitalize(), chip))
        return out

    @staticmethod
    def _collision(c: dict[str, Any], before: dict[str, Any]) -> list[dict[str, Any]]:
        act = c.get("action")
        if not act or (act, c.get("source")) == (before.get("action"), before.get("source")):
            return []
        if act == "stop":
            return [notice("error", f"Collision monitor stops the base: {c.get('reason') or c.get('source')}")]
        if act == "slowdown" and before.get("action") != "slowdown":
            return [notice("warn", f"Collision monitor slows the base: {c.get('reason') or c.get('source')}")]
        return []

    # ------------------------------------------------------------------ nodes
    def _status(self, name: str, health: Any) -> list[dict[str, Any]]:
        level, before = int(health.level), self._levels.get(name)
        self._levels[name] = level
        self._seen_ns[name] = int(getattr(health, "recv_ns", 0) or time.time_ns())
        back = name in self._silent
        self._silent.discard(name)
        if level == before and not back:
            return []
        if name == "control" and level <= 1 and not back:  # its state (cancel, stale, ...) is said already
            return []
        if level == 0:
            return [] if before in (None, 0) and not back else [notice("info", f"{name}: ok again ({health.message})")]
        return [notice(LEVELS.get(level, "warn"), f"{name}: {health.message}")]

    def silent(self, now_ns: int | None = None) -> list[dict[str, Any]]:
        """Nodes whose status stopped arriving for `silent_after_s` (once each until it comes back)."""
        now = time.time_ns() if now_ns is None else now_ns
        out = []
        with self._lock:
            for name, seen in self._seen_ns.items():
                age = (now - seen) * 1e-9
                if age > self.silent_after_s and name not in self._silent and self._levels.get(name) != 3:
                    self._silent.add(name)
                    out.append(notice("error", f"{name}: no status for {age:.0f} s (stuck, or gone)"))
        return out

    # ------------------------------------------------------------------ plans and commands
    @staticmethod
    def _plan(p: dict[str, Any]) -> list[dict[str, Any]]:
        st = str(p.get("status") or "")
        if st in ("planned", "fallback", ""):
            return []
        if st == "cancelled":
            return [notice("warn", f"Plan cancelled: {p.get('message') or 'no reason given'}", "stopped")]
        return [notice("error", f"Plan {st}: {p.get('message') or p.get('error') or 'no reason given'}", "error")]

    @staticmethod
    def _result(r: dict[str, Any]) -> list[dict[str, Any]]:
        st = r.get("status")
        if st == "clarification" and r.get("clarification_kind") == "absent_anchor":
            return [notice("warn", str(r.get("clarification") or "That is not in the map"), "not-found")]
        if st == "error" and r.get("kind") == "bad_answer":  # a refused answer: the question may still be open
            still_open = (r.get("answer_to") or {}).get("reason") == "not_offered"
            return [notice("warn", str(r.get("message") or "the answer was refused"),
                           "clarification" if still_open else "error")]
        if st == "error":
            return [notice("error", str(r.get("message") or r.get("error") or "the command failed"), "error")]
        return []


def attach(client: Any, emit: Any, narrator: Narrator | None = None) -> Narrator:
    """Hook a Narrator to every stream of `client`; `emit(notice)` for each notice (on bus threads)."""
    nar = narrator or Narrator()

    def hook(kind: str, value: Any) -> None:
        for n in nar.update(kind, value):
            emit(n)

    client.on(None, hook)
    return nar


def web_notices(console: Any) -> Narrator:
    """The web console's notices: every one broadcast as {"type": "notice", ...}; silent nodes checked each second."""
    import asyncio

    loop = console.loop

    def emit(n: dict[str, Any]) -> None:
        if not loop.is_closed():
            loop.call_soon_threadsafe(console.broadcast, {"type": "notice", **n})

    nar = attach(console.client, emit)

    async def watch() -> None:
        while True:
            await asyncio.sleep(1.0)
            for n in nar.silent():
                console.broadcast({"type": "notice", **n})

    console.notice_task = loop.create_task(watch())
    return nar


def terminal_notices(client: Any, out: Any) -> Narrator:
    """The terminal console's notices: one "status: ..." line each; silent nodes checked each second."""
    nar = attach(client, lambda n: out(f"status: {n['text']}"))

    def watch() -> None:
        while not nar.closed.wait(1.0):
            for n in nar.silent():
                out(f"status: {n['text']}")

    threading.Thread(target=watch, daemon=True, name="console-notices").start()
    return nar
