"""The Hydra-export oracle (bench/grounding/hydra_oracle.py) on the default log's scene: which anchors a
coarse, noisy, axis-aligned export can tell apart in principle, by size, by the query's words and by room."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from mapg_robot.bench.grounding import hydra_oracle as H
from mapg_robot.bench.grounding.queries import ExpectedClause, Query
from mapg_robot.bench.grounding.scene import GtScene
from mapg_robot.scenegraph.hydra_export import write_hydra
from tests.conftest import REPO


@pytest.fixture(scope="module")
def scene_and_export(tmp_path_factory) -> tuple[GtScene, Path]:
    out = tmp_path_factory.mktemp("oracle") / "s.hydra.json"
    write_hydra(REPO / "logs" / "default.gt.json", out)
    return GtScene.load(REPO / "logs" / "default.gt.json"), out


def _q(scene: GtScene, k: int, head: str, anchor: str, relation: list[str] | None = None, cat: str = "near") -> Query:
    return Query(f"q{k}", scene.seed, cat, f"near the {head}", [0.0, 0.0, 0.0], "object_to_world",
                 [ExpectedClause("near", head, relation=relation, anchor_id=anchor)], anchor_id=anchor)


def test_sizes_fit_the_catalogue_class_at_the_yaws_it_stands_at() -> None:
    assert H.fits_true("oven", np.array([0.6, 0.61, 0.84]))  # a dishwasher's box is an oven's
    assert not H.fits_true("cabinet", np.array([1.02, 0.51, 0.91]))  # a dresser is wider than any cabinet
    assert not H.fits_true("chair", np.array([0.5, 0.45, 1.6]))
    # an armchair turned 45 deg has a wider axis-aligned box; a wall-standing cabinet never does
    assert H.fits_true("armchair", np.array([1.2, 1.2, 0.87])) and not H.fits_true("cabinet", np.array([0.9, 0.9, 0.97]))


def test_the_oracle_tells_which_anchors_the_export_can_identify(scene_and_export) -> None:
    scene, export = scene_and_export
    qs = [_q(scene, 0, "fridge", "fridge_1"),
          _q(scene, 1, "dishwasher", "dishwasher_1"),
          _q(scene, 2, "red armchair", "armchair_1", cat="anchor_attribute"),
          _q(scene, 3, "bookshelf", "bookshelf_2", ["in", "office"], cat="anchor_relation"),
          _q(scene, 4, "wardrobe", "wardrobe_1")]
    v = H.identifiability(scene, export, qs)
    assert v["q0"]["true"] == {"size": True, "words": True, "room": True}
    # an oven and a washing machine have a dishwasher's box; the washer stands in the bathroom, the oven does not
    left = v["q1"]["anchors"][0]["left"]
    assert set(left["size"]) == {"oven_1", "washing_machine_1"} and left["room"] == ["oven_1"]
    assert not v["q1"]["true"]["room"]
    assert v["q2"]["true"] == {"size": False, "words": False, "room": False}  # colours are not in the export
    assert v["q3"]["true"] == {"size": False, "words": True, "room": True}  # 'in the office' excludes the other
    assert v["q4"]["true"]["size"]
    table = H.bound_table(qs, v)
    assert table["overall"]["n"] == 5 and table["overall"]["true_size"] == pytest.approx(2 / 5)
    assert table["overall"]["true_room"] == pytest.approx(3 / 5) and table["anchor_attribute"]["true_room"] == 0.0
