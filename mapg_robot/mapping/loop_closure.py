"""Loop-closure detection and verification between keyframes (SE(2), any point cloud in base_link).

Candidates (for the newest keyframe j, against older keyframes i):
1. Not recent: i <= j - `exclude_recent_keyframes`, at least `exclude_recent_s` older, and at
   least `min_travel_m` back along the path.
2. Near in the current estimate: ||t_i - t_j|| <= search_radius_m + search_radius_per_m * path(i..j)
   (the radius grows with the drift the path may have accumulated), capped at max_search_radius_m.
3. Similar place: the ring key distance <= max_descriptor_distance. The ring key is Scan Context's
   rotation-invariant part: the xy plane around the base is cut into `descriptor_rings` rings
   x 60 sectors out to `descriptor_max_range_m`; entry r = the fraction of sectors of ring r
   holding a point. It is unit-normalised; the distance is Euclidean (0 = same, ~1.4 = disjoint).
   The ring key is rotation-invariant only for a scan that sees all round: it is used (filter and
   ranking) when j's points cover at least `descriptor_min_coverage` of the 60 directions. A
   narrower scan (a 180-degree laser) sees other things at the same place when it faces another
   way — on the fr-clinic log true revisits 2 m apart have ring keys ~1.0 apart and ICP fitness
   0.8-0.9 — so there the candidates are ranked by overlap instead: the share of the candidate's
   points within max(0.3 m, expected drift) of j's points, both placed by the current estimate,
   i.e. what ICP will have to work with. The best `max_candidates` are verified.

path(i..j) is the EFFECTIVE travel: min(path length from i to j, path since the last accepted
closure + closure_slack_m), because a closure re-anchors the estimate; it sizes the search
radius, the expected drift and the correction gates below.

Verification (source = j's points, target = i's points plus `target_neighbours` keyframes each
side, in i's frame; fitness = Open3D's inlier fraction of the source):
- prior T_i_j = inv(T_map_i) @ T_map_j from the current estimate.
- ICP (point-to-point, Open3D) from the prior, twice: coarse correspondence distance
  (max(icp_max_corr_m, expected_m), at most 1 m), then fine; result projected to SE(2).
- If that fails the fitness/RMSE gates and expected_m = expected_drift_per_m * path(i..j)
  exceeds global_if_prior_worse_m (the prior is poor): coarse global alignment with Open3D
  FPFH + RANSAC on clouds lifted into a slab (z +- h copies, so walls get horizontal
  normals; voxel global_voxel_m), then the same ICP.
- Accept iff fitness >= min_fitness, inlier RMSE <= max_rmse_m AND the correction
  inv(prior) @ T_i_j is plausible: translation <= max_correction_m + max_correction_per_m *
  path(i..j), yaw <= max_correction_rad + max_correction_rad_per_m * path(i..j). (No global
  search after an implausible ICP correction: the place is then probably another one.)
- With `refine_max_corr_m` (PoseGraph2D sets it) the accepted closure is re-registered
  (closure_refine.py) and its fitness taken again without the pairs that are two faces of one wall
  (fit_information.facing_share: a revisit from the wall's other side); below min_fitness it is rejected.
Every verified candidate is returned as a `LoopClosure` with `accepted` and a `reason`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Protocol

import numpy as np

from mapg_robot.config.pose_graph import LoopClosureConfig
from mapg_robot.mapping.closure_refine import two_way_refine
from mapg_robot.mapping.fit_information import facing_share, registration_information
from mapg_robot.mapping.odometry_kiss import project_se2
from mapg_robot.mapping.place_recognition import ring_key, sector_coverage
from mapg_robot.mapping.types import LoopClosure

_MAX_OVERLAP_CHECKS = 40  # candidates (nearest first) whose overlap with the query is computed


class KeyframeLike(Protocol):
    id: int
    stamp_ns: int
    T_map_base: np.ndarray
    points_base: np.ndarray
    descriptor: np.ndarray | None


def _yaw(T: np.ndarray) -> float:
    return float(math.atan2(T[1, 0], T[0, 0]))


def _pcd(points: np.ndarray):
    import open3d as o3d

    p = o3d.geometry.PointCloud()
    p.points = o3d.utility.Vector3dVector(np.ascontiguousarray(points, dtype=np.float64))
    return p


class LoopCloser:
    """Finds and verifies loop closures; stateless apart from its config and counters."""

    def __init__(self, config: LoopClosureConfig | None = None):
        self.config = config or LoopClosureConfig()
        self.attempts = 0
        self.global_alignments = 0
        self._places = None  # GlobalCloser (place recognition), made on first use
        # accepted closures re-registered point-to-line both ways (closure_refine.py) when set (pairs within
        # this distance, m); PoseGraph2D sets it (noise.fit_max_corr_m)
        self.refine_max_corr_m: float | None = None
        self.refined = 0
        self.facing_rejected = 0  # closures whose fitness fell below min_fitness without two-faced pairs
        # () -> closure_consistency.OdometryChain of the graph being built (PoseGraph2D sets it): wide-window
        # closures below their score floor are then held until a consistent second one supports them
        self.odometry_chain = None

    def place_stats(self) -> dict:
        """Wide-window closures held below their score floor and accepted later with support (global_closure.py)."""
        p = self._places
        return {"loop_closures_place_held": p.held_count if p is not None else 0,
                "loop_closures_place_supported": p.supported if p is not None else 0}

    def descriptor(self, points_base: np.ndarray) -> np.ndarray:
        c = self.config
        return ring_key(points_base, c.descriptor_rings, c.descriptor_max_range_m)

    # -- candidates --------------------------------------------------------------------------
    def effective_travel(self, path_i: float, path_j: float, last_closure_path: float | None) -> float:
        """Path length whose drift the current estimate of j relative to i may carry (see module doc)."""
        travel = path_j - path_i
        if last_closure_path is not None:
            travel = min(travel, path_j - last_closure_path + self.config.closure_slack_m)
        return max(travel, 0.0)

    def candidates(self, keyframes: Sequence[KeyframeLike], path_m: Sequence[float], j: int | None = None,
                   last_closure_path: float | None = None) -> list[tuple[int, float]]:
        """[(index i, descriptor distance)] for keyframe index j (default: the newest), best first."""
        c = self.config
        j = len(keyframes) - 1 if j is None else j
        n = j - c.exclude_recent_keyframes + 1  # candidates are keyframes[:n]
        if n <= 0:
            return []
        kj = keyframes[j]
        dj = kj.descriptor if kj.descriptor is not None else self.descriptor(kj.points_base)
        path = np.asarray(path_m[:n], dtype=float)
        stamps = np.fromiter((k.stamp_ns for k in keyframes[:n]), dtype=np.int64, count=n)
        xy = np.array([k.T_map_base[:2, 3] for k in keyframes[:n]])
        ok = ((kj.stamp_ns - stamps) * 1e-9 >= c.exclude_recent_s) & (path_m[j] - path >= c.min_travel_m)
        travel = path_m[j] - path
        if last_closure_path is not None:
            travel = np.minimum(travel, path_m[j] - last_closure_path + c.closure_slack_m)
        radius = np.minimum(c.max_search_radius_m, c.search_radius_m + c.search_radius_per_m * np.maximum(travel, 0))
        if not c.use_descriptor_search:
            ok &= np.linalg.norm(xy - kj.T_map_base[:2, 3], axis=1) <= radius
        idx = np.flatnonzero(ok)
        if idx.size == 0:
            return []
        desc = np.array([keyframes[i].descriptor if keyframes[i].descriptor is not None
                         else self.descriptor(keyframes[i].points_base) for i in idx])
        d = np.linalg.norm(desc - dj, axis=1)
        if sector_coverage(kj.points_base) >= c.descriptor_min_coverage:  # an all-round scan: the ring key holds
            keep = d <= c.max_descriptor_distance
            idx, d = idx[keep], d[keep]
            rank = d
        else:  # a 180-degree laser: its ring key changes with heading; what the two scans share decides
            rank = -self._overlap(keyframes, kj, idx, np.maximum(0.3, np.minimum(c.expected_drift_per_m * travel[idx], 2.0)))
        order = np.argsort(rank, kind="stable")[: c.max_candidates]
        return [(int(idx[o]), float(d[o])) for o in order]

    def _overlap(self, keyframes: Sequence[KeyframeLike], kj: KeyframeLike, idx: np.ndarray, tol_m: np.ndarray) -> np.ndarray:
        """(len(idx),) share of each candidate's points within tol_m of j's points, both placed by the
        current estimate: how much of the same surfaces the two scans see if the estimate is right
        (the nearest `_MAX_OVERLAP_CHECKS` candidates by position are checked, the rest count 0)."""
        from scipy.spatial import cKDTree

        xy_j = kj.points_base[:, :2] @ kj.T_map_base[:2, :2].T + kj.T_map_base[:2, 3]
        out = np.zeros(len(idx))
        if len(xy_j) == 0:
            return out
        dist = np.array([np.linalg.norm(keyframes[i].T_map_base[:2, 3] - kj.T_map_base[:2, 3]) for i in idx])
        near = np.argsort(dist, kind="stable")[:_MAX_OVERLAP_CHECKS]
        parts = [keyframes[idx[n]].points_base[:, :2] @ keyframes[idx[n]].T_map_base[:2, :2].T + keyframes[idx[n]].T_map_base[:2, 3]
                 for n in near]
        if not parts:
            return out
        d, _ = cKDTree(xy_j).query(np.concatenate(parts))
        owner = np.repeat(np.arange(len(near)), [len(p) for p in parts])
        hit = d <= tol_m[near][owner]
        counts = np.bincount(owner, minlength=len(near))
        out[near] = np.bincount(owner, weights=hit, minlength=len(near)) / np.maximum(counts, 1)
        return out

    # -- verification ------------------------------------------------------------------------
    def target_points(self, keyframes: Sequence[KeyframeLike], i: int, span: tuple[int, int] | None = None) -> np.ndarray:
        """Keyframe i's points plus its neighbours' (by index; `span` = (first, last) instead of
        `target_neighbours` each side), in i's frame (current estimates)."""
        Ti_inv = np.linalg.inv(keyframes[i].T_map_base)
        parts = []
        n = self.config.target_neighbours
        lo, hi = span if span is not None else (max(0, i - n), min(len(keyframes) - 1, i + n))
        for k in range(lo, hi + 1):
            T = Ti_inv @ keyframes[k].T_map_base
            p = keyframes[k].points_base
            parts.append(p @ T[:3, :3].T + T[:3, 3])
        return np.concatenate(parts) if parts else np.zeros((0, 3))

    def verify(self, source_j: np.ndarray, target_i: np.ndarray, T_i_j_prior: np.ndarray, travel_m: float,
               ids: tuple[int, int] = (0, 0), allow_global: bool = True) -> LoopClosure:
        """Register j's points onto i's; the gates of the module doc decide `accepted`."""
        c = self.config
        self.attempts += 1
        i_id, j_id = ids
        if len(source_j) < c.min_points or len(target_i) < c.min_points:
            return LoopClosure(i_id, j_id, T_i_j_prior, 0.0, float("inf"), False, "too few points")
        src, tgt = _pcd(source_j).voxel_down_sample(c.voxel_m), _pcd(target_i).voxel_down_sample(c.voxel_m)
        expected = c.expected_drift_per_m * travel_m
        prior = np.asarray(T_i_j_prior, dtype=float)
        lc = self._icp_and_gate(src, tgt, prior, prior, max(c.icp_max_corr_m, min(expected, 1.0)), travel_m, ids, "icp")
        if not (lc.accepted or not allow_global or expected <= c.global_if_prior_worse_m or lc.reason.endswith("travel")):
            g = self._global(source_j, target_i)
            if g is None:
                return LoopClosure(i_id, j_id, lc.T_i_j, lc.fitness, lc.rmse, False, lc.reason + "; fpfh+ransac found nothing")
            lc = self._icp_and_gate(src, tgt, g, prior, c.icp_max_corr_m, travel_m, ids, "fpfh+ransac+icp")
        return self._with_fit(lc, src, tgt)

    def verify_from(self, source_j: np.ndarray, target_i: np.ndarray, init: np.ndarray, prior: np.ndarray,
                    travel_m: float, ids: tuple[int, int], method: str) -> LoopClosure:
        """ICP from `init` (e.g. a correlative match) with the module doc's gates against `prior`."""
        c = self.config
        self.attempts += 1
        if len(source_j) < c.min_points or len(target_i) < c.min_points:
            return LoopClosure(*ids, np.asarray(init, dtype=float), 0.0, float("inf"), False, "too few points")
        src, tgt = _pcd(source_j).voxel_down_sample(c.voxel_m), _pcd(target_i).voxel_down_sample(c.voxel_m)
        lc = self._icp_and_gate(src, tgt, np.asarray(init, dtype=float), np.asarray(prior, dtype=float),
                                c.icp_max_corr_m, travel_m, ids, method)
        return self._with_fit(lc, src, tgt)

    def _with_fit(self, lc: LoopClosure, src, tgt) -> LoopClosure:
        """An accepted closure gets its fit's covariance (a corridor does not pin it down along itself);
        with `refine_max_corr_m` set it is first re-registered point-to-line both ways (closure_refine.py)."""
        if lc.accepted:
            c = self.config
            extra = None
            if self.refine_max_corr_m is not None:
                refined = two_way_refine(np.asarray(src.points), np.asarray(tgt.points), lc.T_i_j, self.refine_max_corr_m)
                if refined is not None:
                    lc.T_i_j, extra = refined
                    self.refined += 1
                facing = facing_share(np.asarray(src.points), np.asarray(tgt.points), lc.T_i_j, c.icp_fine_corr_m)
                if facing < c.min_fitness:  # ICP's fitness counted two faces of one wall as inliers
                    lc.accepted = False
                    lc.reason = f"{lc.reason}; facing fitness {facing:.2f} < {c.min_fitness:.2f}"
                    self.facing_rejected += 1
                    return lc
            info = registration_information(np.asarray(src.points), np.asarray(tgt.points), lc.T_i_j,
                                            max_corr_m=c.icp_fine_corr_m, decorrelation_m=c.fit_decorrelation_m)
            lc.cov = info.cov if info is not None else None
            if extra is not None:
                lc.cov = extra if lc.cov is None else lc.cov + extra
        return lc

    def _icp_and_gate(self, src, tgt, init: np.ndarray, prior: np.ndarray, coarse_m: float, travel_m: float,
                      ids: tuple[int, int], method: str) -> LoopClosure:
        import open3d as o3d

        c = self.config
        reg = o3d.pipelines.registration
        crit = reg.ICPConvergenceCriteria(max_iteration=30)
        est = reg.TransformationEstimationPointToPoint()
        r1 = reg.registration_icp(src, tgt, coarse_m, init, est, crit)
        r2 = reg.registration_icp(src, tgt, c.icp_fine_corr_m, project_se2(np.asarray(r1.transformation), 0.0), est, crit)
        T = project_se2(np.asarray(r2.transformation), 0.0)
        fitness = float(r2.fitness)
        rmse = float(r2.inlier_rmse) if r2.fitness > 0 else float("inf")
        corr = np.linalg.inv(prior) @ T
        dt, dyaw = float(np.linalg.norm(corr[:2, 3])), abs(_yaw(corr))
        max_t = c.max_correction_m + c.max_correction_per_m * travel_m
        max_r = c.max_correction_rad + c.max_correction_rad_per_m * travel_m
        i_id, j_id = ids
        if fitness < c.min_fitness:
            return LoopClosure(i_id, j_id, T, fitness, rmse, False, f"{method}: fitness {fitness:.2f} < {c.min_fitness:.2f}")
        if rmse > c.max_rmse_m:
            return LoopClosure(i_id, j_id, T, fitness, rmse, False, f"{method}: rmse {rmse:.3f} m > {c.max_rmse_m:.3f} m")
        if dt > max_t or dyaw > max_r:
            return LoopClosure(i_id, j_id, T, fitness, rmse, False,
                               f"{method}: correction {dt:.2f} m / {math.degrees(dyaw):.1f} deg exceeds "
                               f"{max_t:.2f} m / {math.degrees(max_r):.1f} deg for {travel_m:.1f} m of travel")
        return LoopClosure(i_id, j_id, T, fitness, rmse, True, f"{method}: correction {dt:.3f} m / {math.degrees(dyaw):.2f} deg")

    def _global(self, src_xyz: np.ndarray, tgt_xyz: np.ndarray) -> np.ndarray | None:
        """FPFH + RANSAC on slab-lifted clouds; T_target_source (4x4) or None."""
        import open3d as o3d

        c = self.config
        reg = o3d.pipelines.registration
        self.global_alignments += 1
        o3d.utility.random.seed(0)
        h = c.slab_half_height_m

        def prep(xyz: np.ndarray):
            xyz = np.asarray(_pcd(xyz).voxel_down_sample(c.global_voxel_m).points)
            if h > 0 and np.ptp(xyz[:, 2]) < h:
                xyz = np.concatenate([xyz, xyz + [0, 0, h], xyz - [0, 0, h]])
            p = _pcd(xyz)
            p.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=3 * c.global_voxel_m, max_nn=30))
            f = reg.compute_fpfh_feature(p, o3d.geometry.KDTreeSearchParamHybrid(radius=c.fpfh_radius_m, max_nn=60))
            return p, f

        ps, fs = prep(src_xyz)
        pt, ft = prep(tgt_xyz)
        dist = 1.5 * c.global_voxel_m
        with o3d.utility.VerbosityContextManager(o3d.utility.VerbosityLevel.Error):  # "too few correspondences"
            res = reg.registration_ransac_based_on_feature_matching(
                ps, pt, fs, ft, True, dist, reg.TransformationEstimationPointToPoint(False), 3,
                [reg.CorrespondenceCheckerBasedOnEdgeLength(0.9), reg.CorrespondenceCheckerBasedOnDistance(dist)],
                reg.RANSACConvergenceCriteria(c.ransac_max_iterations, c.ransac_confidence))
        if res.fitness <= 0:
            return None
        return project_se2(np.asarray(res.transformation), 0.0)

    # -- one keyframe ------------------------------------------------------------------------
    def detect(self, keyframes: Sequence[KeyframeLike], path_m: Sequence[float],
               last_closure_path: float | None = None) -> list[LoopClosure]:
        """Verify the best candidates for the newest keyframe; accepted and rejected ones.

        `last_closure_path`: path length at the newest keyframe of the last accepted closure
        (None = never), which bounds the drift the estimate can carry.
        """
        if not self.config.enabled or len(keyframes) < 2:
            return []
        j = len(keyframes) - 1
        out: list[LoopClosure] = []
        globals_left = self.config.max_global_per_keyframe
        for i, _ in self.candidates(keyframes, path_m, j, last_closure_path):
            prior = np.linalg.inv(keyframes[i].T_map_base) @ keyframes[j].T_map_base
            before = self.global_alignments
            travel = self.effective_travel(path_m[i], path_m[j], last_closure_path)
            lc = self.verify(keyframes[j].points_base, self.target_points(keyframes, i), prior, travel,
                             (keyframes[i].id, keyframes[j].id), allow_global=globals_left > 0)
            globals_left -= self.global_alignments - before
            out.append(lc)
            if lc.accepted:
                break
        if self.config.place_recognition:  # place recognition over the whole map (global_closure.py)
            if self._places is None:
                from mapg_robot.mapping.global_closure import GlobalCloser

                self._places = GlobalCloser(self.config)
            if not any(lc.accepted for lc in out) and j % self.config.place_every_n_keyframes == 0:
                out += self._places.propose(self, keyframes, path_m, last_closure_path,
                                             [lc.i for lc in out if lc.reason != "too few points"])
        return out
