"""The independent phrasing corpus (tests/data/phrasing_corpus/): how often the parser gets the clauses
a careful human annotator wrote, per voice and per phrasing class, on the tune and held-out halves.

The corpus was written and frozen before the parser was tuned on it (GUIDE.md there). A line's half is
a function of its id (`split_of`), so adding lines never moves old ones between halves.

"Exact" compares what grounding depends on: the query type, the number and order of clauses, and per
clause the predicate, the anchor (head, part, ordinal and its relations, recursively), anchor2, the
distance (within 1 cm or 1 %) and the frame. Attributes (set F1) and the hedge flag are reported apart:
annotators disagree on them more than on the rest. The parser writes a deictic selector ("on the left",
"the nearest") as a relation to the viewer where the guide writes an attribute: such relations are
compared like attributes (left out of "exact").
"""

from __future__ import annotations

import hashlib
import json
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mapg_robot.bench.phrasing_breakdown import breakdown, details, fields
from mapg_robot.errors import MapgError

CORPUS_DIR = Path(__file__).resolve().parents[2] / "tests" / "data" / "phrasing_corpus"
SPLITS = ("tune", "heldout", "all")


@dataclass(frozen=True)
class Item:
    id: str
    voice: str
    classes: tuple[str, ...]
    text: str
    expect: dict[str, Any]

    @property
    def split(self) -> str:
        return split_of(self.id)


def split_of(item_id: str) -> str:
    """'tune' or 'heldout', half and half by a hash of the id."""
    return "tune" if hashlib.sha1(item_id.encode()).digest()[0] % 2 == 0 else "heldout"


def load_corpus(folder: Path = CORPUS_DIR, split: str = "all") -> list[Item]:
    if split not in SPLITS:
        raise MapgError(f"split must be one of {', '.join(SPLITS)}, got {split!r}")
    files = sorted(Path(folder).glob("*.jsonl"))
    if not files:
        raise MapgError(f"no *.jsonl corpus files in {folder}")
    items: list[Item] = []
    for f in files:
        for n, line in enumerate(f.read_text(encoding="utf-8").splitlines(), 1):
            if not line.strip():
                continue
            try:
                d = json.loads(line)
                it = Item(str(d["id"]), str(d["voice"]), tuple(d.get("classes", [])), str(d["text"]), d["expect"])
            except (ValueError, KeyError, TypeError) as e:
                raise MapgError(f"{f.name} line {n} is not a corpus item ({e})") from None
            if split == "all" or it.split == split:
                items.append(it)
    return items


def _head(r: dict | None) -> str | None:
    return None if r is None else " ".join(str(r.get("head", "")).lower().replace("-", " ").split())


def _object_relations(r: dict) -> list[dict]:
    """Relations to other objects. A relation to the viewer ("the chair on the left", "the nearest
    lamp": the parser's `head: "viewer"` selector) is what the guide annotates as an attribute, and
    attributes are not scored exactly, so it is left out on both sides."""
    return [x for x in (r.get("relations") or []) if _head(x["anchor"]) != "viewer"]


def _ref_diff(e: dict | None, g: dict | None, where: str) -> list[str]:
    if (e is None) != (g is None):
        return [f"{where}: expected {_head(e)!r}, got {_head(g)!r}"]
    if e is None or g is None:
        return []
    out = []
    if _head(e) != _head(g):
        out.append(f"{where}.head: expected {_head(e)!r}, got {_head(g)!r}")
    for k in ("part", "ordinal"):
        if e.get(k) != g.get(k):
            out.append(f"{where}.{k}: expected {e.get(k)!r}, got {g.get(k)!r}")
    er, gr = _object_relations(e), _object_relations(g)
    if len(er) != len(gr):
        out.append(f"{where}.relations: expected {[(r['predicate'], _head(r['anchor'])) for r in er]}, "
                   f"got {[(r['predicate'], _head(r['anchor'])) for r in gr]}")
    else:
        for k, (a, b) in enumerate(zip(er, gr)):
            if a["predicate"] != b["predicate"]:
                out.append(f"{where}.relations[{k}]: expected {a['predicate']}, got {b['predicate']}")
            out += _ref_diff(a["anchor"], b["anchor"], f"{where}.relations[{k}].anchor")
    return out


def _dist_ok(e: float | None, g: float | None) -> bool:
    if e is None or g is None:
        return e is None and g is None
    return abs(float(e) - float(g)) <= max(0.01, 0.01 * abs(float(e)))


def diff(expect: dict[str, Any], got: dict[str, Any] | None) -> list[str]:
    """What differs between the annotation and the parser's JSON (empty = exact)."""
    if expect.get("error"):
        return [] if got is None else ["expected an error, got clauses"]
    if got is None:
        return ["parse error"]
    out = []
    if expect["type"] != got["type"]:
        out.append(f"type: expected {expect['type']}, got {got['type']}")
    ec, gc = expect["clauses"], got["clauses"]
    if len(ec) != len(gc):
        out.append(f"clauses: expected {[(c['predicate'], _head(c['anchor'])) for c in ec]}, "
                   f"got {[(c['predicate'], _head(c['anchor'])) for c in gc]}")
        return out
    for k, (e, g) in enumerate(zip(ec, gc)):
        w = f"clauses[{k}]"
        if e["predicate"] != g["predicate"]:
            out.append(f"{w}.predicate: expected {e['predicate']}, got {g['predicate']}")
        out += _ref_diff(e["anchor"], g["anchor"], f"{w}.anchor")
        out += _ref_diff(e.get("anchor2"), g.get("anchor2"), f"{w}.anchor2")
        if not _dist_ok(e.get("distance_m"), g.get("distance_m")):
            out.append(f"{w}.distance_m: expected {e.get('distance_m')}, got {g.get('distance_m')}")
        if e.get("frame", "auto") != g.get("frame", "auto"):
            out.append(f"{w}.frame: expected {e.get('frame', 'auto')}, got {g.get('frame', 'auto')}")
    return out


def _attr_f1(expect: dict, got: dict | None) -> float | None:
    if expect.get("error") or got is None or len(expect["clauses"]) != len(got["clauses"]):
        return None
    e = {(k, a.lower()) for k, c in enumerate(expect["clauses"]) for a in c["anchor"].get("attributes", [])}
    g = {(k, a.lower()) for k, c in enumerate(got["clauses"]) for a in c["anchor"].get("attributes", [])}
    if not e and not g:
        return 1.0
    tp = len(e & g)
    return 2 * tp / (len(e) + len(g))


@dataclass
class Tally:
    n: int = 0
    exact: int = 0
    errors: int = 0          # commands with a place that the parser refused
    expected_errors: int = 0
    refused_ok: int = 0      # texts with no place that the parser refused
    attr_f1: list[float] = field(default_factory=list)

    def add(self, it: Item, got: dict | None, d: list[str]) -> None:
        self.n += 1
        self.exact += not d
        if it.expect.get("error"):
            self.expected_errors += 1
            self.refused_ok += got is None
        else:
            self.errors += got is None
            f1 = _attr_f1(it.expect, got)
            if f1 is not None:
                self.attr_f1.append(f1)

    def row(self) -> dict[str, Any]:
        cmds = self.n - self.expected_errors
        return {"n": self.n, "exact": self.exact / self.n if self.n else None,
                "error_rate": self.errors / cmds if cmds else None, "errors": self.errors,
                "no_place_refused": f"{self.refused_ok}/{self.expected_errors}",
                "attribute_f1": sum(self.attr_f1) / len(self.attr_f1) if self.attr_f1 else None}


def score(items: list[Item], parse) -> dict[str, Any]:
    """`parse(text) -> clause JSON dict`, raising on a refusal. Returns per split/voice/class tallies
    and the failures."""
    by: dict[str, dict[str, Tally]] = {"split": {}, "voice": {}, "class": {}}
    failures, rows = [], []
    t0 = time.perf_counter()
    for it in items:
        try:
            got = parse(it.text)
        except Exception as e:  # noqa: BLE001 - any refusal scores as a refusal; the text is kept
            got, why = None, str(e).splitlines()[0][:160]
        else:
            why = None
        d = diff(it.expect, got)
        keys = {"split": [it.split, "all"], "voice": [it.voice], "class": list(it.classes) or ["untagged"]}
        for dim, ks in keys.items():
            for k in ks:
                by[dim].setdefault(k, Tally()).add(it, got, d)
        rows.append({"split": it.split, "voice": it.voice, "fields": fields(it.expect, got, d),
                     "details": details(it.expect, got, d), "error": why})
        if d:
            failures.append({"id": it.id, "split": it.split, "text": it.text, "diff": d, "error": why})
    return {"items": len(items), "wall_s": time.perf_counter() - t0,
            "tables": {dim: {k: t.row() for k, t in sorted(v.items())} for dim, v in by.items()},
            "breakdown": breakdown(rows), "failures": failures}
