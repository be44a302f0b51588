"""Loop closures found anywhere in the map, whatever the current estimate says (place recognition).

loop_closure.py proposes keyframes near the current estimate; after a long excursion the
estimate can be metres off and the revisit is never proposed. Here, for a keyframe j that no
local candidate closed:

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
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from mapg_robot.config.pose_graph import LoopClosureConfig
from mapg_robot.mapping.types import LoopClosure

_SECTORS = 60


class GlobalCloser:
    """Holds the place index; `propose` verifies the best places for the newest keyframe."""

    def __init__(self, config: LoopClosureConfig):
        from mapg_robot.mapping.place_recognition import PlaceIndex

        self.config = config
        c = config
        self.index = PlaceIndex(rings=c.descriptor_rings, sectors=_SECTORS, max_range_m=c.descriptor_max_range_m)
        self.attempts = 0  # correlative matches run
        self.accepted = 0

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
                skip: set[int]) -> list[LoopClosure]:
        """Verified global candidates for the newest keyframe j (accepted one last, if any); `closer`
        is the LoopCloser (its ICP gates, target clouds and travel rule are reused); `skip`: keyframe
        indices the local search already tried."""
        from mapg_robot.mapping.correlative_match import correlative_match

        c = self.config
        j = len(keyframes) - 1
        ok = self.eligible(keyframes, path_m, j)
        self._index_up_to(keyframes, j)
        out: list[LoopClosure] = []
        if ok.size:
            allowed = set(ok.tolist()) - skip
            exclude = {keyframes[k].id for k in range(j) if k not in allowed}
            kj = keyframes[j]
            for i_id, dist, yaw in self.index.query(kj.points_base, exclude_ids=exclude, top_k=c.place_max_candidates,
                                                    max_sc_distance=c.place_max_sc_distance):
                i = i_id  # keyframe ids are their index in the graph
                target = closer.target_points(keyframes, i)
                self.attempts += 1
                m = correlative_match(kj.points_base[:, :2], target[:, :2], yaw0=yaw, search_xy_m=c.place_search_m,
                                      search_yaw_rad=c.place_search_yaw_rad, min_score=c.place_min_score)
                ids = (keyframes[i].id, kj.id)
                if m.score < c.place_min_score or m.ambiguity > c.place_max_ambiguity:
                    out.append(LoopClosure(*ids, m.matrix4(), 0.0, float("inf"), False,
                                           f"place: scan context {dist:.2f}, match score {m.score:.2f} / ambiguity "
                                           f"{m.ambiguity:.2f} (need >= {c.place_min_score:.2f} / <= "
                                           f"{c.place_max_ambiguity:.2f})"))
                    continue
                prior = np.linalg.inv(keyframes[i].T_map_base) @ kj.T_map_base
                travel = closer.effective_travel(path_m[i], path_m[j], last_closure_path)
                lc = closer.verify_from(kj.points_base, target, m.matrix4(), prior, travel, ids, "place")
                out.append(lc)
                if lc.accepted:
                    self.accepted += 1
                    break
        self.index.add(keyframes[j].id, keyframes[j].points_base)
        return out
