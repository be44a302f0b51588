"""The latency benchmark's answer fingerprint (bench/grounding/latency.py `answers_sha256`): the same
code on the same scene answers the same (the fingerprint repeats, the cache of kept anchor grids on or
cleared), and a change of what the commands answer changes it."""

from __future__ import annotations

from pathlib import Path

from mapg_robot.bench.grounding.generate import load_scenes
from mapg_robot.bench.grounding.latency import latency_500
from mapg_robot.config.grounding import GroundingConfig
from mapg_robot.grounding.anchor_fields import FIELDS


def test_the_answer_fingerprint_repeats_and_follows_the_answers(tmp_path: Path) -> None:
    scene = load_scenes([100], tmp_path / "scenes")[0].path
    FIELDS.clear()
    first = latency_500(scene, 120, 6)
    again = latency_500(scene, 120, 6)  # the anchors' grids now kept from the first run
    assert len(first["answers_sha256"]) == 64 and first["answers_sha256"] == again["answers_sha256"]
    cfg = GroundingConfig()
    wider = cfg.model_copy(update={"spatial": cfg.spatial.model_copy(update={"top_k_separation_m": 1.5,
                                                                            "sigma_frac": 0.4})})
    other = latency_500(scene, 120, 6, config=wider)
    assert other["answers_sha256"] != first["answers_sha256"]
