"""Noun phrases -> `Referent`: determiners, attributes (colour, size, material, "l shaped",
"2 seater", ordinals), a compound head noun in the singular ("trash can", "tv stand"), and
nested relational modifiers ("the chair close to the door", "the bar stool on the right"),
recursively. Pronouns ("it") and the viewer ("me", "you", "the robot") are flagged for the parser.
"""

from __future__ import annotations

from dataclasses import dataclass

from mapg_robot.grounding.clauses import Referent, Relation
from mapg_robot.grounding.orchestrator import lexicon as lx
from mapg_robot.grounding.orchestrator import phrases as phr
from mapg_robot.grounding.orchestrator.np_items import items as np_items
from mapg_robot.grounding.orchestrator.numbers import is_digits, parse_number
from mapg_robot.grounding.orchestrator.tokens import Tokens

from mapg_robot.grounding.orchestrator.phrases import COUNT_FROM as _COUNT_FROM, POSSESSED_PARTS as _POSSESSED_PARTS, \
    TIME_WORDS as _TIME_WORDS
from mapg_robot.grounding.orchestrator.np_words import _AFTER_LABEL, PRENOMINAL, distance_at, is_boundary, is_content, metric_at, singular  # noqa: F401
from mapg_robot.grounding.orchestrator.wn_nouns import adjective_only, is_named_person, is_person, is_time, lexicalized
from mapg_robot.grounding.orchestrator.np_parts import _FACING, _LEVELS, _OPPOSITE, _of, _part, _with, owner_ellipsis, \
    room_side, way_into

#: Head of a relation anchor that is "it" ("the radiator underneath it"), until drafts.resolve names it.
PRONOUN_HEAD = "\x00it"
#: Head of the Referent that stands for the viewer (the robot): "to my left", "the stool on the right".
VIEWER_HEAD = "viewer"
MAX_DEPTH = 6
_STOP_WORDS = phr.STOP_WORDS
_WHOSE = {"kids", "children", "guests", "boys", "girls", "staff", "visitors", "patients", "men", "women", "ladies",
          "gents", "students", "teachers", "nurses", "doctors", "employees", "parents", "babies", "baby", "kid",
          "child", "guest", "master", "staff", "visitor", "dog", "cat"}
_TAIL_PARTS = {"end", "corner", "edge", "foot", "side", "top", "bottom", "back", "front", "rear", "headboard", "footboard"}
_COUNT_WORDS = {"from", "counting", "after", "past", "beyond"}
_POSITION_WORDS = {"back", "corner", "rear", "side", "north", "south", "east", "west"}   # ("the east wall": a wall)
_VAGUE_TAILS = {"thing", "thingy", "thingie", "stuff", "whatsit", "doohickey", "contraption"}


@dataclass
class NounPhrase:
    ref: Referent
    start: int
    end: int
    plural: bool = False
    pronoun: str | None = None
    viewer: bool = False
    has_det: bool = False
    known: bool = False


def viewer_ref(text: str = "") -> Referent:
    return Referent(text=text, head=VIEWER_HEAD)


def parse_np(t: Tokens, i: int, allow_relations: bool = True, depth: int = 0) -> NounPhrase | None:
    """The noun phrase at i, or None when there is none."""
    if i >= len(t) or depth > MAX_DEPTH:
        return None
    v = t.match_any(i, lx.VIEWER_WORDS)
    if v and not (v[-1] == "robot" and is_content(t, i + len(v))):        # (not "the robot arm": a thing)
        return NounPhrase(viewer_ref(t.text(i, i + len(v))), i, i + len(v), viewer=True)
    p = t.match_any(i, _PRONOUN_PHRASES)
    if p in (("its",), ("their",)) and (is_content(t, i + 1) or t.at(i + 1) in ("foot", "feet")) and \
            not t.match_any(i + 1, lx.POSSESSIVE_DIRS) and \
            depth < MAX_DEPTH:
        owned = parse_np(t, i + 1, False, depth + 1)   # "level with its door handle": a part of "it"
        if owned is not None and p == ("their",) and owned.ref.head.split()[-1] not in phr.PART_NOUNS and \
                not owned.pronoun and not owned.viewer:
            p = None                            # "their bed": a possessive determiner
        elif owned is not None and not owned.pronoun and not owned.viewer:
            return NounPhrase(Referent(text=t.text(i, owned.end), head="", part=owned.ref.head.split()[-1]), i,
                              owned.end, pronoun="it")
    if p == ("her",) and is_content(t, i + 1) and not t.match_any(i + 1, lx.POSSESSIVE_DIRS) and \
            not t.match_any(i + 1, lx.PRED_PHRASES):
        p = None                                # "her bed": a possessive determiner, not the pronoun
    if p and not (len(p) == 1 and t.at(i + 1) == "'s"):
        return NounPhrase(Referent(text=t.text(i, i + len(p)), head=""), i, i + len(p), pronoun=" ".join(p),
                          plural=p == ("them",))
    j, has_det = i, False
    while j < len(t):
        d = t.match_any(j, _DET_PHRASES)
        if not d and t[j] in ("my", "your", "his", "her", "their") and t.at(j + 1) not in _DIR_WORDS:
            d = (t[j],)
        if not d:
            break
        has_det, j = True, j + len(d)
    part = _part(t, i, j, allow_relations, depth)
    if part is not None:
        return part
    start_words, seen_noun = j, False
    while j < len(t) and not is_boundary(t, j, seen_noun):
        w = t[j]
        seen_noun = seen_noun or not (w in lx.ATTRIBUTES or w in lx.POSITIONAL_ATTRS or w in PRENOMINAL
                                      or w in lx.ORDINALS or is_digits(w) or w in lx.NUMBER_WORDS)
        j += 1
    if j == start_words:
        return None
    number, words_end = None, j
    if seen_noun and (is_digits(t.at(j) or "") or t.at(j) in lx.NUMBER_WORDS):
        got = parse_number(t, j)                    # "bed 6", "room 3", "theatre two": a number names the object
        if got and got[0].denominator == 1 and (t.at(got[1]) not in lx.UNITS or t.at(got[1]) == "in") and \
                not distance_at(t, j) and \
                (t.at(got[1]) is None or not t[got[1]].isalpha() or t[got[1]] in _AFTER_LABEL):
            number, j = str(got[0].numerator), got[1]
    items = np_items(t, start_words, words_end)
    nouns_at_end = 0
    for kind, _ in reversed(items):
        if kind != "noun":
            break
        nouns_at_end += 1
    if nouns_at_end == 0:                       # "the light", "the white one": the last word is the head
        items[-1] = ("noun", items[-1][1])
        nouns_at_end = 1
        while nouns_at_end < len(items) and items[-1 - nouns_at_end][0] == "noun":
            nouns_at_end += 1                   # "the ceiling light"
    head_words = [w for _, w in items[-nouns_at_end:]]
    plural = False
    if "of" in head_words[1:-1] and tuple(head_words[-3:]) not in lx.OF_COMPOUNDS:   # "suits of armour"
        first = head_words.index("of") - 1
        plural = singular(head_words[first]) != head_words[first]
        head_words[first] = singular(head_words[first])
    last = singular(head_words[-1])
    if last != head_words[-1] and not plural:
        plural, head_words[-1] = True, last
    attrs = [w for kind, w in items[:-nouns_at_end] if kind in ("attr", "noun")]
    plural = plural or bool({"two", "both", "2"} & {w for _, w in items[:-nouns_at_end]})   # "the two bed"
    relations = [Relation(kind[4:], viewer_ref()) for kind, w in items[:-nouns_at_end]  # type: ignore[arg-type]
                 if kind.startswith("pos:")]
    if len(head_words) >= 2 and head_words[-1] in _VAGUE_TAILS and head_words[-2] in lx.NOUNS:
        head_words.pop()                         # "the couch thing", "the printer thingy": the known noun
    if len(head_words) >= 2 and head_words[-1] in lx.ATTRIBUTES and head_words[-1] not in lx.NOUNS and \
            head_words[-2] in lx.NOUNS:
        attrs.append(head_words.pop())           # "the plant big" (non-native): a big plant
    if len(head_words) == 2 and (head_words[0] in _POSITION_WORDS or adjective_only(head_words[0])) and \
            head_words[1] in lx.NOUNS and not lexicalized(" ".join(head_words)):
        attrs.append(head_words.pop(0))          # "the back corridor", "the hot stove" (not "the back door")
    part = None
    if len(head_words) >= 2 and head_words[-1] in _TAIL_PARTS and head_words[-2] in lx.NOUNS and \
            head_words[-2] not in phr.PART_NOUNS and " ".join(head_words[-2:]) not in lx.NOUNS and \
            head_words[-2] not in lx.ROOM_WORDS:
        part = head_words.pop()                  # "the conveyor end", "the desk corner", "bed foot"
    head = " ".join(head_words)
    if (head in _TIME_WORDS or is_time(head)) and not relations:  # "hang on a second", "on friday": no object
        return None
    ordinal = next((lx.ORDINALS[a] for a in attrs if a in lx.ORDINALS), None)
    if number is not None:
        attrs.append(number)
    ref = Referent(text="", head=head, attributes=attrs, relations=relations, ordinal=ordinal, part=part)
    known = head in lx.NOUNS or head_words[-1] in lx.NOUNS
    np = NounPhrase(ref, i, j, plural=plural, has_det=has_det, known=known)
    if t.at(j) == "'s" and t.at(j + 1) in _POSSESSED_PARTS and not is_content(t, j + 2):
        ref.part, np.end = t[j + 1], j + 2        # "the bed's foot", "the table's edge"
        if allow_relations:
            _relations(t, np, depth)
        ref.text = t.text(i, np.end)
        return np
    if t.at(j) == "'s" and not t.match_any(j + 1, lx.POSSESSIVE_DIRS) and is_content(t, j + 1) and \
            not t.match_any(j + 1, lx.INTRINSIC_VIEW_NOUNS):  # "the kitchen's sink" -> sink in the kitchen
        owned = parse_np(t, j + 1, allow_relations, depth + 1)
        if owned is not None and not owned.pronoun and not owned.viewer and t.at(j - 1) in _WHOSE:
            owned.ref.head = f"{t.at(j - 1)} {owned.ref.head}"     # "the kids' bedroom", "the men's toilets"
            owned.start, owned.has_det = i, True
            owned.ref.text = t.text(i, owned.end)
            return owned
        if owned is not None and not owned.pronoun and not owned.viewer and (is_person(head) and head_words[-1] not in
                                                                             lx.NOUNS or is_named_person(head_words)):
            owned.ref.attributes.insert(0, f"{head}'s")          # "my mum's armchair": whose, not where
            owned.start, owned.has_det = i, True
            owned.ref.text = t.text(i, owned.end)
            return owned
        if owned is not None and not owned.pronoun and not owned.viewer:
            pred = "in" if head_words[-1] in lx.ROOM_WORDS else "near"
            ref.text = t.text(i, j)
            owned.ref.relations.insert(0, Relation(pred, ref))  # type: ignore[arg-type]
            owned.start, owned.has_det = i, owned.has_det or has_det
            owned.ref.text = t.text(i, owned.end)
            return owned
    if t.at(j) == "of" and head not in lx.FILLER_NOUNS and head not in lx.MIDPOINT_NOUNS and \
            head not in lx.TARGET_NOUNS:
        of = _of(t, np, depth)
        if of is not None:
            return of
    if allow_relations:
        _relations(t, np, depth)
    ref.text = t.text(i, np.end)
    return np


def relations_after(t: Tokens, np: NounPhrase) -> None:
    """The relational modifiers from np.end on, added to np.ref (", which stands by the window")."""
    _relations(t, np, 1)


def _relations(t: Tokens, np: NounPhrase, depth: int) -> None:
    """Relational modifiers after the head: "close to the door", "in the kitchen", "on the right"."""
    ref = np.ref
    superlative = next((r for r in ref.relations if r.predicate in ("closest_to", "farthest_from")), None)
    along: list[Relation] = []
    _modifiers(t, np, depth, superlative, along)
    ref.relations += along


def _modifiers(t: Tokens, np: NounPhrase, depth: int, superlative: Relation | None, along: list[Relation]) -> None:
    ref = np.ref
    while np.end < len(t):
        k = np.end
        while t.at(k) in lx.RELATIVE_PRONOUNS or t.at(k) in ("is", "are") and k > np.end or \
                t.at(k) in ("there", "here") and t.at(k - 1) in ("is", "are") and k > np.end + 1 or \
                t.at(k) == "what" and t.at(k + 1) in ("is", "are"):      # "the fridge what is in the kitchen"
            k += 1
        if k > np.end and t.at(k - 1) in ("that", "which", "thats") or t.at(k - 1) in ("is", "are") and k > np.end + 1:
            e = k                                 # "the box that was (left / put) on", "that used to be on"
            while t.at(e) in _WAS:
                e += 1
            if e > k and t.match_any(e, lx.PRED_PHRASES):
                k = e
        if t.at(k - 1) in ("that", "which") and t.at(k) in _SUBJECTS and (t.at(k + 1) or "").isalpha() and \
                t.match_any(k + 2, lx.PRED_PHRASES):
            k += 2                                # "the monitor that IT left on the desk"
        if t.at(k) in lx.POSSESSIVE_PREPS and ref.head in lx.FILLER_NOUNS:
            owner = parse_np(t, k + 1, False, depth + 1)   # "a spot on the bed's left side": a clause, not "on"
            if owner is not None and t.at(owner.end) == "'s" and t.match_any(owner.end + 1, lx.POSSESSIVE_DIRS):
                break
        if superlative is not None and t.at(k) in ("to", "from"):
            inner = parse_np(t, k + 1, True, depth + 1)
            if inner and not inner.pronoun:
                superlative.anchor = inner.ref
                np.end, superlative = inner.end, None
                continue
        if k == np.end and way_into(t, np, depth):
            continue                              # "the door to the staircase"
        bare = t.match_any(k, lx.BARE_DIRECTIONS)
        if bare and bare[0] in ("on", "to") and lx.BARE_DIRECTIONS[bare] in ("left_of", "right_of") and \
                len(t.match_any(k, lx.PRED_PHRASES) or ()) < len(bare):
            ref.relations.append(Relation(lx.BARE_DIRECTIONS[bare], viewer_ref()))  # type: ignore[arg-type]
            np.end = k + len(bare)
            continue
        if t.at(k) in ("on", "to") and t.at(k + 1) in lx.VIEWER_POSSESSIVES and t.at(k + 2) in ("left", "right"):
            pred = "left_of" if t[k + 2] == "left" else "right_of"
            end = k + 3 + (1 if t.at(k + 3) == "side" else 0)
            ref.relations.append(Relation(pred, viewer_ref(t.text(k + 1, k + 2))))  # type: ignore[arg-type]
            np.end = end
            continue
        if t.at(k) == "as" and ref.head.split()[-1] == "side":    # "on the same side as the sinks"
            inner = parse_np(t, k + 1, True, depth + 1)
            if inner and not inner.pronoun and not inner.viewer:
                ref.relations.append(Relation("near", inner.ref))
                np.end = inner.end
                continue
        if t.at(k) in ("along", "down", "up") and t.at(k + 1) in lx.DETERMINERS:
            inner = parse_np(t, k + 1, False, depth + 1)          # "the fourth portrait along the corridor"
            if inner and not inner.pronoun and inner.ref.head.split()[-1] in lx.ROOM_WORDS | {"stairs", "street"}:
                far = parse_np(t, inner.end + 1, True, depth + 1) if t.at(inner.end) == "from" and \
                    ref.ordinal is None else None
                if far is not None and not far.pronoun and not far.viewer:   # "down the hall from the suite": near it
                    ref.relations.append(Relation("near", far.ref))
                    np.end = far.end
                    continue
                along.append(Relation("in", inner.ref))
                np.end = inner.end
                continue
        if t.at(k) == "with":
            if _with(t, np, k, depth):
                continue
            break
        if t.at(k) == "from" and t.at(k + 1) == "the" and t.at(k + 2) in ("left", "right") and \
                not is_content(t, k + 3):                       # "the second chair from the left"
            ref.relations.append(Relation("left_of" if t[k + 2] == "left" else "right_of", viewer_ref()))
            np.end = k + 3
            continue
        if ref.ordinal is None and t.at(k) in lx.ORDINALS and t.at(k + 1) in ("from", "counting"):
            ref.ordinal = lx.ORDINALS[t[k]]         # "the chair second from the door"
            k += 1
            np.end = k
        if ref.ordinal is not None and t.at(k) in _COUNT_WORDS and not any(
                r.predicate == "closest_to" for r in ref.relations):   # "the second chair from / after the door"
            inner = parse_np(t, k + 1 + (t.at(k + 1) in ("from", "after", "past")), False, depth + 1)
            if inner and not inner.pronoun and not inner.viewer and inner.ref.head in _COUNT_FROM:
                ref.attributes.append(f"from the {inner.ref.head}")     # "the second shelf from the top"
                if inner.ref.head in ("end", "far end") and ref.ordinal > 0:
                    ref.ordinal = -ref.ordinal          # "the second from the end": counted back from the last
                np.end = inner.end
                continue
            if inner and not inner.pronoun and not inner.viewer:
                ref.relations.append(Relation("closest_to", inner.ref))
                np.end = inner.end
                continue
        opp = t.match_any(k, _OPPOSITE)
        if opp:                                   # "the sink on the opposite side of the lab"
            inner = parse_np(t, k + len(opp), True, depth + 1) if opp[-1] == "of" else None
            ref.attributes.append(next(w for w in opp if w in ("opposite", "other", "far")) + " side")
            if inner is not None and not inner.pronoun and not inner.viewer:
                room = inner.ref.head.split()[-1] in lx.ROOM_WORDS
                ref.relations.append(Relation("in" if room else "near", inner.ref))
                np.end = inner.end
            else:
                np.end = k + len(opp) - (opp[-1] == "of")
            continue
        if ref.head == "one" or t.at(k - 1) in lx.RELATIVE_PRONOUNS:
            f = t.match_any(k, _FACING)
            if f:                                 # "the one facing the reception"
                inner = parse_np(t, k + len(f), True, depth + 1)
                if inner and not inner.pronoun and not inner.viewer:
                    ref.relations.append(Relation("in_front_of", inner.ref))
                    np.end = inner.end
                    continue
        if metric_at(t, k):                      # "... at a distance of 4 feet": a distance, not "at X"
            break
        if t.at(k) in lx.MODIFIER_INTENSIFIERS:
            ph0, ph1 = t.match_any(k, lx.PRED_PHRASES), t.match_any(k + 1, lx.PRED_PHRASES)
            if ph1 and lx.PRED_PHRASES[ph1] in lx.MODIFIER_PREDICATES and (ph0 is None or ph0 == ("over",)):
                k += 1                            # "the lamp right by the tv", "the lamp over in the kitchen"
        if t.match_any(k, lx.INTRINSIC_FIXED) or t.match_any(k, lx.RELATIVE_CUES):
            break                                 # "the sofa in its own frame": a frame cue, not in(it)
        ph = t.match_any(k, lx.PRED_PHRASES)
        pred = lx.PRED_PHRASES.get(ph) if ph else None
        middle = ph[-2] if pred == "middle*" and len(ph) >= 2 else None  # type: ignore[index]
        pred = "in" if pred == "middle*" else pred
        if pred not in lx.MODIFIER_PREDICATES:
            break
        inner = parse_np(t, k + len(ph), True, depth + 1)  # type: ignore[arg-type]
        if inner is None or inner.viewer:
            break
        if inner.pronoun:                         # "the radiator underneath it": it is the anchor named before
            if inner.pronoun not in ("it", "them"):
                break
            ref.relations.append(Relation(pred, Referent(text="it", head=PRONOUN_HEAD)))  # type: ignore[arg-type]
            np.end = inner.end                    # resolved to the anchor named before (drafts.resolve)
            continue
        words = inner.ref.head.split()
        if middle in ("middle", "centre", "center") and inner.ref.part is None:
            inner.ref.part = middle                 # "the plinth in the middle of the room"
        if pred == "on" and words[-1] == "floor" and t.at(k + len(ph)) in ("our", "this", "my", "your", "same"):  # type: ignore[arg-type]
            np.end = inner.end                      # "on our floor" names nothing
            continue
        if pred == "on" and words[-1] in _LEVELS:   # "the doors on the mezzanine"; "on our floor" names nothing
            if t.at(k + len(ph)) in ("our", "this", "my", "your", "the same"):  # type: ignore[arg-type]
                np.end = inner.end
                continue
            pred = "in"
        pred = room_side(pred, ph, inner.ref)  # type: ignore[arg-type]
        ref.relations.append(Relation(pred, inner.ref))  # type: ignore[arg-type]
        np.end = owner_ellipsis(t, inner, ref.head)     # ("the desk opposite Sarah's": Sarah's desk)


_SUBJECTS = {"i", "we", "you", "he", "she", "they", "it", "someone", "somebody", "people"}
_WAS = {"was", "were", "been", "has", "had", "used", "to", "be", "left", "put", "set", "dropped", "last", "once",
        "earlier", "yesterday", "always", "usually", "normally", "just", "kept", "lying", "sitting", "standing"}
_PRONOUN_PHRASES = {tuple(p.split()) for p in lx.PRONOUNS} | {("its",), ("their",)}
_DET_PHRASES = {tuple(d.split()) for d in lx.DETERMINERS}
_DIR_WORDS = {"left", "right", "front", "back", "rear", "own", "side", "north", "south", "east", "west"}
