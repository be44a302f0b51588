"""Trajectory files (TUM) and error metrics (ATE, RPE) computed with evo."""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mapg_robot.errors import MapgError


@dataclass(frozen=True)
class TrajectoryErrors:
    """ATE after SE(3) Umeyama alignment (no scale) and RPE over `rpe_delta_m` of travel."""

    matched_poses: int
    ate_rmse_m: float
    ate_mean_m: float
    ate_max_m: float
    rpe_trans_rmse_m: float
    rpe_rot_rmse_deg: float
    rpe_delta_m: float


def load_tum(path: str | Path) -> np.ndarray:
    """(N, 8) rows `t x y z qx qy qz qw` from a TUM file or a simulator sidecar (.gt.json)."""
    p = Path(path)
    if not p.is_file():
        raise MapgError(f"trajectory file {p} does not exist")
    if p.suffix == ".json":
        try:
            data = json.loads(p.read_text())
            rows = np.asarray(data["trajectory"], dtype=float)
        except (json.JSONDecodeError, KeyError, TypeError, ValueError):
            raise MapgError(f"{p} is not a ground-truth sidecar with a 'trajectory' list") from None
    else:
        try:
            rows = np.loadtxt(p, comments="#", ndmin=2)
        except ValueError:
            raise MapgError(f"{p} is not a TUM trajectory (lines of 't x y z qx qy qz qw')") from None
    if rows.ndim != 2 or rows.shape[1] != 8 or len(rows) == 0:
        raise MapgError(f"{p} is not a TUM trajectory (lines of 't x y z qx qy qz qw')")
    if not np.all(np.isfinite(rows)):
        raise MapgError(f"{p} contains NaN or infinite values")
    return rows


def write_tum(path: str | Path, rows: np.ndarray) -> Path:
    """Write (N, 8) rows atomically in TUM format (stamps in seconds, 9 decimals)."""
    p = Path(path)
    tmp = p.with_name(p.name + ".tmp")
    with open(tmp, "w") as fh:
        fh.write("# t x y z qx qy qz qw (map frame, stamps in s)\n")
        for r in np.asarray(rows, dtype=float):
            fh.write(f"{r[0]:.9f} " + " ".join(f"{v:.6f}" for v in r[1:]) + "\n")
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, p)
    return p


def _evo_traj(rows: np.ndarray):
    from evo.core.trajectory import PoseTrajectory3D

    # evo wants quaternions as w, x, y, z
    return PoseTrajectory3D(rows[:, 1:4], rows[:, [7, 4, 5, 6]], rows[:, 0])


def trajectory_errors(est: np.ndarray, ref: np.ndarray, max_dt_s: float = 0.02,
                      rpe_delta_m: float = 1.0) -> TrajectoryErrors:
    """ATE/RPE of `est` against `ref` ((N, 8) TUM rows), associated by nearest stamp."""
    import copy

    from evo.core import metrics, sync
    from evo.core.units import Unit
    from evo.main_ape import ape
    from evo.main_rpe import rpe

    t_ref, t_est = _evo_traj(ref), _evo_traj(est)
    try:
        t_ref, t_est = sync.associate_trajectories(t_ref, t_est, max_diff=max_dt_s)
    except Exception as exc:  # evo raises SyncException with its own text
        raise MapgError(f"the trajectories share no stamps within {max_dt_s} s ({exc})") from None
    if t_est.num_poses < 3:
        raise MapgError(f"only {t_est.num_poses} poses match in time; cannot evaluate")
    ate = ape(copy.deepcopy(t_ref), copy.deepcopy(t_est), metrics.PoseRelation.translation_part, align=True)
    kw = dict(delta=rpe_delta_m, delta_unit=Unit.meters, all_pairs=False, align=True)
    try:
        rpe_t = rpe(copy.deepcopy(t_ref), copy.deepcopy(t_est), metrics.PoseRelation.translation_part, **kw)
        rpe_r = rpe(copy.deepcopy(t_ref), copy.deepcopy(t_est), metrics.PoseRelation.rotation_angle_deg, **kw)
        rpe_t_rmse, rpe_r_rmse = rpe_t.stats["rmse"], rpe_r.stats["rmse"]
    except Exception:  # too short for one RPE pair at this delta
        rpe_t_rmse = rpe_r_rmse = float("nan")
    return TrajectoryErrors(
        matched_poses=t_est.num_poses,
        ate_rmse_m=float(ate.stats["rmse"]), ate_mean_m=float(ate.stats["mean"]), ate_max_m=float(ate.stats["max"]),
        rpe_trans_rmse_m=float(rpe_t_rmse), rpe_rot_rmse_deg=float(rpe_r_rmse), rpe_delta_m=rpe_delta_m,
    )
