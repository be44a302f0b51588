"""Fillers of speech inside a phrase: "stop by, you know, the row of chairs", "go to like the big table", "the
sort of corner by the door". They are dropped where they cannot be words of the command: "you know" unless it
asks ("do you know where ..."), "sort of" / "kind of" unless a noun phrase starts with them ("a kind of
table", "what kind of object"), "like" unless it is a verb ("I'd like you to"), a comparison ("like the one by
the door") or a hedge before a distance ("like a metre", "like 2 m"). A vague noun said before the word found
("the thingy, the lamp by the sofa", "the whatsit the dishwasher") is dropped too."""

from __future__ import annotations

from mapg_robot.grounding.orchestrator import lexicon as lx

_ASK_BEFORE = {"do", "did", "would", "could", "can", "if", "as", "will", "not", "you", "let", "me"}
_WH = {"where", "what", "which", "whether", "if", "how", "who", "why", "when"}
_KIND_NP = {"what", "which", "a", "an", "this", "that", "some", "any", "each", "every", "one", "no", "same",
            "of", "all", "these", "those", "what's"}
_LIKE_KEEP_BEFORE = {"would", "i", "we", "you", "they", "he", "she", "to", "look", "looks", "looked", "feel", "feels",
                     "seems", "seem", "just", "something", "anything", "nothing", "thing", "things", "one", "ones", "it",
                     "that", "this", "exactly", "more", "most", "really", "d", "do", "not", "is", "are", "was", "much"}
_LIKE_KEEP_AFTER = {"you", "to", "that", "this", "it", "them", "a", "an", "half", "about", "around", "maybe", "so",
                    "me", "us", "him", "her", "those", "these"}


def _at(toks: list[str], k: int) -> str | None:
    return toks[k] if 0 <= k < len(toks) else None


def speech_fillers(toks: list[str]) -> list[str]:
    """Tokens without the fillers of the module doc."""
    toks = _vague_first(toks)
    if not ({"know", "of", "like"} & set(toks)):
        return toks
    out: list[str] = []
    k = 0
    while k < len(toks):
        w, prev, nxt = toks[k], out[-1] if out else None, _at(toks, k + 1)
        if w == "you" and nxt == "know" and prev not in _ASK_BEFORE and _at(toks, k + 2) not in _WH:
            k += 2                                  # "stop by you know the row"
            continue
        if w in ("sort", "kind") and nxt == "of" and prev not in _KIND_NP and k + 2 < len(toks):
            k += 2                                  # "go to the sort of corner" ("a kind of table": kept)
            continue
        if w == "like" and prev is not None and prev not in _LIKE_KEEP_BEFORE and nxt is not None and \
                nxt not in _LIKE_KEEP_AFTER and not (nxt or "").isdigit() and nxt not in lx.NUMBER_WORDS and \
                not (nxt in ("the", "that", "this") and _at(toks, k + 2) in ("one", "ones")) and nxt not in (",", "."):
            k += 1                                  # "go to like the big table", "by like the window"
            continue
        out.append(w)
        k += 1
    return out


_VAGUE = {"thing", "thingy", "thingie", "whatsit", "whatsis", "doohickey", "thingamajig", "thingamabob", "whatchamacallit",
          "doodah", "gizmo"}
_DETS = {"the", "a", "an", "that", "this", "my", "your", "our"}


def _vague_first(toks: list[str]) -> list[str]:
    out: list[str] = []
    k = 0
    while k < len(toks):
        w = toks[k]
        j = k + 1 + (_at(toks, k + 1) == ",")
        if w in _VAGUE and out and out[-1] in _DETS and _at(toks, j) in _DETS and _at(toks, j + 1) not in (None, "one"):
            out.pop()                               # "the thingy, the lamp": the lamp
            k = j
            continue
        out.append(w)
        k += 1
    return out
