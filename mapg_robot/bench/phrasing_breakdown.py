"""Where the phrasing corpus fails, as counts: which clause field differs, per split and voice.

A failure's differences (`phrasing.diff`) are paths like `clauses[1].anchor.relations[0].anchor.head`;
each is filed under one field class (the clause count, the anchor's label, its part, ordinal or
relations, the predicate, anchor2, the distance, the frame, a refusal). The table counts items, not
differences: an item with two wrong fields counts once in each, and `sole` counts the items whose
only wrong field is that one (what fixing that class alone would gain). Refusals are also counted
by reason, the message with everything quoted or in brackets and every number taken out, so a
held-out sentence is never part of the output: only counts and the parser's own templates are.
"""

from __future__ import annotations

import difflib
import re
from collections import Counter
from typing import Any

FIELDS = ("refused", "not_refused", "type", "clauses_more", "clauses_fewer", "clauses_more_rest_ok",
          "clauses_fewer_rest_ok", "predicate", "anchor_head", "anchor_part", "anchor_ordinal",
          "anchor_relations", "anchor2", "distance_missing", "distance_extra", "distance_unit",
          "distance_value", "frame")

_UNITS = (100.0, 1000.0, 0.3048, 0.0254, 0.9144, 10.0)


def _clause_key(c: dict) -> tuple:
    a = c.get("anchor") or {}
    return c.get("predicate"), " ".join(str(a.get("head", "")).lower().replace("-", " ").split())


def _subsequence(short: list, long: list) -> bool:
    it = iter(long)
    return all(any(x == y for y in it) for x in short)


def _distance_class(e: float | None, g: float | None) -> str:
    if g is None:
        return "distance_missing"
    if e is None:
        return "distance_extra"
    e, g = float(e), float(g)
    if e and g and any(abs(g / e - f) <= 0.02 * f or abs(e / g - f) <= 0.02 * f for f in _UNITS):
        return "distance_unit"
    return "distance_value"


def _count_class(expect: dict, got: dict) -> str:
    ec, gc = [_clause_key(c) for c in expect["clauses"]], [_clause_key(c) for c in got["clauses"]]
    more = len(gc) > len(ec)
    rest_ok = _subsequence(ec, gc) if more else _subsequence(gc, ec)
    return ("clauses_more" if more else "clauses_fewer") + ("_rest_ok" if rest_ok else "")


def _path_class(path: str) -> str | None:
    p = re.sub(r"\[\d+\]", "", path)
    if p.startswith("clauses.anchor2"):
        return "anchor2"
    if p.startswith("clauses.anchor.relations"):
        return "anchor_relations"
    if p.startswith("clauses.anchor"):
        return {"clauses.anchor.part": "anchor_part", "clauses.anchor.ordinal": "anchor_ordinal"}.get(p, "anchor_head")
    return {"clauses.predicate": "predicate", "clauses.frame": "frame", "type": "type"}.get(p)


def fields(expect: dict[str, Any], got: dict[str, Any] | None, diff: list[str]) -> list[str]:
    """The field classes of one item's differences (empty when exact)."""
    if not diff:
        return []
    if expect.get("error"):
        return ["not_refused"]
    if got is None:
        return ["refused"]
    out: set[str] = set()
    for d in diff:
        path = d.split(":", 1)[0]
        if path == "clauses":
            out.add(_count_class(expect, got))
        elif path.endswith(".distance_m"):
            k = int(re.match(r"clauses\[(\d+)\]", path).group(1))
            out.add(_distance_class(expect["clauses"][k].get("distance_m"), got["clauses"][k].get("distance_m")))
        else:
            c = _path_class(path)
            out.add(c if c is not None else "other")
    return sorted(out)


def _words(h: str | None) -> list[str]:
    return [] if h is None else h.replace("'", "").split()


def _tree_heads(r: dict | None) -> set[str]:
    """Every head and part word below a referent (its relations, recursively)."""
    if not r:
        return set()
    out = {_norm(r.get("head")), _norm(r.get("part"))}
    for x in r.get("relations") or []:
        out |= _tree_heads(x.get("anchor"))
    return out - {None}


def _norm(h: object) -> str | None:
    return None if h is None else " ".join(str(h).lower().replace("-", " ").replace("'", "").split())


def _head_detail(e: str | None, g: str | None, near: set[str] = frozenset(), far: set[str] = frozenset()) -> str:
    """How a head differs: missing, words dropped / added (a compound said apart), singular/plural,
    a word named elsewhere in the same clause (a relation's object, the part) or in another clause,
    a spelling one or two letters off, other."""
    if e is None or g is None:
        return "head:" + ("spurious" if e is None else "missing")
    ew, gw = _words(e), _words(g)
    if gw and set(gw) < set(ew):
        return "head:words_dropped"
    if ew and set(ew) < set(gw):
        return "head:words_added"
    if e.rstrip("s") == g.rstrip("s") or e.rstrip("es") == g.rstrip("es"):
        return "head:number"
    if set(ew) & set(gw):
        return "head:overlap"
    if _norm(g) in near:
        return "head:from_same_clause"
    if _norm(g) in far:
        return "head:from_other_clause"
    if difflib.SequenceMatcher(None, e, g).ratio() >= 0.75:
        return "head:spelling"
    return "head:other"


def details(expect: dict[str, Any], got: dict[str, Any] | None, diff: list[str]) -> list[str]:
    """Finer counts of the same differences: how a head differs, which predicate became which,
    whether a relation is missing or extra. Built from the parser's and the annotation's field
    values (predicate names, head word counts), never from the sentence."""
    out: list[str] = []
    ec = [] if expect.get("error") else expect["clauses"]
    trees = [_tree_heads(c.get("anchor")) | _tree_heads(c.get("anchor2")) for c in ec]
    for d in diff:
        path, _, rest = d.partition(": ")
        k = re.match(r"clauses\[(\d+)\]", path)
        near = trees[int(k.group(1))] if k else set()
        far = set().union(*[t for j, t in enumerate(trees) if not k or j != int(k.group(1))])
        p = re.sub(r"\[\d+\]", "", path)
        m = re.match(r"expected (.*), got (.*)$", rest)
        if not m:
            continue
        e, g = m.group(1), m.group(2)
        rel = ".relations" in p
        if p.endswith((".head", ".anchor", ".anchor2")):
            lit = lambda x: None if x == "None" else x.strip("'\"")  # noqa: E731
            out.append(("rel." if rel else "a2." if "anchor2" in p else "") + _head_detail(lit(e), lit(g), near, far))
        elif path.endswith(".relations"):
            ne, ng = e.count("("), g.count("(")
            out.append("rel:" + ("missing" if ng < ne else "extra" if ng > ne else "other"))
        elif path.endswith("]") or p.endswith(".predicate"):
            out.append(("rel." if rel else "") + f"pred:{e}>{g}")
    return out


def reason_template(message: str | None) -> str:
    """A refusal's message with the quoted, bracketed and numeric parts taken out (no user words)."""
    if not message:
        return "(none)"
    m = message.split(";", 1)[0]
    m = re.sub(r"'[^']*'|\"[^\"]*\"", "'…'", m)
    m = re.sub(r"\([^)]*\)", "(…)", m)
    m = re.sub(r"\d+(\.\d+)?", "N", m)
    return " ".join(m.split())[:90]


def breakdown(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """`rows`: one dict per item with `split`, `voice`, `fields` (from `fields`), `details` (from
    `details`) and `error` (the refusal message or None). Returns {split: {"voices": {voice: {"n",
    "failed", "fields": {f: [items, sole]}}}, "reasons": {template: count}, "details": {label: count}}};
    voice "all" sums the voices."""
    out: dict[str, Any] = {}
    for r in rows:
        s = out.setdefault(r["split"], {"voices": {}, "reasons": Counter(), "details": Counter()})
        s["details"].update(r.get("details", []))
        for v in (r["voice"], "all"):
            t = s["voices"].setdefault(v, {"n": 0, "failed": 0, "fields": {}})
            t["n"] += 1
            fs = r["fields"]
            t["failed"] += bool(fs)
            for f in fs:
                c = t["fields"].setdefault(f, [0, 0])
                c[0] += 1
                c[1] += len(fs) == 1
        if "refused" in r["fields"]:
            s["reasons"][reason_template(r.get("error"))] += 1
    for s in out.values():
        s["reasons"] = dict(s["reasons"].most_common())
        s["details"] = dict(s["details"].most_common())
        s["voices"] = dict(sorted(s["voices"].items(), key=lambda kv: (kv[0] == "all", kv[0])))
    return out
