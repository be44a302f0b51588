"""Operator commands as the grounding node receives them: stop words, payloads, command ids, answers
to clarification questions and the question waiting for one (pure: no I/O, times passed in).

A stop is recognised before any grounding, from the words alone, so it is published within
the subscriber callback: the whole utterance must be a stop ("stop", "halt!", "please stop
now", "stop the robot", "emergency stop", "cancel that", "never mind"). A stop word with a
place is a navigation command and is grounded as one ("stop next to the fridge", "go to the
bus stop", "halt at the door").

A payload is plain text, JSON `{"text": ..., "id": ...}` (a command), or JSON
`mapg-clarification-answer/1` (the answer to a question the node asked):

    {"schema": "mapg-clarification-answer/1", "clarification_id": "<from the result>",
     "option_id": "<one of the result's options[*].option_id>", "id": "<optional answer id>"}

`Clarifications` keeps the one question waiting for an answer (a robot has one operator intent at
a time): a new command or a stop supersedes it, it expires after `grounding_node.clarification_timeout_s`,
and answering it closes it; each of these, an unknown id and an option it did not offer is one
sentence (`AnswerError`, with `reason`).
"""

from __future__ import annotations

import copy
import dataclasses
import itertools
import json
import re
import threading
import time
from collections import OrderedDict
from dataclasses import dataclass
from typing import Any

from mapg_robot.errors import MapgError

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

    def as_command(self, text: str) -> Command:
        """The command record of this answer (its own id and receipt time, the question's text)."""
        return Command(text, self.id, self.recv_ns, self.source)


def _answer(doc: dict[str, Any], cid: Any, ids: CommandIds, source: str, recv_ns: int) -> Answer:
    if doc.get("schema") != ANSWER_SCHEMA:
        raise MapgError(f"unknown message schema {str(doc.get('schema'))[:40]!r}: send command text, "
                        f'{{"text": ..., "id": ...}} or a {ANSWER_SCHEMA} answer')
    qid, oid = doc.get("clarification_id"), doc.get("option_id")
    if not isinstance(qid, str) or not qid or not isinstance(oid, (str, int)) or isinstance(oid, bool) \
            or not str(oid):
        raise MapgError(f'a {ANSWER_SCHEMA} answer needs "clarification_id" and "option_id" strings (from the '
                        "clarification result)")
    return Answer(qid, str(oid), str(cid) if cid is not None else ids.next(), recv_ns, source)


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
    cid = None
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
    if not raw:
        raise MapgError("the command is empty: send the text to ground, e.g. 'go to the fridge'")
    if len(raw) > MAX_COMMAND_CHARS:
        raise MapgError(f"the command is {len(raw)} characters long; at most {MAX_COMMAND_CHARS} are accepted")
    return Command(raw, str(cid) if cid is not None else ids.next(), recv_ns, source)


# ---------------------------------------------------------------------------- the question waiting
class AnswerError(MapgError):
    """An answer that cannot be applied; `reason`: unknown | expired | answered | superseded | not_offered."""

    def __init__(self, reason: str, message: str):
        super().__init__(message)
        self.reason = reason


@dataclass
class Pending:
    """A question waiting for its answer: what was asked about what, and how grounding resumes.

    `parsed`: the Orchestrator's result (the clauses, not parsed again); `pins`: referent keys
    ("clauses[0].anchor") already fixed by earlier answers -> node id; `subject`: what this
    question is about (a referent key, or "clauses[i]" for a frame question)."""

    id: str
    command: Command
    parsed: Any
    pins: dict[str, str]
    subject: str
    kind: str
    options: list[dict[str, Any]]
    asked_ns: int
    expires_ns: int
    graph_version: int | None = None
    closed: str = ""  # why it is no longer open (part of a sentence), "" while open
    reason: str = ""  # AnswerError.reason for a late answer

    def option(self, option_id: str) -> dict[str, Any] | None:
        return next((o for o in self.options if str(o.get("option_id")) == option_id), None)

    def resume(self, opt: dict[str, Any]) -> tuple[Any, dict[str, str]]:
        """(parsed, pins) to ground again with `opt` chosen: a frame option sets that clause's frame,
        any other pins the referent the question was about to the node the option names."""
        parsed, pins = self.parsed, dict(self.pins)
        if "frame" in opt:  # subject "clauses[i]"
            i = _clause_index(self.subject)
            clauses = list(parsed.query.clauses)
            clauses[i] = dataclasses.replace(clauses[i], frame=opt["frame"])
            parsed = dataclasses.replace(parsed, query=dataclasses.replace(parsed.query, clauses=clauses))
        else:
            pins[self.subject] = str(opt.get("id"))
        return parsed, pins


class Clarifications:
    """The question waiting for an answer, and the recently closed ones (to say why an answer is late)."""

    def __init__(self, prefix: str, timeout_s: float, remember: int = 64):
        self.prefix, self.timeout_ns = prefix, int(timeout_s * 1e9)
        self._seq = itertools.count(1)
        self._lock = threading.Lock()
        self.open: Pending | None = None
        self._closed: OrderedDict[str, Pending] = OrderedDict()
        self._remember = remember

    def ask(self, cmd: Command, parsed: Any, pins: dict[str, str], subject: str, kind: str,
            options: list[dict[str, Any]], graph_version: int | None, now_ns: int | None = None) -> Pending:
        """Open a question (superseding the one waiting, if any); returns it with its new id."""
        now = now_ns or time.time_ns()
        p = Pending(f"{self.prefix}-q{next(self._seq)}", cmd, parsed, dict(pins), subject, kind, list(options), now,
                    now + self.timeout_ns, graph_version)
        with self._lock:
            self._close_open(f"superseded by the newer question {p.id}", "superseded")
            self.open = p
        return p

    def supersede(self, cmd: Command) -> None:
        """A new command (or a stop) came: the question waiting is no longer answered."""
        with self._lock:
            self._close_open(f"superseded by the command '{cmd.text[:60]}' ({cmd.id})", "superseded")

    def take(self, ans: Answer) -> tuple[Pending, dict[str, Any]]:
        """The question `ans` answers and the chosen option, closing the question; AnswerError otherwise."""
        qid = ans.clarification_id
        with self._lock:
            p = self.open
            if p is not None and p.id == qid and ans.recv_ns > p.expires_ns:
                self._close_open(f"expired {self.timeout_ns / 1e9:g} s after it was asked", "expired")
            if self.open is None or self.open.id != qid:
                old = self._closed.get(qid)
                if old is not None:
                    raise AnswerError(old.reason, f"clarification {qid} was {old.closed}; answer the question "
                                      "that is open or type the command again")
                now = f"the open question is {self.open.id}" if self.open else "no question is waiting for an answer"
                raise AnswerError("unknown", f"there is no clarification {qid[:60]!r} on this grounding node ({now})")
            p = self.open
            opt = p.option(ans.option_id)
            if opt is None:
                offered = ", ".join(str(o.get("option_id")) for o in p.options)
                raise AnswerError("not_offered", f"clarification {qid} did not offer option {ans.option_id[:60]!r} "
                                  f"(it offers: {offered}); the question is still open")
            self._close_open(f"already answered with option {ans.option_id} (answer {ans.id})", "answered")
        return p, opt

    def find(self, qid: str) -> Pending | None:
        """The open or a recently closed question with this id."""
        with self._lock:
            return self.open if self.open is not None and self.open.id == qid else self._closed.get(qid)

    def _close_open(self, why: str, reason: str) -> None:
        p, self.open = self.open, None
        if p is None:
            return
        p.closed, p.reason = why, reason
        self._closed[p.id] = p
        while len(self._closed) > self._remember:
            self._closed.popitem(last=False)


_INTERROGATIVES = ("where", "what", "which", "is there", "are there", "show me where", "tell me where",
                   "can you see", "do you see", "do we have")


def is_question(text: str, query_type: str | None, verb: str | None) -> bool:
    """True for a question about the map ("where is ...?", "what is left of ...?"): answered, not driven to.

    Object-to-object queries are questions; an object-to-world one is a question when it has no
    motion verb and asks ("where ...", or ends with '?'). "can you go to the fridge?" has a verb:
    a command; "2 m left of the sofa" has neither: a command."""
    if query_type == "object_to_object":
        return True
    if verb:
        return False
    t = " ".join(_WORD.findall(text.lower()))
    return t.startswith(_INTERROGATIVES) or text.rstrip().endswith("?")


# ---------------------------------------------------------------------------- resuming a grounding
def _clause_index(key: str) -> int:
    m = re.match(r"clauses\[(\d+)\]", key)
    if m is None:
        raise MapgError(f"the question is about {key!r}, which names no clause of the command")
    return int(m.group(1))


def pinned_grounder(grounder: Any, parsed: Any, pins: dict[str, str], graph: Any) -> Any:
    """A shallow copy of `grounder` whose Grounding Agent answers the pinned referents (keys as the
    Verifier names them: "clauses[0].anchor", "clauses[1].anchor2", "target") with the chosen node.
    MapgError when a chosen node left the map or the key names nothing of `parsed`."""
    refs: dict[int, str] = {}
    for key, node_id in pins.items():
        if node_id not in graph.objects and node_id not in graph.rooms:
            raise MapgError(f"'{node_id}' is no longer in the map; type the command again")
        if key == "target":
            ref = parsed.target
        else:
            i = _clause_index(key)
            ref = getattr(parsed.query.clauses[i], key.partition(".")[2], None) \
                if i < len(parsed.query.clauses) else None
        if ref is None:
            raise MapgError(f"the answer is about {key!r}, which this command does not have")
        refs[id(ref)] = node_id
    g = copy.copy(grounder)
    g.agent = _PinnedAgent(grounder.agent, refs)
    return g


class _PinnedAgent:
    """A Grounding Agent whose beliefs for the chosen referents (by identity: the clauses are the
    question's, not parsed again) are the operator's choice with probability 1."""

    def __init__(self, agent: Any, pins: dict[int, str]):
        self.agent, self.pins = agent, pins

    def __getattr__(self, name: str) -> Any:
        return getattr(self.agent, name)

    def resolve_many(self, referents: Any, graph: Any, robot_pose: Any = None) -> list:
        from mapg_robot.grounding.referents import Belief

        out = self.agent.resolve_many(referents, graph, robot_pose)
        done = set()
        for k, ref in enumerate(referents):
            node_id = self.pins.get(id(ref))
            if node_id is None:
                continue
            node = graph.objects.get(node_id) or graph.rooms.get(node_id)
            out[k] = Belief(ref, "room" if node_id in graph.rooms else "object", [(node_id, 1.0)], margin=1.0,
                            labels={node_id: node.label}, considered=1,
                            notes=[f"{node_id} chosen by the operator (the answer to a clarification)"])
            done.add(id(ref))
        if done != set(self.pins):
            raise MapgError("the answer could not be applied: grounding did not resolve the referent it chose; "
                            "type the command again")
        return out
