"""`mapg eval-traj`: trajectory error against ground truth (evo)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from mapg_robot.cli.common import console


def eval_traj(
    est: Annotated[Path, typer.Argument(help="Estimated trajectory (TUM).")],
    gt: Annotated[Path, typer.Argument(help="Ground truth (TUM, or a simulator .gt.json sidecar).")],
    max_dt: Annotated[float, typer.Option("--max-dt", help="Max stamp difference to pair poses (s).")] = 0.02,
    delta: Annotated[float, typer.Option("--delta", help="RPE distance between pose pairs (m).")] = 1.0,
) -> None:
    """ATE (SE(3)-aligned RMSE) and RPE of a trajectory against ground truth, with evo.

    Examples:

      mapg eval-traj maps/default/trajectory.tum logs/default.gt.json

      mapg eval-traj est.tum gt.tum --max-dt 0.05 --delta 2
    """
    from rich.table import Table

    from mapg_robot.eval.trajectory import load_tum, trajectory_errors

    e = trajectory_errors(load_tum(est), load_tum(gt), max_dt_s=max_dt, rpe_delta_m=delta)
    table = Table(title=f"{est} vs {gt}")
    for c in ("matched poses", "ATE RMSE (m)", "ATE mean (m)", "ATE max (m)", f"RPE/{delta:g} m trans (m)", "RPE rot (deg)"):
        table.add_column(c, justify="right")
    table.add_row(str(e.matched_poses), f"{e.ate_rmse_m:.4f}", f"{e.ate_mean_m:.4f}", f"{e.ate_max_m:.4f}",
                  f"{e.rpe_trans_rmse_m:.4f}", f"{e.rpe_rot_rmse_deg:.3f}")
    console.print(table)
