"""The optional CLIP-style plug-in: a Protocol, a registry entry by config, its effect on B(o).

The embedder here is a tiny deterministic fake (hashed bag of words), not CLIP: it implements
the Protocol so the plumbing (config -> registry -> belief) is exercised for real."""

from __future__ import annotations

import hashlib

import numpy as np
import pytest

from mapg_robot.config.grounding_agent import GroundingAgentConfig
from mapg_robot.errors import ConfigError
from mapg_robot.grounding import embedders
from mapg_robot.grounding.clauses import Referent
from mapg_robot.grounding.referents import GroundingAgent
from mapg_robot.scenegraph.model import ObjectNode, SceneGraph


class HashEmbedder:
    """Words -> fixed pseudo-random unit vectors (sha256-seeded), summed and normalised."""

    name = "hash-bow"

    def __init__(self, dim: int = 64) -> None:
        self.dim = dim

    def _word(self, w: str) -> np.ndarray:
        seed = int.from_bytes(hashlib.sha256(w.encode()).digest()[:8], "little")
        v = np.random.default_rng(seed).normal(size=self.dim)
        return v / np.linalg.norm(v)

    def embed_text(self, texts):
        out = np.array([sum((self._word(w) for w in t.lower().split()), np.zeros(self.dim)) for t in texts])
        return out / np.maximum(np.linalg.norm(out, axis=1, keepdims=True), 1e-12)

    def embed_image(self, rgb):  # a "crop" here is the text a camera would have seen, for the test
        return self.embed_text([str(rgb)])[0]


def _chairs(emb: HashEmbedder | None) -> SceneGraph:
    g = SceneGraph()
    for i, (x, look) in enumerate(((2.0, "beige easy chair"), (6.0, "green easy chair"), (9.0, "plant"))):
        label = "plant" if look == "plant" else "armchair"
        g.add_object(ObjectNode(f"{label}_{i}", {label: 1.0}, [x, 3.0, 0.45], [0.8, 0.8, 0.9],
                                embedding=None if emb is None else emb.embed_image(look)))
    return g


def test_fake_embedder_is_a_text_image_embedder():
    assert isinstance(HashEmbedder(), embedders.TextImageEmbedder)
    assert not isinstance(object(), embedders.TextImageEmbedder)


def test_registry_by_name_and_by_import_path():
    embedders.register("hash-bow-test", HashEmbedder)
    assert "hash-bow-test" in embedders.registered()
    assert embedders.create("hash-bow-test", {"dim": 32}).dim == 32
    assert embedders.create("tests.test_grounding_clip:HashEmbedder").dim == 64
    with pytest.raises(ConfigError, match="neither a registered"):
        embedders.create("no-such-clip")
    with pytest.raises(ConfigError, match="cannot be imported"):
        embedders.create("tests.no_such_module:Clip")
    with pytest.raises(ConfigError, match="could not be created"):
        embedders.create("tests.test_grounding_clip:HashEmbedder", {"weights": "/nonexistent.pt"})
    with pytest.raises(ConfigError, match="does not make a TextImageEmbedder"):
        embedders.create("builtins:dict")


def test_clip_similarity_picks_the_crop_that_matches_the_words():
    emb = HashEmbedder()
    g = _chairs(emb)
    ref = Referent("the beige easy chair", "easy chair", attributes=["beige"])
    plain = GroundingAgent().resolve(ref, g)  # no colours in the map: the two armchairs tie
    assert abs(plain.prob("armchair_0") - plain.prob("armchair_1")) < 0.05
    cfg = GroundingAgentConfig(clip={"embedder": "tests.test_grounding_clip:HashEmbedder", "weight": 0.2})
    b = GroundingAgent(cfg).resolve(ref, g)
    assert b.top == "armchair_0" and b.prob("armchair_0") > 0.9
    assert b.breakdown["armchair_0"].clip == 0.0 and b.breakdown["armchair_1"].clip < -2.0
    assert b.to_json()["breakdown"]["armchair_1"]["clip"] < 0


def test_nodes_without_embeddings_are_not_penalised():
    g = _chairs(None)
    cfg = GroundingAgentConfig(clip={"embedder": "tests.test_grounding_clip:HashEmbedder"})
    b = GroundingAgent(cfg).resolve(Referent("the beige easy chair", "easy chair", attributes=["beige"]), g)
    assert all(s.clip == 0.0 for s in b.breakdown.values())
    assert any("no candidate has an image embedding" in n for n in b.notes)
    wrong = _chairs(HashEmbedder(dim=16))
    b = GroundingAgent(cfg).resolve(Referent("the easy chair", "easy chair"), wrong)
    assert any("do not have the hash-bow size 64" in n for n in b.notes)


def test_a_bad_embedder_setting_is_one_config_error():
    with pytest.raises(ConfigError):
        GroundingAgent(GroundingAgentConfig(clip={"embedder": "missing"}))
