"""The clarification question a grounding node keeps open, and grounding resumed from its answer.

`Clarifications` keeps the one question waiting for an answer (a robot has one operator intent at
a time): a new command or a stop supersedes it, it expires after `grounding_node.clarification_timeout_s`,
and answering it closes it; each of these, an unknown id and an option it did not offer is one
sentence (`AnswerError`, with `reason`). `Pending.resume` + `pinned_grounder` ground the same
parsed clauses again with the chosen anchor pinned or the chosen frame set (no second parse);
"get as close as you can" grounds them again with any reachable pose accepted, "go to that spot"
as a go-command, and "no, never mind" grounds nothing (grounding/options.py names the kinds).
Pure: no I/O, times passed in. The answer message itself is parsed in nodes/commands.py.
"""

from __future__ import annotations

import copy
import dataclasses
import itertools
import re
import threading
import time
from collections import OrderedDict
from dataclasses import dataclass
from typing import Any

from mapg_robot.errors import MapgError
from mapg_robot.grounding.options import reply_option, yes_no
from mapg_robot.nodes.commands import Answer, Command
from mapg_robot.nodes.results import grounding_result_doc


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

    def resume(self, opt: dict[str, Any]) -> tuple[Any, dict[str, str], str]:
        """(parsed, pins, how) to ground again with `opt` chosen. `how`: "ground" (a frame option sets
        that clause's frame, an anchor option pins the referent the question was about to the node
        it names), "closest" (the same clauses, any reachable pose), "drive" (the described spot as a
        go-command) or "decline" (nothing to ground)."""
        parsed, pins = self.parsed, dict(self.pins)
        kind = opt.get("kind")
        if kind == "decline":
            return parsed, pins, "decline"
        if kind == "closest":
            return parsed, pins, "closest"
        if kind == "spot":  # "what is 2 m left of X?" found no object: drive to the spot it names
            q = dataclasses.replace(parsed.query, type="object_to_world")
            return dataclasses.replace(parsed, query=q), pins, "drive"
        if "frame" in opt:  # subject "clauses[i]"
            i = _clause_index(self.subject)
            clauses = list(parsed.query.clauses)
            clauses[i] = dataclasses.replace(clauses[i], frame=opt["frame"])
            parsed = dataclasses.replace(parsed, query=dataclasses.replace(parsed.query, clauses=clauses))
        else:
            pins[self.subject] = str(opt.get("id"))
        return parsed, pins, "ground"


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


def typed_reply(p: Pending | None, cmd: Command) -> Answer | dict[str, Any] | None:
    """A command typed while question `p` waits that only replies to it ("yes", "no thanks", "2", an
    option's words) as its Answer; a bare yes / no to a choice between several options as an error
    record (kind "bad_answer", reason "not_offered": the question stays open); else None (a command)."""
    if p is None:
        return None
    k = reply_option(cmd.text, p.options)
    if k is not None:
        return Answer(p.id, str(p.options[k].get("option_id")), cmd.id, cmd.recv_ns, cmd.source)
    if yes_no(cmd.text) is None:
        return None
    to = {"clarification_id": p.id, "option_id": None, "command_id": p.command.id, "reason": "not_offered",
          "reply": cmd.text}
    return grounding_result_doc(cmd, "error", f"'{cmd.text[:40]}' does not answer the question about "
                                f"'{p.command.text[:60]}': choose 1-{len(p.options)} or say which one; the "
                                "question is still open", kind="bad_answer", answer_to=to)


def declined_doc(cmd: Command, opt: dict[str, Any], answer_to: dict[str, Any]) -> dict[str, Any]:
    """The result of "no, never mind": nothing is grounded, nothing moves."""
    return grounding_result_doc(cmd, "declined", f"OK, I will not go: you answered '{opt.get('text', 'no')}'; "
                                "nothing moves", kind="declined", answer_to=answer_to)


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
        from mapg_robot.grounding.belief import Belief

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
