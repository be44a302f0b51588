"""`mapg eval-traj`: trajectory error against ground truth (evo) and/or a relations file (Freiburg)."""

from __future__ import annotations

import json
import warnings
from pathlib import Path
from typing import Annotated, Optional

import typer
from rich.text import Text

from mapg_robot.cli.common import console

ATE_MAX_DT_S = 0.02


def eval_traj(
    est: Annotated[Path, typer.Argument(help="Estimated trajectory (TUM).")],
    gt: Annotated[Optional[Path], typer.Argument(help="Ground truth (TUM, or a simulator .gt.json sidecar); optional with --relations.", show_default=False)] = None,
    relations: Annotated[Optional[Path], typer.Option("--relations", "-r", help="Relations file (Freiburg SLAM-evaluation format 't1 t2 x y z roll pitch yaw'): score with the relations metric.", show_default=False)] = None,
    max_dt: Annotated[Optional[float], typer.Option("--max-dt", help="Max stamp difference to pair poses (s); default 0.02 for ATE/RPE, 0.1 for --relations (the Freiburg tool's).", show_default=False)] = None,
    delta: Annotated[float, typer.Option("--delta", help="RPE distance between pose pairs (m).")] = 1.0,
    json_out: Annotated[bool, typer.Option("--json", help="Print the numbers as JSON instead of tables.")] = False,
) -> None:
    """ATE (SE(3)-aligned RMSE) and RPE against ground truth with evo, and/or the Freiburg relations metric.

    With --relations the trajectory is scored against relative poses between pairs of stamps (the Freiburg SLAM-evaluation metric, Kümmerle et al. 2009): translational error mean ± std in m and m² (squared), rotational error in deg and deg², and how many relations could be scored (both stamps within --max-dt of a pose; no interpolation). `mapg sim` writes NAME.relations next to NAME.mcap.

    Examples:

      mapg eval-traj maps/default/trajectory.tum logs/default.gt.json

      mapg eval-traj est.tum gt.tum --max-dt 0.05 --delta 2

      mapg eval-traj maps/default/trajectory.tum --relations logs/default.relations

      mapg eval-traj maps/intel/trajectory.tum --relations intel.relations --json
    """
    from mapg_robot.errors import MapgError

    if gt is None and relations is None:
        raise typer.BadParameter("give a ground truth (GT) or --relations FILE", param_hint="GT")
    if max_dt is not None and not max_dt >= 0:
        raise MapgError(f"--max-dt must be a non-negative number of seconds (got {max_dt})")
    traj = _load(est)
    report: dict = {"trajectory": str(est)}
    tables = []
    if gt is not None:
        from mapg_robot.eval.trajectory import trajectory_errors

        e = trajectory_errors(traj, _load(gt), max_dt_s=ATE_MAX_DT_S if max_dt is None else max_dt,
                              rpe_delta_m=delta)
        report["ground_truth"] = str(gt)
        report["ate"] = {"matched_poses": e.matched_poses, "ate_rmse_m": e.ate_rmse_m, "ate_mean_m": e.ate_mean_m,
                         "ate_max_m": e.ate_max_m, "rpe_delta_m": e.rpe_delta_m,
                         "rpe_trans_rmse_m": _finite(e.rpe_trans_rmse_m), "rpe_rot_rmse_deg": _finite(e.rpe_rot_rmse_deg)}
        tables.append(_ate_table(est, gt, e, delta))
    if relations is not None:
        from mapg_robot.eval.relations import FREIBURG_MAX_DT_S, load_relations, relations_error

        r = relations_error(traj, load_relations(relations), max_dt_s=FREIBURG_MAX_DT_S if max_dt is None else max_dt)
        report["relations_file"] = str(relations)
        report["relations"] = r.to_dict()
        tables.append(_relations_table(est, relations, r))
    if json_out:
        typer.echo(json.dumps(report, indent=2))
        return
    for table in tables:
        console.print(table)


def _load(path: Path):
    from mapg_robot.eval.trajectory import load_tum

    with warnings.catch_warnings():  # numpy warns about an empty file; load_tum says it in one sentence
        warnings.simplefilter("ignore")
        return load_tum(path)


def _finite(v: float) -> float | None:
    return v if v == v else None  # NaN (no RPE pair at this delta) -> null


def _ate_table(est: Path, gt: Path, e, delta: float):
    from rich.table import Table

    table = Table(title=Text(f"{est} vs {gt}"))
    for c in ("matched poses", "ATE RMSE (m)", "ATE mean (m)", "ATE max (m)", f"RPE/{delta:g} m trans (m)", "RPE rot (deg)"):
        table.add_column(c, justify="right")
    table.add_row(str(e.matched_poses), f"{e.ate_rmse_m:.4f}", f"{e.ate_mean_m:.4f}", f"{e.ate_max_m:.4f}",
                  f"{e.rpe_trans_rmse_m:.4f}", f"{e.rpe_rot_rmse_deg:.3f}")
    return table


def _relations_table(est: Path, relations: Path, r):
    from rich.table import Table

    table = Table(title=Text(f"{est} vs {relations}"),
                  caption=f"Freiburg relations metric (Kümmerle et al. 2009); poses within {r.max_dt_s:g} s of each stamp")
    table.add_column("error")
    table.add_column("mean ± std", justify="right")
    table.add_column("unit")
    table.add_row("relations scored", f"{r.count_scored} / {r.count_total} ({100 * r.fraction_scorable:.1f} %)", "")
    table.add_row("translational, absolute", f"{r.trans_mean_m:.5f} ± {r.trans_std_m:.5f}", "m")
    table.add_row("translational, squared", f"{r.trans_sq_mean_m2:.5f} ± {r.trans_sq_std_m2:.5f}", "m²")
    table.add_row("rotational, absolute", f"{r.rot_mean_deg:.5f} ± {r.rot_std_deg:.5f}", "deg")
    table.add_row("rotational, squared", f"{r.rot_sq_mean_deg2:.5f} ± {r.rot_sq_std_deg2:.5f}", "deg²")
    return table
