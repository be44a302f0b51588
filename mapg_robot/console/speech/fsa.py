"""A word automaton (finite-state grammar) built directly, and its pocketsphinx FsgModel.

States are integers; arcs carry a word or nothing (an epsilon arc). A sub-automaton used in
several contexts (the number words, the object list) is built once per distinct continuation and
reached by epsilon arcs, so the automaton stays compact: a JSGF rule reference, in contrast,
is expanded into a fresh copy at every use, which made pocketsphinx's FSG search slow on the
full command grammar. `phrases(src, dst, ...)` adds a list of phrases as a word trie
(shared prefixes leave a state once). One start state (0) and one final state.

`accepts(words)` decides membership (the decoder's best path may end inside a sentence when the
right path was pruned); `sample(rng, n)` draws sentences (a random walk, uniform over the arcs
leaving each state) for tests and for measuring what the grammar covers.
"""

from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass, field
from typing import Any, Iterable

import numpy as np


def epsilon_closure(states, nul: dict[int, list[int]]) -> set[int]:
    """The states reachable from `states` over the empty moves `nul` (state -> states), `states` included."""
    todo, seen = list(states), set(states)
    while todo:
        for d in nul.get(todo.pop(), ()):
            if d not in seen:
                seen.add(d)
                todo.append(d)
    return seen


@dataclass
class Automaton:
    """Word arcs `(src, dst, word, prob)` and epsilon arcs `(src, dst, prob)`; `start` 0, `final` set by
    `finish`. `prob` is the arc's weight in the decoder (1 = no preference)."""

    n_states: int = 1
    arcs: list[tuple[int, int, str, float]] = field(default_factory=list)
    eps: list[tuple[int, int, float]] = field(default_factory=list)
    final: int = -1

    start = 0

    def state(self) -> int:
        self.n_states += 1
        return self.n_states - 1

    def word(self, src: int, dst: int, word: str, prob: float = 1.0) -> None:
        self.arcs.append((src, dst, word, prob))

    def skip(self, src: int, dst: int, prob: float = 1.0) -> None:
        """An epsilon arc: `dst` is reached from `src` without a word."""
        if src != dst:
            self.eps.append((src, dst, prob))

    def phrases(self, src: int, dst: int, phrases: Iterable[str], prob: float = 1.0) -> None:
        """Every phrase (space-separated words) as a path src -> dst; common prefixes share states.
        The phrases share `prob` equally (each path's arc weights multiply to prob / len(phrases))."""
        trie: dict[str, Any] = {}
        for p in sorted(set(phrases)):
            node = trie
            for w in p.split():
                node = node.setdefault(w, {})
            node[""] = {}
        if not trie:
            raise ValueError("an automaton slot needs at least one phrase")
        if "" in trie:
            raise ValueError("an empty phrase: use skip() for an optional slot")
        self._trie(src, dst, trie, prob)

    @staticmethod
    def _count(node: dict[str, Any]) -> int:
        return sum(1 if not w else Automaton._count(c) for w, c in node.items())

    def _trie(self, src: int, dst: int, node: dict[str, Any], prob: float) -> None:
        total = self._count(node)
        for w, child in node.items():
            if not w:
                continue
            share = self._count(child) / total
            rest = {k: v for k, v in child.items() if k}
            if not rest:
                self.word(src, dst, w, prob * share)
                continue
            mid = self.state()
            self.word(src, mid, w, prob * share)
            if "" in child:
                self.skip(mid, dst, 1.0 / self._count(child))
            self._trie(mid, dst, rest, self._count(rest) / self._count(child))

    def finish(self, final: int) -> "Automaton":
        self.final = final
        return self

    # ------------------------------------------------------------------ as a language
    @property
    def words(self) -> frozenset[str]:
        return frozenset(a[2] for a in self.arcs)

    def _tables(self) -> tuple[dict[int, list[tuple[int, str]]], dict[int, list[int]]]:
        out: dict[int, list[tuple[int, str]]] = defaultdict(list)
        nul: dict[int, list[int]] = defaultdict(list)
        for s, d, w, _ in self.arcs:
            out[s].append((d, w))
        for s, d, _ in self.eps:
            nul[s].append(d)
        return out, nul

    def _closure(self, states: set[int], nul: dict[int, list[int]]) -> set[int]:
        return epsilon_closure(states, nul)

    def accepts(self, words: str | list[str]) -> bool:
        """True when the word sequence is a whole sentence of the automaton."""
        ws = words.split() if isinstance(words, str) else list(words)
        out, nul = self._tables()
        cur = self._closure({self.start}, nul)
        for w in ws:
            cur = self._closure({d for s in cur for d, aw in out.get(s, ()) if aw == w}, nul)
            if not cur:
                return False
        return self.final in cur

    def sample(self, rng: np.random.Generator, n: int, max_words: int = 60) -> list[str]:
        """`n` sentences: from the start, one arc leaving the current state at random until the final
        state (which has no arcs leaving it)."""
        out, nul = self._tables()
        choices = {s: [(d, w) for d, w in out.get(s, ())] + [(d, "") for d in nul.get(s, ())]
                   for s in range(self.n_states)}
        sentences = []
        while len(sentences) < n:
            s, ws = self.start, []
            while s != self.final and len(ws) <= max_words:
                opts = choices[s]
                if not opts:
                    raise ValueError(f"state {s} is a dead end of the automaton")
                s, w = opts[int(rng.integers(len(opts)))]
                if w:
                    ws.append(w)
            if s == self.final:
                sentences.append(" ".join(ws))
        return sentences

    def stats(self) -> dict[str, int]:
        return {"states": self.n_states, "word_arcs": len(self.arcs), "epsilon_arcs": len(self.eps),
                "words": len(self.words)}

    # ------------------------------------------------------------------ pocketsphinx
    def to_fsg(self, name: str, logmath: Any, lw: float) -> Any:
        """A pocketsphinx `FsgModel`; arc weights as log probabilities scaled by the language weight `lw`."""
        import pocketsphinx as ps

        if self.final < 0:
            raise ValueError("the automaton has no final state (call finish)")
        fsg = ps.FsgModel(name, logmath, lw, self.n_states)
        fsg.set_start_state(self.start)
        fsg.set_final_state(self.final)
        ids: dict[str, int] = {}
        def logp(p: float) -> int:
            return int(round(logmath.log(p) * lw)) if p < 1.0 else 0

        for s, d, w, p in self.arcs:
            if w not in ids:
                ids[w] = fsg.word_add(w)
            fsg.trans_add(s, d, logp(p), ids[w])
        for (s, d), p in self.epsilon_closure().items():
            fsg.null_trans_add(s, d, logp(p))
        return fsg

    def epsilon_closure(self) -> dict[tuple[int, int], float]:
        """(src, dst) -> probability of the likeliest epsilon path src -> dst, for every pair joined by
        one. pocketsphinx's FSG search follows one null transition per word exit and relies on the
        grammar holding the transitive closure (its JSGF and file readers compute it; an FsgModel
        built arc by arc does not)."""
        import heapq
        import math

        nul: dict[int, list[tuple[int, float]]] = defaultdict(list)
        for s, d, p in self.eps:
            nul[s].append((d, p))
        out: dict[tuple[int, int], float] = {}
        for src in list(nul):
            best = {src: 0.0}
            heap = [(0.0, src)]
            while heap:
                cost, s = heapq.heappop(heap)
                if cost > best.get(s, math.inf):
                    continue
                for d, p in nul.get(s, ()):
                    c = cost - math.log(p)
                    if c < best.get(d, math.inf):
                        best[d] = c
                        heapq.heappush(heap, (c, d))
            out.update({(src, d): math.exp(-c) for d, c in best.items() if d != src})
        return out
