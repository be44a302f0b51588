"""Distance idioms read as the plain phrase, a token pre-pass (GUIDE.md: "N m from X" -> at_distance):

- "stop 20 cm short of the grinder" -> "20 cm from the grinder" (a distance said: how far before it; "stop short
  of X" with no distance stays "on this side of X");
- "as far from the doors as you can", "as far away as you can from the cot", "as far away from X as possible"
  -> "farthest from X" (tidy.py reads "away from X, the farthest you can" the same way);
- "come / move closer to the wall" -> "near the wall" (a motion towards it; "between A and B, closer to A" is
  still `closest_to`);
- "a bit / a little / slightly" before a side ("a bit to the left", "slightly left of the hob") says no distance:
  dropped;
- the way said between a distance and its direction ("go 2 metres down the corridor towards the exit") is left out;
- a full stop between a distance and "from" / "of" ("stop three meters. from the desk") is a recogniser's."""

from __future__ import annotations

from mapg_robot.grounding.orchestrator import lexicon as lx
from mapg_robot.grounding.orchestrator.numbers import is_digits

_CAN = (("as", "you", "can"), ("as", "possible"), ("as", "you", "are", "able"), ("as", "you", "are", "able", "to"))
_UNITS = set(lx.UNITS)
_A_BIT = sorted({("a", "bit"), ("a", "little"), ("a", "little", "bit"), ("a", "touch"), ("slightly",), ("a", "tad")},
                key=len, reverse=True)
_ROUTE = {"down", "along", "up", "through", "across"}
_MOVES = {"come", "move", "get", "go", "step", "roll", "drive", "edge", "inch", "shift"}


def _metric_before(out: list[str]) -> bool:
    """A distance just said: a number and a unit ("2 metres", "three meters"; not the "in" of "mud in")."""
    return len(out) >= 2 and out[-1] in _UNITS and (is_digits(out[-2]) or out[-2] in lx.NUMBER_WORDS or
                                                     out[-2] in ("a", "half", "one", "couple"))


def _can_at(toks: list[str], k: int) -> int:
    for c in sorted(_CAN, key=len, reverse=True):
        if tuple(toks[k:k + len(c)]) == c:
            return len(c)
    return 0


def distance_idioms(toks: list[str]) -> list[str]:
    out: list[str] = []
    k = 0
    while k < len(toks):
        w = toks[k]
        if w == "." and toks[k + 1:k + 2] in (["from"], ["of"]) and _metric_before(out):
            k += 1                                  # "stop three meters. from the desk": a recogniser's full stop
            continue
        if w in _ROUTE and _metric_before(out) and toks[k + 1:k + 2] in (["the"], ["this"], ["that"]):
            e = k + 2                               # "go 2 metres down the corridor towards the exit": the way
            while e < len(toks) and e - k <= 5 and not any(ph[0] == toks[e] for ph in lx.PRED_PHRASES):
                e += 1
            if e < len(toks) and toks[e] not in ("of", "the") and e - k <= 5:
                k = e
                continue
        n = next((len(b) for b in _A_BIT if tuple(toks[k:k + len(b)]) == b), 0)
        if n and k + n < len(toks) and any(ph[0] == toks[k + n] for ph in lx.PRED_PHRASES) and \
                toks[k + n] not in ("of", "the", "a", "from") and not (out and out[-1] in ("for", "in", "after", "wait")):
            k += n                                  # "a bit to the left as we look at her": how far is not said
            continue
        if w == "closer" and toks[k + 1:k + 2] == ["to"] and out and lx.GERUNDS.get(out[-1], out[-1]) in _MOVES:
            out.append("near")                      # "can you come closer to the wall": go near it
            k += 2
            continue
        if w == "short" and toks[k + 1:k + 2] == ["of"] and (_metric_before(out) or out and is_digits(out[-1])):
            out.append("from")                      # "stop ~1 m short of the enclosure"
            k += 2
            continue
        if w == "as" and toks[k + 1:k + 2] == ["far"]:
            j = k + 2 + (toks[k + 2:k + 3] == ["away"])
            n = _can_at(toks, j)
            if n and toks[j + n:j + n + 1] == ["from"]:      # "as far away as you can from the cot"
                out += ["farthest"]
                k = j + n
                continue
            if toks[j:j + 1] == ["from"]:                    # "as far from the doors as you can"
                e = next((e for e in range(j + 1, min(len(toks), j + 10)) if _can_at(toks, e)), None)
                if e is not None:
                    out += ["farthest"] + toks[j:e]
                    k = e + _can_at(toks, e)
                    continue
        out.append(w)
        k += 1
    return out
