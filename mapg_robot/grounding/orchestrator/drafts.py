"""Clause drafts and their resolution: pronouns and bare directions to their antecedents,
implicit "go to X" goals superseded by later clauses on X, and frames of reference (§3)."""

from __future__ import annotations

import copy
from dataclasses import dataclass, field

from mapg_robot.grounding.clauses import Clause, Referent
from mapg_robot.grounding.orchestrator import lexicon as lx
from mapg_robot.grounding.orchestrator import phrases as phr
from mapg_robot.grounding.orchestrator.noun_phrase import PRONOUN_HEAD, VIEWER_HEAD, NounPhrase, viewer_ref


class Fail(Exception):
    """Internal parse failure: `reason` (one sentence), `kind` and `data` steer the suggestions."""

    def __init__(self, reason: str, kind: str = "", **data: object):
        super().__init__(reason)
        self.reason, self.kind, self.data = reason, kind, data


@dataclass
class Draft:
    predicate: str
    anchor: Referent | None = None
    anchor2: Referent | None = None
    distance: float | None = None
    hedged: bool = False
    frame: str | None = None          # from the phrase itself: possessive -> intrinsic, "my left" -> relative
    cue: str | None = None            # from a cue after it: "from my view", "from the sofa's point of view"
    cue_text: str = ""
    implicit: bool = False            # "go to the fridge" -> near(fridge)
    pronoun: str | None = None        # anchor is "it"/"its"/"them": taken from the last named anchor
    pronoun2: str | None = None
    bare: bool = False                # "1 m to the left": anchored on the last anchor, else the viewer
    phrase: str = ""
    part: str | None = None           # "the foot of it": the part of the pronoun's antecedent
    superseded: bool = field(default=False, repr=False)
    step: bool = field(default=False, repr=False)   # a later step of an errand ("..., then to the sink")


def ref_draft(pred: str, np: NounPhrase, **kw: object) -> Draft:
    """The draft of a clause whose anchor is the noun phrase `np` (its pronoun, to be resolved, when it is one)."""
    d = Draft(pred, **kw)  # type: ignore[arg-type]
    if np.pronoun:
        d.pronoun = "it" if np.pronoun != "them" else "them"
        d.part = np.ref.part
        if np.pronoun == "there" and d.implicit:
            d.phrase = "there"              # "..., go there": the place said before
    else:
        d.anchor = np.ref
    return d


def same_referent(a: Referent, b: Referent) -> bool:
    return a.head == b.head and a.attributes == b.attributes


def _antecedent(ants: list[tuple[Referent, Draft]], drafts_done: list[Draft], word: str) -> Referent:
    if not ants:
        raise Fail(f"'{word}' does not refer to anything named earlier in the command", "pronoun", word=word)
    ref, src = ants[-1]
    if len(ants) == 1 and src.phrase == "context" and word in ("it", "its"):
        raise Fail(f"'{word}' refers to nothing of the command but the room of an aside", "pronoun", word=word)
    if src.implicit:    # ^ ("the cleaner left the cart in the hall, so wait by it": the cart, read by with_antecedent)
        src.superseded = True
    return copy.deepcopy(ref)


def _name_pronouns(r: Referent, ants: list[tuple[Referent, "Draft"]]) -> None:
    """Relations to "it" inside an anchor ("the radiator underneath it") -> the anchor named before, else dropped."""
    keep = []
    for rel in r.relations:
        if rel.anchor.head == PRONOUN_HEAD:
            if ants and ants[-1][0] is not r:
                named = ants[-1][0]                       # the goal named before stays a clause
                rel.anchor = Referent(text=named.text, head=named.head, attributes=list(named.attributes),
                                      part=named.part, ordinal=named.ordinal)
                keep.append(rel)
            elif not ants and " its " not in f" {r.text} ":  # "wait on the mat in front of it", nothing named
                # before: an aside's. A possessive "its" names the phrase's own noun ("the sofa in its own frame")
                raise Fail("'it' does not refer to anything named earlier in the command", "pronoun", word="it")
        else:
            _name_pronouns(rel.anchor, ants)
            keep.append(rel)
    r.relations = keep


#: Words that pick one of a kind named before, not a different kind ("the middle frame", "the last bed").
_SELECTORS = phr.PART_MODIFIERS | set(lx.ORDINALS) - {"open", "round", "rounded", "narrow", "wide", "sharp"}


def _bare_part(r: Referent, ants: list) -> bool:
    """ "the deep end", "the end closest to the fridge" (which end, after "the kitchen island"): a part of the
    object named before; a relation to another object picks the part only of an object that is no room."""
    picks = all(x.predicate in ("near", "closest_to", "farthest_from") for x in r.relations) and \
        bool(ants) and ants[-1][0].head.split()[-1] not in lx.ROOM_WORDS
    return r.part is None and (picks or all(x.anchor.head == VIEWER_HEAD for x in r.relations)) and \
        r.head.split()[-1] in _PARTS and len(r.head.split()) <= 2


_PARTS = {"end", "edge", "corner", "side", "foot", "head", "top", "bottom", "back", "front", "far end", "tip", "middle",
          "centre", "center", "rear"}


def resolve(drafts: list[Draft], global_frame: str | None, global_head: str | None,
            notes: list[str] | None = None) -> list[Clause]:
    """Drafts -> clauses; raises Fail for a pronoun without antecedent or two destinations. Two frames in one
    clause ("on its left as you face it"): the viewpoint said in words wins, the other is noted in `notes`."""
    ants: list[tuple[Referent, Draft]] = []
    if global_head and global_frame == "intrinsic":     # "From the sofa's perspective, go to its left"
        ants.append((Referent(text=f"the {global_head}", head=global_head), Draft("near")))
    for d in drafts:
        if d.phrase == "there" and d.implicit and any(not x.superseded for x in drafts[:drafts.index(d)]):
            d.superseded = True             # "the storage by the door, go there": nothing new
            continue
        if d.pronoun == "them" and d.predicate != "between" and ants:
            d.pronoun = "it"                # "go to the vending machines and wait 2 m right of them": the group
        if d.pronoun == "them" or d.pronoun2 == "them":
            named = [r for r, _ in ants]
            if len(named) == 1 and d.pronoun == "them":
                named = named * 2           # "the two beds ..., between them"
            if len(named) < 2:
                raise Fail("'them' does not refer to two objects named earlier in the command", "pronoun", word="them")
            d.anchor, d.anchor2 = copy.deepcopy(named[-2]), copy.deepcopy(named[-1])
            for _, src in ants[-2:]:
                src.superseded = src.superseded or src.implicit
        else:
            if d.pronoun:
                d.anchor = _antecedent(ants, drafts, d.pronoun)
                d.anchor.part = None if d.part == "" else d.part or d.anchor.part
            elif d.anchor is not None and ants and d.anchor.head in ("one", "ones"):
                own = d.anchor                  # "the lockers ..., wait by the last one": one of the lockers
                d.anchor = _antecedent(ants, drafts, "one")
                d.anchor.ordinal = own.ordinal if own.ordinal is not None else d.anchor.ordinal
                d.anchor.attributes += [a for a in own.attributes if a not in d.anchor.attributes]
                d.anchor.relations += own.relations
                d.anchor.part = own.part or d.anchor.part
            elif d.anchor is not None and ants and _bare_part(d.anchor, ants):   # "2 m from the deep end" (of the pool)
                words, rels = d.anchor.head.split(), [x for x in d.anchor.relations if x.anchor.head != VIEWER_HEAD]
                d.anchor = _antecedent(ants, drafts, "")
                d.anchor.relations += rels
                d.anchor.part, d.anchor.attributes = words[-1], [*d.anchor.attributes, *words[:-1]]
                if d.predicate == "near" and d.anchor.head.split()[-1] in lx.ROOM_WORDS:
                    d.predicate = "in"          # "go to the conference room and stand at the back"
            elif d.bare:
                if ants:
                    d.anchor = _antecedent(ants, drafts, "")
                else:
                    d.anchor = viewer_ref()
                    d.frame = d.frame or ("relative" if d.predicate in lx.DIRECTIONAL else None)
            if d.pronoun2:
                d.anchor2 = _antecedent(ants, drafts, d.pronoun2)
        for r in (d.anchor, d.anchor2):
            if r is not None:
                _name_pronouns(r, ants)
            if r is not None and r.head != VIEWER_HEAD and " " not in r.head and not r.relations and \
                    all(a in _SELECTORS for a in r.attributes):   # ("the cold frames ... the middle frame")
                same = [p for p, _ in ants if p.head.endswith(" " + r.head)]
                if len({p.head for p in same}) == 1 and not any(p.head == r.head for p, _ in ants):
                    r.head = same[0].head           # "the coffee table ... the edge of the table"
            if r is not None and r.head != VIEWER_HEAD:
                for prev_ref, prev in ants:
                    if prev.implicit and prev is not d and same_referent(prev_ref, r):
                        prev.superseded = True
                        if not r.relations and prev_ref.relations:   # "go to the shelf above the sink and
                            r.relations = copy.deepcopy(prev_ref.relations)   # stand under the shelf": that one
                ants.append((r, d))
    live = [d for d in drafts if not d.superseded] or drafts[-1:]   # (a named antecedent nothing refers back to)
    to_me = [d for d in live if d.predicate == "near" and d.distance is None and d.anchor is not None and
             d.anchor.head == VIEWER_HEAD and not d.anchor.relations]
    if to_me and any(d.anchor is not None and d.anchor.head != VIEWER_HEAD for d in live[live.index(to_me[0]):]):
        for d in to_me:                     # "come to me, stand between the tomatoes and the cucumbers": where
            d.superseded = True             # by me is said next
            if notes is not None:
                notes.append("to me")
        live = [d for d in live if not d.superseded]
    goals = [d for d in live if d.implicit]
    if any(d.anchor is not None and d.anchor.head.split()[-1] not in lx.ROOM_WORDS for d in goals):
        goals = [d for d in goals if d.anchor is not None and d.anchor.head.split()[-1] not in lx.ROOM_WORDS]
    if len({(d.anchor.head, tuple(d.anchor.attributes)) for d in goals if d.anchor}) > 1 and \
            all(d.step for d in goals[1:]):
        for d in goals[:-1]:                # "go to the fridge, then to the sink": the fridge is on the way
            d.superseded = True
            if notes is not None and d.anchor is not None:
                notes.append(f"on the way: {d.anchor.text or d.anchor.head}")
        live = [d for d in drafts if not d.superseded]
        goals = goals[-1:]
    if len({(d.anchor.head, tuple(d.anchor.attributes)) for d in goals if d.anchor}) > 1:
        names = " and ".join(f"'{d.anchor.text or d.anchor.head}'" for d in goals if d.anchor)
        raise Fail(f"the command names more than one destination ({names}); give one goal at a time", "two_goals",
                   heads=[d.anchor.head for d in goals if d.anchor])
    return [_clause(d, global_frame, global_head, notes) for d in live]


def _frame(d: Draft, global_frame: str | None, global_head: str | None, notes: list[str] | None = None) -> str:
    if d.predicate in lx.COMPASS_PREDICATES:
        return "absolute"
    if d.predicate not in lx.DIRECTIONAL:
        return "auto"
    assert d.anchor is not None
    explicit = d.frame or ("relative" if d.anchor.head == VIEWER_HEAD else None)
    if explicit and d.cue and explicit != d.cue:
        if notes is None:
            raise Fail(f"the command gives two frames of reference: '{d.phrase}' is {explicit} but '{d.cue_text}' is "
                       f"{d.cue}; keep one", "frames", pred=d.predicate)
        notes.append(f"the {explicit} frame of '{d.phrase}' ('{d.cue_text}' is {d.cue}, used)")
    if d.cue or explicit:
        return d.cue or explicit or "auto"
    if global_frame and (global_head is None or global_head == d.anchor.head):
        return global_frame
    return "auto"


def _clause(d: Draft, global_frame: str | None, global_head: str | None, notes: list[str] | None = None) -> Clause:
    assert d.anchor is not None
    pred = d.predicate
    return Clause(predicate=pred, anchor=d.anchor, anchor2=d.anchor2,  # type: ignore[arg-type]
                  distance_m=d.distance, frame=_frame(d, global_frame, global_head, notes),  # type: ignore[arg-type]
                  hedged=d.hedged)
