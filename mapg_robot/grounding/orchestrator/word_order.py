"""Non-native word order and idioms, as token pre-passes before parsing (issue 12 item 1):

- motion idioms read as their verb ("make your way to", "pop over to", "swing by");
- stacked or missing prepositions ("stand at between of A and B", "go to behind of the sofa", "go left the
  sofa"), an ordinal among a group ("the second of the three chairs"), "bed number 4";
- postpositions ("sofa front 2 meter" -> "in front of sofa 2 meter", "table near", "sofa and tv between",
  "from machine away"), a verb said last ("bed left side stand"), a question word said last ("sofa left
  what is?").
"""

from __future__ import annotations

from mapg_robot.grounding.orchestrator import lexicon as lx
from mapg_robot.grounding.orchestrator.questions_last import question_last
from mapg_robot.grounding.orchestrator.word_classes import _DETS, PUNCT, _verb
from mapg_robot.grounding.orchestrator.numbers import is_digits
from mapg_robot.grounding.orchestrator.phrases import PART_NOUNS
from mapg_robot.grounding.orchestrator.tokens import Tokens
from mapg_robot.grounding.orchestrator.wn_nouns import lexicalized

_POSTPOSED = {"front": ("in", "front", "of"), "behind": ("behind",), "near": ("near",), "nearby": ("near",),
              "beside": ("beside",), "left": ("left", "of"), "right": ("right", "of"), "back": ("behind",),
              "between": ("between",), "away": ("away", "from"), "opposite": ("opposite",), "under": ("under",),
              "above": ("above",), "next": ("next", "to"), "close": ("close", "to")}
_LEAD = {"you", "i", "we", "to", "the", "please", "go", "move", "stand", "wait", "stay", "park", "stop", "come", "drive", "walk",
         "head"}


def _content(w: str) -> bool:
    if w in lx.NUMBER_WORDS or w in lx.UNITS or (w,) in lx.HEDGES_BEFORE or is_digits(w) or w in lx.HEADING_WORDS:
        return False                            # "turn left" is no postposition
    return w.isalpha() and w not in lx.PRED_PHRASES_WORDS and w not in _LEAD and not _verb(w) and w not in (
        "and", "from", "there", "it", "me", "you", "of", "side", "hand", "its", "their", "my", "your", "our", "his",
        "her", "them", "us", "here", "this", "that") or w in ("the", "a", "an")


_IDIOMS = {("make", "your", "way"): "go", ("find", "your", "way"): "go", ("make", "my", "way"): "go",
           ("get", "yourself"): "go", ("take", "yourself"): "go", ("pop", "over"): "go", ("nip", "over"): "go",
           ("scoot", "over"): "go", ("head", "on", "over"): "go", ("get", "over"): "go", ("mosey", "over"): "go",
           ("swing", "by"): "go to", ("pop", "by"): "go to", ("drop", "by"): "go to",
           ("hang", "around"): "wait", ("hang", "about"): "wait", ("stick", "around"): "wait", ("hang", "out"): "wait",
           ("wait", "around"): "wait", ("hanging", "around"): "waiting",
           ("make", "distance"): "keep distance", ("make", "a", "distance"): "keep a distance",   # non-native
           ("hold", "distance"): "keep distance", ("have", "distance"): "keep distance",
           ("lead", "the", "way", "to"): "take me to", ("show", "me", "the", "way", "to"): "take me to",
           ("show", "us", "the", "way", "to"): "take us to", ("tell", "me", "the", "way", "to"): "take me to",
           ("point", "me", "towards"): "take me to", ("showing", "me", "the", "way", "to"): "taking me to",
           ("round", "to"): "to", ("around", "to"): "to", ("stay", "off"): "stay away from", ("keep", "off"): "keep away from",
           ("away", "of"): "away from", ("point", "me", "in", "the", "direction", "of"): "take me to"}
for _p1, _p2 in ((a, b) for a in ("at", "in", "on") for b in ("a", "the", "")):       # "stop at the distance of 2 m
    _IDIOMS[tuple(f"{_p1} {_p2} distance of".split())] = ""                           # from the wall"


for _v in ("pop", "nip", "hop", "dash", "zip", "whizz", "scoot"):    # "pop up to the staff kitchen", "nip down to"
    for _part in ("up", "down", "in", "into", "along", "out", "across", "back", "through"):
        _IDIOMS.setdefault((_v, _part), f"go {_part}")

_IDIOM_FIRST = {ph[0] for ph in _IDIOMS}


_BLOCK = {"block", "obstruct"}
_NEG_SUBJECTS = {"you", "i", "we", "they", "he", "she", "it", "people", "that", "to"}


_NEAR_WORDS = (("near",), ("close", "to"), ("next", "to"), ("by",), ("beside",), ("near", "to"), ("nearby",),
               ("blocking",), ("block",))
_NEAR_LEADS = {"too", "so", "very", "right", "go", "come", "get", "stand", "park", "wait", "stay", "be", "stop",
               "directly", "really", "anywhere"}


def _near_said(out: list[str], k: int) -> int:
    """After a negation at k: the end of "(too / go / stand) near / close to / next to / blocking", else 0."""
    while k < len(out) and out[k] in _NEAR_LEADS:
        k += 1
    for ph in _NEAR_WORDS:
        if tuple(out[k:k + len(ph)]) == ph:
            return k + len(ph)
    return 0


def _nearness(out: list[str], k: int) -> bool:
    """ "(too / anywhere) near", "too close to" after "not": how near, which is avoided (GUIDE.md: away_from); "not
    next to / by X" rejects a place and stays ignored."""
    while k < len(out) and out[k] in ("too", "so", "very", "anywhere", "that", "really"):
        k += 1
    return out[k:k + 1] in (["near"], ["close"], ["nearby"])


def _apart(out: list[str], k: int) -> list[str]:
    """[","] when what is avoided at k follows a noun ("... from the table nowhere near the sinks"): a constraint
    of its own, not the direction of a route "N m from the table away from X"; else []."""
    prev = out[k - 1] if k > 0 else None
    return [","] if prev is not None and prev.isalpha() and prev not in _NEG_SUBJECTS and not _verb(prev) and \
        (prev in lx.NOUNS or prev.endswith("s") and prev[:-1] in lx.NOUNS) else []


def negative_constraints(toks: list[str]) -> list[str]:
    """A constraint said as what to avoid is `away_from`: "don't block the door", "(and) the bin not block"
    (object first), "nowhere near the sinks", "not in the way of the till", "and don't go near the fire", "and
    avoid the fire", ", without / not blocking the door". A purpose with a subject ("so you don't block the
    door") is left to the subordinate-clause pass; how near is avoided too (", but not (too) near / close to the
    stove", "don't stand anywhere near X"); a negated place ("not behind the door", "not by the window") stays
    ignored after a positive one and refused alone; one of a pronoun ("not next to it") is left."""
    out = list(toks)
    k = 0
    while k < len(out):
        w = out[k]
        if w == "nowhere" and out[k + 1:k + 2] == ["near"]:
            out[k:k + 2] = _apart(out, k) + ["away", "from"]
        elif out[k:k + 5] == ["not", "in", "the", "way", "of"] and (k == 0 or out[k - 1] not in _NEG_SUBJECTS):
            out[k:k + 5] = _apart(out, k) + ["away", "from"]
        elif out[k:k + 5] == ["out", "of", "the", "way", "of"] and _apart(out, k):
            out[k:k] = [","]                     # "2 m from the door out of the way of the hooks": two constraints
            k += 1
        elif (w == "without" and k > 1 or w == "not" and k > 1 and out[k - 1] in (",", "but", "and") and
              (out[k + 1:k + 2] in (["blocking"], ["block"]) or _nearness(out, k + 1))) and _near_said(out, k + 1):
            e = _near_said(out, k + 1)            # ", but not too close to the fire", "and don't go near the fire"
            if out[e:e + 1] and out[e] not in ("it", "them", "there", "here", *PUNCT):
                out[k:e] = ["away", "from"]
        elif w == "do" and out[k + 1:k + 2] == ["not"] and k > 1 and out[k - 1] in (",", "but", "and") and \
                out[k + 2:k + 3] and out[k + 2] in _NEAR_LEADS and _near_said(out, k + 2):
            e = _near_said(out, k + 2)
            if out[e:e + 1] and out[e] not in ("it", "them", "there", "here", *PUNCT):
                out[k:e] = ["away", "from"]
        elif w in ("avoid", "avoiding") and (k > 1 and out[k - 1] in (",", "but", "and") or (
                k == 0 or out[k - 1] in (".", "!", ";", "please")) and any(v in lx.NAV_VERBS for v in out[k + 2:])) \
                and out[k + 1:k + 2] and out[k + 1] in _DETS:   # "wait by X and avoid the fire"; "avoid the mat, go to X"
            out[k:k + 1] = ["away", "from"] if k > 1 and out[k - 1] in (",", "but", "and") else ["keep", "away", "from"]
        elif w == "not" and out[k + 1:k + 2] and out[k + 1] in _BLOCK:
            s = k - (k > 0 and out[k - 1] == "do")
            nxt = out[k + 2] if k + 2 < len(out) else None
            if nxt is not None and nxt not in PUNCT and (s == 0 or out[s - 1] not in _NEG_SUBJECTS):
                out[s:k + 2] = ["away", "from"]                # "don't block the door"
            elif nxt is None or nxt in PUNCT:                   # "door don't block": the object said first
                a = s
                while a > 0 and out[a - 1] not in PUNCT and out[a - 1] not in ("and", "but", "please"):
                    a -= 1
                if a < s and not set(out[a:s]) & _NEG_SUBJECTS - {"that"}:
                    out[a:k + 2] = ["away", "from"] + out[a:s]
        k += 1
    return out


def bare_near(toks: list[str]) -> list[str]:
    """ "go to the bench and stand near", "wait close, but ...": a nearness with no object after a verb is the
    object named before ("near it")."""
    out = list(toks)
    for k in range(len(out) - 1, 0, -1):
        nxt = out[k + 1] if k + 1 < len(out) else None
        if out[k] in ("near", "close", "nearby") and _verb(out[k - 1]) and (nxt is None or nxt in PUNCT or
                                                                           nxt in ("but", "and", "please")):
            out[k:k + 1] = ["near", "it"]
    return out


def verb_idioms(toks: list[str]) -> list[str]:
    """Motion idioms read as their verb: "make your way to", "get yourself over to", "pop over to", "swing by"."""
    if not _IDIOM_FIRST.intersection(toks):
        return toks
    out: list[str] = []
    k = 0
    while k < len(toks):
        for ph, rep in _IDIOMS.items() if toks[k] in _IDIOM_FIRST else ():
            nxt = toks[k + len(ph)] if k + len(ph) < len(toks) else None
            if ph[-1] in ("around", "about", "out") and (nxt in _DETS or nxt is not None and nxt in lx.NOUNS and
                                                         nxt not in lx.PRED_PHRASES_WORDS):
                continue                       # "wait around the corner", "hang out the washing": no idiom
            if not rep and not (k + len(ph) < len(toks) and (is_digits(toks[k + len(ph)]) or
                                                             toks[k + len(ph)] in lx.NUMBER_WORDS or
                                                             toks[k + len(ph)] in ("a", "an", "about", "roughly"))):
                continue                       # "at a distance of" only before the distance
            if tuple(toks[k:k + len(ph)]) == ph and (k + len(ph) < len(toks)):
                out += rep.split()
                k += len(ph)
                break
        else:
            out.append(toks[k])
            k += 1
    return out


_STACKABLE = {"between", "behind", "near", "beside", "under", "above", "below", "underneath", "beneath", "over"}


def stacked_prepositions(toks: list[str]) -> list[str]:
    """Prepositions stacked by non-native speakers: "stand at between of A and B" -> "between A and B",
    "go to behind of the sofa" -> "behind the sofa"; "the second of the three chairs" -> "the second chairs"
    (an ordinal counted among a group); "to there where is X" -> "where is X"; "to direction the X" -> "in
    direction of the X"."""
    out: list[str] = []
    k = 0
    while k < len(toks):
        w, nxt = toks[k], toks[k + 1] if k + 1 < len(toks) else None
        if w in ("at", "to", "in", "on") and nxt in _STACKABLE and not (w == "in" and nxt in ("between",)):
            k += 1                                 # "at between", "to behind"
            continue
        if w == "to" and nxt == "there" and k + 2 < len(toks) and toks[k + 2] == "where":
            k += 2                                 # "go to there where is the sofa": "go where is the sofa"
            continue
        if w in ("to", "in") and nxt == "direction" and k + 2 < len(toks) and toks[k + 2] in _DETS:
            out += ["in", "direction", "of"]       # "move to direction the door": towards it
            k += 2
            continue
        if w in ("can", "could", "must", "should", "will", "would", "need", "have", "want", "like") and \
                nxt == "to" and k + 2 < len(toks) and _verb(toks[k + 2]) and w not in ("need", "have", "want", "like") \
                or w == "to" and _verb(nxt) and (out[-1:] and out[-1] in ("can", "could", "must", "should", "will") or
                                                 out[-1:] and out[-1] in ("i", "we") and out[-2:-1] and
                                                 out[-2] in ("can", "could", "should", "may", "must")):
            if w != "to":
                out.append(w)                      # "you must to go", "where can I to find" (non-native)
                k += 2
            else:
                k += 1
            continue
        if w == "at" and out and out[-1] in ("near", "next", "beside", "behind", "close") and nxt in _DETS | {None} \
                | set(lx.NOUNS):
            k += 1                                 # "go near at fridge"
            continue
        if w in ("halfway", "midway") or w == "half" and nxt == "way":
            j = k + 1 + (w == "half")             # "halfway from the sofa to the tv", "halfway to the door"
            if j < len(toks) and toks[j] == "from" and "to" in toks[j + 2:j + 8]:
                e = toks.index("to", j + 2)
                out += ["between"] + toks[j + 1:e] + ["and"]
                k = e + 1
                continue
            if j < len(toks) and toks[j] == "to" and j + 1 < len(toks) and toks[j + 1] in _DETS:
                out += ["between", "me", "and"]
                k = j + 1
                continue
        if w == "of" and out and (out[-1] in _STACKABLE or out[-1] == "and" and "between" in out[-6:]):
            k += 1                                 # "between of", "behind of", "between of A and of B"
            continue
        if w == "from" and out and out[-1] in ("middle", "centre", "center") and "and" in toks[k + 2:k + 6]:
            out.append("of")                       # "in the middle from sofa and tv"
            k += 1
            continue
        if w == "the" and nxt == "near" and k + 2 < len(toks) and toks[k + 2] == "of":
            if out and out[-1] in ("at", "to", "in", "on"):
                out.pop()
            out.append("near")                     # "go at the near of window"
            k += 3
            continue
        if w == "where" and nxt in ("is", "are") and out and (_verb(out[-1]) and out[-2:-1] != ["the"] or
                                                             out[-1] == "," and len(out) > 1 and _verb(out[-2])) \
                and out[-1] not in ("find", "locate", "show", "tell", "know") and k + 2 < len(toks) and \
                toks[k + 2] in _DETS | {"my"} | set(lx.NOUNS):
            if out[-1] == ",":
                out.pop()
            out.append("to")                       # "go where is the sofa", "you go, where is table"
            k += 2
            continue
        if w in ("number", "no", "nr", "num", "#") and out and out[-1].isalpha() and out[-1] in lx.NOUNS and \
                nxt is not None and (is_digits(nxt) or nxt in lx.NUMBER_WORDS):
            k += 1                                 # "bed number 3" -> "bed 3" (a number names the object)
            continue
        if w in ("left", "right") and nxt in _DETS and out and (out[-1] in ("to", "on", "at", "in", "the") or
                                                                _verb(out[-1])) and nxt not in ("that", "this"):
            out += [w, "of"]                       # "go left the sofa" -> "go left of the sofa"
            k += 1
            continue
        if w in ("left", "right", "north", "south", "east", "west") and nxt in lx.NOUNS and \
                (not out or _verb(out[-1]) or out[-1] in lx.UNITS and w not in ("left", "right")) and \
                (k + 2 >= len(toks) or toks[k + 2] in PUNCT or is_digits(toks[k + 2]) or toks[k + 2] in lx.NUMBER_WORDS):
            out += [w, "of"]                       # "left fridge 1m", "2 m north door" (terse)
            k += 1
            continue
        if w == "back" and nxt in _DETS and out and out[-1] in ("to", "at", "in", "on") and nxt not in ("that", "this"):
            out[-1:] = ["behind"]                  # "go to back the sofa" -> "go behind the sofa"
            k += 1
            continue
        if w == "where" and out and out[-1] in ("there", "to") and nxt in ("is", "are", "stands", "sits"):
            out[-1:] = ["to"]                      # "go there where is the lamp" -> "go to the lamp"
            k += 2
            continue
        if w == "of" and out and out[-1] in lx.ORDINALS and nxt in ("the", "these", "those", "all"):
            k += 2                                 # "the second of the (three) chairs"
            if k < len(toks) and (is_digits(toks[k]) or toks[k] in lx.NUMBER_WORDS):
                k += 1
            continue
        out.append(w)
        k += 1
    return out


def postpositions(toks: list[str]) -> list[str]:
    """Non-native word order: "sofa front 2 meter" -> "in front of sofa 2 meter", "table near" -> "near table",
    "sofa and tv between" -> "between sofa and tv", "from machine away" -> "away from machine"."""
    toks, asked = question_last(toks)
    out: list[str] = list(asked)
    seg: list[str] = []
    for n, w in enumerate([*toks, None]):
        if w is None or w in PUNCT or w in ("and", "then") and seg and n + 1 < len(toks) and (
                _verb(toks[n + 1]) or len(seg) >= 3 and _verb(seg[-1]) and not _verb(seg[0])):
            out += _verb_last(_postposed(_from_metric(seg)))   # "go bathroom and wait door near": per clause
            seg = []
            if w is not None:
                out.append(w)
        else:
            seg.append(w)
    return out


def _verb_last(seg: list[str]) -> list[str]:
    """ "1 meter left from sofa stand" -> "stand 1 meter left from sofa": a verb said last, when none is said
    first (not a compound noun: "the tv stand")."""
    if len(seg) > 3 and seg[0] in ("and", "but", "then"):
        return seg[:1] + _verb_last(seg[1:])    # ", and left of the till wait"
    if len(seg) > 3 and seg[-1] in ("please", "now") and _verb(seg[-2]):
        return _verb_last(seg[:-1]) + seg[-1:]  # "in kitchen near fridge wait please"
    if len(seg) < 3 or not _verb(seg[-1]) or any(_verb(w) and not (n and seg[n - 1] in _DETS)   # ("the end")
                                                 for n, w in enumerate(seg[:-1])) or \
            f"{seg[-2]} {seg[-1]}" in lx.NOUNS or seg[-2] in ("the", "a", "an", "to", "'s", "my", "your", "his", "their",
                                                                  "our", "its") or seg[-1] in ("be", "is") or \
            seg[-1] in lx.NOUNS and (seg[-2] not in lx.NOUNS or lexicalized(f"{seg[-2]} {seg[-1]}") or
                                     seg[-1] in PART_NOUNS) or \
            seg[-2] in lx.ATTRIBUTES:                             # "next to the dead plant", "the tv stand": nouns
        return seg
    if not (is_digits(seg[0]) or seg[0] in lx.NUMBER_WORDS or Tokens(seg).match_any(0, lx.PRED_PHRASES) or
            seg[0] in ("to", "into", "until", "till") and seg[1] in _DETS):     # "to the counter go", "until the end go"
        return seg                              # only a clause said first: "1 meter left from sofa stand"
    return [seg[-1], *seg[:-1]]


def _from_metric(seg: list[str]) -> list[str]:
    """ "door from 2 meter" -> "2 meter from door" (postposed distance)."""
    if "from" not in seg:
        return seg
    f = seg.index("from")
    k = 1 if seg and _verb(seg[0]) else 0
    if f - k >= 3 and seg[f - 1] in lx.UNITS and (is_digits(seg[f - 2]) or seg[f - 2] in lx.NUMBER_WORDS) and \
            all(_content(w) for w in seg[k:f - 2]) and all(_verb(w) or w == "please" for w in seg[f + 1:]):
        return seg[:k] + seg[f + 1:] + seg[f - 2:f] + ["from"] + seg[k:f - 2]   # "door 2 meter from stay"
    body, rest = seg[k:f], seg[f + 1:]
    if not body or not rest or not all(_content(w) for w in body) or body[-1] in ("the", "a", "an"):
        return seg
    m = 0
    while m < len(rest) and (is_digits(rest[m]) or rest[m] in lx.NUMBER_WORDS or rest[m] in ("about", "around")):
        m += 1
    if m == 0 or m >= len(rest) or rest[m] not in lx.UNITS or m + 1 < len(rest) and not _verb(rest[m + 1]):
        return seg
    return seg[:k] + [w for w in rest[m + 1:]] + rest[:m + 1] + ["from"] + body


def _postposed(seg: list[str]) -> list[str]:
    k = 0
    while k < len(seg) and (seg[k] in _LEAD and seg[k] not in ("the",) or _verb(seg[k])):
        k += 1
    e = len(seg)
    while e > k and (seg[e - 1] in ("there", "please", "go") and seg[e - 2] not in ("right", "left") or
                     _verb(seg[e - 1]) and e - 1 > k or is_digits(seg[e - 1]) or seg[e - 1] in lx.UNITS
                     or seg[e - 1] in lx.NUMBER_WORDS):
        e -= 1
    if e - k < 2:
        return seg
    last = seg[e - 1]
    if last == "top" and seg[e - 2] == "on" and e - k > 2:       # "table on top" -> "on table"
        body = seg[k:e - 2]
        if all(_content(w) for w in body) and body and body[-1] not in ("the", "a", "an"):
            return seg[:k] + ["on"] + body + seg[e:]
        return seg
    side = last == "side" and seg[e - 2] in ("left", "right", "back", "front") or \
        last == "to" and seg[e - 2] in ("next", "close") and e - k > 2     # "door next to wait"
    p = seg[e - 2] if side else last
    if p not in _POSTPOSED:
        return seg
    body = seg[k:e - 1 - side]
    metric: list[str] = []
    for a, b in ((len(body) - 2, len(body)), (0, 2)):   # "fridge 2 meter right side", "2 meter sofa left"
        if len(body) > 2 and 0 <= a and (is_digits(body[a]) or body[a] in lx.NUMBER_WORDS) and body[a + 1] in lx.UNITS:
            metric, body = body[a:b], body[:a] + body[b:]
            break
    if p == "away" and body and body[0] == "from":
        body = body[1:]
    if body and body[0] in ("near", "to", "at", "by") and len(body) > 1 and p != "near":
        body = body[1:]                           # "go near fridge left side 1 meter": the side names the place
    if p == "between":
        ok = "and" in body and all(_content(w) or w == "and" for w in body)
    else:
        ok = 1 <= len(body) <= 4 and all(_content(w) for w in body)
    if not ok or not body or body[-1] in ("the", "a", "an"):
        return seg
    tail = seg[e:]
    verbs = [w for w in tail if _verb(w)]          # "bed left side stand" -> "stand left of bed"
    return seg[:k] + verbs + metric + list(_POSTPOSED[p]) + body + [w for w in tail if not _verb(w)]
