"""A mapped node's colour as votes, and how well a colour word fits them (the Grounding Agent's colour factor)."""

from __future__ import annotations

import math

from mapg_robot.grounding import lexical


def colour_votes(attributes: dict[str, str]) -> dict[str, float]:
    """A mapped node's colour vote shares ({"white": 0.51, "black": 0.40}) from its "color_votes"
    attribute (mapping/colour.py); {} without one or when it does not parse."""
    out: dict[str, float] = {}
    for part in str(attributes.get("color_votes") or "").split(","):
        name, sep, share = part.rpartition(":")
        try:
            p = float(share)
        except ValueError:
            continue
        if sep and name.strip() and math.isfinite(p) and p > 0:
            out[name.strip()] = p
    return out


def colour_factor(word: str, colour: str | None, votes: dict[str, float]) -> float:
    """The colour factor of one node for a colour word: over its vote shares when the map kept them
    (the expected similarity; a lamp seen 51 % white and 40 % black is 0.4 "black", not a mismatch),
    else the similarity to its colour, at least the mismatch floor; 0.5 without any colour."""
    if votes:
        total = sum(votes.values())
        sim = sum(p * lexical.color_similarity(word, c) for c, p in votes.items()) / total
        return max(sim, lexical.COLOR_MISMATCH)
    if colour:
        return max(lexical.color_similarity(word, colour), lexical.COLOR_MISMATCH)
    return 0.5
