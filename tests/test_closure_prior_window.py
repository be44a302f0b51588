"""A revisit the local search proposes but whose ICP fails from a poor estimate is searched
correlatively around that estimate (global_closure.py, module doc 0: the prior window)."""

from __future__ import annotations

import math

import numpy as np

from mapg_robot.config.pose_graph import LoopClosureConfig
from mapg_robot.mapping.loop_closure import LoopCloser
from mapg_robot.msgs.geometry import se2_matrix
from tests.test_global_closure import _Kf
from tests.test_map_scan2d import room_scan


def _scan(q, seed: int, variant: int = 0, half: bool = False) -> np.ndarray:
    p = room_scan(*q, n=720, seed=seed, variant=variant)
    return p[p[:, 0] > 0] if half else p  # half: the front half, a 180-degree laser as on fr-clinic


REVISIT = (0.3, 0.1, math.radians(70))
ERROR = se2_matrix(1.6, -1.0, math.radians(14))  # the estimate of the revisit, in its own frame


def _graph(variant_of_revisit: int = 0, half: bool = False):
    """Keyframe 0 in the room; 29 keyframes far away; the newest back in the room, its estimate
    1.9 m / 14 deg off: near enough for the local search (radius 12 m after 300 m), too far for ICP."""
    place = (0.0, 0.0, 0.0)
    kfs = [_Kf(0, 0, se2_matrix(*place), _scan(place, 1, half=half))]
    for k in range(1, 30):
        kfs.append(_Kf(k, k * 2_000_000_000, se2_matrix(30.0 + k, 0.0, 0.0), _scan((0.5, 0.0, 0.1 * k), k + 10, 1, half)))
    kfs.append(_Kf(30, 80_000_000_000, se2_matrix(*REVISIT) @ ERROR, _scan(REVISIT, 99, variant_of_revisit, half)))
    return kfs, [10.0 * k for k in range(len(kfs))]


def _cfg(**kw) -> LoopClosureConfig:
    # FPFH + RANSAC off: on real 2D scans it rarely finds these; the test isolates the window search
    return LoopClosureConfig(exclude_recent_s=1.0, place_every_n_keyframes=1, max_global_per_keyframe=0, **kw)


def test_a_failed_local_icp_is_searched_around_the_estimate_and_closes():
    kfs, path = _graph()
    closer = LoopCloser(_cfg())
    out = closer.detect(kfs, path)
    local = [lc for lc in out if lc.reason.startswith("icp")]
    assert local and local[0].i == 0 and not local[0].accepted, [lc.reason for lc in out]  # ICP from the estimate fails
    acc = [lc for lc in out if lc.accepted]
    assert len(acc) == 1 and acc[0].i == 0 and acc[0].reason.startswith("place (prior window"), [lc.reason for lc in out]
    err = np.linalg.inv(se2_matrix(*REVISIT)) @ acc[0].T_i_j  # keyframe 0 is at the origin
    assert np.hypot(err[0, 3], err[1, 3]) < 0.05 and abs(math.degrees(math.atan2(err[1, 0], err[0, 0]))) < 1.0


def test_the_window_is_the_correction_gate_for_the_travel_capped():
    kfs, path = _graph()
    # caps above the error (1.9 m / 14 deg): closed
    assert any(lc.accepted for lc in LoopCloser(_cfg(prior_window_max_m=2.5, prior_window_max_rad=0.3)).detect(kfs, path))
    # caps below it: the window does not reach the place
    out = LoopCloser(_cfg(prior_window_max_m=0.5, prior_window_max_rad=0.1)).detect(kfs, path)
    win = [lc for lc in out if lc.reason.startswith("place (prior window")]
    assert win and "+-0.5 m / 6 deg" in win[0].reason and not any(lc.accepted for lc in out), [lc.reason for lc in out]
    # a gate below the caps sizes the window: 0.3 m + 0.001 x 300 m, 5 deg + 0.01 deg x 300 m
    out = LoopCloser(_cfg(max_correction_per_m=0.001, max_correction_rad_per_m=math.radians(0.01))).detect(kfs, path)
    win = [lc for lc in out if lc.reason.startswith("place (prior window")]
    assert win and "+-0.6 m / 8 deg" in win[0].reason and not any(lc.accepted for lc in out), [lc.reason for lc in out]
    # the submap: keyframes within 20 m of path of the candidate (10 m a keyframe here)
    assert "keyframes 0-2" in win[0].reason


def test_a_good_prior_is_not_searched_again():
    # 30 m of path: the expected drift (0.3 m) is within ICP's reach, so a failed ICP stands
    kfs, path = _graph()
    path = [1.0 * k for k in range(len(kfs))]
    out = LoopCloser(_cfg()).detect(kfs, path)
    assert not any(lc.reason.startswith("place (prior window") for lc in out), [lc.reason for lc in out]


def test_another_room_under_the_estimate_is_not_closed():
    # 180-degree scans: the local search ranks by overlap (no ring-key filter), so the window runs
    kfs, path = _graph(variant_of_revisit=2, half=True)
    out = LoopCloser(_cfg()).detect(kfs, path)
    assert any(lc.reason.startswith("place (prior window") for lc in out)
    assert not any(lc.accepted for lc in out), [lc.reason for lc in out]
