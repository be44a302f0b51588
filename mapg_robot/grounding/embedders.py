"""CLIP-style image-text similarity for the Grounding Agent: an optional plug-in (paper, Grounding Agent (ii)).

The paper scores a referent against each candidate's image crop with CLIP. The weights are not
shipped here, so the default pipeline runs without it; a deployment that has a model plugs it in:

    class MyClip:                      # anything with these members is a TextImageEmbedder
        name = "my-clip"; dim = 512
        def embed_text(self, texts): ...   # (N, dim) float array, unit rows
        def embed_image(self, rgb): ...    # (dim,) unit vector for an (H, W, 3) uint8 crop

    register("my-clip", MyClip)        # or name it in the config as "package.module:factory"

and sets `grounding_agent.clip.embedder` (plus `options`, passed to the factory as keywords).
The image side is the scene graph's `ObjectNode.embedding` (written by whatever mapped the crops
with the same model; `embed_image` is for that mapper). The Grounding Agent embeds the referent
phrase ("beige easy chair") and adds  weight * logit_scale * cos(text, node)  (relative to the
best candidate) to each candidate's logit; a node without an embedding gets the best candidate's
value, so an unobserved crop never counts against it.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping, Sequence
from typing import Any, Protocol, runtime_checkable

import numpy as np

from mapg_robot.errors import ConfigError


@runtime_checkable
class TextImageEmbedder(Protocol):
    """Texts and image crops into one embedding space (CLIP and its kin)."""

    name: str
    dim: int

    def embed_text(self, texts: Sequence[str]) -> np.ndarray:
        """(len(texts), dim) float array of unit rows."""
        ...

    def embed_image(self, rgb: np.ndarray) -> np.ndarray:
        """(dim,) unit vector of an (H, W, 3) uint8 RGB crop."""
        ...


_REGISTRY: dict[str, Callable[..., TextImageEmbedder]] = {}


def register(name: str, factory: Callable[..., TextImageEmbedder]) -> None:
    """Make `factory(**options)` available as `grounding_agent.clip.embedder: <name>`."""
    _REGISTRY[name] = factory


def registered() -> list[str]:
    return sorted(_REGISTRY)


def create(spec: str, options: Mapping[str, Any] | None = None) -> TextImageEmbedder:
    """The embedder a config names: a registered name or "package.module:factory"; ConfigError."""
    factory = _REGISTRY.get(spec)
    if factory is None:
        mod, sep, attr = spec.partition(":")
        if not sep or not mod or not attr:
            known = ", ".join(registered()) or "none registered"
            raise ConfigError(f"grounding_agent.clip.embedder '{spec}' is neither a registered embedder ({known}) "
                              "nor 'package.module:factory'")
        try:
            factory = getattr(importlib.import_module(mod), attr)
        except (ImportError, AttributeError) as e:
            raise ConfigError(f"grounding_agent.clip.embedder '{spec}' cannot be imported: {e}") from None
    try:
        emb = factory(**dict(options or {}))
    except Exception as e:  # noqa: BLE001 - a plug-in's own failure (missing weights, ...) is a config problem
        raise ConfigError(f"the image-text embedder '{spec}' could not be created: {type(e).__name__}: {e}") from None
    if not isinstance(emb, TextImageEmbedder) or not isinstance(getattr(emb, "dim", None), int) or emb.dim < 1:
        raise ConfigError(f"'{spec}' does not make a TextImageEmbedder (name, dim, embed_text, embed_image)")
    return emb


def _unit(a: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(a, axis=-1, keepdims=True)
    return np.divide(a, n, out=np.zeros_like(a), where=n > 0)


def similarity_logits(embedder: TextImageEmbedder, phrase: str, node_embeddings: Sequence[np.ndarray | None],
                      weight: float, logit_scale: float) -> tuple[np.ndarray, np.ndarray, str]:
    """(logits (N,), cosines (N,) with NaN where a node has none, note) for one referent phrase.

    logits = weight * logit_scale * (cos - best cos), 0 for the best and for nodes without an
    (usable) embedding."""
    n = len(node_embeddings)
    cos = np.full(n, np.nan)
    text = _unit(np.asarray(embedder.embed_text([phrase]), float).reshape(1, -1))[0]
    bad = 0
    for k, e in enumerate(node_embeddings):
        if e is None:
            continue
        e = np.asarray(e, float).reshape(-1)
        if e.shape != text.shape:
            bad += 1
            continue
        cos[k] = float(_unit(e) @ text)
    seen = np.isfinite(cos)
    note = ""
    if bad:
        note = f"{bad} embeddings do not have the {embedder.name} size {text.shape[0]}: not used"
    if not seen.any():
        return np.zeros(n), cos, note or "no candidate has an image embedding: CLIP not used"
    logits = np.where(seen, weight * logit_scale * (cos - np.nanmax(cos)), 0.0)
    return logits, cos, note
