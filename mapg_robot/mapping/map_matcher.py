"""Where is a probe cloud in a saved map? Global 2D search + ICP + free-space checks. Pure: no I/O.

`MapMatcher(saved_keyframes).match(probe_base)` registers a probe (base_link points, e.g. a
few stitched scans) against the saved keyframes' scans, with no prior on the pose:

1. Coarse global search, `method="correlative"` (default; planar robots): the saved points
   (xy in `map`; 3D clouds: the z band `z_band_m` of base_link) are rasterised at
   `coarse_resolution_m` into a likelihood field exp(-d^2 / 2 sigma^2), d = distance to the
   nearest saved point, sigma = `field_sigma_m`. For every yaw in `yaw_step_deg` steps the
   probe is rasterised and cross-correlated with the field by FFT, which scores every base
   position at once (the mean likelihood of the probe's points, 0..1). Positions must lie
   within `search_radius_m` of a saved keyframe (or of the initial guess; then the yaw within
   `guess_yaw_deg` of it too) and `min_clearance_m` away from saved points. The
   `max_candidates` best peaks at distinct places (non-maximum suppression) go on.
   `method="fpfh"`: every saved keyframe (near the guess, if any) is a candidate, aligned by
   FPFH + RANSAC on slab-lifted clouds (LoopCloser's global registration). Measured on the
   default log: as accurate, ~10x slower (one RANSAC per keyframe).
2. Each candidate is refined by ICP (LoopCloser.verify: point-to-point, coarse then fine,
   projected to SE(2)) against the saved points around it and gated on fitness (inlier
   fraction of the probe) >= `min_fitness` and inlier RMSE <= the loop closer's max_rmse_m.
3. Free-space consistency against the saved occupancy grid (ray-cast from the saved scans):
   at most `max_in_free` of the probe's points may land in clear saved free space (>=
   `free_margin_m` from an occupied cell), and at most `max_see_through` of the newest scan's
   beams may pass a saved occupied cell and go on more than `see_through_margin_m` (at a wrong
   place a scan sees through walls; this also catches points landing outside the saved map).
   Fitness alone cannot tell a partly unmapped view of the right place (fitness ~0.55) from a
   similar room elsewhere (~0.6); these two fractions can (right: <= 0.01 / <= 0.09 on the
   default log, wrong: >= 0.11 / mostly >= 0.15).
4. Unambiguous only: the best passing candidate must beat every consistent candidate at a
   different place (refined poses `distinct_m` apart or `distinct_deg` turned) by
   `min_margin` in fitness; otherwise the attempt is rejected as ambiguous.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np

from mapg_robot.config.pose_graph import LoopClosureConfig
from mapg_robot.errors import MapgError
from mapg_robot.mapping.loop_closure import KeyframeLike, LoopCloser
from mapg_robot.mapping.occupancy import GridView
from mapg_robot.mapping.odometry_kiss import project_se2


class RelocalizationError(MapgError):
    """The new session could not be placed in the saved map unambiguously."""


@dataclass
class RelocalizeConfig:
    """Knobs of the search (see the module doc); lengths in m, angles in degrees."""

    method: Literal["correlative", "fpfh"] = "correlative"
    max_attempts: int = 5
    probe_every_m: float = 0.5
    probe_every_deg: float = 30.0
    probe_span_m: float = 3.0
    max_range_m: float = 10.0
    z_band_m: tuple[float, float] = (0.1, 2.0)
    coarse_resolution_m: float = 0.2
    field_sigma_m: float = 0.2
    yaw_step_deg: float = 2.0
    search_radius_m: float = 2.0
    min_clearance_m: float = 0.15
    guess_yaw_deg: float = 30.0
    max_candidates: int = 8
    distinct_m: float = 1.0
    distinct_deg: float = 30.0
    min_fitness: float = 0.5
    free_margin_m: float = 0.15
    max_in_free: float = 0.06
    see_through_margin_m: float = 0.3
    max_see_through: float = 0.15
    min_margin: float = 0.1
    prior_sigma_xy: float = 0.05
    prior_sigma_yaw: float = 0.02


@dataclass
class Candidate:
    """One hypothesis: T_map_base (4x4) after ICP, its coarse score and the ICP gates."""

    T_map_base: np.ndarray
    coarse_score: float
    fitness: float
    rmse: float
    passed: bool
    reason: str
    in_free: float = 0.0  # fraction of the probe's points in the saved map's clear free space
    see_through: float = 0.0  # fraction of the newest scan's beams through saved walls
    consistent: bool = True  # both below their limits: a place the robot could be


@dataclass
class Attempt:
    """One probe: its stamp, the candidates (best first) and the verdict."""

    stamp_ns: int
    probe_points: int
    candidates: list[Candidate]
    accepted: bool
    reason: str

    @property
    def best(self) -> Candidate | None:
        return self.candidates[0] if self.candidates else None


def _distinct(A: np.ndarray, B: np.ndarray, dist_m: float, ang_deg: float) -> bool:
    d = np.linalg.inv(A) @ B
    turned = abs(math.degrees(math.atan2(d[1, 0], d[0, 0])))
    return bool(np.linalg.norm(A[:2, 3] - B[:2, 3]) > dist_m or turned > ang_deg)


def _xy_of(points: np.ndarray, z_band: tuple[float, float]) -> np.ndarray:
    """(N, 2) xy of a base_link cloud: all of a planar scan, the z band of a 3D cloud."""
    p = np.asarray(points, dtype=float).reshape(-1, 3)
    p = p[np.isfinite(p).all(axis=1)]
    if len(p) and np.ptp(p[:, 2]) > 0.2:
        p = p[(p[:, 2] >= z_band[0]) & (p[:, 2] <= z_band[1])]
    return p[:, :2]


class MapMatcher:
    """Registers probe clouds (base_link) against saved keyframes; see the module doc."""

    def __init__(self, keyframes: Sequence[KeyframeLike], config: RelocalizeConfig | None = None,
                 loop_closure: LoopClosureConfig | None = None, grid: GridView | None = None):
        if not keyframes:
            raise RelocalizationError("the saved map has no keyframes to relocalise against")
        self.cfg = config or RelocalizeConfig()
        self.keyframes = list(keyframes)
        self.closer = LoopCloser(loop_closure or LoopClosureConfig())
        parts = [kf.points_base @ kf.T_map_base[:3, :3].T + kf.T_map_base[:3, 3] for kf in self.keyframes]
        self.points_map = np.concatenate(parts) if parts else np.zeros((0, 3))  # (N, 3) for ICP
        planar = [_xy_of(kf.points_base, self.cfg.z_band_m) for kf in self.keyframes]
        self.xy_map = np.concatenate([xy @ kf.T_map_base[:2, :2].T + kf.T_map_base[:2, 3]
                                      for xy, kf in zip(planar, self.keyframes)])  # (M, 2) for the field
        if len(self.xy_map) == 0:
            raise RelocalizationError("the saved map's keyframes hold no scan points to relocalise against")
        self.kf_xy = np.array([kf.T_map_base[:2, 3] for kf in self.keyframes])
        self._field = None
        self.grid = grid
        self._free = None
        self._occ = None

    # -- coarse: correlative ---------------------------------------------------------------------
    def _likelihood(self):
        """(field (H, W), origin_xy, clearance-ok mask) of the saved points, built once."""
        if self._field is None:
            from scipy import ndimage

            c = self.cfg
            r = c.coarse_resolution_m
            lo = np.minimum(self.xy_map.min(0), self.kf_xy.min(0)) - c.search_radius_m - 1.0
            hi = np.maximum(self.xy_map.max(0), self.kf_xy.max(0)) + c.search_radius_m + 1.0
            shape = tuple(np.ceil((hi - lo) / r).astype(int) + 1)
            occ = np.zeros(shape, dtype=bool)
            ij = np.floor((self.xy_map - lo) / r).astype(int)
            occ[ij[:, 0], ij[:, 1]] = True
            d = ndimage.distance_transform_edt(~occ) * r
            L = np.exp(-0.5 * (d / c.field_sigma_m) ** 2).astype(np.float32)
            self._field = (L, lo, d >= c.min_clearance_m)
        return self._field

    def _clear_free(self):
        """(H, W) bool: saved FREE cells (rays of the saved scans crossed them) at least
        free_margin_m from an occupied cell, and the grid's view; built once."""
        if self._free is None:
            from scipy import ndimage

            view = self.grid
            if view is None:
                from mapg_robot.mapping.occupancy import OccupancyGridMap

                occ = OccupancyGridMap()
                for kf in self.keyframes:
                    p = np.asarray(kf.points_base, dtype=float).reshape(-1, 3)
                    if len(p) == 0:
                        continue
                    occ.add_keyframe(kf.id, kf.T_map_base, p[:, :2] if np.ptp(p[:, 2]) <= 0.2 else p)
                view = occ.view()
            d = ndimage.distance_transform_edt(view.grid != 100) * view.resolution
            self._free = ((view.grid == 0) & (d >= self.cfg.free_margin_m), view)
        return self._free

    def in_free_space(self, T_map_base: np.ndarray, probe_xy: np.ndarray) -> float:
        """Fraction of the probe's points (N, 2, base_link) that land in clear saved free space,
        where the saved scans saw through: near 0 at the right place, large at a wrong one."""
        free, view = self._clear_free()
        if len(probe_xy) == 0:
            return 0.0
        rows, cols = view.cells_of(probe_xy @ T_map_base[:2, :2].T + T_map_base[:2, 3])
        inside = (rows >= 0) & (cols >= 0) & (rows < free.shape[0]) & (cols < free.shape[1])
        return float(free[rows[inside], cols[inside]].sum() / len(probe_xy))

    def see_through(self, T_map_base: np.ndarray, scan_xy: np.ndarray) -> float:
        """Fraction of a scan's beams (base_link origin -> each point (N, 2)) that pass a saved
        occupied cell and go on more than see_through_margin_m beyond the last one: at a wrong
        place a scan sees through saved walls (also where its points land in unknown space)."""
        c = self.cfg
        _, view = self._clear_free()
        occ = self._occupied()
        d = np.hypot(scan_xy[:, 0], scan_xy[:, 1])
        keep = (d > c.see_through_margin_m) & (d <= c.max_range_m)
        if not keep.any():
            return 0.0
        d = d[keep]
        u = (scan_xy[keep] / d[:, None]) @ T_map_base[:2, :2].T  # beam directions in map
        s = np.arange(0.0, float(d.max()), 0.5 * view.resolution)
        rows, cols = view.cells_of((T_map_base[:2, 3] + u[:, None, :] * s[None, :, None]).reshape(-1, 2))
        inside = (rows >= 0) & (cols >= 0) & (rows < occ.shape[0]) & (cols < occ.shape[1])
        hit = np.zeros(len(rows), dtype=bool)
        hit[inside] = occ[rows[inside], cols[inside]]
        hit = hit.reshape(len(d), len(s)) & (s[None, :] < d[:, None])
        last = np.where(hit.any(axis=1), s[np.argmax(np.where(hit, s[None, :], -1.0), axis=1)], np.inf)
        return float((last < d - c.see_through_margin_m).mean())

    def _occupied(self) -> np.ndarray:
        if self._occ is None:
            from scipy import ndimage

            _, view = self._clear_free()
            self._occ = ndimage.binary_dilation(view.grid == 100, np.ones((3, 3), dtype=bool))
        return self._occ

    def coarse(self, probe_xy: np.ndarray, guess: np.ndarray | None = None) -> list[tuple[np.ndarray, float]]:
        """[(T_map_base 4x4, score)] of the best distinct peaks of the correlative search."""
        from scipy import fft, ndimage

        c = self.cfg
        L, lo, clear = self._likelihood()
        r = c.coarse_resolution_m
        probe_xy = probe_xy[np.hypot(probe_xy[:, 0], probe_xy[:, 1]) <= c.max_range_m]
        if len(probe_xy) == 0:
            return []
        Rc = int(math.ceil(float(np.hypot(probe_xy[:, 0], probe_xy[:, 1]).max()) / r)) + 1
        R = Rc * r  # probe cell u = floor((q + R) / r) meets map cell u + s - Rc: base at lo + s * r
        H, W = L.shape
        shape = (fft.next_fast_len(H + 2 * Rc + 1), fft.next_fast_len(W + 2 * Rc + 1))
        Lpad = np.zeros(shape, dtype=np.float32)
        Lpad[Rc:Rc + H, Rc:Rc + W] = L
        FL = fft.rfft2(Lpad)
        # allowed base positions: near a saved keyframe (or the guess), clear of saved points
        seeds = np.zeros((H, W), dtype=bool)
        centers = self.kf_xy if guess is None else guess[None, :2, 3]
        ij = np.floor((centers - lo) / r).astype(int)
        seeds[np.clip(ij[:, 0], 0, H - 1), np.clip(ij[:, 1], 0, W - 1)] = True
        allowed = (ndimage.distance_transform_edt(~seeds) * r <= c.search_radius_m) & clear
        yaws = np.deg2rad(np.arange(0.0, 360.0, c.yaw_step_deg))
        if guess is not None:
            g = math.atan2(guess[1, 0], guess[0, 0])
            yaws = yaws[np.abs((yaws - g + np.pi) % (2 * np.pi) - np.pi) <= math.radians(c.guess_yaw_deg)]
        vol = np.full((len(yaws), H, W), -np.inf, dtype=np.float32)
        n = len(probe_xy)
        for start in range(0, len(yaws), 32):
            chunk = yaws[start:start + 32]
            P = np.zeros((len(chunk), *shape), dtype=np.float32)
            for k, th in enumerate(chunk):
                cs, sn = math.cos(th), math.sin(th)
                q = probe_xy @ np.array([[cs, sn], [-sn, cs]])
                u = np.floor((q + R) / r).astype(int)
                np.add.at(P[k], (u[:, 0], u[:, 1]), 1.0)
            C = fft.irfft2(np.conj(fft.rfft2(P)) * FL, s=shape)[:, :H, :W] / n
            vol[start:start + len(chunk)] = np.where(allowed, C, -np.inf)
        out: list[tuple[np.ndarray, float]] = []
        dy = max(1, int(round(c.distinct_deg / c.yaw_step_deg)))
        dc = int(math.ceil(c.distinct_m / r))
        for _ in range(c.max_candidates):
            k, i, j = np.unravel_index(int(np.argmax(vol)), vol.shape)
            s = float(vol[k, i, j])
            if not math.isfinite(s):
                break
            x, y = lo + np.array([i, j]) * r
            T = np.eye(4)
            cs, sn = math.cos(yaws[k]), math.sin(yaws[k])
            T[:2, :2] = [[cs, -sn], [sn, cs]]
            T[0, 3], T[1, 3] = x, y
            out.append((T, s))
            ks = np.arange(k - dy, k + dy + 1)
            ks = ks % len(yaws) if guess is None else ks[(ks >= 0) & (ks < len(yaws))]  # a guess cuts the circle
            ii, jj = np.ogrid[max(0, i - dc):i + dc + 1, max(0, j - dc):j + dc + 1]
            disk = (ii - i) ** 2 + (jj - j) ** 2 <= dc * dc
            for kk in np.unique(ks):
                sub = vol[kk, max(0, i - dc):i + dc + 1, max(0, j - dc):j + dc + 1]
                sub[disk[:sub.shape[0], :sub.shape[1]]] = -np.inf
        return out

    # -- refinement ------------------------------------------------------------------------------
    def refine(self, probe: np.ndarray, T_map_base: np.ndarray, coarse_score: float) -> Candidate:
        """ICP of the probe against the saved points around T_map_base, with the fitness/RMSE gates."""
        c = self.cfg
        near = np.linalg.norm(self.points_map[:, :2] - T_map_base[:2, 3], axis=1) <= c.max_range_m + 1.0
        lc = self.closer.verify(probe, self.points_map[near], T_map_base, self._travel_for_coarse(), allow_global=False)
        return self._candidate(lc, coarse_score)

    def _travel_for_coarse(self) -> float:
        """The path length whose loop-closure correction gate (max_correction_m + max_correction_per_m
        * travel) lets ICP move a coarse peak by up to distinct_m: a partly unmapped probe can peak
        that far off along a corridor. Beyond that it is another candidate's place."""
        lc = self.closer.config
        if lc.max_correction_per_m <= 0:
            return 0.0
        return max(0.0, (self.cfg.distinct_m - lc.max_correction_m) / lc.max_correction_per_m)

    def _candidate(self, lc, coarse_score: float, T_map_target: np.ndarray | None = None) -> Candidate:
        """A Candidate from a LoopCloser result (ICP gates, plus min_fitness); free space not yet checked."""
        T = project_se2(lc.T_i_j if T_map_target is None else T_map_target @ lc.T_i_j)
        passed, reason = lc.accepted, lc.reason
        if passed and lc.fitness < self.cfg.min_fitness:
            passed, reason = False, f"fitness {lc.fitness:.2f} < {self.cfg.min_fitness:.2f}"
        return Candidate(T, coarse_score, float(lc.fitness), float(lc.rmse), passed, reason)

    def _check_free_space(self, k: Candidate, probe_xy: np.ndarray, scan_xy: np.ndarray) -> None:
        c = self.cfg
        k.in_free, k.see_through = self.in_free_space(k.T_map_base, probe_xy), self.see_through(k.T_map_base, scan_xy)
        k.consistent = k.in_free <= c.max_in_free and k.see_through <= c.max_see_through
        if k.passed and k.in_free > c.max_in_free:
            k.passed, k.reason = False, f"{100 * k.in_free:.0f} % of the probe lies in the saved map's free space"
        elif k.passed and k.see_through > c.max_see_through:
            k.passed, k.reason = False, f"{100 * k.see_through:.0f} % of the beams pass through saved walls"

    def fpfh_candidates(self, probe: np.ndarray, guess: np.ndarray | None = None) -> list[Candidate]:
        """FPFH + RANSAC + ICP of the probe against every saved keyframe (near the guess, if any)."""
        out = []
        for i, kf in enumerate(self.keyframes):
            if guess is not None and np.linalg.norm(kf.T_map_base[:2, 3] - guess[:2, 3]) > self.cfg.search_radius_m:
                continue
            lc = self.closer.verify(probe, self.closer.target_points(self.keyframes, i), np.eye(4), 1e4, (i, 0),
                                    allow_global=True)
            out.append(self._candidate(lc, 0.0, kf.T_map_base))
        return out

    # -- one probe -------------------------------------------------------------------------------
    def match(self, probe: np.ndarray, stamp_ns: int = 0, guess: np.ndarray | None = None,
              scan: np.ndarray | None = None) -> Attempt:
        """Register one probe cloud (N, 3) in base_link; `guess` is an optional T_map_base; `scan` the
        newest single scan of the probe (its beams start at the base; default: the probe itself)."""
        c = self.cfg
        probe_xy = _xy_of(probe, c.z_band_m)
        if c.method == "fpfh":
            cands = self.fpfh_candidates(probe, guess)
        else:
            cands = [self.refine(probe, T, s) for T, s in self.coarse(probe_xy, guess)]
        scan_xy = probe_xy if scan is None else _xy_of(scan, c.z_band_m)
        for k in cands:
            self._check_free_space(k, probe_xy, scan_xy)
        cands.sort(key=lambda k: (not k.passed, -k.fitness))
        if not cands:
            return Attempt(stamp_ns, len(probe), [], False, "no candidate place")
        best = cands[0]
        if not best.passed:
            return Attempt(stamp_ns, len(probe), cands, False, f"best candidate rejected ({best.reason})")
        rivals = [k for k in cands[1:] if k.consistent  # a rival that sees through saved walls is no place
                  and _distinct(best.T_map_base, k.T_map_base, c.distinct_m, c.distinct_deg)]
        rival = max(rivals, key=lambda k: k.fitness) if rivals else None
        if rival is not None and best.fitness - rival.fitness < c.min_margin:
            return Attempt(stamp_ns, len(probe), cands, False,
                           f"ambiguous: fitness {best.fitness:.2f} vs {rival.fitness:.2f} at another place "
                           f"{np.linalg.norm(best.T_map_base[:2, 3] - rival.T_map_base[:2, 3]):.1f} m away")
        return Attempt(stamp_ns, len(probe), cands, True,
                       f"fitness {best.fitness:.2f}, rmse {best.rmse:.3f} m"
                       + (f", next place {rival.fitness:.2f}" if rival is not None else ""))
