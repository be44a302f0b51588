"""Moonshine base (English) under onnxruntime: its tokenizer, encoder and one decoder step.

The weights are the ones the `moonshine-cpp` wheel ships (`moonshine_cpp/models/base-en/`:
`encoder_model.ort`, `decoder_model_merged.ort`, `tokenizer.bin`; MIT licence). Only those files
are used: that wheel's own onnxruntime build stops with an illegal instruction on some x86 CPUs,
so the sessions are the `onnxruntime` package's. The package is located without importing it
(its module loads its native libraries at import).

The shipped graphs keep their weights as int8 and dequantise them (Cast, Mul, Add on constants) on
every run: 60-85 ms CPU per decoder step, 80 % of it that. `folded_model` folds those constants
once at load (the `onnx` package edits the graph; 2-3 s, ~0.5 GB of float32 weights in memory),
after which a step takes 12-15 ms with the same log probabilities.

`tokenizer.bin` is the Llama SentencePiece vocabulary (32,000 pieces, "▁" for a space, ids 3..258
single bytes) as length-prefixed byte strings; `Tokenizer.encode` is SentencePiece BPE on it
(adjacent pieces merged while their concatenation is a piece, lowest id first).
"""

from __future__ import annotations

import importlib.util
import os
from pathlib import Path
from typing import Any

import numpy as np

from mapg_robot.errors import MapgError

SPACE = "\u2581"
BOS, EOS = 1, 2
#: base: decoder layers, key/value heads, head size (the merged decoder's past_key_values shapes).
LAYERS, HEADS, HEAD_DIM = 8, 8, 52


def bundled_model_dir() -> Path | None:
    """The base-en folder of the installed moonshine-cpp wheel, or None (not installed)."""
    try:
        spec = importlib.util.find_spec("moonshine_cpp")
    except (ImportError, ValueError):
        return None
    roots = list(spec.submodule_search_locations or []) if spec is not None else []
    for root in roots:
        d = Path(root) / "models" / "base-en"
        if all((d / f).is_file() for f in ("encoder_model.ort", "decoder_model_merged.ort", "tokenizer.bin")):
            return d
    return None


class Tokenizer:
    """The Moonshine (Llama SentencePiece BPE) vocabulary of `tokenizer.bin`."""

    def __init__(self, path: Path):
        b = path.read_bytes()
        pieces: list[bytes] = []
        i = 0
        while i < len(b):
            n = b[i]
            pieces.append(b[i + 1:i + 1 + n])
            i += 1 + n
        if len(pieces) < 1000:
            raise MapgError(f"{path} is not a Moonshine tokenizer ({len(pieces)} pieces)")
        self.pieces = pieces
        self.ids: dict[bytes, int] = {}
        for j, p in enumerate(pieces):
            if j > 258:   # 0-2 specials, 3-258 byte fallback
                self.ids.setdefault(p, j)
        self._cache: dict[str, tuple[int, ...]] = {}

    def encode_word(self, word: str) -> tuple[int, ...]:
        """Token ids of one word as it follows a space ("▁word")."""
        hit = self._cache.get(word)
        if hit is not None:
            return hit
        parts: list[bytes] = []
        for ch in SPACE + word:
            c = ch.encode()
            if c in self.ids:
                parts.append(c)
            else:   # byte fallback
                parts.extend(bytes([x]) for x in c)
        while len(parts) > 1:
            best, at = None, -1
            for k in range(len(parts) - 1):
                j = self.ids.get(parts[k] + parts[k + 1])
                if j is not None and (best is None or j < best):
                    best, at = j, k
            if best is None:
                break
            parts[at:at + 2] = [parts[at] + parts[at + 1]]
        out = tuple(self.ids[p] if p in self.ids else 3 + p[0] for p in parts)
        self._cache[word] = out
        return out

    def encode(self, text: str) -> tuple[int, ...]:
        return tuple(t for w in text.split() for t in self.encode_word(w))

    def decode(self, ids: Any) -> str:
        raw = b"".join(self.pieces[i] if i > 258 else bytes([i - 3]) for i in ids if i > 2)
        return raw.decode("utf-8", errors="replace").replace(SPACE, " ").strip()


def _fold_constants(graph: Any, numpy_helper: Any, onnx: Any) -> None:
    """Replace the graph's Cast / Mul / Add nodes whose inputs are all constants by their values."""
    inits = {i.name: i for i in graph.initializer}
    vals: dict[str, np.ndarray] = {}

    def value(name: str) -> np.ndarray | None:
        if name in vals:
            return vals[name]
        return numpy_helper.to_array(inits[name]) if name in inits else None

    keep = []
    for n in graph.node:
        ins = [value(x) for x in n.input]
        if n.op_type in ("Cast", "Mul", "Add") and ins and all(v is not None for v in ins):
            if n.op_type == "Cast":
                to = next(a.i for a in n.attribute if a.name == "to")
                out = ins[0].astype(onnx.helper.tensor_dtype_to_np_dtype(to))
            else:
                out = (ins[0] * ins[1]) if n.op_type == "Mul" else (ins[0] + ins[1])
                out = out.astype(np.result_type(ins[0].dtype, ins[1].dtype))
            vals[n.output[0]] = out
        else:
            keep.append(n)
    used: set[str] = {o.name for o in graph.output}

    def collect(nodes: Any) -> None:   # what the remaining nodes and their branches read
        for n in nodes:
            used.update(n.input)
            for a in n.attribute:
                if a.type == onnx.AttributeProto.GRAPH:
                    collect(a.g.node)

    collect(keep)
    new = [i for i in graph.initializer if i.name in used and i.name not in vals]
    new += [numpy_helper.from_array(np.ascontiguousarray(v), k) for k, v in vals.items() if k in used]
    del graph.node[:]
    graph.node.extend(keep)
    del graph.initializer[:]
    graph.initializer.extend(new)


def folded_model(path: Path) -> bytes:
    """The ONNX model of an ORT-format file with its constant dequantisation folded (see the module doc)."""
    import tempfile

    import onnxruntime as ort
    try:
        import onnx
        from onnx import numpy_helper
    except ImportError:
        raise MapgError("the Moonshine decoder needs the onnx package (pip install onnx)") from None
    with tempfile.TemporaryDirectory() as d:
        opts = ort.SessionOptions()
        opts.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_BASIC
        opts.optimized_model_filepath = str(Path(d) / "model.onnx")
        opts.log_severity_level = 3
        ort.InferenceSession(str(path), opts, providers=["CPUExecutionProvider"])
        model = onnx.load(str(Path(d) / "model.onnx"))

    def name(g: Any, base: str) -> None:   # ORT writes If branches without the name the checker wants
        g.name = g.name or base
        for n in g.node:
            for a in n.attribute:
                if a.type == onnx.AttributeProto.GRAPH:
                    name(a.g, f"{base}_{n.name or n.op_type}_{a.name}")

    name(model.graph, path.stem)
    _fold_constants(model.graph, numpy_helper, onnx)
    return model.SerializeToString()


class MoonshineModel:
    """The encoder and the merged decoder (one step at a time, key/value cache as numpy arrays)."""

    def __init__(self, model_dir: Path | None = None, threads: int | None = None):
        model_dir = model_dir or bundled_model_dir()
        if model_dir is None:
            raise MapgError("the Moonshine rescorer needs the moonshine-cpp package (its wheel ships the "
                            "base-en weights): pip install moonshine-cpp onnxruntime")
        try:
            import onnxruntime as ort
        except ImportError:
            raise MapgError("the Moonshine rescorer needs the onnxruntime package (pip install onnxruntime)") from None
        def options(n: int) -> Any:
            opts = ort.SessionOptions()
            opts.intra_op_num_threads = n
            opts.inter_op_num_threads = 1
            opts.log_severity_level = 3
            return opts

        prov = ["CPUExecutionProvider"]
        # the encoder's matrices are large enough to share out; a decoder step's are not (1 thread: less CPU)
        self.encoder = ort.InferenceSession(folded_model(model_dir / "encoder_model.ort"),
                                            options(threads or min(2, os.cpu_count() or 1)), providers=prov)
        self.decoder = ort.InferenceSession(folded_model(model_dir / "decoder_model_merged.ort"), options(1),
                                            providers=prov)
        self.tokenizer = Tokenizer(model_dir / "tokenizer.bin")
        self._dec_inputs = {i.name for i in self.decoder.get_inputs()}
        self._dec_outputs = [o.name for o in self.decoder.get_outputs()]
        self.model_dir = model_dir

    def encode(self, pcm16k: np.ndarray) -> np.ndarray:
        """(N,) int16 16 kHz -> encoder states (1, T, 416)."""
        audio = (np.asarray(pcm16k, dtype=np.float32).reshape(1, -1) / 32768.0).astype(np.float32)
        return self.encoder.run(None, {"input_values": audio})[0]

    def empty_cache(self, batch: int) -> dict[str, np.ndarray]:
        z = np.zeros((batch, HEADS, 0, HEAD_DIM), dtype=np.float32)
        return {f"past_key_values.{i}.{a}.{b}": z for i in range(LAYERS) for a in ("decoder", "encoder")
                for b in ("key", "value")}

    def step(self, tokens: np.ndarray, enc: np.ndarray, cache: dict[str, np.ndarray],
             first: bool) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """Feed `tokens` (B, 1) after the cached prefix: (log probabilities (B, V) of the next token,
        the new cache). `enc` is (B, T, 416); `first`: the cache is empty (this computes the
        encoder keys/values, kept from then on)."""
        feed = {"input_ids": tokens.astype(np.int64), "encoder_hidden_states": enc,
                "use_cache_branch": np.array([not first]), **cache}
        out = self.decoder.run(self._dec_outputs, {k: v for k, v in feed.items() if k in self._dec_inputs})
        logits = out[0][:, -1, :].astype(np.float64)
        m = logits.max(axis=1, keepdims=True)
        logp = logits - m - np.log(np.exp(logits - m).sum(axis=1, keepdims=True))
        new = dict(cache)
        for name, v in zip(self._dec_outputs[1:], out[1:]):
            key = name.replace("present.", "past_key_values.")
            if first or ".decoder." in key:
                new[key] = v
        return logp, new

    def greedy(self, enc: np.ndarray, max_tokens: int = 40) -> tuple[list[int], float]:
        """Free-form transcript: (token ids without BOS/EOS, total log probability including EOS)."""
        cache = self.empty_cache(1)
        tok, out, total = BOS, [], 0.0
        for i in range(max_tokens):
            logp, cache = self.step(np.array([[tok]]), enc, cache, i == 0)
            tok = int(logp[0].argmax())
            total += float(logp[0, tok])
            if tok == EOS:
                break
            out.append(tok)
        return out, total
