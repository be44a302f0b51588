"""Trajectory metrics with evo: known answers."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from mapg_robot.errors import MapgError
from mapg_robot.eval.trajectory import load_tum, trajectory_errors, write_tum
from tests.conftest import REPO


def _circle(n=200, noise=0.0, seed=0):
    rng = np.random.default_rng(seed)
    t = np.linspace(0, 20, n) + 1.7e9
    a = np.linspace(0, 2 * np.pi, n)
    xyz = np.stack([3 * np.cos(a), 3 * np.sin(a), np.zeros(n)], 1) + rng.normal(0, noise, (n, 3)) * [1, 1, 0]
    q = Rotation.from_euler("z", (a + np.pi / 2)[:, None]).as_quat()
    return np.column_stack([t, xyz, q])


def test_identical_is_zero():
    ref = _circle()
    e = trajectory_errors(ref.copy(), ref)
    assert e.ate_rmse_m == pytest.approx(0, abs=1e-9) and e.matched_poses == 200


def test_rigid_offset_is_aligned_away():
    ref = _circle()
    est = ref.copy()
    R = Rotation.from_euler("z", 0.7)
    est[:, 1:4] = R.apply(ref[:, 1:4]) + [5.0, -2.0, 0.0]
    est[:, 4:8] = (R * Rotation.from_quat(ref[:, 4:8])).as_quat()
    assert trajectory_errors(est, ref).ate_rmse_m == pytest.approx(0, abs=1e-6)


def test_known_noise_level():
    ref = _circle(n=2000)
    est = _circle(n=2000, noise=0.05, seed=1)
    e = trajectory_errors(est, ref)
    assert e.ate_rmse_m == pytest.approx(0.05 * np.sqrt(2), rel=0.1)


def test_tum_round_trip_and_sidecar(tmp_path):
    ref = _circle()
    p = write_tum(tmp_path / "a.tum", ref)
    np.testing.assert_allclose(load_tum(p), ref, atol=1e-6)
    gt = load_tum(REPO / "logs/default.gt.json")
    assert gt.shape[1] == 8 and len(gt) > 1000


def test_bad_inputs(tmp_path):
    bad = tmp_path / "bad.tum"
    bad.write_text("1 2 3\n")
    with pytest.raises(MapgError, match="not a TUM trajectory"):
        load_tum(bad)
    with pytest.raises(MapgError, match="does not exist"):
        load_tum(tmp_path / "none.tum")
    far = _circle()
    far[:, 0] += 1000
    with pytest.raises(MapgError, match="share no stamps|match in time"):
        trajectory_errors(far, _circle())
