"""The JSGF subset `grammar.py` writes, as a language: parse it, test membership, sample sentences.

Supported: `#JSGF` header, `grammar name;`, rules `[public] <name> = body;` where a body is
words, `<rule>` references, `( a | b )` groups and `[ optional ]` parts (no weights, tags or
recursion). `JsgfLanguage.accepts(words)` decides whether a word sequence is a sentence of the
top rule (used to reject out-of-grammar decodes); `sample(rng, n)` draws sentences, uniform over
the alternatives at each choice (used to train the decoder's language model).
"""

from __future__ import annotations

import re
from typing import Any

import numpy as np

Node = tuple[str, Any]
#: Probability that a sampled sentence includes an optional part ([please], [about], ...).
OPTIONAL_P = 0.2
_TOKEN = re.compile(r"<[A-Za-z0-9_]+>|[()\[\]|]|[^\s()\[\]|;<>]+")


def _parse_body(tokens: list[str]) -> Node:
    pos = 0

    def alt() -> Node:
        nonlocal pos
        options = [seq()]
        while pos < len(tokens) and tokens[pos] == "|":
            pos += 1
            options.append(seq())
        return options[0] if len(options) == 1 else ("alt", options)

    def seq() -> Node:
        nonlocal pos
        items: list[Node] = []
        while pos < len(tokens) and tokens[pos] not in ("|", ")", "]"):
            tok = tokens[pos]
            pos += 1
            if tok in ("(", "["):
                inner = alt()
                if pos >= len(tokens) or tokens[pos] != (")" if tok == "(" else "]"):
                    raise ValueError(f"unbalanced '{tok}' in JSGF rule")
                pos += 1
                items.append(inner if tok == "(" else ("opt", inner))
            elif tok.startswith("<"):
                items.append(("ref", tok[1:-1]))
            else:
                items.append(("word", tok))
        return items[0] if len(items) == 1 else ("seq", items)

    node = alt()
    if pos != len(tokens):
        raise ValueError(f"unexpected '{tokens[pos]}' in JSGF rule")
    return node


class JsgfLanguage:
    """The language of a JSGF grammar's public rule (the first one when there are several)."""

    def __init__(self, jsgf: str):
        self.rules: dict[str, Node] = {}
        self.top: str | None = None
        for stmt in jsgf.split(";"):
            stmt = stmt.strip()
            if not stmt or stmt.startswith("#") or stmt.startswith("grammar "):
                continue
            m = re.match(r"^(public\s+)?<([A-Za-z0-9_]+)>\s*=\s*(.*)$", stmt, re.S)
            if not m:
                raise ValueError(f"cannot read JSGF statement {stmt[:60]!r}")
            self.rules[m.group(2)] = _parse_body(_TOKEN.findall(m.group(3)))
            if m.group(1) and self.top is None:
                self.top = m.group(2)
        if self.top is None:
            raise ValueError("the JSGF grammar has no public rule")

    # ------------------------------------------------------------------ membership
    def accepts(self, words: list[str] | str) -> bool:
        ws = words.split() if isinstance(words, str) else list(words)
        memo: dict[tuple[int, int], frozenset[int]] = {}

        def ends(node: Node, i: int) -> frozenset[int]:
            key = (id(node), i)
            if key in memo:
                return memo[key]
            kind, val = node
            if kind == "word":
                out = frozenset((i + 1,)) if i < len(ws) and ws[i] == val else frozenset()
            elif kind == "ref":
                out = ends(self.rules[val], i)
            elif kind == "opt":
                out = frozenset((i,)) | ends(val, i)
            elif kind == "alt":
                out = frozenset().union(*(ends(o, i) for o in val))
            else:  # seq
                cur = frozenset((i,))
                for item in val:
                    cur = frozenset().union(*(ends(item, j) for j in cur)) if cur else cur
                out = cur
            memo[key] = out
            return out

        return len(ws) in ends(("ref", self.top), 0)

    # ------------------------------------------------------------------ sampling
    def sample(self, rng: np.random.Generator, n: int) -> list[str]:
        def gen(node: Node, out: list[str]) -> None:
            kind, val = node
            if kind == "word":
                out.append(val)
            elif kind == "ref":
                gen(self.rules[val], out)
            elif kind == "opt":
                if rng.random() < OPTIONAL_P:
                    gen(val, out)
            elif kind == "alt":
                gen(val[int(rng.integers(len(val)))], out)
            else:
                for item in val:
                    gen(item, out)

        sentences = []
        for _ in range(n):
            out: list[str] = []
            gen(("ref", self.top), out)
            sentences.append(" ".join(out))
        return sentences
