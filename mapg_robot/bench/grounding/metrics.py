"""The paper's Table I metrics (design.md section 5) plus parse accuracy and latency.

For a query with ground-truth goal g, anchor center t and predicted goal p:
- O–W distance error ‖p − g‖ (m);
- O–O distance error | ‖p − t‖ − ‖g − t‖ | (m): how well the metric offset is met;
- yaw error: angle between the horizontal projections of p − t and g − t (°);
- pitch error: difference of the elevation angles of p − t and g − t (°);
- grounding success: ‖p − g‖ ≤ 0.25 m;
- object selection: the ground-truth target among the top-1 / top-2 selected objects;
- anchor pick SR: the chosen anchor instance is the ground-truth instance;
- parse accuracy: query type, clause count, and per clause predicate, anchor head (and the
  second referent's), distance within 1e-6 m, frame where the command cues it.
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable, Sequence
from itertools import permutations
from typing import Any

import numpy as np

SUCCESS_M = 0.25
DIST_TOL_M = 1e-6


def ow_error(p: Sequence[float], g: Sequence[float]) -> float:
    return float(np.linalg.norm(np.asarray(p, float) - np.asarray(g, float)))


def oo_error(p: Sequence[float], g: Sequence[float], t: Sequence[float]) -> float:
    p, g, t = (np.asarray(v, float) for v in (p, g, t))
    return float(abs(np.linalg.norm(p - t) - np.linalg.norm(g - t)))


def yaw_error_deg(p: Sequence[float], g: Sequence[float], t: Sequence[float], min_h: float = 1e-3) -> float | None:
    """None when g − t has no horizontal direction (straight above/below); 180 when p − t has none."""
    a = np.asarray(p, float)[:2] - np.asarray(t, float)[:2]
    b = np.asarray(g, float)[:2] - np.asarray(t, float)[:2]
    if np.linalg.norm(b) < min_h:
        return None
    if np.linalg.norm(a) < 1e-9:
        return 180.0
    d = math.atan2(a[1], a[0]) - math.atan2(b[1], b[0])
    return abs(math.degrees(math.atan2(math.sin(d), math.cos(d))))


def elevation_deg(v: Sequence[float]) -> float:
    v = np.asarray(v, float)
    return math.degrees(math.atan2(v[2], float(np.linalg.norm(v[:2]))))


def pitch_error_deg(p: Sequence[float], g: Sequence[float], t: Sequence[float]) -> float | None:
    """|elevation(p − t) − elevation(g − t)|; None when g = t."""
    g_t = np.asarray(g, float) - np.asarray(t, float)
    if np.linalg.norm(g_t) < 1e-9:
        return None
    return abs(elevation_deg(np.asarray(p, float) - np.asarray(t, float)) - elevation_deg(g_t))


def selection(predicted: Sequence[str | None], target: str) -> tuple[bool, bool]:
    """(top-1 correct, best of top-2 correct)."""
    top = list(predicted)[:2]
    return (bool(top) and top[0] == target, target in top)


# ---------------------------------------------------------------------- parse accuracy
def norm_words(s: str | None) -> str:
    s = (s or "").lower().replace("-", " ").replace("'s", "")
    return " ".join(re.sub(r"[^a-z0-9 ]", " ", s).split())


def head_matches(expected: str, ref: dict | None) -> bool:
    """The parsed referent names `expected`: same head, or a compound split into head + modifiers
    ("l shaped sofa" = head "sofa" + attribute "l shaped")."""
    if ref is None:
        return False
    e, h = norm_words(expected), norm_words(ref.get("head"))
    if not h:
        return False
    if e == h:
        return True
    attrs = " ".join(norm_words(a) for a in ref.get("attributes", []))
    if e.endswith(" " + h):
        prefix = e[: -len(h) - 1]
        return prefix in attrs or prefix.replace(" ", "") in attrs.replace(" ", "")
    return False


def _clause_ok(exp: Any, got: dict) -> dict[str, bool | None]:
    dist_e, dist_g = exp.distance_m, got.get("distance_m")
    out: dict[str, bool | None] = {
        "predicate": got.get("predicate") == exp.predicate,
        "head": head_matches(exp.head, got.get("anchor")),
        "head2": None if exp.head2 is None else head_matches(exp.head2, got.get("anchor2")),
        "distance": (dist_g is None) if dist_e is None else (dist_g is not None and abs(dist_g - dist_e) <= DIST_TOL_M),
        "frame": None if exp.frame is None else got.get("frame") == exp.frame,
        "relation": None,
    }
    if exp.relation:
        rels = (got.get("anchor") or {}).get("relations", [])
        out["relation"] = any(r.get("predicate") == exp.relation[0] and head_matches(exp.relation[1], r.get("anchor"))
                              for r in rels)
    return out


PARSE_KEYS = ("predicate", "head", "head2", "distance", "frame")


def parse_match(expected_type: str, expected: Sequence[Any], parsed: dict | None) -> dict[str, Any]:
    """Components and the overall `ok` (type, clause count, PARSE_KEYS of every clause; relations reported apart)."""
    if parsed is None:
        return {"ok": False, "type": False, "count": False, "failed": ["unparsed"], "relation": None}
    got = parsed.get("clauses", [])
    out: dict[str, Any] = {"type": parsed.get("type") == expected_type, "count": len(got) == len(expected)}
    best: list | None = None
    n = min(len(got), len(expected))
    for perm in permutations(range(len(got)), n):
        comps = [_clause_ok(e, got[j]) for e, j in zip(expected, perm)]
        score = sum(v is True for c in comps for k, v in c.items() if k in PARSE_KEYS)
        if best is None or score > best[0]:
            best = [score, comps, perm]
    comps = best[1] if best else []
    out["perm"] = list(best[2]) if best else []  # expected clause i <-> parsed clause perm[i]
    failed = [k for k in ("type", "count") if not out[k]]
    for i, c in enumerate(comps):
        failed += [f"{k}" + (f"[{i}]" if i else "") for k in PARSE_KEYS if c[k] is False]
    rel = [c["relation"] for c in comps if c["relation"] is not None]
    out.update(ok=not failed, failed=failed, relation=None if not rel else all(rel),
               frame_cued=any(e.frame for e in expected))
    return out


# ---------------------------------------------------------------------- aggregation
def _vals(rows: Iterable[dict], key: str) -> np.ndarray:
    return np.array([r[key] for r in rows if r.get(key) is not None], float)


def _rate(rows: Sequence[dict], key: str) -> float | None:
    v = [bool(r[key]) for r in rows if r.get(key) is not None]
    return None if not v else float(np.mean(v))


def _stat(a: np.ndarray, fn) -> float | None:
    return None if a.size == 0 else float(fn(a))


def summarize(rows: Sequence[dict]) -> dict[str, Any]:
    """Aggregate per-query records (see run.score_query) into the report's metric row."""
    rows = list(rows)
    ow, oo, yaw, pitch = (_vals(rows, k) for k in ("ow", "oo", "yaw", "pitch"))
    lat, cpu = _vals(rows, "latency_ms"), _vals(rows, "cpu_ms")
    return {
        "n": len(rows),
        "parse_acc": _rate(rows, "parse_ok"),
        "anchor_pick_sr": _rate(rows, "anchor_ok"),
        "ow_median_m": _stat(ow, np.median), "ow_mean_m": _stat(ow, np.mean), "ow_p90_m": _stat(ow, lambda a: np.percentile(a, 90)),
        "oo_median_m": _stat(oo, np.median), "oo_mean_m": _stat(oo, np.mean),
        "yaw_median_deg": _stat(yaw, np.median), "yaw_mean_deg": _stat(yaw, np.mean),
        "pitch_median_deg": _stat(pitch, np.median), "pitch_mean_deg": _stat(pitch, np.mean),
        "success_rate": _rate(rows, "success"),
        "answered_rate": _rate(rows, "answered"),
        # a question "which one?" answered by the simulated user with the object they meant, then grounded
        # again (bench/grounding/system.py); `success_rate` above counts every question as a failure
        "success_after_answer_rate": _rate(rows, "success_after_answer"),
        "asked_with_truth_rate": _rate(rows, "asked_with_truth"),
        "obj_sel_top1": _rate(rows, "sel_top1"), "obj_sel_top2": _rate(rows, "sel_top2"),
        "obj_sel_label_top2": _rate(rows, "sel_label_top2"),
        "nav_sr": _rate(rows, "nav_ok"),
        "goal_free_rate": _rate(rows, "goal_free"),
        "clarify_rate": _rate(rows, "clarified"),
        "latency_p50_ms": _stat(lat, np.median), "latency_p95_ms": _stat(lat, lambda a: np.percentile(a, 95)),
        "cpu_p50_ms": _stat(cpu, np.median), "cpu_p95_ms": _stat(cpu, lambda a: np.percentile(a, 95)),
    }


TARGETS = {"parse_acc": (">=", 0.98), "anchor_pick_sr": (">=", 0.98), "ow_median_m": ("<=", 0.05),
           "ow_mean_m": ("<=", 0.10), "yaw_mean_deg": ("<=", 1.0), "pitch_mean_deg": ("<=", 1.0),
           "obj_sel_top2": (">=", 0.90), "latency_p95_ms": ("<=", 50.0)}


#: The latency target (design notes §8, issue 12: p95 <= 20 ms) is for 500-object scenes with mixtures
#: (bench.grounding.latency), on the wall clock of a machine shared with the rest of the pipeline and in
#: CPU time (what the grounding itself costs, whatever else runs).
TARGETS_500 = {"latency_p95_ms_500_objects": ("<=", 20.0), "cpu_p95_ms_500_objects": ("<=", 20.0)}


def check_targets(row: dict[str, Any], targets: dict[str, tuple[str, float]] = TARGETS) -> dict[str, dict]:
    out = {}
    for k, (op, v) in targets.items():
        x = row.get(k)
        ok = None if x is None else (x >= v if op == ">=" else x <= v)
        out[k] = {"value": x, "target": f"{op} {v:g}", "pass": ok}
    return out
