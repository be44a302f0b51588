"""Frame-of-reference cues (design notes §3): "from my view", "as I see it", "from here" ->
relative; "from the sofa's point of view", "from its perspective" -> intrinsic."""

from __future__ import annotations

from dataclasses import dataclass

from mapg_robot.grounding.orchestrator import lexicon as lx
from mapg_robot.grounding.orchestrator.drafts import Fail
from mapg_robot.grounding.orchestrator.noun_phrase import parse_np
from mapg_robot.grounding.orchestrator.tokens import Tokens

_SEEN_FROM = lx._p("as seen from", "seen from", "looking from", "viewed from", "as viewed from", "relative to",
                   "as seen by", "seen by", "as looked at from", "from the point of view of", "from the perspective of",
                   "from the viewpoint of", "from the view of", "from the vantage point of", "in the frame of",
                   "from the standpoint of")


@dataclass
class Cue:
    frame: str
    head: str | None    # the anchor an intrinsic cue names ("sofa"), None for relative cues / "its"
    end: int
    text: str


def _check(np_head: str, anchor_head: str | None, text: str) -> None:
    if anchor_head is not None and np_head != anchor_head:
        raise Fail(f"'{text}' names a viewpoint other than the robot's or the {anchor_head}'s, which is not supported",
                   "viewpoint", head=np_head)


def frame_cue(t: Tokens, k: int, anchor_head: str | None) -> Cue | None:
    """The cue at k, if any. `anchor_head`: the head of the clause anchor the cue follows."""
    c = t.match_any(k, lx.RELATIVE_CUES)
    if c:
        return Cue("relative", None, k + len(c), t.text(k, k + len(c)))
    c = t.match_any(k, lx.INTRINSIC_FIXED)
    if c:
        return Cue("intrinsic", None, k + len(c), t.text(k, k + len(c)))
    if t.at(k) == "from" and t.at(k + 1) in lx.POSSESSIVE_PRONOUNS:
        v = t.match_any(k + 2, lx.INTRINSIC_VIEW_NOUNS)
        if v:
            return Cue("intrinsic", None, k + 2 + len(v), t.text(k, k + 2 + len(v)))
    if t.at(k) in ("from", "in"):
        np = parse_np(t, k + 1, allow_relations=False)
        if np and not np.pronoun and t.at(np.end) == "'s":
            v = t.match_any(np.end + 1, lx.INTRINSIC_VIEW_NOUNS)
            if v:
                end = np.end + 1 + len(v)
                if np.viewer:
                    return Cue("relative", None, end, t.text(k, end))
                _check(np.ref.head, anchor_head, t.text(k, end))
                return Cue("intrinsic", np.ref.head, end, t.text(k, end))
    s = t.match_any(k, _SEEN_FROM)
    if s:
        j = k + len(s)
        if t.at(j) in ("it", "itself"):
            return Cue("intrinsic", None, j + 1, t.text(k, j + 1))
        np = parse_np(t, j, allow_relations=False)
        if np is None:
            return None
        text = t.text(k, np.end)
        if np.viewer or t.at(j) in ("here",):
            return Cue("relative", None, np.end, text)
        if np.pronoun:
            return None
        _check(np.ref.head, anchor_head, text)
        return Cue("intrinsic", np.ref.head, np.end, text)
    return None
