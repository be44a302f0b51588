"""Draft rewrites after the clauses are read and before pronouns are resolved: what a careful reader
does with a whole command.

- "on the side by the window" / "on the side nearest the window" -> near(window); "on the side, away from
  the heater" -> away_from(heater) alone; "stand there, left of the table": the place is "there";
- a room that carries object relations ("in bathroom near mirror") -> in(room) plus those clauses;
- "between A and the bins in the back corridor" -> between(A, bins) plus in(corridor);
- a route "past the radiology doors" (no distance) before or after the goal -> ignored;
- "where is the monitor ..., next to the dead plant": later modifiers describe the object asked for.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from mapg_robot.grounding.clauses import Referent, Relation
from mapg_robot.grounding.orchestrator import lexicon as lx
from mapg_robot.grounding.orchestrator.drafts import Draft
from mapg_robot.grounding.orchestrator.degrade import segment_end
from mapg_robot.grounding.orchestrator.noun_phrase import VIEWER_HEAD, parse_np

if TYPE_CHECKING:
    from mapg_robot.grounding.orchestrator.reading import Reading

_MEASURED = {"near", "in_front_of", "behind", "left_of", "right_of", "north_of", "south_of", "east_of", "west_of"}
_SIDE_HEADS = {"side", "same side", "other side", "near side", "far side", "window side", "side nearest"}


def _room(r: Referent | None) -> bool:
    return r is not None and r.head.split()[-1] in lx.ROOM_WORDS


def rewrite(drafts: list[Draft], ignored: list[str], where: bool) -> list[Draft]:
    out: list[Draft] = []
    for n, d in enumerate(drafts):
        a = d.anchor
        if d.phrase == "there" and d.implicit and d.pronoun and n == 0 and len(drafts) > 1 and \
                drafts[1].anchor is not None and not drafts[1].pronoun:
            continue                            # "stand there, left of the table": the place says where "there" is
        if a is not None and a.head == "side" and not a.relations and not a.attributes and d.predicate in ("on", "at") \
                and n + 1 < len(drafts) and drafts[n + 1].predicate in ("away_from", "near", "closest_to") and \
                drafts[n + 1].anchor is not None:
            continue                            # "on the side away from the heater": that side is the next clause
        words = a.head.split() if a is not None else []
        if a is not None and len(words) == 2 and words[-1] == "side" and a.part is None and words[0] in lx.NOUNS:
            a.head, a.part = words[0], "side"   # "the door side"
            if _room(a) and d.predicate == "near" and d.distance is None:
                d.predicate, a.part = "in", None    # "come to kitchen side": the kitchen's part of the place
        if a is not None and d.predicate in ("on", "near") and d.phrase.startswith("on") and a.part == "side" and \
                not a.relations and not a.attributes and " of " not in f" {a.text} " and a.head in lx.NOUNS and \
                a.head.split()[-1] not in lx.ROOM_WORDS:
            a.part = None                       # ", on the window side": by the window
            d.predicate, d.implicit = "near", False
            out.append(d)
            continue
        if a is not None and d.predicate == "on" and a.part == "side" and d.phrase.startswith("on"):
            d.predicate = "near"                # "wait on the side of the bed": by that side
        if a is not None and a.head in _SIDE_HEADS and a.relations and d.predicate in ("on", "near", "in"):
            d.predicate, d.anchor = "near", a.relations[0].anchor   # "on the side by the window"
            d.implicit = False
            out.append(d)
            continue
        out.append(d)
        for r in list(a.relations if a is not None else []):
            words = r.anchor.head.split()                   # "the airlock door on the corridor side"
            if len(words) >= 2 and words[-1] == "side" and words[-2] in lx.ROOM_WORDS and a is not None:
                a.relations.remove(r)
                out.append(Draft("in", Referent(text=" ".join(words[:-1]), head=" ".join(words[:-1])), phrase="in"))
        if a is not None and _room(a) and d.predicate in ("in", "near") and d.distance is None:
            keep = [r for r in a.relations if r.predicate in ("in", "closest_to", "farthest_from") or _room(r.anchor)
                    or a.part is not None or a.ordinal is not None]   # which end / which room: "the third room from"
            for r in a.relations:
                if r not in keep and r.anchor.head != VIEWER_HEAD:
                    out.append(Draft(r.predicate, r.anchor, phrase=r.predicate))
            a.relations = keep
        if d.predicate == "between":
            for r in (d.anchor2, d.anchor):
                if r is not None and r.relations and r.relations[-1].predicate == "in" and _room(r.relations[-1].anchor):
                    out.append(Draft("in", r.relations.pop().anchor, phrase="in"))
                    break
    if len(out) > 1:
        route = [d for d in out if d.phrase in ("past", "route") and d.distance is None]
        if len(route) == len(out):               # "through the hall and past the stairs": the last is the goal
            route = route[:-1]
        for d in route:
            ignored.append(f"{'past ' if d.phrase == 'past' else ''}{d.anchor.text or d.anchor.head}" if d.anchor
                           else d.phrase)
        out = [d for d in out if d not in route]
    if where and out and out[0].implicit and out[0].anchor is not None and not _room(out[0].anchor):
        head = out[0].anchor
        rest = []
        for d in out[1:]:
            if d.predicate in lx.MODIFIER_PREDICATES and d.anchor is not None and not d.bare and not d.pronoun \
                    and not d.implicit and d.distance is None and d.anchor.head != VIEWER_HEAD and d.frame is None:
                head.relations.append(Relation(d.predicate, d.anchor))  # type: ignore[arg-type]
            else:
                rest.append(d)
        out = [out[0], *rest]
    return out


def located(drafts: list[Draft], ref: Referent) -> Referent:
    """ "over the sink is a cupboard, stand under it": the place said first locates the thing the existential
    names (a relation of the cupboard), it is no clause of the goal. A room stays a clause ("in the lobby is a
    sofa, wait behind it": in(lobby))."""
    if len(drafts) == 1 and drafts[0].anchor is not None and not _room(drafts[0].anchor) and \
            drafts[0].predicate in lx.MODIFIER_PREDICATES and drafts[0].distance is None:
        d = drafts.pop()
        ref.relations.append(Relation(d.predicate, d.anchor))  # type: ignore[arg-type]
    return ref


def apposition(p: "Reading") -> bool:
    """ ", the (big) one in the second gallery" after a clause: more about its anchor (attributes, relations)."""
    t, k = p.t, p.i
    last = p.drafts[-1]
    a = last.anchor
    if a is None or a.head == VIEWER_HEAD or last.predicate == "between":
        return False
    if t.at(k) in ("it", "they", "that", "this") and t.at(k + 1) in ("is", "are", "'s", "s", "re", "was") and \
            t.at(k + 2) not in ("not",):
        k += 2                                  # ", it's the blue one beside the fridge", ", they are next to the lifts"
        if t.at(k) not in ("the", "a", "an"):
            from mapg_robot.grounding.orchestrator.noun_phrase import NounPhrase, relations_after

            holder = NounPhrase(a, k, k)
            n = len(a.relations)
            relations_after(t, holder)
            if len(a.relations) > n:
                p.i = holder.end
                return True
            return False
    if t.at(k) in ("which", "who", "that") and t.at(k + 1) in lx.RELATIVE_PRONOUNS | {"stands", "is", "are", "sits"}:
        from mapg_robot.grounding.orchestrator.noun_phrase import NounPhrase, relations_after

        holder = NounPhrase(a, k, k)            # ", which stands by the window": more relations of the anchor
        n = len(a.relations)
        relations_after(t, holder)
        if len(a.relations) > n:
            p.i = holder.end
            return True
        return False
    if t.at(k) in ("this", "that") and t.at(k + 1) in ("one", "ones"):
        from mapg_robot.grounding.orchestrator.noun_phrase import NounPhrase, relations_after

        holder = NounPhrase(a, k + 2, k + 2)    # ", this one near the window" (a pronoun "this one")
        n = len(a.relations)
        relations_after(t, holder)
        if len(a.relations) > n:
            p.i = holder.end
            return True
        return False
    if t.at(k) not in ("the", "a", "an", "that", "this") and not (t.at(k) == "one" or t.at(k + 1) == "one"):
        return False                            # (", big one in second gallery": the article dropped)
    np = parse_np(t, k, True)
    if np is None or np.pronoun or np.viewer:
        return False
    said = np.ref.head.split()
    again = said[-1] == a.head.split()[-1] and a.part is None and np.ref.part is None and t.at(k) == "the" and \
        (len(said) > 1 or np.ref.attributes or np.ref.relations)      # ", the corner sofa in the den": the same sofa
    part_again = a.part is not None and said == [a.part] and np.ref.relations and t.at(k) == "the"  # ", the side by X"
    if said[-1] not in ("one", "ones") and not again and not part_again:
        return False
    if part_again:
        said = ["one"]
    if again:
        said = said[:len(said) - len(a.head.split())] + ["one"]
    if not again and not part_again and a.ordinal is not None and a.relations and a.relations[-1].predicate == "in" \
            and not _room(a.relations[-1].anchor):
        a = a.relations[-1].anchor              # "the second shelf of the bookcase, the tall one ...": the bookcase
    a.attributes += [w for w in said[:-1] + list(np.ref.attributes) if w not in a.attributes]
    a.relations += [r for r in np.ref.relations if r.anchor.head != VIEWER_HEAD or not a.relations]
    a.ordinal = a.ordinal if np.ref.ordinal is None else np.ref.ordinal
    p.i = np.end
    if t.at(p.i) in lx.RELATIVE_PRONOUNS:         # ", the one that sells sandwiches"
        e = segment_end(t, p.i)
        p._ignore(p.i, e)
        p.i = e
    return True


def merge(p: "Reading", last: Draft, new: list[Draft], sep: bool, conj: tuple[str, ...] | None) -> bool:
    """A clause that restates the last one: "to the left of the cooler, its left" (the frame), ", in the
    waiting room" after an object (a relation of that object)."""
    n0 = new[0]
    if len(new) != 1 or last.anchor is None:
        return False
    if n0.pronoun and n0.predicate == last.predicate and n0.distance is None and n0.frame and not last.pronoun:
        last.frame = last.frame or n0.frame
        return True
    if sep and n0.predicate == last.predicate and n0.distance is None and n0.frame and n0.anchor is not None and \
            not last.pronoun and (n0.anchor.head == VIEWER_HEAD or n0.anchor.head == last.anchor.head):
        last.frame = last.frame or n0.frame      # "left of the cabinet, my left" / ", the bed's left": the frame
        return True
    if n0.pronoun and n0.predicate == last.predicate and last.distance is None and n0.distance is not None and \
            not last.pronoun and not last.bare:   # "go near the door, within 1 m of it"
        last.distance, last.hedged, last.implicit = n0.distance, last.hedged or n0.hedged, False
        return True
    if n0.pronoun == "it" and n0.predicate == "at_distance" and last.predicate in _MEASURED and \
            last.distance is None and not last.pronoun and not last.bare and n0.distance is not None and \
            n0.part is None and last.anchor.head.split()[-1] not in lx.ROOM_WORDS:
        last.predicate = "at_distance" if last.predicate == "near" else last.predicate
        last.distance, last.implicit = n0.distance, False     # "in front of the shelf, half a metre back from it"
        last.hedged = last.hedged or n0.hedged    # "stand next to the trolley, about a metre from it": one clause
        return True
    r = n0.anchor
    if sep and conj is None and n0.predicate == "in" and not n0.implicit and r is not None and n0.distance is None \
            and r.head.split()[-1] in lx.ROOM_WORDS and last.anchor.head.split()[-1] not in lx.ROOM_WORDS and \
            last.anchor.head != VIEWER_HEAD and not last.bare and (last.implicit or last.predicate in ("on", "near")) \
            and last.distance is None:
        last.anchor.relations.append(Relation("in", r))
        return True
    return False


def merge_adjacent(last: Draft, new: list[Draft], sep: bool) -> bool:
    """A clause said right after the last one that completes it: "3 m past the desk in the direction of the
    window", "toward the window 2 m from the bed", "2 m from X towards Y", "left 1 m from the fridge"."""
    n0 = new[0]
    if not sep and last.distance is not None and last.phrase in ("past", "beyond") and len(new) == 1 and \
            n0.predicate == "towards" and n0.anchor2 is None and n0.distance is None and not n0.bare:
        last.predicate, last.anchor2, last.pronoun2, last.frame = "towards", n0.anchor, n0.pronoun, None
        return True                    # "3 m past the desk in the direction of the window"
    if not sep and last.predicate == "towards" and last.anchor2 is None and last.pronoun2 is None and \
            last.distance is None and len(new) == 1 and n0.predicate == "at_distance" and \
            n0.distance is not None and not last.bare:     # "go toward the window 2 meter from the bed"
        last.anchor2, last.pronoun2 = last.anchor, last.pronoun
        last.anchor, last.pronoun, last.distance = n0.anchor, n0.pronoun, n0.distance
        last.hedged = last.hedged or n0.hedged
        return True
    if not sep and last.predicate == "at_distance" and len(new) == 1 and n0.distance is None and (
            n0.predicate in ("towards", "away_from") and n0.anchor2 is None and not n0.bare):
        last.predicate, last.anchor2, last.pronoun2 = n0.predicate, n0.anchor, n0.pronoun
        last.hedged = last.hedged or n0.hedged
        return True
    if not sep and last.bare and last.distance is None and len(new) == 1 and n0.predicate == "at_distance" \
            and not n0.bare:          # "go left 1 meter from the fridge"
        last.anchor, last.pronoun, last.distance, last.bare = n0.anchor, n0.pronoun, n0.distance, False
        last.hedged = last.hedged or n0.hedged
        return True
    if last.predicate == "at_distance" and len(new) == 1 and n0.bare and n0.distance is None:
        last.predicate, last.frame, last.phrase = n0.predicate, n0.frame, n0.phrase
        return True
    return False
