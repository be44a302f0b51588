"""Suggestions for text that does not parse: the closest commands it could have been, built from
the words that were recognised (verb, distance, direction words, nouns) and checked to parse.
They are offered, never applied: the parse still fails."""

from __future__ import annotations

from mapg_robot.grounding.orchestrator import lexicon as lx
from mapg_robot.grounding.orchestrator.drafts import Fail
from functools import lru_cache

from mapg_robot.grounding.orchestrator.normalize import CLOSED, FuzzyIndex, tokenize
from mapg_robot.grounding.orchestrator.noun_phrase import is_content, singular
from mapg_robot.grounding.orchestrator.numbers import Metric, UnitlessNumber, parse_metric
from mapg_robot.grounding.orchestrator.tokens import Tokens

PLACEHOLDER = "<object>"
EXAMPLES = ("go 2 m to the right of the fridge", "where is 1 m in front of the sofa?",
            "which object is to the left of the oven?")
PHRASE = {"left_of": "to the left of", "right_of": "to the right of", "in_front_of": "in front of", "behind": "behind",
          "above": "above", "below": "below", "on": "on", "near": "next to", "at_distance": "from",
          "towards": "towards", "away_from": "away from", "north_of": "north of", "south_of": "south of",
          "east_of": "east of", "west_of": "west of", "in": "in", "closest_to": "closest to",
          "farthest_from": "farthest from", "between": "between"}
#: Loose keywords -> predicate, matched exactly or within a small edit distance.
KEYWORDS = {"left": "left_of", "right": "right_of", "front": "in_front_of", "behind": "behind", "back": "behind",
            "rear": "behind", "above": "above", "over": "above", "below": "below", "under": "below",
            "underneath": "below", "beneath": "below", "top": "on", "near": "near", "next": "near",
            "beside": "near", "close": "near", "between": "between", "towards": "towards", "toward": "towards",
            "away": "away_from", "north": "north_of", "south": "south_of", "east": "east_of", "west": "west_of",
            "inside": "in", "closest": "closest_to", "nearest": "closest_to", "farthest": "farthest_from",
            "furthest": "farthest_from", "opposite": "in_front_of", "across": "in_front_of"}


_FUNCTION = CLOSED | lx.NAV_VERBS | lx.THEME_VERBS | set(lx.GERUNDS) | lx.COPULAS | {
    "go", "me", "us", "be", "do", "is", "it", "its", "to", "of", "in", "on", "at", "by", "up", "my", "i", "we"}
_SIDE = {"left_of": "left", "right_of": "right", "in_front_of": "front", "behind": "back"}


def _keyword(w: str) -> str | None:
    if w in KEYWORDS:
        return KEYWORDS[w]
    if len(w) < 4 or w in CLOSED or w in lx.NOUNS:
        return None
    near = [c for _, c in _fuzzy("keywords").near(w, 1 if len(w) <= 5 else 2) if len(c) >= 4]
    return KEYWORDS[near[0]] if near else None


@lru_cache(maxsize=2)
def _fuzzy(which: str) -> FuzzyIndex:
    return FuzzyIndex(set(KEYWORDS) if which == "keywords" else lx.NOUNS)


def _noun(words: list[str]) -> str:
    """A noun run, its last word fuzzily matched to a known noun when unknown ("frdge" -> "fridge")."""
    last = singular(words[-1])
    if last not in lx.NOUNS and len(last) >= 4:
        cands = _fuzzy("nouns").near(last, 1 if len(last) <= 5 else 2)
        if cands:
            last = cands[0][1]
    return " ".join([*words[:-1], last])


def _salvage(t: Tokens) -> tuple[str, str, list[str], list[str], list[str]]:
    """(prefix, question mark, metrics, predicates, anchors) recognised in the tokens."""
    prefix, qmark = "go", ""
    metrics: list[str] = []
    preds: list[str] = []
    anchors: list[str] = []
    run: list[str] = []
    k = 0
    while k < len(t):
        w = t[k]
        m = parse_metric(t, k)
        if isinstance(m, Metric) and m.value_m is not None:
            amount = m.value_m / float(lx.UNITS[m.unit]) if m.unit in lx.UNITS else m.value_m
            metrics.append(f"{amount:.4g} {m.unit}")
            k = m.end
            continue
        if isinstance(m, UnitlessNumber):
            metrics.append(f"{float(m.value):.4g} m")
            k = m.end
            continue
        ph = t.match_any(k, lx.PRED_PHRASES)
        kw = lx.PRED_PHRASES[ph].split(":")[-1].split("+")[0] if ph and len(ph) > 1 else _keyword(w)
        if kw in ("between*", "middle*"):
            kw = "between"
        if w == "where":
            prefix, qmark = "where is", "?"
        elif w in ("what", "which"):
            prefix, qmark = "what is", "?"
        elif k == 0 and lx.GERUNDS.get(w, w) in lx.NAV_VERBS:
            prefix = lx.GERUNDS.get(w, w)
            if prefix in ("take", "bring", "lead", "guide") and t.at(k + 1) == "me":
                prefix, k = f"{prefix} me", k + 1
        if kw and kw in PHRASE:
            if run:
                anchors.append(_noun(run))
                run = []
            if kw not in preds:
                preds.append(kw)
            k += len(ph) if ph and len(ph) > 1 else 1
            continue
        if is_content(t, k) and w not in _FUNCTION and w not in lx.ATTRIBUTES:
            run.append(w)
        elif run:
            anchors.append(_noun(run))
            run = []
        k += 1
    if run:
        anchors.append(_noun(run))
    return prefix, qmark, metrics, preds, anchors


def _join(*parts: str) -> str:
    return " ".join(p for p in parts if p)


def _candidates(text: str, fail: Fail) -> list[str]:
    t = Tokens(tokenize(text))
    prefix, q, metrics, preds, anchors = _salvage(t)
    metric = metrics[0] if metrics else ""
    if fail.kind == "no_unit" and isinstance(fail.data.get("value"), float):
        v = f"{fail.data['value']:.4g}"
        units = [f"{v} m", f"{v} ft"]
    else:
        units = [metric]
    if fail.kind == "two_goals":
        return [f"go to the {h}" for h in fail.data.get("heads", [])][:3]  # type: ignore[union-attr]
    if fail.kind == "heading" and isinstance(fail.data.get("before"), str):
        return [str(fail.data["before"])]
    theme, verb = fail.data.get("theme"), fail.data.get("verb")
    if fail.kind == "no_place" and isinstance(theme, str) and isinstance(verb, str):
        return [f"{verb} {theme} on {PLACEHOLDER}", f"{verb} {theme} next to {PLACEHOLDER}"]
    if fail.kind in ("gibberish", "empty", "no_place"):
        anchors = [a for a in anchors if a.split()[-1] in lx.NOUNS]
    if fail.kind == "empty" or not (preds or anchors or metrics):
        return list(EXAMPLES)
    named = anchors or [PLACEHOLDER]
    the = [a if a == PLACEHOLDER else f"the {a}" for a in named]
    if fail.kind == "ambiguous":
        preds = ["in_front_of", "behind"]
    if fail.kind in ("frames", "viewpoint"):
        p = str(fail.data.get("pred") or next((x for x in preds if x in _SIDE), "left_of"))
        if p in _SIDE:
            return [_join(prefix, metric, f"to {the[0]}'s", _SIDE[p]) + q,
                    _join(prefix, metric, PHRASE[p], the[0], "from my view") + q]
    if fail.kind == "pronoun" and not anchors:
        p = next((x for x in preds if x in _SIDE), "left_of")
        return [_join(prefix, metric, PHRASE[p], PLACEHOLDER) + q,
                _join(prefix, metric, f"to the {PLACEHOLDER}'s", _SIDE[p]) + q]
    out: list[str] = []
    if not preds:
        for a in the:
            if metric:
                out.append(_join(prefix, metric, "from", a) + q)
            elif prefix == "what is":
                out += [f"what is next to {a}?", f"what is in front of {a}?"]
            else:
                out.append(_join(prefix if prefix != "go" else "go to", a) + q)
        if metric:
            out.append(_join(prefix, metric, "in front of", the[0]) + q)
        return out
    for p in preds:
        for u in units:
            if p == "between":
                second = the[1] if len(the) > 1 else PLACEHOLDER
                out.append(_join(prefix, "between", the[0], "and", second) + q)
            elif p == "at_distance" or (p == "towards" and u):
                out.append(_join(prefix, u, PHRASE[p], the[0]) + q)
            else:
                for a in the[:2]:
                    out.append(_join(prefix, u, PHRASE[p], a) + q)
    return out


def suggest(text: str, fail: Fail, limit: int = 3) -> tuple[list[str], bool]:
    """Up to `limit` commands close to `text` that parse (placeholders aside), and whether they are
    only generic examples (nothing in the text was recognised)."""
    from mapg_robot.grounding.orchestrator.parser import parse_outcome

    out: list[str] = []
    norm = " ".join(tokenize(text))
    cands = _candidates(text, fail)
    generic = cands == list(EXAMPLES)
    for cand in cands:
        if cand in out or " ".join(tokenize(cand)) == norm:
            continue
        try:
            parse_outcome(cand.replace(PLACEHOLDER, "object"))
        except Fail:
            continue
        out.append(cand)
        if len(out) >= limit:
            break
    return out, generic
