"""`mapg bench phrasing`: the parser against the independent phrasing corpus (tests/data/phrasing_corpus)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated, Optional

import typer

from mapg_robot.cli.common import console


def phrasing(
    split: Annotated[str, typer.Option(help="tune, heldout or all (the held-out half is only reported).")] = "heldout",
    corpus: Annotated[Optional[Path], typer.Option(help="Corpus folder (*.jsonl); default tests/data/phrasing_corpus.")] = None,
    failures: Annotated[int, typer.Option(help="Print this many failures with their differences.")] = 0,
    report: Annotated[Optional[Path], typer.Option(help="Also write the tallies and every failure as JSON here.")] = None,
    breakdown: Annotated[bool, typer.Option(help="Print failures counted by the clause field that differs, per voice (counts only).")] = False,
) -> None:
    """Clause accuracy of the embedded parser on commands written by people who never read it.

    Examples:

      mapg bench phrasing                       # the held-out half

      mapg bench phrasing --split tune --failures 30

      mapg bench phrasing --split all --breakdown   # counts by wrong field, both halves
    """
    from rich.markup import escape
    from rich.table import Table

    from mapg_robot.bench.phrasing import CORPUS_DIR, load_corpus, score
    from mapg_robot.grounding.orchestrator import Orchestrator

    orch = Orchestrator()
    items = load_corpus(corpus or CORPUS_DIR, split)
    res = score(items, lambda text: orch.parse(text).to_json())
    res["meta"] = {"split": split, "corpus": str(corpus or CORPUS_DIR), "backend": "embedded"}
    for dim in ("split", "voice", "class"):
        t = Table(title=f"phrasing corpus by {dim} ({split})")
        for c in ("", "n", "exact", "error rate", "no-place refused", "attribute F1"):
            t.add_column(c, justify="left" if not c else "right")
        for k, r in res["tables"][dim].items():
            f = lambda v: "-" if v is None else f"{v:.3f}"  # noqa: E731
            t.add_row(k, str(r["n"]), f(r["exact"]), f(r["error_rate"]), r["no_place_refused"], f(r["attribute_f1"]))
        console.print(t)
    if breakdown:
        _print_breakdown(res["breakdown"])
    for fl in res["failures"][:failures]:
        console.print(f"[bold]{fl['id']}[/] {escape(fl['text'])}", highlight=False, markup=True)
        for d in fl["diff"]:
            console.print(f"    {escape(d)}", highlight=False)
        if fl["error"]:
            console.print(f"    [red]{escape(fl['error'])}[/]", highlight=False, markup=True)
    if report is not None:
        report.parent.mkdir(parents=True, exist_ok=True)
        report.write_text(json.dumps(res, indent=2))
        console.print(f"report written to {report}")


def _print_breakdown(bd: dict) -> None:
    """Items per wrong field and voice as 'items/sole' (sole: that field is the item's only error)."""
    from rich.table import Table

    from mapg_robot.bench.phrasing_breakdown import FIELDS

    for split, s in sorted(bd.items()):
        voices = list(s["voices"])
        t = Table(title=f"failures by field ({split}; items/sole)")
        t.add_column("")
        for v in voices:
            t.add_column(v, justify="right")
        t.add_row("n (failed)", *[f"{s['voices'][v]['n']} ({s['voices'][v]['failed']})" for v in voices])
        seen = {f for v in voices for f in s["voices"][v]["fields"]}
        for f in [f for f in FIELDS if f in seen] + sorted(seen - set(FIELDS)):
            t.add_row(f, *["/".join(map(str, s["voices"][v]["fields"].get(f, [0, 0]))) for v in voices])
        console.print(t)
        _print_counts(f"finer differences ({split})", "difference", s["details"])
        _print_counts(f"refusals by reason ({split})", "reason", s["reasons"])


def _print_counts(title: str, what: str, counts: dict) -> None:
    from rich.table import Table

    if not counts:
        return
    t = Table(title=title)
    t.add_column(what)
    t.add_column("n", justify="right")
    for k, n in counts.items():
        t.add_row(k, str(n))
    console.print(t)
