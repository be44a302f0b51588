"""Simulated route and ground-truth trajectory: collision-free, visits every room, has a loop."""

from __future__ import annotations

import numpy as np
import pytest

from mapg_robot.config.robot import RobotConfig
from mapg_robot.config.sim import SimConfig
from mapg_robot.sim.occupancy import clearance_m
from mapg_robot.sim.record import plan

FOOTPRINT = 0.44


@pytest.fixture(scope="module", params=[7, 3])
def run(request):
    return plan(SimConfig(seed=request.param), RobotConfig())


def test_trajectory_keeps_the_footprint_clear(run):
    w, tr = run.world, run.trajectory
    clear = clearance_m(w.occupied | ~w.known, w.grid.resolution)
    rc = w.grid.cell_of(tr.xy)
    # cell-center distances under-estimate by at most one cell diagonal
    assert clear[rc[:, 0], rc[:, 1]].min() >= FOOTPRINT + 0.5 * w.grid.resolution


def test_route_visits_every_room(run):
    xy = run.trajectory.xy
    for room in run.world.layout.rooms:
        x0, y0, x1, y1 = room.rect
        inside = (xy[:, 0] > x0 + 0.3) & (xy[:, 0] < x1 - 0.3) & (xy[:, 1] > y0 + 0.3) & (xy[:, 1] < y1 - 0.3)
        assert inside.any(), room.id


def _loops(xy: np.ndarray, t: np.ndarray, min_gap_s: float = 20.0, near: float = 0.4, min_area: float = 4.0):
    """(i, j) where the robot is back within `near` m after `min_gap_s` and the closed path between
    encloses at least `min_area` m^2 (a real cycle through the map, not driving back the same way)."""
    idx = np.arange(0, len(xy), 10)
    P = xy[idx]
    close = np.linalg.norm(P[:, None] - P[None, :], axis=2) <= near
    late = (t[idx][None, :] - t[idx][:, None]) >= min_gap_s
    out = []
    for a, b in zip(*np.nonzero(close & late)):
        seg = xy[idx[a]:idx[b] + 1]
        area = 0.5 * abs(np.dot(seg[:, 0], np.roll(seg[:, 1], -1)) - np.dot(seg[:, 1], np.roll(seg[:, 0], -1)))
        if area >= min_area:
            out.append((int(idx[a]), int(idx[b]), float(area)))
    return out


def test_route_contains_a_loop(run):
    tr = run.trajectory
    loops = _loops(tr.xy, tr.t)
    assert loops, "the robot never comes back to a place along a different way"
    assert max(area for _, _, area in loops) >= 8.0


def test_a_retraced_path_is_not_a_loop():
    x = np.concatenate([np.linspace(0, 5, 300), np.linspace(5, 0, 300)])
    xy = np.stack([x, np.zeros_like(x)], axis=1)
    assert _loops(xy, np.arange(600) * 0.1) == []


def test_motion_limits_and_sample_rate(run):
    tr, m = run.trajectory, SimConfig().motion
    dt = np.diff(tr.t)
    assert np.allclose(dt, 1.0 / m.rate_hz) and 1.0 / dt.max() >= 20.0
    v = tr.body_velocity()
    speed = np.hypot(v[:, 0], v[:, 1])
    assert speed.max() <= m.speed_mps + 1e-6 and 0.4 <= m.speed_mps <= 0.6
    assert np.abs(v[:, 2]).max() <= m.yaw_rate_max + 1e-6
    assert np.abs(np.gradient(speed, tr.t)).max() <= m.accel_mps2 * 1.25
    moving = speed > 0.2
    # heading mostly follows the direction of travel (small crab angle from smoothing)
    assert np.percentile(np.abs(v[moving, 1]) / speed[moving], 95) < 0.15
    assert 60.0 <= tr.duration <= 150.0
    assert np.abs(np.diff(tr.yaw)).max() < 0.1  # no heading jumps
