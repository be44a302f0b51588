"""Loop closures found anywhere in the map, whatever the current estimate says (place recognition).

loop_closure.py proposes keyframes near the current estimate; after a long excursion the
estimate can be metres off and the revisit is never proposed, or it is proposed but ICP from the
poor estimate does not converge. Here, for a keyframe j that no local candidate closed:

0. Prior window: the best local candidate i whose ICP failed while the expected drift exceeded
   `global_if_prior_worse_m` (ICP's reach; the same condition as loop_closure's FPFH search) is
   matched correlatively around the current estimate of T_i_j over the window the correction
   gates allow for the travel between the two (translation max_correction_m + max_correction_per_m
   x travel, yaw max_correction_rad + max_correction_rad_per_m x travel: the uncertainty the drift
   model gives the pair), capped at `prior_window_max_m` / `prior_window_max_rad`. The target is a
   submap, every keyframe within `prior_window_submap_m` of path of i (in i's frame): a revisit
   from another heading sees, with a 180-degree laser, what i's neighbours saw, not i itself. Kept
   with a score >= `prior_window_min_score` (0.75, as place_min_score; at 0.5 a corridor match
   0.9 m off passed the gates and GNC on clean fr-clinic, nothing in the graph could contradict it
   yet, and the local search from its estimate then failed for 30 keyframes) and the ambiguity rule
   of 2, then the refinement and gates of 3. A failed local attempt therefore does not end the
   search for that pair; only a pair checked here is left out of the retrieval below.
1. Retrieval: `place_recognition.PlaceIndex` ranks every eligible older keyframe by Scan Context
   (ring-key prefilter, column-shift cosine distance, the shift's yaw) — descriptors of
   `points_base` only, so pose errors do not matter. Eligible = the same rules as local
   candidates (not among the last `exclude_recent_keyframes`, `exclude_recent_s` older,
   `min_travel_m` back along the path).
2. Geometric check: correlative scan matching (branch and bound) of j's points against keyframe
   i's neighbourhood cloud over +- `place_search_m` and +- `place_search_yaw_rad` around the Scan
   Context yaw (sector-quantised, off by up to ~10 deg); kept only with a score >= `place_min_score` and an ambiguity (second-best pose
   >= 0.5 m / 5 deg away over best) <= `place_max_ambiguity`: a featureless corridor or a
   symmetric room fits several poses and is refused.
3. Refinement and gates: ICP from the correlative pose and the usual fitness / RMSE gates and
   plausibility against the current estimate (correction <= max_correction_m + max_correction_per_m
   x path since the candidate: large after a long excursion, as drift is).
4. Safety net: after a global closure is added, PoseGraph2D runs GNC over the whole graph, so a
   wrong one that passed the gates is taken out at once (pose_graph.reject_inconsistent_closures).
5. Held closures (when the graph gives the closer its odometry, PoseGraph2D does): a match scoring below
   the floor of 0 or 2 (0.75) but at least `HOLD_MIN_SCORE` that passes the ambiguity rule, ICP and the
   gates (the correction the travel allows) is not accepted alone but held; it is accepted with the
   largest set of held closures it agrees with pairwise (closure_consistency: the loop two closures
   form with the odometry between them, within its covariance; PCM), once that set holds another
   closure with another i and another j (a second look at the revisit from elsewhere). On drifted
   fr-clinic a right revisit 1,200 s later scored 0.49-0.66 (0.1-0.4 m from the clean map's) for 18
   keyframes before one reached 0.75; the wrong places that scored 0.45-0.53 were 8-136 m off. The
   newest `MAX_HELD` held closures are kept.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from mapg_robot.config.pose_graph import LoopClosureConfig
from mapg_robot.mapping.types import LoopClosure

_SECTORS = 60
HOLD_MIN_SCORE = 0.5  # least correlative score of a held closure (module doc, 5): half the points on walls
MAX_HELD = 32


class GlobalCloser:
    """Holds the place index; `propose` verifies the best places for the newest keyframe."""

    def __init__(self, config: LoopClosureConfig):
        from mapg_robot.mapping.place_recognition import PlaceIndex

        self.config = config
        c = config
        self.index = PlaceIndex(rings=c.descriptor_rings, sectors=_SECTORS, max_range_m=c.descriptor_max_range_m)
        self.attempts = 0  # correlative matches run
        self.accepted = 0
        self.held: list[LoopClosure] = []  # module doc, 5 (the newest MAX_HELD)
        self.held_count = 0
        self.supported = 0  # held closures accepted with a consistent set
        self._released: list[LoopClosure] = []  # held closures accepted with the newest one, returned after it

    def _index_up_to(self, keyframes: Sequence, n: int) -> None:
        """Describe every keyframe before index n not yet in the index (incl. a resumed map's)."""
        for k in range(len(self.index), n):
            self.index.add(keyframes[k].id, keyframes[k].points_base)

    def eligible(self, keyframes: Sequence, path_m: Sequence[float], j: int) -> np.ndarray:
        """Indices i < j a closure with j may use (module doc, 1)."""
        c = self.config
        n = max(0, j - c.exclude_recent_keyframes + 1)
        if n == 0:
            return np.zeros(0, dtype=np.int64)
        stamps = np.fromiter((k.stamp_ns for k in keyframes[:n]), dtype=np.int64, count=n)
        path = np.asarray(path_m[:n], dtype=float)
        ok = ((keyframes[j].stamp_ns - stamps) * 1e-9 >= c.exclude_recent_s) & (path_m[j] - path >= c.min_travel_m)
        return np.flatnonzero(ok)

    def propose(self, closer, keyframes: Sequence, path_m: Sequence[float], last_closure_path: float | None,
                failed_local: Sequence[int] = ()) -> list[LoopClosure]:
        """Verified global candidates for the newest keyframe j (accepted one last, if any); `closer`
        is the LoopCloser (its ICP gates, target clouds and travel rule are reused); `failed_local`:
        keyframe indices whose local ICP failed, best candidate first (module doc, 0)."""
        c = self.config
        j = len(keyframes) - 1
        ok = self.eligible(keyframes, path_m, j)
        self._index_up_to(keyframes, j)
        out: list[LoopClosure] = []
        checked: set[int] = set()
        for i in failed_local:
            travel = closer.effective_travel(path_m[i], path_m[j], last_closure_path)
            if c.expected_drift_per_m * travel > c.global_if_prior_worse_m:  # the prior may be beyond ICP's reach
                checked.add(i)
                out.append(self._prior_window(closer, keyframes, path_m, i, j, travel))
            break  # the best candidate only: one window search per keyframe
        if ok.size and not any(lc.accepted for lc in out):
            allowed = set(ok.tolist()) - checked
            exclude = {keyframes[k].id for k in range(j) if k not in allowed}
            kj = keyframes[j]
            for i_id, dist, yaw in self.index.query(kj.points_base, exclude_ids=exclude, top_k=c.place_max_candidates,
                                                    max_sc_distance=c.place_max_sc_distance):
                i = i_id  # keyframe ids are their index in the graph
                travel = closer.effective_travel(path_m[i], path_m[j], last_closure_path)
                lc = self._check(closer, keyframes, i, j, travel, yaw, np.zeros(2), c.place_search_m,
                                 c.place_search_yaw_rad, c.place_min_score, f"place: scan context {dist:.2f}", "place")
                out.append(lc)
                if lc.accepted:
                    break
        self.index.add(keyframes[j].id, keyframes[j].points_base)
        released, self._released = self._released, []
        return out + released

    def _prior_window(self, closer, keyframes: Sequence, path_m: Sequence[float], i: int, j: int,
                      travel: float) -> LoopClosure:
        """Module doc, 0: the correlative search around the current estimate of T_i_j, against the
        keyframes within `prior_window_submap_m` of path of i (before j's recent ones)."""
        c = self.config
        p = np.asarray(path_m[: max(i + 1, j - c.exclude_recent_keyframes + 1)], dtype=float)
        near = np.flatnonzero(np.abs(p - p[i]) <= c.prior_window_submap_m)
        span = (int(near.min()), int(near.max()))
        prior = np.linalg.inv(keyframes[i].T_map_base) @ keyframes[j].T_map_base
        win_m = min(c.max_correction_m + c.max_correction_per_m * travel, c.prior_window_max_m)
        win_rad = min(c.max_correction_rad + c.max_correction_rad_per_m * travel, c.prior_window_max_rad)
        yaw = float(np.arctan2(prior[1, 0], prior[0, 0]))
        return self._check(closer, keyframes, i, j, travel, yaw, prior[:2, 3], win_m, win_rad, c.prior_window_min_score,
                           f"place (prior window +-{win_m:.1f} m / {np.degrees(win_rad):.0f} deg, "
                           f"keyframes {span[0]}-{span[1]})", "place (prior window)", span)

    def _check(self, closer, keyframes: Sequence, i: int, j: int, travel: float, yaw0: float, centre: np.ndarray,
               win_m: float, win_rad: float, min_score: float, what: str, method: str,
               span: tuple[int, int] | None = None) -> LoopClosure:
        """Correlative match of j onto i's neighbourhood over the window, then ICP and the gates
        (module doc, 2-3). The reason starts with "place", so PoseGraph2D runs GNC on acceptance."""
        from mapg_robot.mapping.correlative_match import correlative_match

        c = self.config
        kj = keyframes[j]
        target = closer.target_points(keyframes, i, span)
        self.attempts += 1
        m = correlative_match(kj.points_base[:, :2], target[:, :2], yaw0=yaw0, search_xy_m=win_m,
                              search_yaw_rad=win_rad, center_xy=centre, min_score=min_score)
        ids = (keyframes[i].id, kj.id)
        hold = closer.odometry_chain is not None and HOLD_MIN_SCORE <= m.score < min_score
        if (m.score < min_score and not hold) or m.ambiguity > c.place_max_ambiguity:
            return LoopClosure(*ids, m.matrix4(), 0.0, float("inf"), False,
                               f"{what}, match score {m.score:.2f} / ambiguity {m.ambiguity:.2f} (need >= "
                               f"{min_score:.2f} / <= {c.place_max_ambiguity:.2f})")
        prior = np.linalg.inv(keyframes[i].T_map_base) @ kj.T_map_base
        lc = closer.verify_from(kj.points_base, target, m.matrix4(), prior, travel, ids,
                                f"{method}, match score {m.score:.2f} / ambiguity {m.ambiguity:.2f}")
        if lc.accepted and hold:
            self._hold(closer, lc, min_score)
        if lc.accepted:
            self.accepted += 1
        return lc

    def _hold(self, closer, lc: LoopClosure, min_score: float) -> None:
        """Module doc, 5: `lc` (verified, below `min_score`) stays rejected unless a consistent set of held
        closures supports it; then it and the set's others (returned after it by `propose`) are accepted."""
        from mapg_robot.mapping.closure_consistency import CHI2_3DOF_99, Closure, largest_consistent_set

        c = self.config
        chain = closer.odometry_chain()
        floor = np.diag([c.sigma_xy**2, c.sigma_xy**2, c.sigma_yaw**2])

        def as_closure(h: LoopClosure) -> Closure:
            return Closure(h.i, h.j, h.T_i_j, floor if h.cov is None else floor + h.cov)

        lc.accepted = False
        self.held = self.held[-(MAX_HELD - 1):] + [lc]
        self.held_count += 1
        pool = [h for h in self.held if h is lc or (h.i != lc.i and h.j != lc.j)]
        best = largest_consistent_set([as_closure(h) for h in pool], chain, CHI2_3DOF_99, must_include=len(pool) - 1)
        if len(best) < 2:
            lc.reason += f"; held: score < {min_score:.2f}, waits for a consistent second closure"
            return
        members = [pool[k] for k in best]
        for h in members:
            others = ", ".join(f"{o.i}-{o.j}" for o in members if o is not h)
            h.reason = h.reason.split("; held")[0] + f"; supported by consistent {others}"
            h.accepted = True
        self.supported += len(members)
        self.accepted += len(members) - 1
        self.held = [h for h in self.held if not h.accepted]
        self._released += [h for h in members if h is not lc]
