"""The Spatial Agent's result: P(x) on a window of cells, with the per-clause ledger record.

`GoalDensity` is what `SpatialAgent.density` returns (grids, frames, kernel parameters, anchor
posteriors, timings); goal selection (`goals`) and the Fig. 3 plot read it.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from mapg_robot.grounding.clauses import Clause
from mapg_robot.grounding.grid_logs import broadcast_full, log_mixture
from mapg_robot.grounding.kernels import AnchorGeom, KernelSpec

@dataclass
class ClauseReport:
    """Ledger record of one clause: the chosen frame and per-candidate kernel parameters."""

    index: int
    predicate: str
    kind: str
    frame: str | None
    frame_reason: str
    ambiguous_frame: bool
    alternative: dict | None
    candidates: list[dict]
    pruned: list[str] = field(default_factory=list)

    def to_json(self) -> dict:
        return {"index": self.index, "predicate": self.predicate, "kind": self.kind, "frame": self.frame,
                "frame_reason": self.frame_reason, "ambiguous_frame": self.ambiguous_frame,
                "alternative": self.alternative, "candidates": self.candidates, "pruned": self.pruned}


@dataclass
class GoalDensity:
    """P(x) on a window of cells; row 0 = lowest y. log_density is −inf where infeasible."""

    log_density: np.ndarray  # (H, W) log cell probability, masked to free space, logsumexp = 0
    log_likelihood: np.ndarray  # (H, W) composed clauses before masking, normalised over the window
    z: np.ndarray  # (H, W) goal height per cell
    feasible: np.ndarray  # (H, W) bool
    origin: tuple[float, float]  # lower-left corner of cell (0, 0)
    resolution: float
    clause_logs: list[np.ndarray]
    _components: list[tuple] = field(repr=False)  # per clause (specs, X, Y, res, shape): its component grids' recipe
    clauses: list[ClauseReport]
    free_mass: float  # share of the composed likelihood's mass that lies in free space
    anchors: dict[str, AnchorGeom]
    primary_anchor: str | None
    robot_pose: tuple[float, float, float] | None = None
    timings_ms: dict[str, float] = field(default_factory=dict)
    evaluate: Callable[[np.ndarray], np.ndarray] | None = field(default=None, repr=False)
    # evaluate(points (N, 2)) -> (N,) the unmasked log_likelihood at arbitrary points (goal refinement)
    probability: np.ndarray | None = field(default=None, repr=False)  # exp(log_density) when already computed
    coarse: tuple | None = field(default=None, repr=False)  # the coarse focus' clause grids (a retry reuses them)
    fine: object | None = field(default=None, repr=False)  # fine_reuse.FineRecord of the focused window (likewise)
    memo: object | None = field(default=None, repr=False)  # component_memo.ComponentMemo (a frame retry takes it)

    @property
    def shape(self) -> tuple[int, int]:
        return self.log_density.shape  # type: ignore[return-value]

    @property
    def xs(self) -> np.ndarray:
        return self.origin[0] + (np.arange(self.shape[1]) + 0.5) * self.resolution

    @property
    def ys(self) -> np.ndarray:
        return self.origin[1] + (np.arange(self.shape[0]) + 0.5) * self.resolution

    @property
    def extent(self) -> tuple[float, float, float, float]:
        """(xmin, xmax, ymin, ymax): imshow(..., origin="lower", extent=extent)."""
        h, w = self.shape
        ox, oy, res = self.origin[0], self.origin[1], self.resolution
        return (ox, ox + w * res, oy, oy + h * res)

    @property
    def components(self) -> list[dict[str, np.ndarray]]:
        """Per clause: its component grids ("metric", "spatial", "tiebreak"), mixed over the anchor
        belief (log Σ B(o) exp(component)); computed on first use (Fig. 3 panels), each candidate's
        components evaluated again on the density's cells (pure functions of them: the same grids)."""
        if not hasattr(self, "_mixed"):
            self._mixed = [_mix_components(ss, [s.evaluate(X, Y, res) for s in ss], shape)
                           for ss, X, Y, res, shape in self._components]
        return self._mixed

    @property
    def empty(self) -> bool:
        return not bool(np.isfinite(self.log_density).any())

    @property
    def frame(self) -> str | None:
        """The frame of the first directional clause (what the result states)."""
        return next((c.frame for c in self.clauses if c.frame is not None), None)

    @property
    def frame_ambiguous(self) -> bool:
        return any(c.ambiguous_frame for c in self.clauses)

    def cell_center(self, row: int, col: int) -> tuple[float, float]:
        return (self.origin[0] + (col + 0.5) * self.resolution, self.origin[1] + (row + 0.5) * self.resolution)

    def cell_index(self, x: float, y: float) -> tuple[int, int]:
        return (int(math.floor((y - self.origin[1]) / self.resolution)),
                int(math.floor((x - self.origin[0]) / self.resolution)))

    def prob(self) -> np.ndarray:
        return np.exp(self.log_density)

    def anchor_posterior(self, index: int = 0) -> list[tuple[str, float]]:
        """(anchor id, posterior) of clause `index` after all clauses and free space."""
        return [(c["anchor_id"], c["posterior"]) for c in self.clauses[index].candidates]

    def summary(self) -> dict:
        """The ledger record (JSON-ready): grid, frames, kernel parameters, free mass, timings."""
        return {"extent": [round(v, 4) for v in self.extent], "resolution": self.resolution,
                "shape": list(self.shape), "free_mass": round(self.free_mass, 6), "frame": self.frame,
                "frame_ambiguous": self.frame_ambiguous, "clauses": [c.to_json() for c in self.clauses],
                "timings_ms": {k: round(v, 3) for k, v in self.timings_ms.items()}}


def _mix_components(ss: list[KernelSpec], comp_sets: list[dict[str, np.ndarray]], shape) -> dict[str, np.ndarray]:
    names = list(dict.fromkeys(k for cs in comp_sets for k in cs))
    out = {}
    for k in names:
        if len(ss) == 1:
            out[k] = broadcast_full(comp_sets[0].get(k, 0.0), shape)
        else:
            out[k] = log_mixture([math.log(s.weight) + broadcast_full(cs.get(k, 0.0), shape)
                                  for s, cs in zip(ss, comp_sets)])[0]
    return out


def _report(i: int, c: Clause, ss: list[KernelSpec], pruned: list[str], mix: tuple, p: np.ndarray | None,
            feasible: np.ndarray) -> ClauseReport:
    """Kernel parameters per candidate; for mixtures also the posterior (responsibility-weighted mass of
    the final density) and the share of the candidate's own kernel that lies in free space."""
    exps, mshift, acc = mix if len(mix) > 2 else (*mix, None)
    cands = []
    if exps is not None and p is not None:
        if acc is None:  # Σ e_o, as grid_logs.log_mixture_sum adds them
            acc = exps[0] + exps[1]
            for e in exps[2:]:
                acc += e
        if acc.all():  # each cell has a finite candidate (acc >= 1 there): the plain quotient
            q = np.divide(p, acc).ravel()
        else:
            q = np.divide(p, acc, out=np.zeros_like(p), where=acc > 0).ravel()
        fm = (np.exp(mshift) * feasible).ravel()
    for k, s in enumerate(ss):
        d = s.params_json()
        if exps is not None and p is not None:
            ek = exps[k].ravel()
            d["posterior"] = float(np.dot(q, ek))
            d["free_mass"] = float(np.dot(fm, ek)) / s.weight
        else:
            d["posterior"] = 1.0
        cands.append(d)
    top = ss[0].frame
    return ClauseReport(i, c.predicate, ss[0].kind, top.frame, top.reason, top.ambiguous, top.alternative, cands,
                        pruned)
