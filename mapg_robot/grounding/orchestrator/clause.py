"""One clause: [metric] predicate anchor ("2 m to the left of the sofa", "to the foot of the bed"); two objects
("between A and B") are between.py, what may trail a clause is trailing.py."""

from __future__ import annotations

from typing import TYPE_CHECKING

from mapg_robot.grounding.clauses import Referent
from mapg_robot.grounding.orchestrator import lexicon as lx
from mapg_robot.grounding.orchestrator import phrases as phr
from mapg_robot.grounding.orchestrator.between import between, midpoint
from mapg_robot.grounding.orchestrator.drafts import Draft, Fail, ref_draft
from mapg_robot.grounding.orchestrator.noun_phrase import NounPhrase, is_content, parse_np, viewer_ref
from mapg_robot.grounding.orchestrator.np_parts import _is_filler, _side_of, place_pred, room_place, room_side
from mapg_robot.grounding.orchestrator.numbers import Metric, UnitlessNumber, parse_metric, parse_number
from mapg_robot.grounding.orchestrator.wn_nouns import lexicalized

if TYPE_CHECKING:
    from mapg_robot.grounding.orchestrator.reading import Reading

_GOTO = ("to", "for", "till", "until")
PUNCT_END = (",", ".", "!", "?", ";")
_BARE_PARTS = {"back", "front", "rear", "end", "corner", "middle", "centre", "center"}
_OPENINGS = {"door", "doorway", "gate", "entrance", "exit", "window", "doors"}

_WAS_WORDS = {"is", "are", "was", "were", "used", "to", "be", "stood", "stands", "sat", "sits", "stand", "standing",
              "usually", "normally", "always", "once", "had", "has", "been", "kept", "parked", "lies", "lay"}
_DISTANCE_AWAY = {"safe", "good", "fair", "respectful", "reasonable", "decent", "healthy", "comfortable"}
_STEPS = {"step", "steps", "pace", "paces", "stride", "strides", "footstep", "footsteps"}
_ARM = set(lx._p("arm 's length", "arms length", "arm length", "arm 's length away", "arms reach", "arm 's reach"))


def _vague_length(t, i: int) -> int | None:
    """The end of "(about) a few steps", "two paces", "an arm's length" at i (lengths without a unit), else None."""
    k = i + len(t.match_any(i, lx.HEDGES_BEFORE) or ())
    q = t.match_any(k, lx.VAGUE_QUANTITIES)
    if q:
        k += len(q) + (t.at(k + len(q)) == "of")
    elif t.at(k) in ("a", "an", "one") or t.at(k) in lx.NUMBER_WORDS or (t.at(k) or "").isdigit():
        k += 1
    else:
        return None
    if t.at(k) in _STEPS:
        return k + 1
    arm = t.match_any(k, _ARM)
    return k + len(arm) if arm else None


def _unitless(m: UnitlessNumber) -> Fail:
    return Fail(f"the distance '{m.text}' has no unit (m, cm, mm, ft, in or yd)", "no_unit", value=float(m.value))


def _filler(p: "Reading", np: NounPhrase) -> tuple[list[Draft], int]:
    """ "the spot 2 m left of the sofa", "the point closest to the window": the filler noun names no object."""
    drafts = [Draft(r.predicate, r.anchor, phrase=r.predicate) for r in np.ref.relations]
    if drafts:
        return drafts, np.end
    k = np.end
    if p.t.at(k) == "to" and lx.GERUNDS.get(p.t.at(k + 1) or "", p.t.at(k + 1)) in lx.NAV_VERBS:
        k += 2                                  # "a good place to wait near the entrance"
    while p.t.at(k) in lx.RELATIVE_PRONOUNS:
        k += 1
    if p.t.at(k) == "of" or p.t.at(k) == "where" and p.t.at(k + 1) in ("is", "are", "was", "stands", "sits"):
        there = parse_np(p.t, k + 1 + (p.t.at(k) == "where"), True)   # "the place where is the sofa", "of the sofa"
        if there is not None and not there.pronoun and not there.viewer:
            return [ref_draft("near", there, implicit=True, phrase="to")], there.end
    if p.t.at(k) == "where":                    # "the spot where the old piano used to be / stood"
        there = parse_np(p.t, k + 1, False)
        words = there.ref.head.split() if there is not None else []
        if there is not None and not there.known and len(words) > 1 and words[-2] in lx.NOUNS and \
                p.t.at(there.end) is None:      # "where the piano stood": the last word is the verb
            there.ref.head, there.known = " ".join(words[:-1]), True
        if there is not None and not there.pronoun and not there.viewer and there.known and \
                (p.t.at(there.end) in _WAS_WORDS or p.t.at(there.end) is None):
            e = there.end
            while p.t.at(e) in _WAS_WORDS:
                e += 1
            return [ref_draft("near", there, implicit=True, phrase="to")], e
    saved, p.i = p.i, k
    more = parse_clause(p, "none")
    if more is None:
        p.i = saved
        raise Fail(f"'{np.ref.text}' needs a place, for example '{np.ref.text} 2 m left of the sofa'", "no_place")
    return more, p.i


def _front_with_distance(d: Draft) -> None:
    """ "(go) to the front of the stove, 24 inches away": a distance from the front is in_front_of (behind for
    the back), measured from the box, not a ring around its front face."""
    a = d.anchor
    if d.predicate == "near" and a is not None and a.part in ("front", "back", "rear") and \
            a.head.split()[-1] not in lx.ROOM_WORDS:
        d.predicate, d.implicit = ("in_front_of" if a.part == "front" else "behind"), False
        a.part = None


def _core(p: "Reading", i: int, mode: str, metric: Metric | None) -> tuple[list[Draft], int] | None:
    t = p.t
    if metric is not None and metric.value_m is not None:
        a = t.match_any(i, lx.AT_DISTANCE_PHRASES)
        if a:
            np = parse_np(t, i + len(a), True)
            if np is None:
                raise Fail(f"'{metric.text} {t.text(i, i + len(a))}' needs an object after it", "no_anchor",
                           pred="at_distance")
            return [ref_draft("at_distance", np, phrase=t.text(i, i + len(a)))], np.end
        if t.at(i) in ("to", "up to") and not t.match_any(i, lx.PRED_PHRASES) and not p._possessive(i):
            np = parse_np(t, i + 1, True)       # "go 2 m to the window": 2 m towards it
            if np is not None and not np.viewer:
                return [ref_draft("towards", np, phrase="to")], np.end
    if metric is None and t.at(i) == "from":
        np = parse_np(t, i + 1, True)           # "from the door 2 meter" (non-native order)
        m = parse_metric(t, np.end) if np is not None and not np.viewer else None
        if isinstance(m, Metric) and m.value_m is not None and np is not None:
            return [ref_draft("at_distance", np, distance=m.value_m, hedged=m.hedged, phrase="from")], m.end
    pos = p._possessive(i)
    if pos:
        pred, np, kind, end = pos
        text = t.text(i, end)
        if kind.startswith("pronoun:"):
            return [Draft(pred, pronoun=kind[8:], frame="intrinsic", phrase=text, part="")], end
        if kind in ("relative_np", "intrinsic_np") and np is not None:
            return [Draft(pred, np.ref, frame=kind.split("_")[0], phrase=text)], end
        if kind == "viewer":
            return [Draft(pred, viewer_ref(t.text(i, end - 1).split()[-1] if np is None else np.ref.text),
                          frame="relative", phrase=text)], end
        assert np is not None
        return [Draft(pred, np.ref, frame="intrinsic", phrase=text)], end
    the = t.at(i) == "the"                      # a verbless "Back of the sofa." names its back, as "to the back of"
    part_only = mode == "bare" and not p.drafts and t.at(i + the) in ("back", "front") and t.at(i + the + 1) == "of"
    if metric is None and (t.at(i) in _GOTO or part_only):  # "to the far end of the table", "to the front of X"
        np = parse_np(t, i + (not part_only), True)
        side = _side_of(np)
        if side is not None:                    # "to the right(-hand) side of the fridge": right_of, not a part
            return [ref_draft(side, np, phrase=t.text(i, np.end))], np.end
        if np is not None and np.ref.part and (mode != "none" or np.ref.part not in ("front", "back", "rear")) and \
                not any(a in ("north", "south", "east", "west") for a in np.ref.attributes):
            pred = "near" if np.pronoun else room_place(np.ref)
            return [ref_draft(pred, np, implicit=True, phrase="to")], np.end
    ph = t.match_any(i, lx.PRED_PHRASES)
    if t.starts(i, ("out", "of")) and (not ph or len(ph) <= 2) and (p.verb in ("stay", "keep", "remain") or t.at(i - 1) in (
            "stay", "keep", "remain", "staying", "keeping")):
        ph = ("out", "of")                      # "stay out of the spotlight"
    elif not ph and metric is None and (t.starts(i, ("out", "of")) or t.at(i) in ("through", "via", "thru")):
        np = parse_np(t, i + 1 + (t.at(i) == "out"), True)     # a route: "out of the lift", "through the hall"
        if np is not None and not np.pronoun and not np.viewer:
            pred = "away_from" if t.at(i) == "out" else ("in" if np.ref.head.split()[-1] in lx.ROOM_WORDS else "near")
            return [ref_draft(pred, np, phrase="route")], np.end
    if ph:
        pred, k = lx.PRED_PHRASES.get(ph, "away_from"), i + len(ph)
        text = t.text(i, k)
        if pred == "part:side":                 # "on the opposite side of the table": near its far side
            np = parse_np(t, k, True)
            if np is None:
                raise Fail(f"'{text}' needs an object after it", "no_anchor", pred="near", phrase=text)
            np.ref.part = "side"
            np.ref.attributes.insert(0, next((w for w in ph if w in ("far", "near")), "opposite"))
            room = not np.pronoun and np.ref.head.split()[-1] in lx.ROOM_WORDS
            return [ref_draft("in" if room else "near", np, phrase=text)], np.end
        if pred == "ambiguous":
            raise Fail(f"'{text}' is ambiguous here (in front of it or behind it)", "ambiguous")
        if pred in ("between*", "middle*"):
            return between(p.t, pred, k, text)
        np = parse_np(t, k, True)
        if np is not None and pred in ("near", "in"):
            mid = midpoint(p.t, np)              # "at the midpoint between A and B"
            if mid is not None:
                return mid
        if np is not None and pred in ("near", "in", "on") and np.ref.head in lx.FILLER_NOUNS and \
                not np.ref.attributes and not np.ref.relations and t.match_any(np.end, lx.PRED_PHRASES):
            return _filler(p, np)               # "wait in the gap between the sofa and the armchair"
        mid = t.match_any(k, lx.PRED_PHRASES) if np is None and pred in ("near", "in", "on") else None
        if mid and lx.PRED_PHRASES[mid] == "middle*":       # "near the centre of the rug", "by the middle of"
            return between(p.t, "middle*", k + len(mid), t.text(i, k + len(mid)))
        if np is None and pred in ("near", "in") and t.at(k) == "the" and t.at(k + 1) in _BARE_PARTS and \
                t.at(k + 2) != "of" and not is_content(t, k + 2):     # "stand at the back": of the room said before
            return [Draft("near", Referent(text=t.text(k, k + 2), head=t[k + 1]), phrase=text)], k + 2
        if np is None:
            bare = t.match_any(i, lx.BARE_DIRECTIONS)
            if bare and len(bare) >= len(ph):
                return [Draft(lx.BARE_DIRECTIONS[bare], bare=True, phrase=t.text(i, i + len(bare)))], i + len(bare)
            raise Fail(f"'{text}' needs an object after it", "no_anchor", pred=pred.split(":")[-1], phrase=text)
        frame = None
        if not np.pronoun:
            pred = room_side(pred, ph, np.ref)      # "go to the back of the room": in it, at the back
        last_word = "" if np.pronoun else np.ref.head.split()[-1]
        if pred in ("on", "near") and last_word in lx.ROOM_WORDS and ph in (("on",), ("onto",), ("at",)) and \
                room_place(np.ref) == "in":
            pred = "in"                     # "out onto the balcony", "on the terrace", "wait at the kitchen"
        elif pred in ("in", "on") and last_word in _OPENINGS and len(ph) == 1:  # type: ignore[arg-type]
            pred = "near"                   # "wait in the door" (non-native): at it
        if pred.startswith("relative:"):
            pred, frame = pred[9:], "relative"
        implicit = ph in (("at",), ("outside",), ("just", "outside")) and metric is None and pred == "near"
        # ^ "stand at the far edge of the rug", "wait outside the door, to the right of it": where, said next
        return [ref_draft(pr, np, frame=frame, phrase=text, implicit=implicit) for pr in pred.split("+")], np.end
    bare = t.match_any(i, lx.BARE_DIRECTIONS)
    if bare and not is_content(t, i + len(bare)) and not (
            bare[-1] in ("straight", "right", "ahead") and t.at(i + len(bare)) in (*_GOTO, "towards", "toward", "into")):
        return [Draft(lx.BARE_DIRECTIONS[bare], bare=True, phrase=t.text(i, i + len(bare)))], i + len(bare)
    wh = i + (t.at(i) in ("to", "there", "towards"))
    if metric is None and mode != "none" and t.at(wh) == "where" and t.at(wh + 1) in ("is", "are") and \
            t.at(wh + 2) in lx.DETERMINERS:
        np = parse_np(t, wh + 2, True)              # "take me where are the chairs" (non-native order)
        if np is not None and not np.pronoun and not np.viewer:
            return [ref_draft("near", np, implicit=True, phrase="to")], np.end
    if metric is None and mode != "none" and t.at(wh) == "where" and t.at(wh + 1) not in ("is", "are"):
        if t.starts(wh + 1, ("i", "am")) or t.starts(wh + 1, ("we", "are")):
            return [Draft("near", viewer_ref("me"), implicit=True, phrase="to")], wh + 3   # "go where I am"
        np = parse_np(t, wh + 1, True)             # "go where the sofa is", "bring me to where the fridge is"
        if np is not None and not np.pronoun and not np.viewer and t.at(np.end) in _WAS_WORDS:
            e = np.end                              # "go to where the old piano used to be"
            while t.at(e) in _WAS_WORDS:
                e += 1
            return [ref_draft("near", np, implicit=True, phrase="to")], e
    if metric is None and mode != "none":
        np = None
        if t.at(i) in _GOTO:
            np = parse_np(t, i + 1, True)
        elif mode in ("goto_np", "bare") or t.at(i) == "there":
            np = parse_np(t, i, True)           # "wait there": the place said before
            if np is not None and mode == "bare" and not (np.has_det or np.known or np.pronoun or
                                                          " " in np.ref.head and lexicalized(np.ref.head)):
                np = None                       # (a compound noun alone is a place: "Loading dock.")
        elif mode == "goto" and t.at(i) in lx.NOUNS:
            np = parse_np(t, i, True)           # "wait door", "stand window" (non-native: no preposition)
            if np is None or not np.known or np.has_det or t.at(np.end) not in (None, *PUNCT_END, "and", "please"):
                np = None
        mid = midpoint(p.t, np) if np is not None else None
        if mid is not None:
            return mid
        if np is not None and _is_filler(np):
            return _filler(p, np)
        if np is not None:
            return [ref_draft(place_pred(np), np, implicit=True, phrase="to")], np.end
    return None


def parse_clause(p: "Reading", mode: str) -> list[Draft] | None:
    """The clause at p.i (advancing p.i), or None when none starts there."""
    t = p.t
    i = p.i
    nearest_np = t.at(i + 1) in ("nearest", "closest") and is_content(t, i + 2) and \
        t.at(i + 2) not in lx.DETERMINERS and not t.match_any(i + 2, lx.PRED_PHRASES)   # "to nearest seating"
    if t.at(i) in _GOTO and not t.match_any(i, lx.PRED_PHRASES) and not p._possessive(i) and \
            p._clause_starts(i + 1) and not nearest_np:
        i += 1
    if mode == "goto_np" and t.at(i - 1) in ("is", "are") and t.at(i) in ("nearest", "closest") and \
            is_content(t, i + 1) and t.at(i + 1) not in lx.DETERMINERS and not t.match_any(i + 1, lx.PRED_PHRASES):
        np = parse_np(t, i, True)               # "where's nearest fire extinguisher" (the article dropped)
        if np is not None and not np.pronoun and not np.viewer:
            p.i = np.end
            return [ref_draft(place_pred(np), np, implicit=True, phrase="to")]
    metric: Metric | None = None
    if t.at(i) in ("a", "at") and t.at(i + 1 + (t.at(i) == "at")) in ("a",) * (t.at(i) == "at") + tuple(
            _DISTANCE_AWAY) and "distance" in t.toks[i + 1:i + 4]:
        e = t.toks.index("distance", i + 1) + 1  # "keep a safe distance from the cooker": away from it
        if t.at(e) in ("from", "away", "of", "to"):
            np = parse_np(t, e + 1 + (t.at(e) == "away" and t.at(e + 1) == "from"), True)
            if np is not None and not np.viewer:
                p.i = np.end
                return [ref_draft("away_from", np, phrase="safe distance")]
    v = _vague_length(t, i)
    if v is not None:                           # "a few steps from the door", "an arm's length from X": no number
        a = t.match_any(v, lx.AT_DISTANCE_PHRASES)
        if a and a != ("of",):
            np = parse_np(t, v + len(a), True)
            if np is not None and not np.viewer:
                p.i = np.end
                return [ref_draft("near", np, phrase="vague")]
        i = v
    if t.at(i) in ("on", "at", "in") and isinstance(parse_metric(t, i + 1), Metric):  # "stay on 2 meters of the door"
        i += 1
    w = t.match_any(i, lx.WITHIN_WORDS)
    if w:
        m = parse_metric(t, i + len(w))
        if isinstance(m, Metric) and m.value_m is not None and t.at(m.end) in ("of", "from", "to"):
            np = parse_np(t, m.end + 1, True)
            if np is not None:
                p.i = np.end
                return [ref_draft("near", np, distance=m.value_m, hedged=m.hedged, phrase="within")]
    if t.at(i) == "between" and parse_number(t, i + 1):
        lo, j = parse_number(t, i + 1)  # type: ignore[misc]
        m = parse_metric(t, j + 1) if t.at(j) == "and" else None
        hi = parse_number(t, j + 1) if t.at(j) == "and" else None
        if isinstance(m, Metric) and m.value_m is not None and hi and hi[0] > 0:
            v = (float(lo) * m.value_m / float(hi[0]) + m.value_m) / 2
            metric, i = Metric(v, True, t.text(i, m.end), m.end, m.unit), m.end
    if metric is None:
        m = parse_metric(t, i)
        if isinstance(m, UnitlessNumber):
            raise _unitless(m)
        if m is not None:
            metric, i = m, m.end
    it = t.match_any(i, phr.INTENSIFIERS)
    if it and (t.match_any(i + len(it), lx.PRED_PHRASES) or p._possessive(i + len(it)) or
               t.match_any(i + len(it), lx.BARE_DIRECTIONS)):
        i += len(it)
    core = _core(p, i, mode, metric)
    if core is None and it:
        core = _core(p, i + len(it), mode, metric)
    if core is None:
        if metric is not None and metric.value_m is not None:
            raise Fail(f"the distance '{metric.text}' is not tied to a direction or an object", "metric_only")
        return None
    drafts, p.i = core
    if metric is not None:
        for d in drafts:
            d.distance = metric.value_m if metric.value_m is not None else d.distance
            d.hedged = d.hedged or metric.hedged
    return drafts
