"""The Freiburg SLAM-evaluation "relations" metric (Kümmerle et al. 2009, "On measuring the accuracy
of SLAM algorithms", Autonomous Robots 27(4)), as its reference tool `metricEvaluator` computes it.

A relations file holds one relation a line, `t1 t2 x y z roll pitch yaw`: stamps in seconds and the
pose of the robot at t2 in its frame at t1 (m, rad; roll/pitch/yaw as in the tool, R = Rz(yaw)
Ry(pitch) Rx(roll)). `#` comments and blank lines are skipped.

The error of one relation, exactly as `metricEvaluator` computes it (its `calcErrors()`):

- the estimate is the trajectory's relative pose inv(T(t1)) @ T(t2), planar like the tool's SLAM
  poses: x, y and yaw of each pose (yaw from the TUM quaternion), z = roll = pitch = 0;
- delta = (x, y, z, roll, pitch, yaw)(estimate) - (x, y, z, roll, pitch, yaw)(relation), the angle
  differences normalised to (-pi, pi];
- translational error = sqrt(dx² + dy² + dz²) (the tool's weights -w "{1,1,1,0,0,0}"), rotational
  error = sqrt(droll² + dpitch² + dyaw²) (-w "{0,0,0,1,1,1}"); "squared" (-q) is their square.

For planar relations (z = roll = pitch = 0, as in the 2D Freiburg data sets) this is the norm of
the translation and |yaw| of relation^-1 ∘ estimate: ‖R_relᵀ (t_est - t_rel)‖ = ‖t_est - t_rel‖.
Statistics are those of the tool's `Statistics` class: the mean and the sample standard deviation
(n - 1), here reported as the Freiburg result pages do: translation absolute (m) and squared (m²),
rotation absolute (deg) and squared (deg²). With one scored relation the standard deviation is 0
(the tool divides 0 by 0).

Association: each relation stamp takes the trajectory pose nearest in time if it is within
`max_dt_s` (default 0.1 s, the tool's `g_MaxTimeRelationToSlam`); poses are never interpolated, so a
gap in the trajectory is not bridged. Where the tool then falls back to odometry (or, without it, the
nearest pose however far), a relation here whose t1 or t2 has no pose within `max_dt_s` is not
scored and is counted as unscorable.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import NamedTuple

import numpy as np

from mapg_robot.errors import MapgError
from mapg_robot.fsutil import atomic_write_text

FREIBURG_MAX_DT_S = 0.1
HEADER = ("# relations (Freiburg SLAM-evaluation format): t1 t2 x y z roll pitch yaw = "
          "the pose at t2 in the frame of the pose at t1 (s, m, rad)")


class Relation(NamedTuple):
    """One relation: the pose at `t2` in the robot's frame at `t1`."""

    t1: float
    t2: float
    x: float
    y: float
    z: float
    roll: float
    pitch: float
    yaw: float


Relations = list[Relation]


@dataclass(frozen=True)
class RelationsResult:
    """Errors of a trajectory against a relations file (means ± sample standard deviations)."""

    count_scored: int
    count_total: int
    fraction_scorable: float
    trans_mean_m: float
    trans_std_m: float
    trans_sq_mean_m2: float
    trans_sq_std_m2: float
    rot_mean_deg: float
    rot_std_deg: float
    rot_sq_mean_deg2: float
    rot_sq_std_deg2: float
    max_dt_s: float
    scored: np.ndarray = field(repr=False)  # (count_total,) bool, in the relations' order
    trans_errors_m: np.ndarray = field(repr=False)  # (count_scored,) of the scored relations, in order
    rot_errors_deg: np.ndarray = field(repr=False)

    def to_dict(self) -> dict:
        """The summary numbers (no per-relation arrays), JSON-ready."""
        keys = ("count_scored", "count_total", "fraction_scorable", "trans_mean_m", "trans_std_m",
                "trans_sq_mean_m2", "trans_sq_std_m2", "rot_mean_deg", "rot_std_deg", "rot_sq_mean_deg2",
                "rot_sq_std_deg2", "max_dt_s")
        return {k: getattr(self, k) for k in keys}


# --- files ---------------------------------------------------------------------------------------

def load_relations(path: str | Path) -> Relations:
    """Read a relations file (`t1 t2 x y z roll pitch yaw` a line; `#` comments, blank lines skipped)."""
    p = Path(path)
    if not p.is_file():
        raise MapgError(f"relations file {p} does not exist")
    try:
        text = p.read_text(encoding="utf-8", errors="strict")
    except (OSError, UnicodeDecodeError) as exc:
        raise MapgError(f"cannot read relations file {p} ({getattr(exc, 'strerror', None) or exc})") from None
    out: Relations = []
    for n, line in enumerate(text.splitlines(), start=1):
        s = line.strip()
        if not s or s.startswith("#"):
            continue
        parts = s.split()
        try:
            values = [float(v) for v in parts]
        except ValueError:
            values = []
        if len(values) != 8 or len(parts) != 8:
            shown = s if len(s) <= 60 else s[:57] + "..."
            raise MapgError(f"{p} line {n} is not a relation 't1 t2 x y z roll pitch yaw' (8 numbers): '{shown}'")
        if not all(math.isfinite(v) for v in values):
            raise MapgError(f"{p} line {n} contains NaN or infinite values")
        out.append(Relation(*values))
    if not out:
        raise MapgError(f"{p} contains no relations")
    return out


def _num(v: float, decimals: int) -> str:
    return f"{round(float(v), decimals) + 0.0:.{decimals}f}"  # + 0.0: no '-0.000000'


def write_relations(path: str | Path, relations: Iterable[Relation | Sequence[float]]) -> Path:
    """Write relations atomically (temp file + rename) with a one-line `#` header; stamps with 6
    decimals, poses with 9 (sub-micrometre, so ground truth scores 0 against its own relations)."""
    rows = []
    for r in relations:
        if len(r) != 8:
            raise MapgError("a relation has 8 values: t1 t2 x y z roll pitch yaw")
        rows.append(" ".join(_num(v, 6 if k < 2 else 9) for k, v in enumerate(r)))
    return atomic_write_text(path, HEADER + "\n" + "".join(row + "\n" for row in rows))


# --- geometry ------------------------------------------------------------------------------------

def _wrap(a: np.ndarray) -> np.ndarray:
    """Angles to (-pi, pi] (the tool's normalize_theta)."""
    return np.arctan2(np.sin(a), np.cos(a))


def _yaw(q: np.ndarray) -> np.ndarray:
    """Yaw (about +z, ZYX convention) of (N, 4) quaternions `qx qy qz qw`."""
    norm = np.linalg.norm(q, axis=1)
    if np.any(norm < 1e-9):
        raise MapgError("the trajectory contains a zero quaternion")
    qx, qy, qz, qw = (q / norm[:, None]).T
    return np.arctan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))


def _euler_roundtrip(roll: np.ndarray, pitch: np.ndarray, yaw: np.ndarray) -> np.ndarray:
    """The tool's Matrix4x4::rot(phi, theta, psi) followed by getAngles(): canonical (roll, pitch, yaw)."""
    cr, sr, cp, sp, cy, sy = np.cos(roll), np.sin(roll), np.cos(pitch), np.sin(pitch), np.cos(yaw), np.sin(yaw)
    r00, r10, r20 = cy * cp, sy * cp, -sp
    r21, r22 = cp * sr, cp * cr
    return np.stack([np.arctan2(r21, r22), np.arcsin(np.clip(-r20, -1.0, 1.0)), np.arctan2(r10, r00)], axis=1)


def _planar(traj: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(stamps sorted, (N, 3) x y yaw) of an (N, 8) TUM array, validated."""
    a = np.asarray(traj, dtype=float)
    if a.ndim != 2 or a.shape[1] != 8:
        raise MapgError("the trajectory must be rows of 't x y z qx qy qz qw' (8 columns)")
    if len(a) == 0:
        raise MapgError("the trajectory has no poses")
    if not np.all(np.isfinite(a)):
        raise MapgError("the trajectory contains NaN or infinite values")
    a = a[np.argsort(a[:, 0], kind="stable")]
    return a[:, 0], np.column_stack([a[:, 1], a[:, 2], _yaw(a[:, 4:8])])


def _nearest(stamps: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Index of the stamp nearest each t (the earlier one on a tie) and its |dt|."""
    j = np.clip(np.searchsorted(stamps, t), 1, max(len(stamps) - 1, 1))
    lo = np.maximum(j - 1, 0)
    hi = np.minimum(j, len(stamps) - 1)
    pick = np.where(np.abs(stamps[hi] - t) < np.abs(t - stamps[lo]), hi, lo)
    return pick, np.abs(stamps[pick] - t)


def _relative(p1: np.ndarray, p2: np.ndarray) -> np.ndarray:
    """(N, 3) planar relative poses inv(T1) @ T2 of (N, 3) x y yaw poses."""
    c, s = np.cos(p1[:, 2]), np.sin(p1[:, 2])
    dx, dy = p2[:, 0] - p1[:, 0], p2[:, 1] - p1[:, 1]
    return np.column_stack([c * dx + s * dy, -s * dx + c * dy, _wrap(p2[:, 2] - p1[:, 2])])


def _as_array(relations: Sequence[Relation] | np.ndarray) -> np.ndarray:
    rel = np.asarray(relations if len(relations) else np.zeros((0, 8)), dtype=float)
    if rel.ndim != 2 or rel.shape[1] != 8:
        raise MapgError("relations must be rows of 't1 t2 x y z roll pitch yaw' (8 values)")
    if len(rel) == 0:
        raise MapgError("there are no relations to score")
    if not np.all(np.isfinite(rel)):
        raise MapgError("the relations contain NaN or infinite values")
    return rel


def _mean_std(v: np.ndarray) -> tuple[float, float]:
    return float(np.mean(v)), float(np.std(v, ddof=1)) if len(v) > 1 else 0.0


# --- the metric ----------------------------------------------------------------------------------

def relations_error(trajectory_tum: np.ndarray, relations: Sequence[Relation] | np.ndarray,
                    max_dt_s: float = FREIBURG_MAX_DT_S) -> RelationsResult:
    """Score an (N, 8) TUM trajectory (`t x y z qx qy qz qw`) against relations (see the module doc).

    Each relation stamp takes the trajectory pose nearest in time, if it is within `max_dt_s`; there
    is no interpolation between samples, so a relation over a gap is not scored but counted as
    unscorable. Raises MapgError on bad input and when no relation can be scored.
    """
    if not (max_dt_s >= 0 and math.isfinite(max_dt_s)):
        raise MapgError(f"max_dt_s must be a non-negative number of seconds (got {max_dt_s})")
    stamps, poses = _planar(trajectory_tum)
    rel = _as_array(relations)
    i1, dt1 = _nearest(stamps, rel[:, 0])
    i2, dt2 = _nearest(stamps, rel[:, 1])
    scored = (dt1 <= max_dt_s) & (dt2 <= max_dt_s)
    n = int(scored.sum())
    if n == 0:
        raise MapgError(f"none of the {len(rel)} relations can be scored: the trajectory "
                        f"({stamps[0]:.3f}-{stamps[-1]:.3f} s) has no poses within {max_dt_s:g} s of their stamps "
                        f"({rel[:, :2].min():.3f}-{rel[:, :2].max():.3f} s)")
    r = rel[scored]
    est = _relative(poses[i1[scored]], poses[i2[scored]])
    ref_angles = _euler_roundtrip(r[:, 5], r[:, 6], r[:, 7])
    d_trans = np.column_stack([est[:, 0] - r[:, 2], est[:, 1] - r[:, 3], -r[:, 4]])
    d_rot = _wrap(np.column_stack([-ref_angles[:, 0], -ref_angles[:, 1], est[:, 2] - ref_angles[:, 2]]))
    trans_sq = np.sum(d_trans ** 2, axis=1)
    rot_deg = np.degrees(np.sqrt(np.sum(d_rot ** 2, axis=1)))
    trans = np.sqrt(trans_sq)
    tm, ts = _mean_std(trans)
    tqm, tqs = _mean_std(trans_sq)
    rm, rs = _mean_std(rot_deg)
    rqm, rqs = _mean_std(rot_deg ** 2)
    return RelationsResult(
        count_scored=n, count_total=len(rel), fraction_scorable=n / len(rel),
        trans_mean_m=tm, trans_std_m=ts, trans_sq_mean_m2=tqm, trans_sq_std_m2=tqs,
        rot_mean_deg=rm, rot_std_deg=rs, rot_sq_mean_deg2=rqm, rot_sq_std_deg2=rqs, max_dt_s=float(max_dt_s),
        scored=scored, trans_errors_m=trans, rot_errors_deg=rot_deg,
    )


# --- relations from ground truth -----------------------------------------------------------------

def relations_from_trajectory(gt_tum: np.ndarray, pairs: Iterable[tuple[float, float]] | None = None, *,
                              step_m: float = 0.5, step_deg: float = 30.0,
                              revisit_radius_m: float = 1.5, revisit_min_dt_s: float = 10.0,
                              max_dt_s: float = FREIBURG_MAX_DT_S) -> Relations:
    """Relations from a ground-truth (N, 8) TUM trajectory, planar (z = roll = pitch = 0), deterministic.

    With `pairs` ((t1, t2) stamps): one relation per pair between the ground-truth poses nearest to
    those stamps (each within `max_dt_s`, else MapgError), stamped with the ground truth's stamps.

    Without, the rule mirrors how the Freiburg relations were made (pairs of scans close in time plus
    pairs at revisits): anchor poses are picked along the trajectory like keyframes, the first pose,
    then each pose `step_m` of travel or `step_deg` of turning after the previous anchor (a robot
    standing still adds none) and the last pose; every two consecutive anchors give a relation, and
    each anchor also gets one revisit relation to the nearest later anchor within `revisit_radius_m`
    that is at least `revisit_min_dt_s` later (ties: the earlier one). Ordered by (t1, t2).
    """
    stamps, poses = _planar(gt_tum)
    if pairs is not None:
        pr = np.asarray(list(pairs), dtype=float).reshape(-1, 2)
        if len(pr) == 0:
            return []
        a, da = _nearest(stamps, pr[:, 0])
        b, db = _nearest(stamps, pr[:, 1])
        bad = np.nonzero((da > max_dt_s) | (db > max_dt_s))[0]
        if len(bad):
            k = int(bad[0])
            raise MapgError(f"pair {k + 1} ({pr[k, 0]:.3f}, {pr[k, 1]:.3f}) has no ground-truth pose "
                            f"within {max_dt_s:g} s")
        idx = list(zip(a.tolist(), b.tolist()))
    else:
        if not (step_m > 0 and step_deg > 0 and revisit_radius_m >= 0 and revisit_min_dt_s >= 0):
            raise MapgError("relation steps must be positive and revisit limits non-negative")
        anchors = [0]
        step_rad = math.radians(step_deg)
        for k in range(1, len(poses)):
            last = poses[anchors[-1]]
            if (math.hypot(poses[k, 0] - last[0], poses[k, 1] - last[1]) >= step_m
                    or abs(math.remainder(poses[k, 2] - last[2], math.tau)) >= step_rad):
                anchors.append(k)
        if anchors[-1] != len(poses) - 1:
            anchors.append(len(poses) - 1)
        idx = list(zip(anchors[:-1], anchors[1:]))
        an = np.asarray(anchors)
        xy, ts = poses[an, :2], stamps[an]
        for m in range(len(an)):
            later = np.nonzero(ts - ts[m] >= revisit_min_dt_s)[0]
            if len(later) == 0:
                continue
            d = np.hypot(*(xy[later] - xy[m]).T)
            ok = d <= revisit_radius_m
            if ok.any():
                best = later[ok][np.argmin(d[ok])]  # argmin: the first (earliest) on ties
                idx.append((int(an[m]), int(an[best])))
        idx.sort(key=lambda ij: (stamps[ij[0]], stamps[ij[1]]))
    out: Relations = []
    for i, j in idx:
        x, y, yaw = _relative(poses[[i]], poses[[j]])[0]
        out.append(Relation(float(stamps[i]), float(stamps[j]), float(x), float(y), 0.0, 0.0, 0.0, float(yaw)))
    return out
