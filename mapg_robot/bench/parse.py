"""Orchestrator latency: the embedded parser over the test phrasings (orchestrator/corpus.py)."""

from __future__ import annotations

import time

import numpy as np

from mapg_robot.errors import MapgError

TARGET_MS = 5.0
METHOD = ("embedded backend, Orchestrator.parse per command (normalise, spell-correct, parse, resolve); "
          "each phrasing of tests/test_parse_phrasings.py `repeats` times after one warm-up pass; failing "
          "texts (ParseError with suggestions) timed separately; one process, one thread; wall-clock times (what a "
          "caller sees, including preemption on a loaded machine) and thread CPU times (the parser's own cost)")


def _stats(ms: list[float]) -> dict:
    a = np.asarray(ms, dtype=np.float64)
    p50, p95, p99 = np.percentile(a, [50, 95, 99])
    return {"n": int(a.size), "p50_ms": float(p50), "p95_ms": float(p95), "p99_ms": float(p99),
            "max_ms": float(a.max()), "mean_ms": float(a.mean())}


def bench_parse(repeats: int = 20) -> dict:
    """p50/p95 per-command parse time (ms); returns a dict (no printing)."""
    from mapg_robot.grounding.orchestrator import Orchestrator, ParseError
    from mapg_robot.grounding.orchestrator.corpus import ERRORS, PHRASINGS

    if repeats < 1:
        raise MapgError(f"the parse benchmark needs at least one repeat, got {repeats}")
    orch = Orchestrator()
    t0 = time.perf_counter()
    orch.parse(PHRASINGS[0])                       # first call builds the lexicon indexes
    cold_ms = (time.perf_counter() - t0) * 1e3
    for text in PHRASINGS:                         # warm-up pass
        orch.parse(text)
    ok: list[float] = []
    bad: list[float] = []
    ok_cpu: list[float] = []
    bad_cpu: list[float] = []
    for _ in range(repeats):
        for text in PHRASINGS:
            t, c = time.perf_counter(), time.thread_time()
            orch.parse(text)
            ok.append((time.perf_counter() - t) * 1e3)
            ok_cpu.append((time.thread_time() - c) * 1e3)
        for text in ERRORS:
            t, c = time.perf_counter(), time.thread_time()
            try:
                orch.parse(text)
            except ParseError:
                pass
            bad.append((time.perf_counter() - t) * 1e3)
            bad_cpu.append((time.thread_time() - c) * 1e3)
    res = {"method": METHOD, "n_phrasings": len(PHRASINGS), "n_error_texts": len(ERRORS), "repeats": repeats,
           "cold_first_call_ms": cold_ms, "parsed": _stats(ok), "errors": _stats(bad),
           "parsed_cpu": _stats(ok_cpu), "errors_cpu": _stats(bad_cpu), "target_ms": TARGET_MS}
    res["meets_target"] = res["parsed"]["p95_ms"] <= TARGET_MS and res["errors"]["p95_ms"] <= TARGET_MS
    return res
