"""A question said last, non-native word order: "sofa left what is?", "shelf on top is what?", "desk on top what is
there?", "sofa behind have what thing?" -> the question words first ("what is left of sofa")."""

from __future__ import annotations

from mapg_robot.grounding.orchestrator.word_classes import PUNCT

_QUESTIONS_LAST = {("what", "is"): ["what", "is"], ("is", "what"): ["what", "is"], ("what",): ["what", "is"],
                   ("which", "is"): ["which", "is"], ("where", "is"): ["where", "is"], ("is", "where"): ["where", "is"]}
for _n in ("thing", "object", "item"):                  # "table on top is what thing?", "sofa behind have what thing?"
    for _said in (("is", "what", _n), ("what", _n), ("have", "what", _n), ("has", "what", _n), ("what", _n, "is", "there")):
        _QUESTIONS_LAST[_said] = ["what", _n, "is"]
for _said in (("what", "is", "there"), ("what", "there"), ("is", "there", "what"), ("have", "what"), ("has", "what")):
    _QUESTIONS_LAST[_said] = ["what", "is"]             # "desk on top what is there?"


def question_last(toks: list[str]) -> tuple[list[str], list[str]]:
    """ "sofa left what is?", "shelf on top is what?": (the words before the question, the question words to
    say first), so that "what is left of sofa", "what is on top of shelf" are parsed."""
    body = toks[:-1] if toks and toks[-1] in PUNCT else toks
    for n in (4, 3, 2, 1):
        q = tuple(body[-n:])
        if len(body) > n + 1 and q in _QUESTIONS_LAST and body[0] not in ("what", "which", "where", "is") and \
                "," not in body:
            return body[:-n], _QUESTIONS_LAST[q]
    return toks, []
