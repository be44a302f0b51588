"""The collision monitor's pure core (mapg_robot/safety/): known answers, no bus, no clock."""

from __future__ import annotations

import math

import numpy as np
import pytest

from drivers.base import BaseCommand
from mapg_robot.config.collision import CollisionMonitorConfig, CollisionPolygonConfig, CollisionSourceConfig
from mapg_robot.errors import ConfigError
from mapg_robot.safety.approach import circle_contact_times, discrete_time_to_collision, time_to_collision
from mapg_robot.safety.monitor import CollisionMonitor
from mapg_robot.safety.points import SourcePoints, depth_points_base, scan_points_base
from mapg_robot.safety.shapes import Shape

R = 0.44
NOW = 100.0
SCAN = CollisionSourceConfig(name="scan", type="scan", topic="/scan", timeout_s=0.5)


def monitor(*polygons, sources=(SCAN,), compensation=False) -> CollisionMonitor:
    cfg = CollisionMonitorConfig(enabled=True, polygons=list(polygons), sources=list(sources),
                                 motion_compensation=compensation)
    return CollisionMonitor(cfg, R)


def wall_at(x: float, n: int = 41, half: float = 1.0) -> np.ndarray:
    return np.stack([np.full(n, x), np.linspace(-half, half, n)], axis=1)


def fresh(points, age_s: float = 0.05) -> dict:
    return {"scan": SourcePoints(np.asarray(points, dtype=float), NOW - age_s)}


STOP = CollisionPolygonConfig(name="stop", action="stop", points=[(0, -R), (0.6, -R), (0.6, R), (0, R)])
SLOW = CollisionPolygonConfig(name="slow", action="slowdown", slowdown_ratio=0.4, frame="travel",
                              points=[(0, -0.6), (1.0, -0.6), (1.0, 0.6), (0, 0.6)])
APPROACH = CollisionPolygonConfig(name="approach", action="approach", radius=R, time_before_collision_s=1.0)


def test_polygon_and_circle_contain_known_points():
    square = Shape(points=[(0, 0), (1, 0), (1, 1), (0, 1)])
    pts = np.array([[0.5, 0.5], [1.5, 0.5], [-0.1, 0.2], [0.99, 0.01]])
    assert square.contains(pts).tolist() == [True, False, False, True]
    assert Shape(points=[(0, 1), (1, 1), (1, 0), (0, 0)]).contains(pts).tolist() == [True, False, False, True]
    concave = Shape(points=[(0, 0), (2, 0), (2, 2), (1, 1), (0, 2)])  # a notch from the top
    assert concave.contains(np.array([[1.0, 1.5], [0.5, 1.2], [1.0, 0.5]])).tolist() == [False, True, True]
    assert Shape(radius=0.5).contains(np.array([[0.3, 0.3], [0.4, 0.4]])).tolist() == [True, False]


def test_stop_polygon_zeroes_and_names_polygon_source_and_nearest_point():
    m = monitor(STOP)
    out, a = m.check(BaseCommand(0.3, 0.0, 0.1), fresh(wall_at(0.55)), NOW)
    assert out == BaseCommand() and a.action == "stop" and a.polygon == "stop" and a.source == "scan"
    assert a.nearest_m == pytest.approx(0.55 - R, abs=1e-9) and a.cmd_out == BaseCommand()
    out, a = m.check(BaseCommand(0.3, 0.0, 0.0), fresh(wall_at(0.65)), NOW)  # beyond the polygon
    assert out == BaseCommand(0.3, 0.0, 0.0) and a.action == "pass" and a.polygon is None


def test_min_points_ignores_a_lone_return():
    m = monitor(STOP)
    _, a = m.check(BaseCommand(0.3, 0, 0), fresh([[0.5, 0.0], [0.5, 0.01], [3, 3]]), NOW)
    assert a.action == "pass"  # two points < min_points 3
    _, a = m.check(BaseCommand(0.3, 0, 0), fresh([[0.5, 0.0], [0.5, 0.01], [0.5, -0.01]]), NOW)
    assert a.action == "stop"


def test_travel_slowdown_follows_the_commanded_direction():
    m = monitor(SLOW)
    side = np.array([[0.0, 0.8 + 0.01 * i] for i in range(5)])  # obstacle to the left, 0.8 m
    out, a = m.check(BaseCommand(0.5, 0.0, 0.0), fresh(side), NOW)  # driving forward: not in the way
    assert a.action == "pass" and out == BaseCommand(0.5, 0.0, 0.0)
    out, a = m.check(BaseCommand(0.0, 0.5, 0.2), fresh(side), NOW)  # driving left: towards it
    assert a.action == "slowdown" and a.ratio == pytest.approx(0.4)
    assert out == pytest.approx(BaseCommand(0.0, 0.2, 0.08))
    _, a = m.check(BaseCommand(0.0, 0.0, 1.0), fresh(side), NOW)  # turning in place: a travel polygon is idle
    assert a.action == "pass"


def test_robot_body_points_are_ignored():
    m = monitor(STOP, APPROACH)
    ring = R * 0.9 * np.stack([np.cos(np.linspace(0, 6.2, 50)), np.sin(np.linspace(0, 6.2, 50))], axis=1)
    out, a = m.check(BaseCommand(0.5, 0.0, 0.0), fresh(ring), NOW)
    assert a.action == "pass" and out == BaseCommand(0.5, 0.0, 0.0) and a.nearest_m is None


def test_stale_or_silent_source_stops():
    m = monitor(STOP)
    out, a = m.check(BaseCommand(0.2, 0, 0), fresh(wall_at(3.0), age_s=0.6), NOW)
    assert out == BaseCommand() and a.action == "stop" and a.source == "scan" and "0.60 s" in a.reason
    out, a = m.check(BaseCommand(0.2, 0, 0), {"scan": None}, NOW)
    assert out == BaseCommand() and a.action == "stop" and "nothing yet" in a.reason
    _, a = m.check(BaseCommand(0.2, 0, 0), fresh(wall_at(3.0), age_s=0.4), NOW)
    assert a.action == "pass"


def test_a_source_whose_samples_cannot_be_used_says_why_it_stops():
    """A sensor that sends, but whose samples are unusable (no /joint_states for a head camera), is not
    'silent': the stop names the reason, so an operator knows what to start."""
    m = monitor(STOP)
    why = "no /joint_states for head_joint1 yet"
    out, a = m.check(BaseCommand(0.2, 0, 0), {"scan": None}, NOW, errors={"scan": why})
    assert out == BaseCommand() and a.action == "stop"
    assert "no usable sample yet" in a.reason and why in a.reason and "nothing" not in a.reason
    _, a = m.check(BaseCommand(0.2, 0, 0), fresh(wall_at(3.0), age_s=0.6), NOW, errors={"scan": why})
    assert "no usable sample for 0.60 s" in a.reason and why in a.reason


def test_approach_scales_so_contact_stays_time_before_collision_away():
    m = monitor(APPROACH)
    # head-on at 0.5 m/s, a wall 0.30 m beyond the footprint: contact in ~0.6 s (the 3rd point, min_points,
    # is 5 cm off the axis: 0.606 s) -> the command is scaled by t / 1.0 s
    out, a = m.check(BaseCommand(0.5, 0.0, 0.0), fresh(wall_at(R + 0.30)), NOW)
    t = (R + 0.30 - math.sqrt(R**2 - 0.05**2)) / 0.5
    assert a.action == "approach" and a.time_to_collision_s == pytest.approx(t, abs=1e-6)
    assert out.vx == pytest.approx(0.5 * t, abs=1e-6) and a.ratio == pytest.approx(t, abs=1e-6)
    # at the limited speed the contact is exactly time_before_collision_s away
    assert (0.5 * t / out.vx) == pytest.approx(APPROACH.time_before_collision_s, abs=1e-6)
    # far enough: more than 1 s to contact -> untouched; backing away: untouched
    assert m.check(BaseCommand(0.5, 0, 0), fresh(wall_at(R + 0.6)), NOW)[1].action == "pass"
    assert m.check(BaseCommand(-0.5, 0, 0), fresh(wall_at(R + 0.05)), NOW)[1].action == "pass"


def test_approach_lets_the_base_drive_along_a_wall_and_away_from_what_is_already_close():
    m = monitor(CollisionPolygonConfig(name="approach", action="approach", radius=R + 0.02))
    wall = np.stack([np.linspace(-2, 2, 200), np.full(200, R + 0.03)], axis=1)  # 3 cm beside: outside the pad
    assert m.check(BaseCommand(0.4, 0.0, 0.0), fresh(wall), NOW)[1].action == "pass"
    _, a = m.check(BaseCommand(0.4, 0.2, 0.0), fresh(wall), NOW)  # drifting into it: limited
    assert a.action == "approach" and a.ratio < 0.2
    post = np.array([[0.0, R + 0.01], [0.005, R + 0.01], [-0.005, R + 0.01]])  # 1 cm beside: inside the pad
    assert m.check(BaseCommand(0.4, 0.0, 0.0), fresh(post), NOW)[1].action == "pass"  # driving past it
    assert m.check(BaseCommand(0.0, -0.3, 0.0), fresh(post), NOW)[1].action == "pass"  # away from it
    out, a = m.check(BaseCommand(0.0, 0.3, 0.0), fresh(post), NOW)  # into it
    assert a.action == "approach" and out.vy < 0.01


def test_closed_form_circle_contact_matches_the_projection():
    rng = np.random.default_rng(3)
    shape = Shape(radius=0.46)
    for k in range(200):
        pts = rng.uniform(-2, 2, (40, 2))
        twist = (rng.uniform(-0.6, 0.6), rng.uniform(-0.6, 0.6), rng.uniform(-1.5, 1.5) if k % 2 else 0.0)
        t_exact, _ = time_to_collision(pts, twist, shape, 1.5, 0.001, 1)
        t_steps, _ = discrete_time_to_collision(pts, twist, shape, 1.5, 0.001, 1)
        assert math.isinf(t_exact) == math.isinf(t_steps)
        if not math.isinf(t_exact):
            assert t_steps <= t_exact <= t_steps + 0.0011
    # straight ahead, 1 m away, 0.5 m/s: the 0.46 m circle touches after (1 - 0.46) / 0.5 s
    assert circle_contact_times(np.array([[1.0, 0.0]]), (0.5, 0, 0), np.array([0.46]))[0] == pytest.approx(1.08)


def test_motion_compensation_carries_old_points_to_now():
    m = monitor(STOP, compensation=True)
    # a wall 0.62 m ahead seen 0.2 s ago while driving 0.5 m/s: now 0.52 m -> inside the 0.6 m stop polygon
    _, a = m.check(BaseCommand(0.5, 0, 0), fresh(wall_at(0.62), age_s=0.2), NOW, velocity=BaseCommand(0.5, 0, 0))
    assert a.action == "stop" and a.nearest_m == pytest.approx(0.52 - R, abs=1e-6)


def test_scan_and_depth_points_land_in_base_link():
    T = np.eye(4)
    T[:3, :3] = [[0, -1, 0], [1, 0, 0], [0, 0, 1]]  # facing +y (the left lidar)
    T[:3, 3] = [-0.1, 0.24, 0.34]
    pts = scan_points_base([1.0, np.inf, 2.0], -math.pi / 2, math.pi / 2, 0.05, 20.0, T)
    assert pts == pytest.approx(np.array([[0.9, 0.24], [-2.1, 0.24]]))  # ahead, behind; the 2nd beam is invalid
    # a camera at 1 m looking along +x (optical z = base x, optical y = down)
    Tc = np.eye(4)
    Tc[:3, :3] = [[0, 0, 1], [-1, 0, 0], [0, -1, 0]]
    Tc[:3, 3] = [0, 0, 1.0]
    K = np.array([[10.0, 0, 2.0], [0, 10.0, 2.0], [0, 0, 1]])
    depth = np.full((5, 5), 2.0, dtype=np.float32)
    depth[4, :] = np.nan
    p = depth_points_base(depth, K, Tc, 25, 0.9, 1.05, 3.0)  # rows 2 (z = 1.0) and 1 (z = 1.2: above) ...
    assert len(p) == 5 and np.allclose(p[:, 0], 2.0)  # ... only the centre row is between 0.9 and 1.05 m


def test_bad_config_is_one_sentence(tmp_path):
    from mapg_robot.config.app import load_config

    bad = tmp_path / "c.yaml"
    bad.write_text("collision_monitor:\n  polygons:\n    - {name: s, action: stop}\n")
    with pytest.raises(ConfigError) as err:
        load_config(bad)
    assert "collision_monitor.polygons" in str(err.value) and "points or radius" in str(err.value)
    bad.write_text("collision_monitor:\n  sources:\n    - {name: d, type: depth, topic: /d}\n")
    with pytest.raises(ConfigError, match="info_topic"):
        load_config(bad)
    cfg = load_config(None)
    assert [p.name for p in cfg.collision_monitor.polygons] == ["stop", "slowdown", "approach"]
    assert [s.topic for s in cfg.collision_monitor.sources][:2] == ["/scan_left", "/scan_right"]


def test_config_dump_shows_the_section_and_the_robot_config_turns_it_on():
    import subprocess
    import sys

    from tests.conftest import REPO

    out = subprocess.run([sys.executable, "-m", "mapg_robot", "config", "dump", "-c", "configs/ai_worker.yaml"],
                         capture_output=True, text=True, timeout=60, cwd=REPO)
    assert out.returncode == 0, out.stderr
    section = out.stdout[out.stdout.index("collision_monitor:"):]
    assert "enabled: true" in section.splitlines()[1] and "time_before_collision_s: 1.2" in section
