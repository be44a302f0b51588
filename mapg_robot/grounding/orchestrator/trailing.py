"""What may follow a clause without starting a new one: a final heading or another object's viewpoint (ignored),
a frame cue ("as I see it"), "on the opposite side from X", "with the mirror behind you", a hedge ("or so"),
a distance (", about a metre away"), "from X" after "towards Y", another anchor after "and"."""

from __future__ import annotations

from typing import TYPE_CHECKING

from mapg_robot.grounding.clauses import Relation
from mapg_robot.grounding.orchestrator import lexicon as lx
from mapg_robot.grounding.orchestrator.clause import _front_with_distance, _unitless
from mapg_robot.grounding.orchestrator.cues import frame_cue
from mapg_robot.grounding.orchestrator.degrade import segment_end
from mapg_robot.grounding.orchestrator.drafts import Draft, ref_draft
from mapg_robot.grounding.orchestrator.noun_phrase import VIEWER_HEAD, parse_np
from mapg_robot.grounding.orchestrator.numbers import Metric, UnitlessNumber, parse_metric

if TYPE_CHECKING:
    from mapg_robot.grounding.orchestrator.reading import Reading

_OPPOSITE_FROM = set(lx._p(*(f"{p} {a} side from" for p in ("on the", "at the", "on", "at", "the", "") for a in (
    "opposite", "other", "far"))))
_AT_MY_BACK = {ph: pred for pred, texts in (
    ("in_front_of", ("behind you", "behind me", "at your back", "behind the robot", "to your back")),
    ("behind", ("in front of you", "in front of me", "ahead of you", "before you"))) for ph in lx._p(*texts)}


_DIR_WORD = {"left_of": "left", "right_of": "right", "in_front_of": "front", "behind": "back"}


def attach_trailing(p: "Reading", sep: bool, conj: tuple[str, ...] | None) -> bool:
    """What may follow a clause without starting a new one; True when something was attached."""
    t, k = p.t, p.i
    last = p.drafts[-1]
    if t.at(k) == "turn":                         # "then turn (around) and stand 1 m in front of the sofa"
        j = k + 1 + (t.at(k + 1) in ("around", "round", "back", "left", "right"))
        if t.at(j) == "and" and lx.GERUNDS.get(t.at(j + 1) or "", t.at(j + 1)) in lx.NAV_VERBS:
            p.i = j
            return True
    if t.at(k) in lx.HEADING_WORDS and not (t.at(k) == "turn" and t.at(k + 1) in ("left", "right", "around", "round")
                                            and k + 2 < len(t)):      # "turn right down the corridor": a route
        e = segment_end(t, k + 1)             # "..., facing the window": a final heading is not a place;
        p.ignored.append(t.text(k, e))        # the navigation pose faces the goal, the words are ignored
        p.i = e
        return True
    said = _DIR_WORD.get(last.predicate)
    j = k + (t.at(k) in ("on", "to", "at")) if said else k
    j += t.at(j) == "the"
    if said and t.at(j) == said:              # ", the right side when you're lying in it", ", left from your view"
        e = j + 1 + (t.at(j + 1) == "hand")
        e += t.at(e) == "side"
        if t.at(e) != "of" and (t.at(e) in (None, ",", ".", ";", "!", "?") or
                                frame_cue(t, e, last.anchor.head if last.anchor is not None else None)):
            p.i = e
            return True
    cue = frame_cue(t, k, last.anchor.head if last.anchor is not None else None)
    if cue and cue.ref is not None and (last.bare or last.anchor is not None and last.anchor.head == VIEWER_HEAD):
        last.anchor, last.bare, last.frame = cue.ref, False, None    # "go to the left for someone on the couch"
    if cue and cue.frame == "other":
        p.ignored.append(cue.text)                # "as seen from the couch": no frame we can use
        p.i = cue.end
        return True
    if cue:
        for d in p.drafts:
            if d.cue is None and (d is last or d.phrase == last.phrase and d.anchor is last.anchor):
                d.cue, d.cue_text = cue.frame, cue.text
        p.i = cue.end
        return True
    a = last.anchor
    if t.at(k) == "from" and a is not None and a.part in ("side", "end", "corner") and \
            {"opposite", "other", "far"} & set(a.attributes):
        np = parse_np(t, k + 1, True)            # "on the opposite side of the bed from the window"
        if np is not None and not np.pronoun and not np.viewer:
            a.relations.append(Relation("farthest_from", np.ref))
            p.i = np.end
            return True
    opp = t.match_any(k, _OPPOSITE_FROM)
    if opp and last.anchor is not None and last.anchor.head != VIEWER_HEAD:
        np = parse_np(t, k + len(opp), True)     # ", on the opposite side from the coffee table"
        if np is not None and not np.pronoun and not np.viewer:
            last.anchor.relations.append(Relation("farthest_from", np.ref))
            p.i = np.end
            return True
    if t.at(k) == "with" and sep:                # ", with the mirror behind you": in front of the mirror
        np = parse_np(t, k + 1, False)
        if np is not None and not np.pronoun and not np.viewer:
            pos = t.match_any(np.end, _AT_MY_BACK)
            if pos:
                p.drafts.append(Draft(_AT_MY_BACK[pos], np.ref, phrase="with"))
                p.i = np.end + len(pos)
                return True
    m0 = k + (t.at(k) in ("roughly", "right", "about", "exactly", "somewhere", "just", "more", "or", "so"))
    if t.at(m0) in ("in", "at") and t.at(m0 + 1) == "the" and t.at(m0 + 2) in ("middle", "centre", "center") and \
            t.at(m0 + 3) != "of" and last.anchor is not None:
        if last.predicate == "in" and last.anchor.part is None and last.anchor.head.split()[-1] in lx.ROOM_WORDS:
            last.anchor.part = t[m0 + 2]          # "go to the conference room and stand in the middle"
            p.i = m0 + 3
            return True
        p.ignored.append(t.text(k, m0 + 3))      # "between the beds, roughly in the middle": said already
        p.i = m0 + 3
        return True
    h = t.match_any(k, lx.HEDGES_AFTER)
    if h and (not sep or t.at(k + len(h)) in (None, ",", ".", "!", "?", ";") and last.distance is not None):
        last.hedged, p.i = True, k + len(h)
        return True
    if last.distance is None:
        m = parse_metric(t, k + (t.at(k) in ("with", "for", "of") and isinstance(parse_metric(t, k + 1), Metric)))
        if isinstance(m, Metric) and m.value_m is not None:
            away = t.at(m.end) in ("away", "off", "out", "apart", "back", "distance", "far") and t.at(m.end + 1) != "from"
            e = m.end + (1 if away else 0)
            if not (t.match_any(e, lx.AT_DISTANCE_PHRASES) or t.match_any(e, lx.PRED_PHRASES)
                    or p._possessive(e) or t.match_any(e, lx.BARE_DIRECTIONS)):
                for d in p.drafts:
                    if d is last or (d.distance is None and d.phrase == last.phrase and d.anchor is last.anchor):
                        d.distance, d.hedged = m.value_m, d.hedged or m.hedged
                        if away and sep and d.predicate == "near" and d.implicit and (
                                d.anchor is not None and d.anchor.head.split()[-1] not in lx.ROOM_WORDS and
                                d.anchor.part not in ("front", "back", "rear") or
                                d.anchor is None and d.pronoun == "it" and d.part not in ("front", "back", "rear")):
                            d.predicate, d.implicit = "at_distance", False   # "at the foot of the bed, 1 m away"
                        _front_with_distance(d)
                p.i = e
                return True
        if isinstance(m, UnitlessNumber) and t.at(m.end) is None:
            raise _unitless(m)
    if last.predicate in ("towards", "away_from") and last.anchor2 is None and last.pronoun2 is None \
            and t.at(k) == "from":
        np = parse_np(t, k + 1, True)
        if np is not None and not np.viewer:
            last.anchor2, last.pronoun2 = last.anchor, ("it" if last.pronoun else None)
            last.anchor, last.pronoun = (None, "it") if np.pronoun else (np.ref, None)
            p.i = np.end
            return True
    if sep and not conj and last.predicate == "at_distance" and last.distance is not None and last.anchor2 is None \
            and t.at(k) in ("towards", "toward"):
        np = parse_np(t, k + 1, True)           # "60 cm from the bed, towards the door": one towards(bed, door)
        if np is not None and not np.viewer:
            last.predicate = "towards"
            last.anchor2, last.pronoun2 = (None, "it") if np.pronoun else (np.ref, None)
            p.i = np.end
            return True
    if sep and conj and conj[0] == "and" and not p._clause_starts(k) and last.predicate != "between" \
            and not last.bare:
        np = parse_np(t, k, True)
        if np is not None and not np.viewer and not _verb_and_object(np, t):
            p.drafts.append(ref_draft(last.predicate, np, distance=last.distance, hedged=last.hedged,
                                       frame=last.frame, implicit=last.implicit, phrase=last.phrase))
            p.drafts[-1].step = p.sequenced  # "go to the fridge and then the sofa"
            p.i = np.end
            return True
    return False


_OBJECTS = {"them", "him", "her", "me", "us", "it", "the", "a", "an", "his", "their", "my", "your", "our", "everyone",
            "anyone", "people", "whoever"}


def _verb_and_object(np, t) -> bool:
    """ "and remind them to ...", "and greet the guests": a word said without a determiner and followed by an object
    is a verb (a new action), not one more anchor of the clause before ("by the door and the window")."""
    return not np.has_det and not np.pronoun and t.at(np.start + 1) in _OBJECTS
