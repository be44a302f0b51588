"""Spatial Agent kernels and frames of reference: known answers derived from the formulas."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mapg_robot.config.spatial import SpatialConfig
from mapg_robot.grounding import frames as F
from mapg_robot.grounding import kernels as K
from mapg_robot.grounding.frames import AnchorGeom, choose_frame
from mapg_robot.scenegraph.model import ObjectNode


def anchor(x=0.0, y=0.0, z=0.5, size=(0.6, 0.8, 1.0), yaw=0.0, front=True, oid="thing_1") -> AnchorGeom:
    return AnchorGeom.from_object(ObjectNode(oid, {oid.split("_")[0]: 1.0}, [x, y, z], list(size), yaw, front))


def close(u, v, tol=1e-9) -> bool:
    return bool(np.allclose(np.asarray(u, float), np.asarray(v, float), atol=tol))


# ---------------------------------------------------------------- frames and directions
@pytest.mark.parametrize("pred, expected", [
    ("in_front_of", (0, 1)), ("behind", (0, -1)), ("left_of", (-1, 0)), ("right_of", (1, 0))])
def test_intrinsic_directions_yaw_half_pi(pred, expected):
    # yaw = pi/2: the object's +x (front) is map +y, its +y (left) is map -x, so its right is map +x.
    fc = choose_frame(pred, "intrinsic", anchor(yaw=math.pi / 2), None)
    assert fc.frame == "intrinsic"
    assert close(fc.direction[:2], expected)


@pytest.mark.parametrize("pred, expected", [
    ("in_front_of", (0, -1)), ("behind", (0, 1)), ("left_of", (-1, 0)), ("right_of", (1, 0))])
def test_relative_directions_viewer_south(pred, expected):
    # viewer at (0, -5) looks along +y: X's front faces the viewer (-y); the viewer's left is -x.
    fc = choose_frame(pred, "relative", anchor(), np.array([0.0, -5.0]))
    assert fc.frame == "relative"
    assert close(fc.direction[:2], expected)


@pytest.mark.parametrize("pred, expected", [
    ("in_front_of", (0, -1)), ("behind", (0, 1)), ("left_of", (-1, 0)), ("right_of", (1, 0))])
def test_absolute_frame_is_the_map_seen_from_the_south(pred, expected):
    fc = choose_frame(pred, "absolute", anchor(yaw=1.0), np.array([3.0, 3.0]))
    assert fc.frame == "absolute"
    assert close(fc.direction[:2], expected)


def test_compass_and_map_heading():
    assert close(F.compass_choice("north_of").direction[:2], (0, 1))
    assert close(F.compass_choice("east_of").direction[:2], (1, 0))
    cfg = SpatialConfig(north_heading=0.0)  # north = map +x
    assert close(F.compass_choice("north_of", cfg).direction[:2], (1, 0))
    assert close(F.compass_choice("east_of", cfg).direction[:2], (0, -1))
    assert close(F.vertical_choice("above").direction, (0, 0, 1))
    assert close(F.vertical_choice("below").direction, (0, 0, -1))


def test_auto_defaults_follow_design_notes():
    viewer = np.array([0.0, -5.0])
    assert choose_frame("in_front_of", "auto", anchor(), viewer).frame == "intrinsic"
    assert choose_frame("in_front_of", "auto", anchor(front=False), viewer).frame == "relative"
    assert choose_frame("left_of", "auto", anchor(), viewer).frame == "relative"
    # without a viewer: left/right fall back to the anchor's own frame, then to the map
    assert choose_frame("left_of", "auto", anchor(), None).frame == "intrinsic"
    assert choose_frame("left_of", "auto", anchor(front=False), None).frame == "absolute"
    # a requested intrinsic frame on an object without a front falls back, and says so
    fc = choose_frame("left_of", "intrinsic", anchor(front=False), viewer)
    assert fc.frame == "relative" and "no front" in fc.reason


def test_frame_ambiguity_flag():
    # the anchor faces the viewer (front = -y, viewer south): its own left is the viewer's right
    a = anchor(yaw=-math.pi / 2)
    viewer = np.array([0.0, -5.0])
    fc = choose_frame("left_of", "auto", a, viewer)
    assert fc.frame == "relative" and fc.ambiguous
    assert fc.alternative["frame"] == "intrinsic" and fc.alternative["angle_deg"] == pytest.approx(180.0)
    # a cue decides: no flag
    assert not choose_frame("left_of", "relative", a, viewer).ambiguous
    assert not choose_frame("left_of", "intrinsic", a, viewer).ambiguous
    # viewer behind the anchor: the readings agree
    assert not choose_frame("left_of", "auto", anchor(yaw=math.pi / 2), viewer).ambiguous
    # front/behind: intrinsic front (+y) vs the side facing a viewer in the south (-y)
    assert choose_frame("in_front_of", "auto", anchor(yaw=math.pi / 2), viewer).ambiguous
    # readings 90 degrees apart are not flagged (threshold is "more than 90")
    assert not choose_frame("in_front_of", "auto", anchor(yaw=0.0), viewer).ambiguous
    # no front: only one reading exists
    assert not choose_frame("left_of", "auto", anchor(front=False), viewer).ambiguous


def test_viewer_on_the_anchor_has_no_line_of_sight():
    fc = choose_frame("left_of", "relative", anchor(front=True), np.array([0.0, 0.0]))
    assert fc.frame == "intrinsic" and "no viewer" in fc.reason


# ---------------------------------------------------------------- vMF and metric kernels
def test_vmf_peaks_at_mean_direction_and_matches_formula():
    theta = np.linspace(-math.pi, math.pi, 721)
    x, y = 3.0 * np.cos(theta), 3.0 * np.sin(theta)
    mu = F.unit_direction(0.7)
    ll = K.vmf(x, y, 0.0, np.zeros(3), mu, 5.0)
    assert theta[np.argmax(ll)] == pytest.approx(0.7, abs=0.01)
    assert ll.max() == pytest.approx(0.0, abs=1e-4)
    assert K.vmf(np.array([-3 * math.cos(0.7)]), np.array([-3 * math.sin(0.7)]), 0.0, np.zeros(3), mu, 5.0)[0] \
        == pytest.approx(-10.0)
    # the formula: kappa * mu . (x - t)/|x - t|, minus kappa
    p = np.array([1.0, 2.0, 0.5])
    expect = 5.0 * (mu @ (p / np.linalg.norm(p))) - 5.0
    assert K.vmf(p[:1], p[1:2], p[2], np.zeros(3), mu, 5.0)[0] == pytest.approx(expect)
    hor, r = K.vmf_xy(x, y, np.zeros(2), mu[:2], 5.0)
    assert np.allclose(hor, ll) and np.allclose(r, 3.0)


def test_metric_ring_peaks_at_d0():
    r = np.linspace(0, 5, 5001)
    ll = K.metric(r, 2.0, 0.2)
    assert r[np.argmax(ll)] == pytest.approx(2.0, abs=1e-3)
    assert K.metric(np.array([2.2]), 2.0, 0.2)[0] == pytest.approx(-0.5)


def test_sigma_grows_with_distance_and_hedges():
    assert K.sigma_for(0.3, 0.1, 0.1) == pytest.approx(0.1)
    assert K.sigma_for(3.0, 0.1, 0.1) == pytest.approx(0.3)
    assert K.sigma_for(3.0, 0.1, 0.1, hedged=True, hedge_factor=2.0) == pytest.approx(0.6)


def test_near_ring_beyond_the_surface():
    a = anchor(size=(1.0, 2.0, 1.0))
    x = np.linspace(0, 3, 3001)
    ll = K.near(x, np.zeros_like(x), a, 0.7, 0.2)
    assert x[np.argmax(ll)] == pytest.approx(0.5 + 0.7, abs=2e-3)
    assert K.near_gap(anchor(size=(0.3, 0.3, 1))) == 0.5 and K.near_gap(anchor(size=(3, 1, 1))) == 1.0


def test_between_midpoint_and_offset():
    p, q = np.array([0.0, 0.0]), np.array([4.0, 2.0])
    xs, ys = np.meshgrid(np.linspace(-1, 5, 601), np.linspace(-2, 4, 601))
    ll = K.between(xs, ys, p, q, 0.3, 0.5)
    i = np.unravel_index(np.argmax(ll), ll.shape)
    assert close((xs[i], ys[i]), (2.0, 1.0), 0.011)
    ll1 = K.between(xs, ys, p, q, 0.3, 0.5, s0=1.0)
    i = np.unravel_index(np.argmax(ll1), ll1.shape)
    assert close((xs[i], ys[i]), np.array([4.0, 2.0]) / math.hypot(4, 2), 0.011)


def test_on_top_is_the_footprint():
    a = anchor(x=1.0, y=1.0, size=(1.0, 0.5, 0.8), yaw=math.pi / 2)  # footprint 0.5 (x) by 1.0 (y)
    assert np.isneginf(K.on_top(np.array([1.4]), np.array([1.0]), a, 0.5))[0]
    assert np.isfinite(K.on_top(np.array([1.2]), np.array([1.45]), a, 0.5))[0]
    assert K.on_top(np.array([1.0]), np.array([1.0]), a, 0.5)[0] == 0.0


def test_box_distance_and_ray_exit():
    a = anchor(size=(2.0, 1.0, 1.0), yaw=math.pi / 2)  # 1 m along map x, 2 m along map y
    assert K.box_surface_distance(np.array([1.5]), np.array([0.0]), a)[0] == pytest.approx(1.0)
    assert K.box_surface_distance(np.array([0.0]), np.array([0.0]), a)[0] == 0.0
    assert a.ray_exit(np.array([1.0, 0.0])) == pytest.approx(0.5)
    assert a.ray_exit(np.array([0.0, 1.0])) == pytest.approx(1.0)
    assert K.default_directional_offset(a, np.array([1.0, 0.0]), 1.0, "center") == pytest.approx(1.5)
    assert K.default_directional_offset(a, np.array([1.0, 0.0]), 1.0, "surface") == pytest.approx(1.0)


def test_extremal_and_region():
    a = anchor()
    x = np.array([0.5, 1.0, 2.0])
    y = np.zeros(3)
    assert np.all(np.diff(K.extremal(x, y, a, 0.5, closest=True)) < 0)
    assert np.all(np.diff(K.extremal(x, y, a, 0.5, closest=False)) > 0)
    d = K.polygon_outside_distance_grid(np.array([[0, 0], [1, 0], [1, 1], [0, 1]]), -1.0, -1.0, (60, 60), 0.05)
    assert d[30, 30] == 0.0 and d[30, 10] == pytest.approx(0.5, abs=0.06)
