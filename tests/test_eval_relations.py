"""The Freiburg relations metric (mapg_robot.eval.relations, `mapg eval-traj --relations`): known answers."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from mapg_robot.errors import MapgError
from mapg_robot.eval.relations import (Relation, load_relations, relations_error, relations_from_trajectory,
                                       write_relations)
from mapg_robot.eval.trajectory import load_tum, write_tum
from tests.conftest import REPO

T0 = 1.7e9


def _traj(n=11, dt=1.0, seed=None):
    """A planar TUM trajectory on a curve: n poses `dt` apart, heading along the path."""
    t = T0 + np.arange(n) * dt
    a = np.linspace(0.0, 1.5 * np.pi, n)
    x, y, yaw = 3 * np.cos(a), 2 * np.sin(a), a + np.pi / 2
    q = Rotation.from_euler("z", yaw[:, None]).as_quat()
    return np.column_stack([t, x, y, np.zeros(n), q])


def _consecutive(gt):
    return relations_from_trajectory(gt, pairs=[(gt[i, 0], gt[i + 1, 0]) for i in range(len(gt) - 1)])


def _set_yaw(rows, k, delta_rad):
    yaw = Rotation.from_quat(rows[k, 4:8]).as_euler("zyx")[0] + delta_rad
    rows[k, 4:8] = Rotation.from_euler("z", yaw).as_quat()


def test_trajectory_equal_to_ground_truth_scores_zero_and_all():
    gt = _traj()
    res = relations_error(gt.copy(), _consecutive(gt))
    assert res.count_scored == res.count_total == 10 and res.fraction_scorable == 1.0
    for v in (res.trans_mean_m, res.trans_std_m, res.trans_sq_mean_m2, res.rot_mean_deg, res.rot_sq_mean_deg2):
        assert v == pytest.approx(0.0, abs=1e-9)


def test_the_metric_is_independent_of_the_global_frame():
    gt = _traj()
    est = gt.copy()
    R = Rotation.from_euler("z", 1.1)
    est[:, 1:4] = R.apply(gt[:, 1:4]) + [40.0, -7.0, 0.0]
    est[:, 4:8] = (R * Rotation.from_quat(gt[:, 4:8])).as_quat()
    res = relations_error(est, _consecutive(gt))
    assert res.trans_mean_m == pytest.approx(0, abs=1e-9) and res.rot_mean_deg == pytest.approx(0, abs=1e-7)


def test_a_10_cm_offset_on_one_pose():
    gt = _traj()
    est = gt.copy()
    est[4, 1] += 0.1  # pose 4 moved 0.1 m in x: relations 3->4 and 4->5 are 0.1 m off, the other 8 exact
    res = relations_error(est, _consecutive(gt))
    expect = np.array([0, 0, 0, 0.1, 0.1, 0, 0, 0, 0, 0])
    np.testing.assert_allclose(res.trans_errors_m, expect, atol=1e-12)
    assert res.trans_mean_m == pytest.approx(0.02)
    assert res.trans_std_m == pytest.approx(np.std(expect, ddof=1))  # the tool's sample std (n - 1)
    assert res.trans_sq_mean_m2 == pytest.approx(0.002)
    assert res.trans_sq_std_m2 == pytest.approx(np.std(expect ** 2, ddof=1))
    assert res.rot_mean_deg == pytest.approx(0.0, abs=1e-9)


def test_a_2_degree_yaw_error():
    gt = _traj(n=2)
    rel = _consecutive(gt)
    est = gt.copy()
    _set_yaw(est, 1, math.radians(2.0))  # the end pose turned, not moved: pure rotational error
    res = relations_error(est, rel)
    assert res.rot_mean_deg == pytest.approx(2.0) and res.rot_sq_mean_deg2 == pytest.approx(4.0)
    assert res.rot_std_deg == 0.0 and res.trans_mean_m == pytest.approx(0.0, abs=1e-12)
    _set_yaw(est, 1, math.radians(-4.0))  # -2 deg: the error is absolute
    assert relations_error(est, rel).rot_mean_deg == pytest.approx(2.0)
    # the start pose turned by 2 deg: 2 deg, and the translation seen from it is off by 2 sin(1 deg) * d
    est = gt.copy()
    _set_yaw(est, 0, math.radians(2.0))
    res = relations_error(est, rel)
    d = np.linalg.norm(gt[1, 1:3] - gt[0, 1:3])
    assert res.rot_mean_deg == pytest.approx(2.0) and res.trans_mean_m == pytest.approx(2 * math.sin(math.radians(1)) * d)


def test_angles_wrap_around_pi():
    gt = _traj(n=2)
    rel = [Relation(gt[0, 0], gt[1, 0], 1.0, 0.0, 0.0, 0.0, 0.0, math.radians(179.0))]
    est = gt.copy()
    est[0, 1:8] = [0, 0, 0, 0, 0, 0, 1]
    est[1, 1:8] = [1, 0, 0, *Rotation.from_euler("z", math.radians(-179.0)).as_quat()]
    assert relations_error(est, rel).rot_mean_deg == pytest.approx(2.0)


def test_translational_error_is_the_translation_of_relation_inverse_times_estimate():
    rng = np.random.default_rng(3)
    gt = _traj(n=30, dt=0.5)
    est = gt.copy()
    est[:, 1:3] += rng.normal(0, 0.05, (30, 2))
    for k in range(30):
        _set_yaw(est, k, rng.normal(0, 0.03))
    rel = relations_from_trajectory(gt, pairs=[(gt[i, 0], gt[j, 0]) for i, j in rng.integers(0, 30, (40, 2))])
    res = relations_error(est, rel)

    def se2(x, y, th):
        return np.array([[np.cos(th), -np.sin(th), x], [np.sin(th), np.cos(th), y], [0, 0, 1]])

    yaw = Rotation.from_quat(est[:, 4:8]).as_euler("zyx")[:, 0]
    index = {t: i for i, t in enumerate(est[:, 0])}
    trans, rot = [], []
    for r in rel:
        i, j = index[r.t1], index[r.t2]
        e = np.linalg.inv(se2(est[i, 1], est[i, 2], yaw[i])) @ se2(est[j, 1], est[j, 2], yaw[j])
        err = np.linalg.inv(se2(r.x, r.y, r.yaw)) @ e
        trans.append(np.hypot(err[0, 2], err[1, 2]))
        rot.append(abs(math.degrees(math.atan2(err[1, 0], err[0, 0]))))
    np.testing.assert_allclose(res.trans_errors_m, trans, atol=1e-12)
    np.testing.assert_allclose(res.rot_errors_deg, rot, atol=1e-9)


def test_gaps_in_the_trajectory_leave_relations_unscored():
    gt = _traj(n=21, dt=0.5)
    rel = _consecutive(gt)  # 20 relations
    est = np.delete(gt, [7, 8, 15], axis=0)  # relations 6-7, 7-8, 8-9, 14-15, 15-16 lose a pose
    res = relations_error(est, rel)
    assert res.count_total == 20 and res.count_scored == 15 and res.fraction_scorable == pytest.approx(0.75)
    assert list(np.nonzero(~res.scored)[0]) == [6, 7, 8, 14, 15]
    assert res.trans_mean_m == pytest.approx(0.0, abs=1e-9)
    # a trajectory sampled 60 ms off the relation stamps: nearest pose within max_dt, never interpolated
    shifted = gt.copy()
    shifted[:, 0] += 0.06
    assert relations_error(shifted, rel).count_scored == 20
    with pytest.raises(MapgError, match="none of the 20 relations can be scored"):
        relations_error(shifted, rel, max_dt_s=0.05)


def test_bad_inputs_are_one_sentence(tmp_path):
    gt = _traj()
    rel = _consecutive(gt)
    with pytest.raises(MapgError, match="no poses"):
        relations_error(np.zeros((0, 8)), rel)
    with pytest.raises(MapgError, match="8 columns"):
        relations_error(np.zeros((3, 7)), rel)
    with pytest.raises(MapgError, match="no relations"):
        relations_error(gt, [])
    with pytest.raises(MapgError, match="does not exist"):
        load_relations(tmp_path / "none.relations")
    bad = tmp_path / "bad.relations"
    bad.write_text("# t1 t2 x y z roll pitch yaw\n\n1 2 0 0 0 0 0 0\n3 4 0.1 0.2 zero 0 0 0\n")
    with pytest.raises(MapgError, match=r"line 4 is not a relation") as exc:
        load_relations(bad)
    assert "\n" not in str(exc.value)
    bad.write_text("1 2 0 0 0 0 0\n")
    with pytest.raises(MapgError, match="line 1"):
        load_relations(bad)
    bad.write_text("1 2 0 0 0 0 0 nan\n")
    with pytest.raises(MapgError, match="line 1 contains NaN"):
        load_relations(bad)
    bad.write_text("# only a comment\n")
    with pytest.raises(MapgError, match="contains no relations"):
        load_relations(bad)


def test_write_and_load_round_trip_skips_comments_and_blank_lines(tmp_path):
    gt = _traj()
    rel = _consecutive(gt)
    p = write_relations(tmp_path / "a.relations", rel)
    lines = p.read_text().splitlines()
    assert lines[0].startswith("#") and len(lines) == 1 + len(rel)
    p.write_text(p.read_text().replace("\n", "\n\n", 3) + "# trailing comment\n")
    back = load_relations(p)
    np.testing.assert_allclose(np.asarray(back), np.asarray(rel), atol=1e-6)
    assert not list(tmp_path.glob("*.tmp*"))  # atomic: no temp file left


def test_relations_from_ground_truth_rule_is_deterministic_local_plus_revisits():
    gt = load_tum(REPO / "logs/default.gt.json")
    rel = relations_from_trajectory(gt)
    assert rel == relations_from_trajectory(gt.copy())
    dt = np.array([r.t2 - r.t1 for r in rel])
    revisits = [r for r in rel if r.t2 - r.t1 >= 10.0]
    assert len(rel) > 60 and 5 <= len(revisits) < len(rel) / 2
    assert all(math.hypot(r.x, r.y) <= 1.5 + 1e-9 for r in revisits)
    assert np.all(dt > 0) and all(r.z == r.roll == r.pitch == 0.0 for r in rel)
    assert [(r.t1, r.t2) for r in rel] == sorted((r.t1, r.t2) for r in rel)
    res = relations_error(gt, rel)
    assert res.fraction_scorable == 1.0 and res.trans_mean_m < 1e-9


def test_the_committed_default_relations_are_the_ground_truth_s(tmp_path):
    gt = load_tum(REPO / "logs/default.gt.json")
    fresh = write_relations(tmp_path / "default.relations", relations_from_trajectory(gt))
    assert fresh.read_bytes() == (REPO / "logs/default.relations").read_bytes()
    res = relations_error(gt, load_relations(REPO / "logs/default.relations"))
    assert res.count_scored == res.count_total and res.trans_mean_m < 1e-8 and res.rot_mean_deg < 1e-6


def test_mapg_sim_writes_relations_and_ground_truth_scores_zero(tmp_path):
    from mapg_robot.cli.sim_cmd import sim

    out = tmp_path / "s.mcap"
    sim(seed=2, out=out, profile="default", duration=6.0, config=None)
    rel_path = tmp_path / "s.relations"
    assert rel_path.is_file()
    rel = load_relations(rel_path)
    assert len(rel) >= 3
    res = relations_error(load_tum(tmp_path / "s.gt.json"), rel)
    assert res.fraction_scorable == 1.0
    assert res.trans_mean_m == pytest.approx(0.0, abs=1e-8) and res.rot_mean_deg == pytest.approx(0.0, abs=1e-6)


# --- the command line ----------------------------------------------------------------------------

def _mapg(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "mapg_robot", *args], capture_output=True, text=True, timeout=120,
                          cwd=REPO, env=dict(os.environ, COLUMNS="160"))


def _one_sentence_error(p: subprocess.CompletedProcess) -> str:
    assert p.returncode == 1, p.stderr
    assert "Traceback" not in p.stderr + p.stdout
    lines = [line for line in p.stderr.strip().splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("error:"), p.stderr
    return lines[0]


def test_cli_relations_table_json_and_errors(tmp_path):
    gt = _traj()
    est = gt.copy()
    est[4, 1] += 0.1
    traj = write_tum(tmp_path / "est.tum", est)
    rel = write_relations(tmp_path / "x.relations", _consecutive(gt))

    p = _mapg("eval-traj", str(traj), "--relations", str(rel))
    assert p.returncode == 0, p.stderr
    assert "10 / 10" in p.stdout and "0.02000" in p.stdout and "translational, squared" in p.stdout
    assert "rotational, absolute" in p.stdout and "deg²" in p.stdout

    p = _mapg("eval-traj", str(traj), "--relations", str(rel), "--json")
    assert p.returncode == 0, p.stderr
    doc = json.loads(p.stdout)["relations"]
    assert doc["count_scored"] == 10 and doc["trans_mean_m"] == pytest.approx(0.02, abs=1e-6)
    assert doc["trans_sq_mean_m2"] == pytest.approx(0.002, abs=1e-6) and doc["max_dt_s"] == 0.1

    bad = tmp_path / "bad.relations"
    bad.write_text("1 2 3\n")
    assert "line 1" in _one_sentence_error(_mapg("eval-traj", str(traj), "--relations", str(bad)))
    assert "does not exist" in _one_sentence_error(_mapg("eval-traj", str(traj), "--relations", str(tmp_path / "no")))
    empty = tmp_path / "empty.tum"
    empty.write_text("")
    assert "not a TUM trajectory" in _one_sentence_error(_mapg("eval-traj", str(empty), "--relations", str(rel)))
    far = est.copy()
    far[:, 0] += 1000
    msg = _one_sentence_error(_mapg("eval-traj", str(write_tum(tmp_path / "far.tum", far)), "--relations", str(rel)))
    assert "none of the 10 relations can be scored" in msg
    assert _mapg("eval-traj", str(traj)).returncode == 2  # neither GT nor --relations: a usage error


def test_cli_ate_usage_still_works(tmp_path):
    gt = _traj(n=200, dt=0.1)
    traj = write_tum(tmp_path / "est.tum", gt)
    ref = write_tum(tmp_path / "gt.tum", gt)
    p = _mapg("eval-traj", str(traj), str(ref))
    assert p.returncode == 0, p.stderr
    assert "ATE RMSE" in p.stdout and "200" in p.stdout
