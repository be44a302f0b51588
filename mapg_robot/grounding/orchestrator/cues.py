"""Frame-of-reference cues (design notes §3): "from my view", "as I see it", "from here" ->
relative; "from the sofa's point of view", "from its perspective" -> intrinsic."""

from __future__ import annotations

from dataclasses import dataclass

from mapg_robot.grounding.clauses import Referent
from mapg_robot.grounding.orchestrator import lexicon as lx
from mapg_robot.grounding.orchestrator import phrases as ph
from mapg_robot.grounding.orchestrator.drafts import Fail
from mapg_robot.grounding.orchestrator.noun_phrase import parse_np
from mapg_robot.grounding.orchestrator.tokens import Tokens
from mapg_robot.grounding.orchestrator.wn_nouns import is_person

_SEEN_FROM = lx._p("as seen from", "seen from", "looking from", "viewed from", "as viewed from", "relative to",
                   "as seen by", "seen by", "as looked at from", "from the point of view of", "from the perspective of",
                   "from the viewpoint of", "from the view of", "from the vantage point of", "in the frame of",
                   "from the standpoint of")

_FACES = {"faces", "facing", "face", "points", "pointing", "looks", "looking", "sees"}


#: "if you were sitting on the sofa", "imagine you are lying in the bed": a viewpoint clause without "for".
_IF_YOU_WERE = set(lx._p("if you were", "if you are", "if i were", "if i was", "if someone were", "if someone is",
                         "if somebody were", "as if you were", "imagine you are", "imagine you were", "when you are",
                         "when someone is", "as if sitting", "imagine sitting", "if you", "when you", "if someone",
                         "if somebody", "if a person", "when someone", "when somebody", "if one", "as if lying",
                         "as if standing", "as though you were", "as though sitting", "as though lying", "as if you are",
                         "as if you sat", "as if you sit"))


@dataclass
class Cue:
    frame: str
    head: str | None    # the anchor an intrinsic cue names ("sofa"), None for relative cues / "its"
    end: int
    text: str
    ref: Referent | None = None   # the object a viewpoint clause names ("for someone sitting on the couch")


def _check(np_head: str, anchor_head: str | None, text: str) -> None:
    if anchor_head is not None and np_head != anchor_head:
        raise Fail(f"'{text}' names a viewpoint other than the robot's or the {anchor_head}'s, which is not supported",
                   "viewpoint", head=np_head)


def _other(np_ref: Referent, anchor_head: str | None, k: int, e: int, text: str, frame: str = "intrinsic") -> Cue:
    """The cue of a viewpoint that names `np_ref`: the anchor's own (intrinsic); a person ("the patient's
    point of view", "for the driver") is someone at the anchor, so intrinsic too; another object ("as seen
    from the couch") is no frame we can use: the words are kept as ignored (frame "other")."""
    if anchor_head is None or np_ref.head == anchor_head or anchor_head == "viewer" or \
            np_ref.head.split()[-1] == anchor_head.split()[-1]:
        return Cue(frame, np_ref.head, e, text, np_ref)
    if is_person(np_ref.head):
        return Cue("intrinsic", None, e, text)
    return Cue("other", None, e, text)


_LOOKING = {"look", "looking", "face", "facing", "see", "view", "viewing", "stand", "standing"}


_SPEAKER_POSTURES = {"sit", "sitting", "stand", "standing", "work", "working"}


def _you_looking(t: Tokens, k: int) -> int | None:
    """The end of "as / if / when / while you (are) look(ing) at / face the screen" (the viewer's own view)."""
    if t.at(k) in ("you", "i", "we") and t.at(k - 1) in ("as", "if", "when", "while"):
        k -= 1                                  # the conjunction was read as a clause separator
    if t.at(k) not in ("as", "if", "when", "while") or t.at(k + 1) not in ("you", "i", "we"):
        return None
    j = k + 2 + (t.at(k + 2) in ("are", "am", "re", "were"))
    if t.at(j) not in _LOOKING and not (t.at(k + 1) in ("i", "we") and t.at(j) in _SPEAKER_POSTURES and
                                        t.at(j + 1) == "at"):
        return None                             # ("as I sit at the desk": the speaker's own view, as seen there)
    j += 1 + (t.at(j + 1) in ("at", "towards", "toward", "in", "front", "from"))
    if t.at(j - 1) == "front" and t.at(j) == "of":
        j += 1
    if t.at(j) in ("it", "them", "this", "that", "here"):
        return j + 1
    np = parse_np(t, j, allow_relations=False)
    if np is None or np.viewer:
        return None
    return np.end


def _viewpoint(t: Tokens, k: int, anchor_head: str | None) -> Cue | None:
    """ "for someone sitting on the sofa", "(left) for a patient who is lying in it", "as it faces (the room)",
    "as the armchair faces" -> intrinsic; "how I see it (from here)", "as you look at it" -> relative."""
    s = k + (t.at(k) in ("left", "right", "front", "back") and t.at(k + 1) == "for")
    look = _you_looking(t, s)
    if look is not None:                        # "as you look at the screen", "if you're facing the headboard"
        return Cue("relative", None, look, t.text(k, look))
    c = t.match_any(s, ph.RELATIVE_EXTRA)
    if c:
        e = s + len(c)
        tail = t.match_any(e, ph.CUE_TAILS)
        e += len(tail) if tail else 0
        return Cue("relative", None, e, t.text(k, e))
    lead = ("for",) if t.at(s) == "for" else t.match_any(s, _SEEN_FROM) or t.match_any(s, _IF_YOU_WERE)
    if not lead and t.at(s) in ("as", "how") and t.match_any(s + 1, ph.VIEW_PEOPLE) and \
            t.at(s + 1) not in ("you", "me", "them", "him", "her", "one"):
        lead = (t[s],)                          # "as someone sitting on it would see it"
    if lead:                                    # "for someone sitting on it", "as seen by a patient lying in it"
        j = s + len(lead)
        who = () if lead in _IF_YOU_WERE else t.match_any(j, ph.VIEW_PEOPLE)
        if who is None and lead == ("for",) and _person_np(t, j):
            who = tuple(t.toks[j:_person_np(t, j)])          # "for my grandmother sitting in it"
        if who is None:
            return None
        j += len(who)
        be = t.match_any(j, ph.VIEW_BE)
        j += len(be) if be else 0
        if lead == ("for",) and not be and t.at(j) in (None, ",", ".", ";", "!", "?", "and", "but", "please") and (
                who and who[-1] not in ("one", "you", "me", "them", "him", "her") or _person_np(t, s + 1)):
            return Cue("intrinsic", None, j, t.text(k, j))       # "left of the car for the driver"
        posed = lead[-1] in ph.VIEW_POSTURES or lead[-1] in ("sat", "sit")     # "as if sitting on it"
        if not posed and t.at(j) not in ph.VIEW_POSTURES and not (t.at(j) in ("in", "on", "at") and lead == ("for",)):
            return None
        j += not posed and t.at(j) in ph.VIEW_POSTURES
        if t.at(j) in ph.VIEW_PREPS:
            j += 1
        return _named(t, k, j, anchor_head)
    if t.at(s) in ("as", "how") or t.starts(s, ("the", "way")):         # "as the armchair faces"
        j = s + (2 if t.at(s) == "the" else 1)
        if t.at(j) in ("it", "its", "this", "that"):
            j += 1
            np_ref = None
        else:
            f = next((m for m in range(j + 1, min(j + 6, len(t))) if t[m] in _FACES), None)
            np = parse_np(Tokens(t.toks[:f]), j, allow_relations=False) if f is not None else None
            if np is None or np.viewer:
                return None
            np_ref, j = (None if np.pronoun else np.ref), np.end
        if t.at(j) in ("is", "are") and t.at(j + 1) in ("facing", "looking", "pointing"):
            j += 1                              # "how the sofa is looking" (non-native): as it faces
        if t.at(j) not in _FACES:
            return None
        e = j + 1 + (t.at(j) == "sees" and t.at(j + 1) in ("it", "things", "them"))
        obj = parse_np(t, e, allow_relations=False)
        if obj is not None and not obj.pronoun and t.at(e) in ("the", "a", "an", "into", "out", "forward"):
            e = obj.end
        elif t.at(e) in ("forward", "forwards", "out", "outwards"):
            e += 1
        if np_ref is not None:
            return _other(np_ref, anchor_head, k, e, t.text(k, e))
        return Cue("intrinsic", None, e, t.text(k, e), np_ref)
    return None


def _person_np(t: Tokens, j: int) -> int | None:
    """The end of a noun phrase at j that names a person (WordNet: "the pianist", "my grandmother"); a bare plural
    names whom a thing is for, not a viewer ("the shelf with books for children", "seats for guests")."""
    np = parse_np(t, j, allow_relations=False)
    if np is None or np.pronoun or np.viewer or not is_person(np.ref.head) or np.plural and not np.has_det:
        return None
    return np.end


def _seeing(t: Tokens, j: int) -> int:
    """Past a trailing "(would) see(s) it" of a viewpoint clause."""
    e = j + (t.at(j) in ("would", "will", "does", "can"))
    if t.at(e) in ("see", "sees", "view", "views") and t.at(e + 1) in ("it", "them", "things"):
        return e + 2
    return j


def _named(t: Tokens, k: int, j: int, anchor_head: str | None) -> Cue | None:
    if t.at(j) in ("it", "them", "there"):
        e = _seeing(t, j + 1)
        return Cue("intrinsic", None, e, t.text(k, e))
    np = parse_np(t, j, allow_relations=False)
    if np is None or np.viewer:
        return None
    if np.pronoun:
        return Cue("intrinsic", None, np.end, t.text(k, np.end))
    return _other(np.ref, anchor_head, k, np.end, t.text(k, np.end))


def frame_cue(t: Tokens, k: int, anchor_head: str | None) -> Cue | None:
    """The cue at k, if any. `anchor_head`: the head of the clause anchor the cue follows."""
    v = _viewpoint(t, k, anchor_head)
    if v is not None:
        return v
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
                return _other(np.ref, anchor_head, k, end, t.text(k, end))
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
        return _other(np.ref, anchor_head, k, np.end, text)
    return None
