"""Words that are verbs here, not places, a token pre-pass:

- "left" after a form of "be" or "got" ("what's been left in front of the fire exit", "what was left on the
  table") is the verb leave, not the side: dropped;
- the end of a where-question that says how the thing is kept ("where is the charger kept?", "where's her pill
  organiser got to?", "where are the batteries stored", "where has the cat gone") is no part of its name: dropped."""

from __future__ import annotations

from mapg_robot.grounding.orchestrator import lexicon as lx

_BE = {"been", "was", "were", "is", "are", "being", "got", "get", "gets", "s"}
_TAIL = {"kept", "stored", "hidden", "hiding", "gone", "got", "put", "placed", "located", "situated", "left", "parked",
         "now", "usually", "normally", "these", "days", "to", "then", "again", "today", "off"}
_END = {".", "?", "!"}


def verb_senses(toks: list[str]) -> list[str]:
    out: list[str] = []
    for k, w in enumerate(toks):
        if w == "left" and out and out[-1] in _BE and k + 1 < len(toks) and toks[k + 1] != "of" and \
                any(ph[0] == toks[k + 1] for ph in lx.PRED_PHRASES):
            continue                                # "what's been left in front of the fire exit"
        out.append(w)
    if out[:1] == ["where"] or out[:2] in (["excuse", "me"],) and "where" in out[:4]:
        end = len(out)
        while end > 0 and out[end - 1] in _END:
            end -= 1
        e = end
        while e > 2 and out[e - 1] in _TAIL and out[e - 2] not in _BE - {"got"} | {"the", "a", "my", "your"}:
            e -= 1
        if e < end and out[e - 1].isalpha() and out[e - 1] not in lx.PRED_PHRASES_WORDS:
            out = out[:e] + out[end:]               # "where is the charger kept?"
    return out
