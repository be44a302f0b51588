"""Keyframe pose graph in SE(2) with GTSAM iSAM2: odometry steps in, optimised keyframes out.

    graph = PoseGraph2D(PoseGraphConfig(), LoopCloser(cfg.loop_closure))
    for step in front_end.steps_from_log(log):
        kf = graph.add_step(step)          # a Keyframe when one was created, else None
        T_map_base = graph.T_map_odom @ step.T_odom_base   # the current map pose
    graph.keyframes                        # id, stamp, T_map_base (optimised), T_odom_base, points_base
    graph.loop_closures                    # every verified candidate (accepted and rejected)
    graph.save("maps/x/pose_graph.npz"); PoseGraph2D.load(path, config, closer)   # resume

SE(2) (gtsam.Pose2): the bases we map are planar and every front end projects to SE(2); the
keyframe poses are returned as 4x4 (z = 0, roll = pitch = 0).

Factors between consecutive keyframes i -> j (d = distance, a = |yaw| between them):
- front end: inv(T_odom_base_i) @ T_odom_base_j, sigma_xy = sqrt(f0^2 + (f1 d)^2 + s^2) where
  s = the largest per-step sigma in the interval (KISS-ICP's error is non-cumulative: frame
  to local map) and fallback steps (ok=False) add their wheel-sized variance; yaw alike; plus the
  covariance of the two keyframes' fit. With `noise.frontend_refine` the measurement is the two
  keyframe clouds registered directly, point-to-line on their xy projection, starting from the
  front end's motion (fit_information.refine_registration): on a 16-ring lidar KISS-ICP's
  point-to-point steps are ~1 cm off per keyframe, the direct registration ~2 mm. Its sigma is
  then the floor and per-metre terms plus its fit: s (the chain's per-step error) is not in it.
- wheel odometry: the same from T_odom_base_wheel, sigma_xy = w0 + w1 d,
  sigma_yaw = y0 + y1 d + y2 a (proportional to the distance travelled), or the calibration's own
  yaw sigma over the interval when larger (OdometryStep.wheel_cal_yaw_sigma; wheel_noise.py says why),
  and then sigma_xy at least d x that sigma (at most d): a turn the wheels are unsure of (across a
  recording gap) rotates the travel that follows it.
- loop closure: the verified T_i_j with a Huber kernel (gtsam.noiseModel.mEstimator.Huber),
  so one wrong closure is down-weighted linearly instead of quadratically; re-registered
  point-to-line both ways, their disagreement in its covariance (closure_refine.py).
  A wide-window closure below its score floor waits (global_closure.py) for a second one that agrees
  with it across the odometry between them (closure_consistency.py, on `odometry_chain()`); GNC over
  the whole graph (closure_gnc.py) takes out what the graph disagrees with.
Keyframe 0 gets a tight prior at its front-end pose: map = odom until the first closure.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import gtsam
import numpy as np

from mapg_robot.config.pose_graph import PoseGraphConfig
from mapg_robot.errors import MapgError
from mapg_robot.mapping.fit_information import refine_registration, registration_information
from mapg_robot.mapping.loop_closure import LoopCloser
from mapg_robot.mapping.odometry_kiss import project_se2
from mapg_robot.mapping.types import LoopClosure, OdometryStep
from mapg_robot.mapping.wheel_noise import WheelNoiseEstimate


@dataclass
class Keyframe:
    id: int
    stamp_ns: int
    T_map_base: np.ndarray  # optimised (4x4)
    T_odom_base: np.ndarray  # front end (4x4)
    points_base: np.ndarray  # (N, 3) deskewed, downsampled
    T_odom_base_wheel: np.ndarray | None = None  # /odom as published (map -> odom is computed against it)
    descriptor: np.ndarray | None = None
    T_odom_base_wheel_cal: np.ndarray | None = None  # calibrated wheels for the wheel factors (None = the above)


@dataclass
class Factor:
    """A between-factor as stored: kind 'frontend' | 'wheel' | 'loop' | 'prior'."""

    kind: str
    i: int
    j: int
    xy_yaw: np.ndarray  # (3,)
    sigmas: np.ndarray  # (3,) the diagonal model, or sqrt(diag(cov)) when `cov` is given
    robust: bool = False
    cov: np.ndarray | None = None  # (3, 3) full covariance in j's frame (from the registration fit)


@dataclass
class _Interval:
    max_sigma: np.ndarray = field(default_factory=lambda: np.zeros(4))
    fallback_var: np.ndarray = field(default_factory=lambda: np.zeros(4))
    wheel_cal_yaw_sigma: float = 0.0  # the steps' calibration yaw sigmas, summed (one model error: correlated)


def se2_of(T: np.ndarray) -> np.ndarray:
    return np.array([T[0, 3], T[1, 3], math.atan2(T[1, 0], T[0, 0])])


def matrix_of(x: float, y: float, yaw: float) -> np.ndarray:
    T = np.eye(4)
    c, s = math.cos(yaw), math.sin(yaw)
    T[:2, :2] = [[c, -s], [s, c]]
    T[0, 3], T[1, 3] = x, y
    return T


class PoseGraph2D:
    def __init__(self, config: PoseGraphConfig | None = None, loop_closer: LoopCloser | None = None):
        self.config = config or PoseGraphConfig()
        self.loop_closer = loop_closer
        if loop_closer is not None:
            # every accepted closure re-registered point-to-line both ways (closure_refine.py), whatever the front
            # end: on the 2D apartment logs point-to-point ICP left closures 1-6 cm off (ATE 0.91 / 0.91 / 1.01 /
            # 0.89 cm, seeds 7 / 1 / 2 / 3; refined 0.67 / 0.90 / 0.90 / 0.87 cm)
            loop_closer.refine_max_corr_m = self.config.noise.fit_max_corr_m
            loop_closer.odometry_chain = self.odometry_chain  # held wide-window closures (closure_consistency.py)
        self.keyframes: list[Keyframe] = []
        self.factors: list[Factor] = []
        self.loop_closures: list[LoopClosure] = []
        self.path_m: list[float] = []  # path length (front end) at each keyframe
        self._factorization = "CHOLESKY"  # iSAM2's; QR once Cholesky found the graph indeterminate
        self._isam = self._new_isam()
        self.recoveries = 0  # iSAM2 updates that failed and were solved in batch instead
        self.gnc_rejected = 0  # accepted closures GNC found inconsistent with the graph and took out
        self.wheel_cal_widened = 0  # wheel factors whose yaw sigma the calibration's own covariance set
        self.wheel_noise = WheelNoiseEstimate(self.config.noise.wheel_noise_window)
        self._interval = _Interval()
        self._last_step: OdometryStep | None = None
        self._path_now = 0.0
        self._session: tuple[np.ndarray, np.ndarray] | None = None  # (T_map_odom, sigmas) of a new session
        self._last_closure_path: float | None = None  # path length at the newest keyframe of the last closure

    # -- public state ------------------------------------------------------------------------
    @property
    def T_map_odom(self) -> np.ndarray:
        """The current map <- odom (front end) correction, from the newest keyframe."""
        if not self.keyframes:
            return np.eye(4)
        k = self.keyframes[-1]
        return k.T_map_base @ np.linalg.inv(k.T_odom_base)

    def stats(self) -> dict:
        """What the back end did beyond adding factors (for summary.json)."""
        return {"loop_closures_gnc_rejected": self.gnc_rejected, "isam_recoveries": self.recoveries,
                "isam_factorization": self._factorization,
                "wheel_noise_scale_xy_yaw": [round(v, 3) for v in self.wheel_noise.scale],
                "wheel_factors_calibration_yaw": self.wheel_cal_widened,
                "loop_closures_refined": self.loop_closer.refined if self.loop_closer is not None else 0,
                **(self.loop_closer.place_stats() if self.loop_closer is not None else {}),
                "factors": len(self.factors)}

    def odometry_chain(self):
        """The keyframes composed from the odometry factors alone, with their covariances (closure_consistency.py)."""
        from mapg_robot.mapping.closure_consistency import OdometryChain

        return OdometryChain.of(self.factors, len(self.keyframes))

    def trajectory(self) -> tuple[np.ndarray, np.ndarray]:
        """(stamps_ns (K,), T_map_base (K, 4, 4)) of the keyframes."""
        return (np.array([k.stamp_ns for k in self.keyframes], dtype=np.int64),
                np.array([k.T_map_base for k in self.keyframes]).reshape(-1, 4, 4))

    # -- input -------------------------------------------------------------------------------
    def begin_session(self, T_map_odom: np.ndarray, sigma_xy: float = 0.1, sigma_yaw: float = 0.05) -> None:
        """A new front-end run (new odom frame) continues this map: the next step becomes a keyframe
        anchored by a prior at T_map_odom @ T_odom_base (e.g. from relocalisation), not by odometry."""
        self._session = (project_se2(np.asarray(T_map_odom, dtype=float)), np.array([sigma_xy, sigma_xy, sigma_yaw]))
        self._last_step = None
        self._interval = _Interval()

    def add_step(self, step: OdometryStep) -> Keyframe | None:
        """Feed every front-end step; returns the new keyframe when this step became one."""
        c = self.config
        T = project_se2(step.T_odom_base)
        if self._last_step is not None:
            d = np.linalg.inv(project_se2(self._last_step.T_odom_base)) @ T
            self._path_now += float(np.linalg.norm(d[:2, 3]))
        s = np.asarray(step.sigma_xyz_yaw, dtype=float)
        if step.ok:
            self._interval.max_sigma = np.maximum(self._interval.max_sigma, s)
        else:
            self._interval.fallback_var += s**2
        self._interval.wheel_cal_yaw_sigma += float(step.wheel_cal_yaw_sigma)
        self._last_step = step
        if self.keyframes and self._session is None:
            rel = np.linalg.inv(self.keyframes[-1].T_odom_base) @ T
            kc = c.keyframes
            moved = np.linalg.norm(rel[:2, 3]) >= kc.distance_m or abs(se2_of(rel)[2]) >= math.radians(kc.angle_deg)
            late = kc.max_interval_s > 0 and (step.stamp_ns - self.keyframes[-1].stamp_ns) * 1e-9 >= kc.max_interval_s
            if not (moved or late):
                return None
        return self._new_keyframe(step, T)

    def add_loop_closure(self, lc: LoopClosure, update: bool = True) -> None:
        """Add an accepted closure as a Huber-robust between-factor (rejected ones are only recorded)."""
        if not (0 <= lc.i < len(self.keyframes) and 0 <= lc.j < len(self.keyframes)):
            raise MapgError(f"loop closure between keyframes {lc.i} and {lc.j}, but the graph has {len(self.keyframes)}")
        if not (lc.accepted and lc.reason.startswith("place") and any(x is lc for x in self.loop_closures)):
            self.loop_closures.append(lc)  # (a held place closure accepted later is already recorded)
        if not lc.accepted:
            return
        c = self.config.loop_closure
        p, anchored = self.path_m[lc.j], self._last_closure_path
        self._last_closure_path = p if anchored is None else max(p, anchored)
        floor = np.diag([c.sigma_xy**2, c.sigma_xy**2, c.sigma_yaw**2])
        cov = floor if lc.cov is None else floor + lc.cov  # never surer than the floor; looser where the fit says
        f = Factor("loop", lc.i, lc.j, se2_of(lc.T_i_j), np.sqrt(np.diag(cov)), robust=True, cov=cov)
        ki, kj = self.keyframes[lc.i], self.keyframes[lc.j]
        corr = np.linalg.inv(np.linalg.inv(ki.T_map_base) @ kj.T_map_base) @ lc.T_i_j
        big = np.linalg.norm(corr[:2, 3]) > self.config.big_correction_m or abs(se2_of(corr)[2]) > self.config.big_correction_rad
        self._add_factors([f], None)
        if lc.reason.startswith("place") and self.config.loop_closure.gnc:
            self.optimize()  # a place-recognition closure must agree with the graph at once (GNC)
            if not lc.accepted:  # GNC took it out: it re-anchored nothing, the drift bounds stay as they were
                self._last_closure_path = anchored
            return
        if update:
            for _ in range(self.config.extra_updates_after_closure if big else 0):  # until nothing relinearises
                if self._isam.update().getVariablesRelinearized() == 0:
                    break
            self._refresh()

    def optimize(self, max_iterations: int = 30) -> None:
        """Converge fully: batch Levenberg-Marquardt over all factors from the current estimate,
        then restart iSAM2 from the result (incremental updates leave the relinearize-threshold's
        worth of linearisation error after big closures). `save` calls this first."""
        if not self.keyframes:
            return
        if self.config.loop_closure.gnc:
            self.reject_inconsistent_closures()
        self._restart_from_batch(None, max_iterations)
        self._refresh()

    def reject_inconsistent_closures(self) -> int:
        """GNC over the whole graph takes out the closures it disagrees with (closure_gnc.py); how many."""
        from mapg_robot.mapping.closure_gnc import reject_inconsistent

        return reject_inconsistent(self)

    def _restart_from_batch(self, new_values, max_iterations: int = 30) -> None:
        """Levenberg-Marquardt over every factor from the keyframes' current estimate (plus `new_values`
        not yet in it), then a fresh iSAM2 holding the result."""
        values = gtsam.Values()
        for k in self.keyframes:
            if new_values is None or not new_values.exists(k.id):
                values.insert(k.id, gtsam.Pose2(*se2_of(k.T_map_base)))
        if new_values is not None:
            values.insert(new_values)
        params = gtsam.LevenbergMarquardtParams()
        params.setMaxIterations(max_iterations)
        graph = self._graph_of(self.factors)
        try:
            result = gtsam.LevenbergMarquardtOptimizer(graph, values, params).optimize()
            try:
                self._isam = self._new_isam()
                self._isam.update(graph, result)
            except RuntimeError:
                if self._factorization == "QR":
                    raise
                # Cholesky of the information matrix squares its condition number: a long chain without
                # closures far from its prior (fr-clinic with drifting odometry: 2,245 keyframes, cond(A)
                # 1.5e6) is "indeterminate" to it although LM solved it. QR factorises A itself.
                self._factorization = "QR"
                self._isam = self._new_isam()
                self._isam.update(graph, result)
        except RuntimeError as exc:
            raise MapgError(f"the pose graph cannot be solved ({str(exc).strip().splitlines()[0]}); "
                            f"{len(self.keyframes)} keyframes, {len(self.factors)} factors") from None

    # -- internals ---------------------------------------------------------------------------
    def _new_isam(self):
        p = gtsam.ISAM2Params()
        p.setRelinearizeThreshold(self.config.relinearize_threshold)
        p.relinearizeSkip = self.config.relinearize_skip
        p.setFactorization(self._factorization)
        return gtsam.ISAM2(p)

    def _current_values(self):
        values = gtsam.Values()
        for k in self.keyframes:
            values.insert(k.id, gtsam.Pose2(*se2_of(k.T_map_base)))
        return values

    def _graph_of(self, factors: list[Factor], robust: bool = True):
        g = gtsam.NonlinearFactorGraph()
        for f in factors:
            if f.kind == "prior":
                g.add(gtsam.PriorFactorPose2(f.i, gtsam.Pose2(*f.xy_yaw), self._noise(f, robust)))
            else:
                g.add(gtsam.BetweenFactorPose2(f.i, f.j, gtsam.Pose2(*f.xy_yaw), self._noise(f, robust)))
        return g

    def _new_keyframe(self, step: OdometryStep, T_odom_base: np.ndarray) -> Keyframe:
        n = self.config.noise
        kid = len(self.keyframes)
        W = project_se2(step.T_odom_base_wheel) if step.T_odom_base_wheel is not None else None
        Wc = project_se2(step.T_odom_base_wheel_cal) if step.T_odom_base_wheel_cal is not None else W
        desc = self.loop_closer.descriptor(step.points_base) if self.loop_closer is not None else None
        if kid == 0 or self._session is not None:
            T_map = T_odom_base.copy() if self._session is None else self._session[0] @ T_odom_base
            sig = np.array([n.prior_xy, n.prior_xy, n.prior_yaw]) if self._session is None else self._session[1]
            factors = [Factor("prior", kid, kid, se2_of(T_map), sig)]
            if self._session is not None:  # relocalised: as fresh an estimate as after a loop closure
                self._last_closure_path = self._path_now
            self._session = None
        else:
            prev = self.keyframes[-1]
            rel = np.linalg.inv(prev.T_odom_base) @ T_odom_base
            T_map = prev.T_map_base @ rel
            d, a = float(np.linalg.norm(rel[:2, 3])), abs(se2_of(rel)[2])
            iv = self._interval
            refined = None  # the two keyframes registered directly (frontend_refine), else the front end's motion
            if n.frontend_refine:
                refined = refine_registration(step.points_base, prev.points_base, rel, max_corr_m=n.fit_max_corr_m)
            meas = rel if refined is None else refined
            chain = iv if refined is None else _Interval()  # a direct registration does not carry the chain's step errors
            s_xy = math.sqrt(n.frontend_xy_floor**2 + (n.frontend_xy_per_m * d) ** 2 + chain.max_sigma[0] ** 2 + chain.fallback_var[0])
            s_yaw = math.sqrt(n.frontend_yaw_floor**2 + (n.frontend_yaw_per_m * d + n.frontend_yaw_per_rad * a) ** 2
                              + chain.max_sigma[3] ** 2 + chain.fallback_var[3])
            cov = np.diag([s_xy**2, s_xy**2, s_yaw**2])
            if n.frontend_from_fit:  # the geometry's share: large along a corridor, at a misfit
                info = registration_information(step.points_base, prev.points_base, meas, **self._fit_kw)
                if info is not None:  # too few points to pair: the model alone
                    cov = cov + info.cov
            factors = [Factor("frontend", prev.id, kid, se2_of(meas), np.sqrt(np.diag(cov)), cov=cov)]
            prev_wc = prev.T_odom_base_wheel_cal if prev.T_odom_base_wheel_cal is not None else prev.T_odom_base_wheel
            if n.use_wheel_factors and Wc is not None and prev_wc is not None:
                wrel = np.linalg.inv(prev_wc) @ Wc
                wd, wa = float(np.linalg.norm(wrel[:2, 3])), abs(se2_of(wrel)[2])
                w_xy = n.wheel_xy_floor + n.wheel_xy_per_m * wd
                w_yaw = n.wheel_yaw_floor + n.wheel_yaw_per_m * wd + n.wheel_yaw_per_rad * wa
                if iv.fallback_var[0] == 0:  # a healthy front-end interval: how far the wheels were from it
                    self.wheel_noise.add(wrel, meas, w_xy, w_yaw)
                k_xy, k_yaw = self.wheel_noise.scale if n.estimate_wheel_noise else (1.0, 1.0)
                w_xy, w_yaw = w_xy * k_xy, w_yaw * k_yaw
                if iv.wheel_cal_yaw_sigma > w_yaw:
                    w_yaw = iv.wheel_cal_yaw_sigma
                    w_xy = max(w_xy, wd * min(w_yaw, 1.0))  # the unsure turn swings the travel after it (~wd past 1 rad)
                    self.wheel_cal_widened += 1
                factors.append(Factor("wheel", prev.id, kid, se2_of(wrel), np.array([w_xy, w_xy, w_yaw])))
        kf = Keyframe(kid, step.stamp_ns, T_map, T_odom_base.copy(), np.asarray(step.points_base), W, desc,
                      None if Wc is W else Wc)
        self.keyframes.append(kf)
        self.path_m.append(self._path_now)
        self._interval = _Interval()
        values = gtsam.Values()
        values.insert(kid, gtsam.Pose2(*se2_of(T_map)))
        self._add_factors(factors, values)
        self._refresh(recent=self.config.refresh_recent)
        lc_cfg = self.config.loop_closure
        if self.loop_closer is not None and lc_cfg.enabled and kid % lc_cfg.every_n_keyframes == 0:
            for lc in self.loop_closer.detect(self.keyframes, self.path_m, self._last_closure_path):
                self.add_loop_closure(lc)
        return kf

    @property
    def _fit_kw(self) -> dict:
        n = self.config.noise
        return {"max_corr_m": n.fit_max_corr_m, "sensor_sigma_m": n.fit_sensor_sigma_m,
                "decorrelation_m": n.fit_decorrelation_m, "max_sigma_m": n.fit_max_sigma_m,
                "max_sigma_rad": n.fit_max_sigma_rad}

    def _noise(self, f: Factor, robust: bool = True):
        if f.cov is not None:
            base = gtsam.noiseModel.Gaussian.Covariance(np.asarray(f.cov, dtype=float))
        else:
            base = gtsam.noiseModel.Diagonal.Sigmas(np.asarray(f.sigmas, dtype=float))
        if not (f.robust and robust):
            return base
        return gtsam.noiseModel.Robust.Create(gtsam.noiseModel.mEstimator.Huber.Create(self.config.loop_closure.huber_k), base)

    def _add_factors(self, factors: list[Factor], values) -> None:
        self.factors.extend(factors)
        try:
            self._isam.update(self._graph_of(factors), values if values is not None else gtsam.Values())
        except RuntimeError:
            # iSAM2's incremental factorisation can end up indeterminate after many strongly conflicting
            # factors (seen on fr-clinic's 1.4 Hz scans); the whole graph from the current estimate is
            # not: solve it in batch and restart iSAM2 from there.
            self.recoveries += 1
            self._restart_from_batch(values)

    def _refresh(self, recent: int | None = None) -> None:
        """Copy iSAM2's estimate into the keyframes: all of them, or only the newest `recent`
        (without a new closure, iSAM2 barely moves old keyframes; a closure refreshes all)."""
        if recent is not None and recent < len(self.keyframes):
            for k in self.keyframes[-recent:]:
                p = self._isam.calculateEstimatePose2(k.id)
                k.T_map_base = matrix_of(p.x(), p.y(), p.theta())
            return
        est = self._isam.calculateEstimate()
        xyt = gtsam.utilities.extractPose2(est)  # rows in key order = keyframe id order
        keys = np.asarray(est.keys(), dtype=np.int64)
        T = np.zeros((len(keys), 4, 4))
        c, s = np.cos(xyt[:, 2]), np.sin(xyt[:, 2])
        T[:, 0, 0], T[:, 0, 1], T[:, 1, 0], T[:, 1, 1] = c, -s, s, c
        T[:, 0, 3], T[:, 1, 3], T[:, 2, 2], T[:, 3, 3] = xyt[:, 0], xyt[:, 1], 1.0, 1.0
        for key, Tk in zip(keys, T):
            self.keyframes[key].T_map_base = Tk

    # -- persistence (pose_graph_io.py) ------------------------------------------------------
    def save(self, path: str | Path, optimize: bool = True) -> Path:
        """Write keyframes, factors and closures to one .npz atomically (temp + fsync + rename),
        after converging the estimate (`optimize`) unless told not to."""
        from mapg_robot.mapping import pose_graph_io

        return pose_graph_io.save(self, path, optimize)

    @classmethod
    def load(cls, path: str | Path, config: PoseGraphConfig | None = None,
             loop_closer: LoopCloser | None = None) -> "PoseGraph2D":
        """Rebuild a saved graph (factors re-added to a fresh iSAM2, saved estimates as initial values)."""
        from mapg_robot.mapping import pose_graph_io

        return pose_graph_io.load(path, config, loop_closer, cls)
