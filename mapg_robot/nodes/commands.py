"""Operator commands as the grounding node receives them: stop words, payloads, command ids and
answers to clarification questions (pure: no I/O, times passed in).

A stop is recognised before any grounding, from the words alone, so it is published within
the subscriber callback: the whole utterance must be a stop ("stop", "halt!", "please stop
now", "stop the robot", "emergency stop", "cancel that", "never mind"). A stop word with a
place is a navigation command and is grounded as one ("stop next to the fridge", "go to the
bus stop", "halt at the door").

A payload is plain text, JSON `{"text": ..., "id": ...}` (a command), or JSON
`mapg-clarification-answer/1` (the answer to a question the node asked):

    {"schema": "mapg-clarification-answer/1", "clarification_id": "<from the result>",
     "option_id": "<one of the result's options[*].option_id>", "id": "<optional answer id>"}
The question waiting for such an answer, and grounding resumed from it, are nodes/clarify.py.

Either JSON form may carry its age (the consoles always send it, console/link.py): `"sent_s"`, the
sender's wall clock at sending (s), `"clock_offset_s"`, the sender's estimate of (receiver's clock -
its own) from its pings (null: clocks taken as synchronised), and `"origin"` + `"seq"`, the sender's
instance and its monotonic command count. The receiver judges them (nodes/command_age.py).
"""

from __future__ import annotations

import itertools
import json
import math
import re
import time
from dataclasses import dataclass
from typing import Any

from mapg_robot.errors import MapgError
from mapg_robot.grounding.options import is_question  # noqa: F401  (re-exported: the node's import)

STOP, CANCEL = "stop", "cancel"
ANSWER_SCHEMA = "mapg-clarification-answer/1"
_STOP_WORDS = {"stop": STOP, "halt": STOP, "freeze": STOP, "estop": STOP, "whoa": STOP,
               "cancel": CANCEL, "abort": CANCEL, "nevermind": CANCEL}
# words that may surround a stop word without making it a place ("stop the robot right now please")
_FILLER = {"please", "pls", "robot", "now", "right", "immediately", "hey", "ok", "okay", "the", "it", "that", "this",
           "everything", "all", "motion", "moving", "movement", "driving", "command", "goal", "navigation", "mission",
           "emergency", "here", "there", "you", "your", "go", "going", "just", "quick", "quickly", "again", "fully"}
_PHRASES = ((r"\be[\s-]?stop\b", "estop"), (r"\bnever\s+mind\b", "nevermind"), (r"\bat\s+once\b", "now"),
            (r"\bright\s+away\b", "now"), (r"\bstop\s+it\b", "stop"))
_WORD = re.compile(r"[a-z]+")
MAX_COMMAND_CHARS = 1000


def stop_kind(text: str) -> str | None:
    """"stop" or "cancel" when the whole utterance asks the base to stop, else None (see the module doc)."""
    t = text.lower()
    for pattern, repl in _PHRASES:
        t = re.sub(pattern, repl, t)
    words = _WORD.findall(t)
    kinds = [_STOP_WORDS[w] for w in words if w in _STOP_WORDS]
    if not kinds or any(w not in _STOP_WORDS and w not in _FILLER for w in words):
        return None
    return STOP if STOP in kinds else CANCEL


@dataclass(frozen=True)
class Command:
    """One received command: its text, id (given by the sender or assigned here) and receipt time."""

    text: str
    id: str
    recv_ns: int
    source: str  # "topic" | "query"
    stamp: Stamp | None = None  # when the sender sent it (None: plain text, no age)


@dataclass(frozen=True)
class Stamp:
    """A command's age fields: sent at `sent_ns` on the receiver's clock (the sender's clock + its offset
    estimate), command `seq` of sender instance `origin` (None when not given)."""

    sent_ns: int
    origin: str | None = None
    seq: int | None = None
    offset_known: bool = True


def _number(doc: dict[str, Any], key: str) -> float | None:
    v = doc.get(key)
    if v is None:
        return None
    try:
        ok = not isinstance(v, bool) and isinstance(v, (int, float)) and math.isfinite(float(v))
    except OverflowError:  # an integer beyond any float
        ok = False
    if not ok:
        raise MapgError(f'the "{key}" of a JSON command must be a finite number of seconds')
    return float(v)


def parse_stamp(doc: dict[str, Any]) -> Stamp | None:
    """The Stamp of a JSON command or answer (None without "sent_s"); MapgError for malformed fields."""
    sent = _number(doc, "sent_s")
    if sent is None:
        return None
    offset = _number(doc, "clock_offset_s")
    origin, seq = doc.get("origin"), doc.get("seq")
    if origin is not None and (not isinstance(origin, str) or not 0 < len(origin) <= 64):
        raise MapgError('the "origin" of a JSON command must be a string of 1 to 64 characters')
    if seq is not None and (isinstance(seq, bool) or not isinstance(seq, int) or seq < 0):
        raise MapgError('the "seq" of a JSON command must be a non-negative integer')
    return Stamp(int(round((sent + (offset or 0.0)) * 1e9)), origin, seq, offset is not None)


class CommandIds:
    """Command ids unique across restarts: '<node start, hex seconds>-<sequence>'."""

    def __init__(self, start_ns: int | None = None):
        self.prefix = f"{(start_ns or time.time_ns()) // 1_000_000_000:x}"
        self._seq = itertools.count(1)

    def next(self) -> str:
        return f"{self.prefix}-{next(self._seq)}"


@dataclass(frozen=True)
class Answer:
    """One received answer to a clarification: which question, which of its options."""

    clarification_id: str
    option_id: str
    id: str
    recv_ns: int
    source: str  # "topic" | "query"
    stamp: Stamp | None = None

    def as_command(self, text: str) -> Command:
        """The command record of this answer (its own id and receipt time, the question's text)."""
        return Command(text, self.id, self.recv_ns, self.source, self.stamp)


def _answer(doc: dict[str, Any], cid: Any, ids: CommandIds, source: str, recv_ns: int) -> Answer:
    if doc.get("schema") != ANSWER_SCHEMA:
        raise MapgError(f"unknown message schema {str(doc.get('schema'))[:40]!r}: send command text, "
                        f'{{"text": ..., "id": ...}} or a {ANSWER_SCHEMA} answer')
    qid, oid = doc.get("clarification_id"), doc.get("option_id")
    if not isinstance(qid, str) or not qid or not isinstance(oid, (str, int)) or isinstance(oid, bool) \
            or not str(oid):
        raise MapgError(f'a {ANSWER_SCHEMA} answer needs "clarification_id" and "option_id" strings (from the '
                        "clarification result)")
    return Answer(qid, str(oid), str(cid) if cid is not None else ids.next(), recv_ns, source, parse_stamp(doc))


def parse_command(payload: bytes | str | None, ids: CommandIds, source: str,
                  recv_ns: int | None = None) -> Command | Answer:
    """A Command (plain UTF-8 text, or JSON {"text": ..., "id": ...}) or an Answer (JSON with
    "schema": "mapg-clarification-answer/1") from a topic or query payload.

    Raises MapgError (one sentence) for an empty, non-UTF-8, oversized or malformed payload."""
    if payload is None:
        raise MapgError("the command is empty: send the text to ground, e.g. 'go to the fridge'")
    try:
        raw = payload.decode("utf-8") if isinstance(payload, (bytes, bytearray, memoryview)) else str(payload)
    except UnicodeDecodeError:
        raise MapgError("the command is not UTF-8 text") from None
    raw = raw.strip()
    recv_ns = recv_ns or time.time_ns()
    cid, stamp = None, None
    if raw.startswith("{"):
        try:
            doc = json.loads(raw)
        except ValueError:
            raise MapgError("the command looks like JSON but does not parse; send plain text or "
                            '{"text": "...", "id": "..."}') from None
        if not isinstance(doc, dict):
            raise MapgError('a JSON command must be an object, e.g. {"text": "go to the fridge", "id": "c1"}')
        cid = doc.get("id")
        if cid is not None and (not isinstance(cid, (str, int)) or isinstance(cid, bool)):
            raise MapgError('the "id" of a JSON command must be a string or an integer')
        if "schema" in doc or "clarification_id" in doc:
            return _answer(doc, cid, ids, source, recv_ns)
        if not isinstance(doc.get("text"), str):
            raise MapgError('a JSON command needs a "text" string, e.g. {"text": "go to the fridge", "id": "c1"}')
        raw = doc["text"].strip()
        stamp = parse_stamp(doc)
    if not raw:
        raise MapgError("the command is empty: send the text to ground, e.g. 'go to the fridge'")
    if len(raw) > MAX_COMMAND_CHARS:
        raise MapgError(f"the command is {len(raw)} characters long; at most {MAX_COMMAND_CHARS} are accepted")
    return Command(raw, str(cid) if cid is not None else ids.next(), recv_ns, source, stamp)
