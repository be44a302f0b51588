"""The goal follows the anchor belief: free space and kernel peakiness say where around an anchor, not which.

A clause over several anchor candidates is the belief-weighted mixture log Σ_o B(o) P_c(x | o)
(density.py). Masked to free space, the candidate that holds most of the density's mass, or the
one whose kernel makes the peak cell, can be another than the one the clauses favour: a kernel that
falls mostly in a wall or in unseen space loses its mass (and the reading may be what is wrong: a
guessed front, the viewer's frame for a frontless box), and a narrow kernel out-peaks a wide one that
holds more mass. Neither is evidence about which object the speaker named, so such a clause is
composed again with its favoured candidate alone ("the dresser" at 0.70 stays the dresser when its
right lies in a wall; the Verifier says so, or asks, instead of sending the robot to the cabinet).

The favoured candidate holds the most mass of the composed likelihood *before* the free-space mask:
its belief weighed by the other clauses ("left of the chair and stay in the kitchen" favours the
chair in the kitchen), a mass, not a peak height.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from mapg_robot.grounding.kernels import KernelSpec


@dataclass
class Overrule:
    """Clause `clause` is kept at its favoured candidate `keep`; free space / peakiness had chosen `usurper`."""

    clause: int
    keep: KernelSpec
    usurper: KernelSpec
    usurper_posterior: float  # its share of the masked density's mass
    keep_posterior: float  # the favoured candidate's share of it
    at_peak: bool  # the usurper's kernel made the peak cell (else it only held more mass)

    def record(self) -> dict:
        """The ledger's note on the kept candidate."""
        return {"anchor_id": self.usurper.anchor.id, "anchor2_id": None if self.usurper.anchor2 is None
                else self.usurper.anchor2.id, "posterior": round(self.usurper_posterior, 6),
                "kept_posterior": round(self.keep_posterior, 6), "at_peak": self.at_peak}


def shares(exps: Sequence[np.ndarray], acc: np.ndarray, p: np.ndarray) -> np.ndarray:
    """(K,) each candidate's share of the mass of p (cells' probabilities), by its responsibility e_o / Σ e."""
    if (acc > 0).all():  # each cell has a finite candidate: the plain float32 quotient, as the masked form makes it
        q = np.divide(p, acc).astype(np.float64).ravel()
    else:
        q = np.divide(p, acc, out=np.zeros(p.shape, np.float64), where=acc > 0).ravel()
    # einsum's own loop, not np.dot: a float64 · float32 dot of a grid's length goes to OpenBLAS's threaded
    # ddot, whose helper threads wait for a core on a loaded machine (the 500-object latency scene: p95
    # 25 -> 160-430 ms wall, process CPU 24 -> 130-280 ms, on 2 shared cores); the same sums otherwise
    return np.array([float(np.einsum("i,i->", q, e.ravel())) for e in exps])


def overrules(specs: Sequence[Sequence[KernelSpec]], mixes: Sequence[tuple], unmasked: Sequence[np.ndarray | None],
              p: np.ndarray, peak: tuple[int, int] | None) -> list[Overrule]:
    """The mixture clauses whose masked density (p, cell probabilities; `peak` its arg-max cell) is won by
    another candidate than the favoured one (the largest share of `unmasked`, each clause's candidate shares
    of the likelihood before the mask, from `shares`)."""
    out = []
    for ci, (ss, mix, pre) in enumerate(zip(specs, mixes, unmasked)):
        exps = mix[0] if len(ss) > 1 else None
        if exps is None or pre is None:
            continue
        acc = mix[2] if len(mix) > 2 and mix[2] is not None else sum(exps[1:], exps[0])
        fav = int(np.argmax(pre))
        post = shares(exps, acc, p)
        owner = int(np.argmax([float(e[peak]) for e in exps])) if peak is not None else fav
        by_mass = int(np.argmax(post))
        if owner == fav and by_mass == fav:
            continue
        usurper = owner if owner != fav else by_mass
        out.append(Overrule(ci, ss[fav], ss[usurper], float(post[usurper]), float(post[fav]), owner != fav))
    return out
