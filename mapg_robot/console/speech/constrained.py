"""Moonshine decoding constrained to the command grammar: a token-level beam search over the word automaton.

Each word arc of the grammar (`fsa.Automaton`) becomes its token chain ("▁word" in the model's
BPE); a hypothesis holds every grammar position its tokens are consistent with (several words can
share a prefix: "bath" / "bathtub"), and at each step only tokens that continue one of those
positions are allowed. A sentence ends with the end token at the grammar's final state. Written
forms the model prefers but the grammar spells otherwise are allowed as variants of a word (digits
for number words, "metre" for "meter", the first word capitalised, a comma after a word, a full
stop or question mark before the end); the grammar's own words are returned.

One extra batch row decodes free-form (greedy) over the same steps: its log probability per
token says how likely the model finds its own best reading, against which the grammar sentence's
is compared (speech outside the grammar scores far below it).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from mapg_robot.console.speech.moonshine_model import BOS, EOS, MoonshineModel, Tokenizer
from mapg_robot.console.speech.fsa import epsilon_closure

_NUMBERS = ["zero", "one", "two", "three", "four", "five", "six", "seven", "eight", "nine", "ten", "eleven", "twelve",
            "thirteen", "fourteen", "fifteen", "sixteen", "seventeen", "eighteen", "nineteen", "twenty"]
#: Written forms of grammar words besides the word itself.
VARIANTS: dict[str, tuple[str, ...]] = {
    **{w: (str(i),) for i, w in enumerate(_NUMBERS)},
    **{f"{t}": (str(v),) for t, v in (("thirty", 30), ("forty", 40), ("fifty", 50), ("sixty", 60), ("seventy", 70),
                                       ("eighty", 80), ("ninety", 90))},
    "meter": ("metre",), "meters": ("metres",), "centimeter": ("centimetre",), "centimeters": ("centimetres",),
    "millimeter": ("millimetre",), "millimeters": ("millimetres",), "center": ("centre",), "grey": ("gray",),
    "tv": ("TV",), "okay": ("OK", "Okay"), "i": ("I",), "first": ("1st",), "second": ("2nd",), "third": ("3rd",),
}


#: Added to a hypothesis' log probability per token when ranking (see constrained_decode).
TOKEN_BONUS = 1.0


@dataclass(frozen=True)
class Decoded:
    """The best grammar sentences (words, total log probability, tokens), best first by log probability
    plus the token bonus, and the free-form row."""

    sentences: tuple[tuple[str, float, int], ...]
    free_text: str
    free_logprob: float
    free_tokens: int
    steps: int


class GrammarTokens:
    """The token-level view of one grammar automaton (built once per grammar)."""

    def __init__(self, automaton: Any, tok: Tokenizer):
        self.tok = tok
        out, nul = automaton._tables()
        self._out, self._nul = out, nul
        self.final = automaton.final
        self.start_state = automaton.start
        self._cache: dict[tuple[int, bool], dict[int, list[tuple]]] = {}
        self.punct = {p: tok.ids[p.encode()] for p in (".", "?", "!", ",") if p.encode() in tok.ids}

    def _forms(self, word: str, first: bool) -> set[tuple[int, ...]]:
        forms = {word, *VARIANTS.get(word, ())}
        if first:
            forms |= {f[:1].upper() + f[1:] for f in forms}
        return {self.tok.encode_word(f) for f in forms}

    def leaving(self, q: int, first: bool) -> dict[int, list[tuple]]:
        """first token -> [(dst, tokens, word)] of the words on arcs leaving state q (closed over epsilon)."""
        key = (q, first)
        hit = self._cache.get(key)
        if hit is None:
            hit = {}
            for d, w in self._out.get(q, ()):
                for toks in self._forms(w, first):
                    hit.setdefault(toks[0], []).append((d, toks, w))
            self._cache[key] = hit
        return hit

    def closure(self, q: int) -> frozenset[int]:
        return frozenset(_closure(q, self._nul))


def _closure(q: int, nul: dict[int, list[int]]) -> set[int]:
    return epsilon_closure((q,), nul)


# A position: ("B", state) at a word boundary; ("W", dst, tokens, k, word) k tokens into a word;
# ("C", state) after a comma (a boundary that allows no second comma); ("E",) after the final stop.
def _moves(g: GrammarTokens, positions: dict[tuple, tuple[str, ...]], first: bool) -> dict[int, dict[tuple, tuple]]:
    """token -> {next position: words} from the hypothesis' positions."""
    moves: dict[int, dict[tuple, tuple]] = {}

    def add(t: int, pos: tuple, words: tuple) -> None:
        moves.setdefault(t, {}).setdefault(pos, words)

    for pos, words in positions.items():
        kind = pos[0]
        if kind == "W":
            _, d, toks, k, w = pos
            if k + 1 == len(toks):
                add(toks[k], ("B", d), words + (w,))
            else:
                add(toks[k], ("W", d, toks, k + 1, w), words)
            continue
        if kind == "E":
            add(EOS, ("F",), words)
            continue
        q = pos[1]
        for s in g.closure(q):
            for t, arcs in g.leaving(s, first).items():
                for d, toks, w in arcs:
                    if len(toks) == 1:
                        add(t, ("B", d), words + (w,))
                    else:
                        add(t, ("W", d, toks, 1, w), words)
            if s == g.final:
                add(EOS, ("F",), words)
                for p in (".", "?", "!"):
                    if p in g.punct:
                        add(g.punct[p], ("E",), words)
        if kind == "B" and not first and "," in g.punct:
            add(g.punct[","], ("C", q), words)
    return moves


def constrained_decode(model: MoonshineModel, g: GrammarTokens, enc: np.ndarray, beam: int = 4,
                       max_steps: int = 40, n_best: int = 3, token_bonus: float = TOKEN_BONUS) -> Decoded:
    """Beam search over the grammar's token automaton; row 0 of each batch decodes free-form (greedy).
    Hypotheses are ranked by log probability plus `token_bonus` per token: the model's end token is
    cheap early (it readily ends "go to the left" before "of the bathtub" when a word is unclear), and
    the bonus keeps the sentence that explains the whole utterance. The search stops when no live
    hypothesis ranks above the best finished one."""
    hyps: list[tuple[float, dict[tuple, tuple]]] = [(0.0, {("B", g.start_state): ()})]
    finished: list[tuple[float, tuple, int]] = []
    free_toks: list[int] = []
    free_lp, free_done = 0.0, False
    cache = model.empty_cache(1 + len(hyps))
    last = np.array([[BOS]] * (1 + len(hyps)))
    encb = np.repeat(enc, 1 + len(hyps), axis=0)
    steps = 0
    for step in range(max_steps):
        logp, cache = model.step(last, encb, cache, step == 0)
        steps += 1
        if not free_done:
            t = int(logp[0].argmax())
            free_lp += float(logp[0, t])
            if t == EOS:
                free_done = True
            else:
                free_toks.append(t)
        cands: list[tuple[float, int, int, dict]] = []
        for i, (score, positions) in enumerate(hyps):
            moves = _moves(g, positions, step == 0)
            row = logp[1 + i]
            for t, nxt in moves.items():
                s = score + float(row[t])
                if t == EOS:
                    words = next(iter(nxt.values()))
                    finished.append((s + token_bonus * (step + 1), s, words, step + 1))
                else:
                    cands.append((s + token_bonus * (step + 1), i, t, nxt, s))
        cands.sort(key=lambda c: -c[0])
        cands = cands[:beam]
        best_done = max((f[0] for f in finished), default=-np.inf)
        if not cands or cands[0][0] < best_done:   # scores only fall: no live hypothesis can overtake
            break
        rows = [0] + [1 + c[1] for c in cands]
        cache = {k: v[rows] for k, v in cache.items()}
        if encb.shape[0] != len(rows):
            encb = np.repeat(enc, len(rows), axis=0)
        last = np.array([[EOS if free_done else (free_toks[-1] if free_toks else BOS)]] + [[c[2]] for c in cands])
        hyps = [(c[4], c[3]) for c in cands]
    finished.sort(key=lambda f: -f[0])
    seen, best = set(), []
    for _rank, s, words, n in finished:
        text = " ".join(words)
        if text not in seen:
            seen.add(text)
            best.append((text, s, n))
        if len(best) >= n_best:
            break
    return Decoded(tuple(best), model.tokenizer.decode(free_toks), free_lp, len(free_toks) + int(free_done), steps)
