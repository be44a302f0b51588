"""The Spatial Agent: clauses with resolved anchors -> a goal density over free space.

Per clause and anchor candidate o, a kernel spec (predicate, frame, κ, θ0, φ0, d0, σm) gives
log-likelihood grids (metric, spatial, tie-break); a clause is the belief-weighted mixture
log Σ_o B(o) P_c(x | o) with each P_c(· | o) normalised over the window; clauses cascade
by adding log-likelihoods; cells outside free space get −inf; the result is normalised
(cell probabilities sum to 1). The density lives on (x, y) cells with a goal height z(x, y)
chosen by the predicate (anchor center height for horizontal predicates, top for on, ...).
Large windows (many anchor candidates spread over the flat) are first composed on 4x coarser
cells; only the part near the composed maximum is evaluated at full resolution, each candidate
keeping the normaliser of its whole kernel, and candidates whose kernels miss it are dropped (focus.py).
A mixture clause whose masked density another candidate wins (by free-space mass or a peakier kernel)
than the one the clauses favour is composed again with that one alone (belief_keep.py).
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from mapg_robot.config.spatial import SpatialConfig
from mapg_robot.errors import MapgError
from mapg_robot.grounding.belief_keep import Overrule, overrules, shares
from mapg_robot.grounding.clause_grid import clause_grid
from mapg_robot.grounding.clauses import Clause
from mapg_robot.grounding.component_memo import ComponentMemo
from mapg_robot.grounding.extent import outside_map
from mapg_robot.grounding.fine_reuse import FineRecord, reuse_clause
from mapg_robot.grounding.focus import FOCUS_MIN_CELLS, cull, focus_window
from mapg_robot.grounding.frames import GeomCache
from mapg_robot.grounding.freespace import FreeSpace, stacked_objects
from mapg_robot.grounding.goal_density import GoalDensity, _report
from mapg_robot.grounding.grid_logs import argmax_stack, broadcast_full, log_mixture
from mapg_robot.grounding.kernels import AnchorGeom, KernelSpec, build_spec
from mapg_robot.grounding.parts import part_geom
from mapg_robot.grounding.point_eval import PointEvaluator
from mapg_robot.scenegraph.model import SceneGraph




class SpatialError(MapgError):
    """A clause the Spatial Agent cannot turn into a density (unknown anchor, empty belief, ...)."""


Belief = Mapping[str, float] | str


@dataclass
class ResolvedClause:
    """A clause with its anchor belief B(o) (id -> weight, or one id), and anchor2's for between/towards."""

    clause: Clause
    anchor: Belief
    anchor2: Belief | None = None


class SpatialAgent:
    """Kernels, composition and free-space restriction (MAPG Spatial Agent)."""

    def __init__(self, config: SpatialConfig | None = None):
        self.cfg = config or SpatialConfig()
        self._geoms = GeomCache()

    # ---------------------------------------------------------------- anchors and beliefs
    def anchor_geom(self, graph: SceneGraph, anchor_id: str) -> AnchorGeom:
        if anchor_id in graph.objects:
            return self._geoms.get(graph.objects[anchor_id], self.cfg.front_confidence_min)
        if anchor_id in graph.rooms:
            return AnchorGeom.from_room(graph.rooms[anchor_id], graph.floor_z)
        raise SpatialError(f"anchor {anchor_id!r} is not an object or room of the scene graph")

    def _belief(self, b: Belief | None, what: str) -> tuple[list[tuple[str, float]], list[str]]:
        if b is None:
            return [], []
        items = [(b, 1.0)] if isinstance(b, str) else [(str(k), float(v)) for k, v in b.items()]
        items = [(k, v) for k, v in items if math.isfinite(v) and v > 0]
        if not items:
            raise SpatialError(f"the belief over {what} is empty (no candidate with positive weight)")
        items.sort(key=lambda kv: -kv[1])
        best = items[0][1]
        kept = [kv for kv in items if kv[1] >= self.cfg.prune_relative * best][: self.cfg.max_candidates]
        pruned = [k for k, _ in items[len(kept):]]
        total = sum(v for _, v in kept)
        return [(k, v / total) for k, v in kept], pruned

    def _resolve(self, item: ResolvedClause | Clause, beliefs: Mapping | None) -> ResolvedClause:
        if isinstance(item, ResolvedClause):
            return item
        if not isinstance(item, Clause):
            raise SpatialError(f"expected a Clause or ResolvedClause, got {type(item).__name__}")
        bl = beliefs or {}

        def find(ref):
            if ref is None:
                return None
            for key in (ref.text, ref.head):
                if key in bl:
                    return bl[key]
            raise SpatialError(f"no anchor belief for {ref.text!r}")
        return ResolvedClause(item, find(item.anchor), find(item.anchor2) if item.anchor2 else None)

    # ---------------------------------------------------------------- specs
    def specs_for(self, rc: ResolvedClause, graph: SceneGraph, viewer_xy: np.ndarray | None
                  ) -> tuple[list[KernelSpec], list[str]]:
        """Kernel specs of one clause, one per (anchor, anchor2) candidate pair, weights summing to 1."""
        c = rc.clause
        b1, pr1 = self._belief(rc.anchor, c.anchor.text)
        b2, pr2 = self._belief(rc.anchor2, c.anchor2.text if c.anchor2 else "the second referent")
        pairs: list[tuple[AnchorGeom, AnchorGeom | None, float]] = []
        if c.predicate == "between" and not b2:
            if len(b1) < 2:
                raise SpatialError(f"'between' needs two referents; only {c.anchor.text!r} was resolved")
            (i, wi), (j, wj) = b1[0], b1[1]
            pairs.append((self.anchor_geom(graph, i), self.anchor_geom(graph, j), 1.0))
        else:
            for i, wi in b1:
                for j, wj in (b2 or [(None, 1.0)]):
                    if i == j:
                        continue
                    a2 = None if j is None else self.anchor_geom(graph, j)
                    pairs.append((self.anchor_geom(graph, i), a2, wi * wj))
        if not pairs:
            raise SpatialError(f"no usable anchor for {c.anchor.text!r}")
        if c.anchor.part:  # "the foot of the bed": measured from that face of the box
            pairs = [(part_geom(a1, c.anchor.part, viewer_xy) or a1, a2, w) for a1, a2, w in pairs]
        pairs.sort(key=lambda p: -p[2])
        best = pairs[0][2]
        pairs = [p for p in pairs if p[2] >= self.cfg.prune_relative * best][: self.cfg.max_candidates]
        tot = sum(p[2] for p in pairs)
        try:
            specs = [build_spec(c, a1, a2, w / tot, viewer_xy, graph.floor_z, self.cfg) for a1, a2, w in pairs]
        except ValueError as e:
            raise SpatialError(f"cannot ground {c.predicate} {c.anchor.text!r}: {e}") from None
        for s in specs:
            if s.kind == "vertical" and s.anchor.kind == "object":  # the goal may be in the anchor's stack
                stack = stacked_objects(graph, s.anchor.id, up=s.predicate == "above")
                s.exempt = tuple(sorted(set(s.exempt) | stack))
        return specs, pr1 + pr2

    def clause_loglik(self, rc: ResolvedClause, graph: SceneGraph, points: np.ndarray,
                      robot_pose: Sequence[float] | None = None) -> np.ndarray:
        """(N,) mixture log-likelihood of one clause at map points (N, 2|3) — for relational modifiers.

        Unnormalised (each candidate's kernel peaks at 0), so scores are comparable across points."""
        p = np.atleast_2d(np.asarray(points, dtype=float))
        viewer = None if robot_pose is None else np.asarray(robot_pose[:2], float)
        specs, _ = self.specs_for(rc, graph, viewer)
        n = (len(p),)
        logs = [math.log(s.weight) + sum(broadcast_full(v, n) for v in s.evaluate(p[:, 0], p[:, 1]).values())
                for s in specs]
        return log_mixture(logs)[0]

    # ---------------------------------------------------------------- window
    def _window(self, specs: list[list[KernelSpec]], fs: FreeSpace | None,
                bounds: Sequence[float] | None) -> tuple[float, float, int, int]:
        res = self.cfg.resolution
        if bounds is not None:
            x0, x1, y0, y1 = map(float, bounds)
        else:
            boxes = [s.support for ss in specs for s in ss if s.support is not None]
            if boxes:
                b = np.array(boxes)
                x0, x1, y0, y1 = b[:, 0].min(), b[:, 1].max(), b[:, 2].min(), b[:, 3].max()
            elif fs is not None:
                x0, x1, y0, y1 = fs.bounds
            else:
                a = specs[0][0].anchor.center
                x0, x1, y0, y1 = a[0] - 10, a[0] + 10, a[1] - 10, a[1] + 10
            if fs is not None and any(s.support is None for ss in specs for s in ss):
                fx0, fx1, fy0, fy1 = fs.bounds
                x0, x1, y0, y1 = min(x0, fx0), max(x1, fx1), min(y0, fy0), max(y1, fy1)
            m = self.cfg.max_window_m
            cx, cy = specs[0][0].anchor.center[:2]
            x0, x1 = max(x0, cx - m / 2), min(x1, cx + m / 2)
            y0, y1 = max(y0, cy - m / 2), min(y1, cy + m / 2)
        ox, oy = (fs.origin if fs is not None and abs(fs.resolution - res) < 1e-9 else (0.0, 0.0))
        gx0 = ox + math.floor((x0 - ox) / res + 1e-9) * res
        gy0 = oy + math.floor((y0 - oy) / res + 1e-9) * res
        w = max(1, int(math.ceil((x1 - gx0) / res - 1e-9)))
        h = max(1, int(math.ceil((y1 - gy0) / res - 1e-9)))
        return gx0, gy0, w, h

    # ---------------------------------------------------------------- the density
    def density(self, clauses: Sequence[ResolvedClause | Clause], graph: SceneGraph, freespace: FreeSpace | None = None,
                robot_pose: Sequence[float] | None = None, beliefs: Mapping | None = None,
                bounds: Sequence[float] | None = None, reuse: GoalDensity | None = None,
                follow_belief: bool = True) -> GoalDensity:
        """Compose the clauses into P(x) over free space (see module docstring).

        `beliefs` (optional) supplies B(o) for plain Clauses, keyed by referent text or head;
        `bounds` (xmin, xmax, ymin, ymax) forces the evaluated window (default: the kernels' supports);
        `reuse`: an earlier density (a corrective retry's first attempt) whose coarse clause grids are
        taken for the clauses whose kernels and coarse window are the same, and its fine grids on the
        cells both windows share (fine_reuse.py), and the metric grids of its directional candidates whose
        frame alone changed (component_memo.py): the same result, faster. `follow_belief`: a mixture clause
        whose masked density another candidate wins than the one the clauses favour is composed again with
        that one alone (belief_keep.py)."""
        t0 = time.perf_counter()
        if not clauses:
            raise SpatialError("there is no clause to ground")
        pose = None if robot_pose is None else tuple(float(v) for v in robot_pose)
        viewer = None if pose is None else np.array(pose[:2])
        resolved = [self._resolve(c, beliefs) for c in clauses]
        built = [self.specs_for(rc, graph, viewer) for rc in resolved]
        specs = [b[0] for b in built]
        _add_tiebreak(specs, viewer, self.cfg)
        if freespace is not None and bounds is None:
            for ss in specs:
                if (out := outside_map(ss, freespace.bounds)) is not None:
                    d0, reach, s = out
                    way = "that way" if s.kind == "dirmetric" else "at its farthest"
                    raise SpatialError(f"it lies outside the map: the map reaches {max(reach, 0.0):.1f} m from the "
                                       f"{s.anchor.label} {way}, not {d0:g} m")
        gx0, gy0, w, h = self._window(specs, freespace, bounds)
        res = self.cfg.resolution
        focus, offsets, coarse, keys = None, None, None, {}
        memo = ComponentMemo(None if reuse is None else reuse.memo)  # a retry takes the frame-free metric grids
        if bounds is None and h * w > FOCUS_MIN_CELLS:
            keys = {id(sp): sp.content_key() for ss in specs for sp in ss}  # specs are final here
            gx0, gy0, w, h, focus, offsets, coarse = focus_window(self, specs, gx0, gy0, w, h,
                                                                  None if reuse is None else reuse.coarse, keys, memo)
            specs, offsets, culled = cull(specs, offsets, (gx0, gx0 + w * res, gy0, gy0 + h * res))
            built = [(ss, pr + cu) for ss, (_, pr), cu in zip(specs, built, culled)]
        xs = gx0 + (np.arange(w) + 0.5) * res
        ys = gy0 + (np.arange(h) + 0.5) * res
        X, Y, shape = xs[None, :].astype(np.float32), ys[:, None].astype(np.float32), (h, w)
        t1 = time.perf_counter()
        fine = None
        if offsets is not None:  # the focused window: grids a retry may take (fine_reuse.py)
            fine = FineRecord(X, Y, res, [])
        clause_logs, cand_logs_all, norms, mixes, comps_out = self._clause_logs(
            specs, X, Y, res, shape, self.cfg.keep_components, offsets,
            None if reuse is None else reuse.fine, [[keys.get(id(sp)) for sp in ss] for ss in specs], memo)
        if fine is not None:
            fine.clauses = [([keys.get(id(sp)) for sp in ss], list(offsets[ci]), cand_logs_all[ci], clause_logs[ci],
                             mixes[ci]) for ci, ss in enumerate(specs)]
        composed = clause_logs[0].copy()
        for cl in clause_logs[1:]:
            composed += cl
        t2 = time.perf_counter()
        zc = min(range(len(specs)), key=lambda i: (_z_rank(resolved[i].clause.predicate, specs[i][0].zmode), i))
        zvals = np.array([s.z for s in specs[zc]])
        zsel: int | np.ndarray = 0
        if len(specs[zc]) > 1 and (np.ptp(zvals) > 1e-6 or specs[zc][0].zmode == "3d"):
            zsel = argmax_stack(cand_logs_all[zc])
        z = np.full(shape, zvals[0]) if np.isscalar(zsel) else zvals[zsel]
        if freespace is None:
            feasible = np.ones(shape, bool)
        elif specs[zc][0].zmode == "3d":
            feas = [freespace.free3d(xs, ys, s.z, s.exempt) for s in specs[zc]]
            feasible = feas[0] if np.isscalar(zsel) else np.choose(zsel, feas)
        else:
            feasible = freespace.free2d(xs, ys)
        m = float(np.max(composed))
        if not math.isfinite(m):
            raise SpatialError("the clauses contradict each other: no point satisfies all of them")
        e = np.exp(composed - m)
        s_all = float(np.sum(e, dtype=np.float64))
        l_all = m + math.log(s_all)
        # each mixture clause's candidate shares before the mask: which one the clauses favour (belief_keep.py)
        unmasked = [shares(mx[0], mx[2] if len(mx) > 2 and mx[2] is not None else sum(mx[0][1:], mx[0][0]), e)
                    if len(ss) > 1 and mx[0] is not None and follow_belief else None for ss, mx in zip(specs, mixes)]
        e *= feasible
        s_free = float(np.sum(e, dtype=np.float64))
        log_lik = composed
        log_lik -= l_all
        if s_free > 0:  # the normaliser where feasible, -inf elsewhere (log of the 0/1 mask, plus it):
            # log_lik + that where feasible, copied over -inf (the same values as adding the log mask)
            log_density = log_lik + np.float32(l_all - (m + math.log(s_free)))
            np.copyto(log_density, np.float32(-np.inf), where=~feasible)
        else:
            log_density = np.full(shape, -np.inf, dtype=np.float32)
        free_mass = s_free / s_all
        t3 = time.perf_counter()
        p = np.exp(log_density) if any(len(ss) > 1 for ss in specs) else None
        if p is not None and s_free > 0 and any(u is not None for u in unmasked):
            peak_cell = np.unravel_index(int(np.argmax(log_density)), shape)
            won = overrules(specs, mixes, unmasked, p, peak_cell)
            if won:  # free space or a peakier kernel took the goal to another anchor: keep the favoured one
                return self._kept(won, resolved, graph, freespace, robot_pose, bounds, reuse)
        reports = [_report(i, resolved[i].clause, ss, built[i][1], mixes[i], p, feasible)
                   for i, ss in enumerate(specs)]
        anchors = {s.anchor.id: s.anchor for ss in specs for s in ss}
        anchors.update({s.anchor2.id: s.anchor2 for ss in specs for s in ss if s.anchor2 is not None})
        t4 = time.perf_counter()

        evaluate = PointEvaluator(specs, norms, l_all, cand_logs_all, clause_logs, (gx0, gy0), res)
        timings = {"specs": 1e3 * (t1 - t0), "kernels": 1e3 * (t2 - t1), "mask": 1e3 * (t3 - t2),
                   "report": 1e3 * (t4 - t3), "total": 1e3 * (t4 - t0), "cells": float(h * w)}
        if focus is not None:
            timings["focus_from_cells"] = float(focus)
        return GoalDensity(log_density, log_lik, z, feasible, (gx0, gy0), res, clause_logs, comps_out, reports,
                           free_mass, anchors, specs[0][0].anchor.id, pose, timings, evaluate, probability=p,
                           coarse=coarse, fine=fine, memo=memo)

    def _kept(self, won: list[Overrule], resolved: list[ResolvedClause], graph: SceneGraph,
              freespace: FreeSpace | None, robot_pose, bounds, reuse: GoalDensity | None) -> GoalDensity:
        """The density again with each overruled clause at its favoured candidate alone (belief_keep.py);
        that candidate's report names the one the mixture had chosen (`overruled`)."""
        out = list(resolved)
        for w in won:
            out[w.clause] = dataclasses.replace(resolved[w.clause], anchor=w.keep.anchor.id,
                                                anchor2=None if w.keep.anchor2 is None else w.keep.anchor2.id)
        d = self.density(out, graph, freespace, robot_pose, bounds=bounds, reuse=reuse, follow_belief=False)
        for w in won:
            rep = d.clauses[w.clause]
            rep.candidates[0]["overruled"] = w.record()
            rep.pruned = list(dict.fromkeys(rep.pruned + [k for k in _ids(resolved[w.clause]) if k not in
                                                          (w.keep.anchor.id, getattr(w.keep.anchor2, "id", None))]))
        return d

    def _clause_logs(self, specs: list[list[KernelSpec]], X: np.ndarray, Y: np.ndarray, res: float,
                     shape: tuple[int, int], keep: bool, offsets: list[list[float]] | None = None,
                     old: FineRecord | None = None, keys: list[list] | None = None, memo: ComponentMemo | None = None
                     ) -> tuple[list, list, list, list, list]:
        """Per clause: its mixture log-likelihood log sum_o B(o) P_c(x | o) on the grid (each candidate
        normalised over the window, or by the given per-candidate `offsets` = log B(o) - log Z_o),
        the candidates' logs, their offsets, the mixture terms and (keep) how to make the component grids
        (specs, X, Y, res, shape: GoalDensity.components evaluates them when a plot asks, the same grids).
        `old` (with `keys`, each spec's content key): a first attempt's fine grids, taken where a clause
        is unchanged (fine_reuse.py); `memo`: directional candidates' metric grids (component_memo.py)."""
        clause_logs, cand_logs_all, norms, mixes, comps_out = [], [], [], [], []
        h, w = shape
        st = 2 if h * w > 40000 else 1  # normalisers on every 2nd cell of large windows (smooth kernels)
        for ci, ss in enumerate(specs):
            offs = None if offsets is None else offsets[ci]
            got = None
            if old is not None and offs is not None and keys is not None:
                got = reuse_clause(old, ci, ss, keys[ci], offs, X, Y, res,
                                   lambda xs, ys, sub: clause_grid(ss, offs, xs, ys, res, sub, st)[:3])
            if got is not None:
                cand_logs, clause_log, mix = got
                nm = [float(o) for o in offs]
            else:
                cand_logs, clause_log, mix, nm = clause_grid(ss, offs, X, Y, res, shape, st, memo)
            mixes.append(mix)
            clause_logs.append(clause_log)
            cand_logs_all.append(cand_logs)
            norms.append(nm)
            if keep:
                comps_out.append((ss, X, Y, res, shape))
        return clause_logs, cand_logs_all, norms, mixes, comps_out


def _ids(rc: ResolvedClause) -> list[str]:
    """The candidate ids of a resolved clause's beliefs."""
    return [k for b in (rc.anchor, rc.anchor2) if b is not None for k in ([b] if isinstance(b, str) else list(b))]


def _add_tiebreak(specs: list[list[KernelSpec]], viewer: np.ndarray | None, cfg: SpatialConfig) -> None:
    """Without any directional clause, break the symmetry of the first clause (design: near, in, ...)."""
    if cfg.tiebreak == "none" or any(s.directional for ss in specs for s in ss):
        return
    for s in specs[0]:
        s.set_tiebreak(viewer, cfg)


_POINT_FIXING = {"left_of", "right_of", "in_front_of", "behind", "between", "towards", "away_from",
                 "north_of", "south_of", "east_of", "west_of"}


def _z_rank(predicate: str, zmode: str) -> int:
    """Which clause sets the goal height: a vertical one (on/above/below), else the one that fixes
    the point (a direction), else a proximity one; a room ("in the kitchen") only when alone."""
    if zmode == "3d":
        return 0
    if predicate in _POINT_FIXING:
        return 1
    return 3 if predicate == "in" else 2
