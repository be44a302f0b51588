"""The phrasing-corpus scorer (bench/phrasing.py): known answers of the comparison, and the frozen corpus
itself is well formed (canonical predicates, every field, unique ids, both halves populated)."""

from __future__ import annotations

import json

import pytest

from mapg_robot.bench.phrasing import CORPUS_DIR, diff, load_corpus, score, split_of
from mapg_robot.errors import MapgError
from mapg_robot.grounding.clauses import PREDICATES


def _ref(head, part=None, ordinal=None, relations=(), attributes=()):
    return {"head": head, "part": part, "ordinal": ordinal, "attributes": list(attributes),
            "relations": [{"predicate": p, "anchor": a} for p, a in relations]}


def _q(*clauses, qtype="object_to_world"):
    return {"type": qtype, "clauses": list(clauses)}


def _c(pred, anchor, d=None, frame="auto", anchor2=None, hedged=False):
    return {"predicate": pred, "anchor": anchor, "anchor2": anchor2, "distance_m": d, "frame": frame, "hedged": hedged}


def test_exact_match_ignores_attributes_hedge_and_case():
    e = _q(_c("right_of", _ref("TV", attributes=["big"]), 1.5, hedged=True))
    g = _q(_c("right_of", _ref("tv"), 1.504))
    assert diff(e, g) == []


def test_each_scored_field_is_a_difference():
    e = _q(_c("at_distance", _ref("bed", part="foot", relations=[("in", _ref("bedroom"))]), 1.0, frame="intrinsic"))
    assert diff(e, _q(_c("near", e["clauses"][0]["anchor"], 1.0, frame="intrinsic"))) == [
        "clauses[0].predicate: expected at_distance, got near"]
    assert "clauses[0].anchor.part: expected 'foot', got None" in diff(
        e, _q(_c("at_distance", _ref("bed", relations=[("in", _ref("bedroom"))]), 1.0, frame="intrinsic")))
    assert diff(e, _q(_c("at_distance", _ref("bed", part="foot", relations=[("in", _ref("kitchen"))]), 1.0,
                         frame="intrinsic"))) == [
        "clauses[0].anchor.relations[0].anchor.head: expected 'bedroom', got 'kitchen'"]
    assert diff(e, _q(_c("at_distance", e["clauses"][0]["anchor"], 1.1, frame="intrinsic"))) == [
        "clauses[0].distance_m: expected 1.0, got 1.1"]
    assert diff(e, _q(_c("at_distance", e["clauses"][0]["anchor"], 1.0))) == [
        "clauses[0].frame: expected intrinsic, got auto"]
    assert diff(e, _q(_c("at_distance", e["clauses"][0]["anchor"], 1.0, frame="intrinsic"), qtype="object_to_object")) \
        == ["type: expected object_to_world, got object_to_object"]
    assert diff(e, None) == ["parse error"]


def test_expected_errors_and_clause_counts():
    assert diff({"error": True}, None) == []
    assert diff({"error": True}, _q(_c("near", _ref("sofa")))) == ["expected an error, got clauses"]
    two = _q(_c("near", _ref("sink")), _c("left_of", _ref("microwave")))
    assert diff(two, _q(_c("near", _ref("sink")))) != []


def test_score_counts_refusals_apart_from_wrong_clauses(tmp_path):
    lines = [{"id": "a-1", "voice": "a", "classes": ["plain"], "text": "go near the sofa",
              "expect": _q(_c("near", _ref("sofa")))},
             {"id": "a-2", "voice": "a", "classes": ["no_place"], "text": "thanks", "expect": {"error": True}},
             {"id": "a-3", "voice": "a", "classes": ["plain"], "text": "go near the bed", "expect": _q(_c("near", _ref("bed")))}]
    (tmp_path / "a.jsonl").write_text("\n".join(json.dumps(x) for x in lines) + "\n")

    def parse(text):
        if text == "thanks" or text.endswith("bed"):
            raise ValueError("no place")
        return _q(_c("near", _ref("sofa")))

    res = score(load_corpus(tmp_path), parse)
    row = res["tables"]["split"]["all"]
    assert row["n"] == 3 and row["exact"] == pytest.approx(2 / 3)
    assert row["errors"] == 1 and row["error_rate"] == pytest.approx(0.5) and row["no_place_refused"] == "1/1"
    assert [f["id"] for f in res["failures"]] == ["a-3"]


def test_bad_corpus_file_is_one_sentence(tmp_path):
    (tmp_path / "x.jsonl").write_text('{"id": "x"}\n')
    with pytest.raises(MapgError, match="x.jsonl line 1 is not a corpus item"):
        load_corpus(tmp_path)
    with pytest.raises(MapgError, match="split must be one of"):
        load_corpus(tmp_path, "train")


def _check_ref(r, where):
    assert set(r) >= {"head", "part", "ordinal", "attributes", "relations"}, where
    assert isinstance(r["head"], str) and r["head"].strip(), where
    for k, rel in enumerate(r["relations"]):
        assert rel["predicate"] in PREDICATES, f"{where}.relations[{k}]"
        _check_ref(rel["anchor"], f"{where}.relations[{k}].anchor")


CORPUS2_DIR = CORPUS_DIR.parent / "phrasing_corpus2"  # written later from GUIDE.md alone; wholly held out


@pytest.mark.parametrize("folder, n", [(CORPUS_DIR, 600), (CORPUS2_DIR, 300)], ids=["corpus", "corpus2"])
def test_frozen_corpus_is_well_formed(folder, n):
    items = load_corpus(folder)
    assert len(items) >= n
    assert len({it.id for it in items}) == len(items)
    assert len({it.voice for it in items}) >= 5
    halves = [split_of(it.id) for it in items]
    assert 0.4 < halves.count("heldout") / len(items) < 0.6
    for it in items:
        if it.expect.get("error"):
            continue
        assert it.expect["type"] in ("object_to_world", "object_to_object"), it.id
        assert it.expect["clauses"], it.id
        for k, c in enumerate(it.expect["clauses"]):
            w = f"{it.id} clauses[{k}]"
            assert set(c) >= {"predicate", "anchor", "anchor2", "distance_m", "frame", "hedged"}, w
            assert c["predicate"] in PREDICATES, w
            assert c["frame"] in ("auto", "intrinsic", "relative", "absolute"), w
            assert c["distance_m"] is None or c["distance_m"] >= 0, w
            _check_ref(c["anchor"], w + ".anchor")
            if c["anchor2"] is not None:
                _check_ref(c["anchor2"], w + ".anchor2")


def test_parser_on_the_frozen_corpus_does_not_regress() -> None:
    """Floors just under the numbers of the session that set them (tune exact 0.977 / 0 % refused, held-out 0.844 / 1.5 %,
    corpus2 0.740 / 3.1 %):
    a parser change that loses ground on people's phrasings fails here, with the benchmark to see why."""
    from mapg_robot.grounding.orchestrator import Orchestrator

    orch = Orchestrator()
    rows = score(load_corpus(CORPUS_DIR), lambda text: orch.parse(text).to_json())["tables"]["split"]
    assert rows["tune"]["exact"] >= 0.96 and rows["tune"]["error_rate"] <= 0.01, rows["tune"]
    assert rows["heldout"]["exact"] >= 0.83 and rows["heldout"]["error_rate"] <= 0.025, rows["heldout"]
    # the second corpus, never tuned on: floors under its numbers of the session that froze it
    rows2 = score(load_corpus(CORPUS2_DIR), lambda text: orch.parse(text).to_json())["tables"]["split"]["all"]
    assert rows2["exact"] >= 0.72 and rows2["error_rate"] <= 0.04, rows2
