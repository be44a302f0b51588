"""Clarification answers as first-class replies: a real grounding node on the fixed map
logs/default.gt.json over loopback Zenoh, asked through its command queryable and topic.

A question with options stays open with its parsed clauses; a mapg-clarification-answer/1 reply
resumes grounding with the chosen anchor (or frame) fixed and without parsing again. Late,
unknown, repeated, superseded answers and options not offered get one sentence and move nothing.
Expected anchors and distances come from the ground-truth JSON, not from the node.
"""

from __future__ import annotations

import json
import math
import threading
import time

import pytest

from mapg_robot.nodes.commands import ANSWER_SCHEMA
from tests.console_rig import GT, GroundingRig

OBJECTS = {o["id"]: o for o in json.loads(GT.read_text())["objects"]}
CHAIRS = sorted(i for i, o in OBJECTS.items() if o["label"] == "chair")
POSE = (4.0, 7.5, 0.0)  # living room, facing the sofa, which faces the robot: its left and ours are opposite


class Inbox:
    def __init__(self):
        self.items, self.lock = [], threading.Lock()

    def __call__(self, msg, _info):
        with self.lock:
            self.items.append(msg)

    def snapshot(self) -> list:
        with self.lock:
            return list(self.items)


class Rig(GroundingRig):
    """A grounding node (own bus, listening) and a probe bus that asks it and listens to its outputs."""

    def __init__(self, timeout_s: float = 60.0):
        def configure(cfg) -> None:
            cfg.verifier.ask_on_frame_ambiguity = True  # so "left of the sofa" asks which frame
            cfg.grounding_node.clarification_timeout_s = timeout_s

        super().__init__(GT, 31, configure=configure)
        gn = self.cfg.grounding_node
        self.results, self.cancels, self.goals = Inbox(), Inbox(), Inbox()
        self.probe.subscribe(gn.result_topic, "std_msgs/msg/String", self.results)
        self.probe.subscribe(gn.cancel_topic, "std_msgs/msg/String", self.cancels)
        self.probe.subscribe(gn.goal_candidates_topic, "nav_msgs/msg/Path", self.goals)
        self.command_pub = self.probe.publisher(gn.command_topic, "std_msgs/msg/String")
        self.command_pub.wait_for_subscribers(5.0)

    def answer(self, question: dict, option_id: str, **extra) -> dict:
        return self.ask({"schema": ANSWER_SCHEMA, "clarification_id": question["clarification_id"],
                         "option_id": option_id, **extra})

    def goal_stamps(self) -> set[int]:
        return {int(m.header.stamp.sec) * 10**9 + int(m.header.stamp.nanosec) for m in self.goals.snapshot()}


@pytest.fixture(scope="module")
def rig():
    r = Rig()
    try:
        yield r
    finally:
        r.close()


def _wait(pred, timeout_s: float, what: str):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if (got := pred()):
            return got
        time.sleep(0.02)
    raise AssertionError(f"timed out waiting for {what}")


def _one_sentence(msg: str) -> None:
    assert msg and "\n" not in msg and "Traceback" not in msg and len(msg) < 300, msg


def _chair_question(rig) -> dict:
    q = rig.ask("go to the chair")
    assert q["status"] == "clarification" and q["clarification_kind"] == "ambiguous_anchor", q["message"]
    assert q["clarification_id"] and q["clarification_subject"] == "clauses[0].anchor"
    assert sorted(o["option_id"] for o in q["options"]) == CHAIRS  # every chair of the map, named by its id
    assert q["clarification_expires_ns"] > q["stamp_ns"]
    return q


def test_answer_fixes_the_chosen_anchor_without_parsing_again(rig):
    goals = {}
    for chosen in ("chair_3", "chair_1"):
        q = _chair_question(rig)
        assert "parse" in q["timings_ms"]
        a = rig.answer(q, chosen, id=f"answer-{chosen}")
        assert a["status"] == "grounded" and a["will_move"], a["message"]
        assert a["command_id"] == f"answer-{chosen}" and a["query"] == "go to the chair"
        assert a["answer_to"] == {"clarification_id": q["clarification_id"], "option_id": chosen,
                                  "command_id": q["command_id"], "reason": None}
        assert a["anchor"]["id"] == chosen and a["anchor"]["belief"] == [[chosen, 1.0]]
        assert "parse" not in a["timings_ms"]  # the question's clauses, not parsed again
        assert a["clauses"] == q["clauses"]
        # the goal is "near" the chosen chair: within 1 m beyond its box (design notes §3; ground truth)
        o = OBJECTS[chosen]
        gx, gy, _ = a["goal_xyz"]
        assert math.hypot(gx - o["center"][0], gy - o["center"][1]) <= math.hypot(*o["size"][:2]) / 2 + 1.05
        # the same goal as the command typed with the option's words ("the white one" -> "the white chair")
        words = next(o for o in q["options"] if o["option_id"] == chosen)["description"]
        typed = rig.ask(f"go to the {words.removeprefix('the ').removesuffix(' one')} chair")
        assert typed["status"] == "grounded" and typed["anchor"]["id"] == chosen, typed["message"]
        # (typed, the belief keeps ~2 % on the other chairs: the peak may move by one 5 cm cell)
        assert a["goal_xyz"] == pytest.approx(typed["goal_xyz"], abs=0.075)
        assert a["nav_pose"][:2] == pytest.approx(typed["nav_pose"][:2], abs=0.075)
        # the goal goes out to the planner, stamped with the answer's receipt time
        _wait(lambda: a["stamp_ns"] in rig.goal_stamps(), 5.0, "the goal candidates of the answer")
        goals[chosen] = a["goal_xyz"]
    assert goals["chair_3"] != goals["chair_1"]  # the choice decides the goal


def test_a_second_question_keeps_the_first_answer(rig):
    q1 = rig.ask("go between the armchair and the cupboard")
    assert q1["status"] == "clarification" and q1["clarification_subject"] == "clauses[0].anchor"
    assert {o["option_id"] for o in q1["options"]} == {i for i, o in OBJECTS.items() if o["label"] == "armchair"}
    q2 = rig.answer(q1, "armchair_2")
    assert q2["status"] == "clarification" and q2["clarification_subject"] == "clauses[0].anchor2"
    assert q2["clarification_id"] != q1["clarification_id"] and q2["anchor"]["id"] == "armchair_2"
    cupboard = q2["options"][0]["option_id"]
    a = rig.answer(q2, cupboard)
    assert a["status"] == "grounded", a["message"]
    assert a["anchor"]["id"] == "armchair_2" and a["answer_to"]["clarification_id"] == q2["clarification_id"]
    # "between" puts the goal between the two chosen objects (ground truth centres)
    (ax, ay), (cx, cy) = (OBJECTS["armchair_2"]["center"][:2], OBJECTS[cupboard]["center"][:2])
    gx, gy, _ = a["goal_xyz"]
    span = math.hypot(cx - ax, cy - ay)
    assert math.hypot(gx - ax, gy - ay) < span and math.hypot(gx - cx, gy - cy) < span


def test_frame_question_is_answered_with_the_chosen_frame(rig):
    rig.publish_pose(POSE)
    for frame, cue in (("intrinsic", "go 1 m to the sofa's left"),
                       ("relative", "go 1 m to the left of the sofa from my view")):
        q = rig.ask("go 1 m to the left of the sofa")
        assert q["status"] == "clarification" and q["clarification_kind"] == "ambiguous_frame", q["message"]
        assert q["clarification_subject"] == "clauses[0]"
        assert sorted(o["option_id"] for o in q["options"]) == ["intrinsic", "relative"]
        a = rig.answer(q, frame)
        assert a["status"] == "grounded" and a["frame"] == frame, a["message"]
        assert a["clauses"][0]["frame"] == frame and "parse" not in a["timings_ms"]
        typed = rig.ask(cue)  # the same reading asked for in words
        assert typed["status"] == "grounded" and typed["frame"] == frame
        assert a["goal_xyz"] == pytest.approx(typed["goal_xyz"], abs=0.02)
    # the options say where each reading goes: the viewer's left of the sofa is south, its own left north
    at = {o["option_id"]: o["goal_xyz"] for o in q["options"]}
    assert at["relative"][1] < OBJECTS["sofa_1"]["center"][1] < at["intrinsic"][1]


def test_bad_answers_get_one_sentence_and_move_nothing(rig):
    q = _chair_question(rig)
    # the question's own cancel (of any older motion) comes on the topic after the reply: counted before
    _wait(lambda: any(q["command_id"] in c.data for c in rig.cancels.snapshot()), 10.0, "the question's cancel")
    goals, cancels = len(rig.goals.snapshot()), len(rig.cancels.snapshot())

    unknown = rig.ask({"schema": ANSWER_SCHEMA, "clarification_id": "nope-q7", "option_id": "chair_1"})
    assert (unknown["status"], unknown["kind"], unknown["answer_to"]["reason"]) == ("error", "bad_answer", "unknown")
    assert f"the open question is {q['clarification_id']}" in unknown["message"]

    wrong = rig.answer(q, "sofa_1")
    assert wrong["answer_to"]["reason"] == "not_offered" and "did not offer option 'sofa_1'" in wrong["message"]
    assert all(c in wrong["message"] for c in CHAIRS) and "still open" in wrong["message"]
    for msg in (unknown["message"], wrong["message"]):
        _one_sentence(msg)
    assert len(rig.goals.snapshot()) == goals and len(rig.cancels.snapshot()) == cancels  # nothing moved

    ok = rig.answer(q, "chair_2")  # the question stayed open through both
    assert ok["status"] == "grounded" and ok["anchor"]["id"] == "chair_2"
    again = rig.answer(q, "chair_4")
    assert again["answer_to"]["reason"] == "answered" and "already answered with option chair_2" in again["message"]

    q2 = _chair_question(rig)
    rig.ask("go to the bed")  # a new command in between supersedes the question
    late = rig.answer(q2, "chair_1")
    assert late["status"] == "error" and late["answer_to"]["reason"] == "superseded"
    assert "superseded by the command 'go to the bed'" in late["message"]
    _one_sentence(late["message"])

    q3 = _chair_question(rig)
    assert rig.ask("stop")["status"] == "stopped"  # so does a stop
    assert rig.answer(q3, "chair_1")["answer_to"]["reason"] == "superseded"

    q4 = _chair_question(rig)
    for payload, words in (({"schema": ANSWER_SCHEMA, "clarification_id": q4["clarification_id"]}, '"option_id"'),
                           ({"schema": "mapg-clarification-answer/9", "clarification_id": "x", "option_id": "y"},
                            "unknown message schema"),
                           ({"clarification_id": q4["clarification_id"], "option_id": "chair_1"},
                            "unknown message schema")):
        bad = rig.ask(payload)
        assert bad["status"] == "error" and bad["kind"] == "bad_command" and words in bad["message"], bad["message"]
        _one_sentence(bad["message"])
    assert rig.answer(q4, "chair_4")["anchor"]["id"] == "chair_4"  # malformed payloads left it open


def test_answer_over_the_command_topic(rig):
    from mapg_robot.msgs.nav import string_msg

    q = _chair_question(rig)
    seen = len(rig.results.snapshot())
    rig.command_pub.publish(string_msg(json.dumps({"schema": ANSWER_SCHEMA, "clarification_id": q["clarification_id"],
                                                   "option_id": "chair_4", "id": "topic-answer"})))

    def got():
        docs = [json.loads(m.data) for m in rig.results.snapshot()[seen:]]
        return next((d for d in docs if d["command_id"] == "topic-answer"), None)

    a = _wait(got, 10.0, "the answer's result on the result topic")
    assert a["source"] == "topic" and a["status"] == "grounded" and a["anchor"]["id"] == "chair_4"
    assert a["answer_to"]["clarification_id"] == q["clarification_id"]


def test_an_answer_after_the_timeout_is_refused():
    r = Rig(timeout_s=0.5)
    try:
        q = _chair_question(r)
        time.sleep(0.8)
        late = r.answer(q, "chair_1")
        assert late["status"] == "error" and late["answer_to"]["reason"] == "expired"
        assert "expired 0.5 s after it was asked" in late["message"]
        _one_sentence(late["message"])
        assert r.answer(q, "chair_1")["answer_to"]["reason"] == "expired"  # and stays refused
        q = _chair_question(r)
        assert r.answer(q, "chair_1")["status"] == "grounded"  # answered in time
    finally:
        r.close()
