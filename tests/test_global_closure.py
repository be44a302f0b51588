"""Loop closures by place recognition when the estimate has drifted beyond the local search radius
(mapping/global_closure.py through LoopCloser.detect)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mapg_robot.config.pose_graph import LoopClosureConfig
from mapg_robot.mapping.loop_closure import LoopCloser
from mapg_robot.msgs.geometry import se2_matrix
from tests.test_map_scan2d import room_scan


@dataclass
class _Kf:
    id: int
    stamp_ns: int
    T_map_base: np.ndarray
    points_base: np.ndarray
    descriptor: np.ndarray | None = None


def _graph(drift_m: float, variant_of_others: int = 1):
    """Keyframe 0 in the room at its true pose; 40 keyframes elsewhere (another room); the newest is
    back in the room 0.4 m / 30 deg from keyframe 0, but its estimate has drifted by `drift_m`."""
    kfs = [_Kf(0, 0, se2_matrix(0.0, 0.0, 0.0), room_scan(0.0, 0.0, 0.0, n=360, seed=1))]
    for k in range(1, 41):
        q = (0.1 * k % 2.0 - 1.0, 0.3 * math.sin(k), 0.2 * k)
        kfs.append(_Kf(k, k * 2_000_000_000, se2_matrix(20.0 + 0.5 * k, 0.0, q[2]),
                       room_scan(*q, n=360, seed=k + 10, variant=variant_of_others)))
    true = se2_matrix(0.4, -0.2, math.radians(30))
    kfs.append(_Kf(41, 90_000_000_000, true @ se2_matrix(drift_m, drift_m / 2, 0.0),
                   room_scan(0.4, -0.2, math.radians(30), n=360, seed=99)))
    path = [10.0 * k for k in range(len(kfs))]  # 410 m: a 17 m drift is plausible (bound 20.8 m) but beyond the 15 m radius
    return kfs, path, true


def _cfg(**kw) -> LoopClosureConfig:
    return LoopClosureConfig(exclude_recent_s=1.0, place_every_n_keyframes=1, **kw)


def test_a_revisit_beyond_the_search_radius_is_found_by_place_recognition():
    kfs, path, true = _graph(drift_m=15.0)
    closer = LoopCloser(_cfg())
    out = closer.detect(kfs, path)
    acc = [lc for lc in out if lc.accepted]
    assert len(acc) == 1 and (acc[0].i, acc[0].j) == (0, 41) and acc[0].reason.startswith("place"), \
        [lc.reason for lc in out]
    err = np.linalg.inv(true) @ acc[0].T_i_j  # T_0_41 = the true relative pose (keyframe 0 is at the origin)
    assert np.hypot(err[0, 3], err[1, 3]) < 0.03 and abs(math.degrees(math.atan2(err[1, 0], err[0, 0]))) < 0.5
    assert acc[0].cov is not None and np.all(np.linalg.eigvalsh(acc[0].cov) > 0)


def test_without_global_search_the_drifted_revisit_is_missed():
    kfs, path, _ = _graph(drift_m=15.0)
    assert not any(lc.accepted for lc in LoopCloser(_cfg(place_recognition=False)).detect(kfs, path))


def test_a_place_that_only_looks_alike_is_not_closed():
    # the newest keyframe is in the other room (variant 1) but keyframes 1..40 are excluded as recent
    kfs, path, _ = _graph(drift_m=15.0)
    kfs[-1].points_base = room_scan(0.2, 0.1, 0.5, n=360, seed=7, variant=2)
    out = LoopCloser(_cfg(exclude_recent_keyframes=41)).detect(kfs, path)
    assert not any(lc.accepted for lc in out)


def test_a_half_circle_laser_ranks_local_candidates_by_overlap_not_by_ring_key():
    """180-degree scans: the ring key of the same place seen facing 70 deg away differs a lot; the
    candidate whose points overlap j's under the estimate is verified first and closes."""
    from mapg_robot.mapping.loop_closure import sector_coverage

    def half(q, seed):
        p = room_scan(*q, n=720, seed=seed)
        return p[p[:, 0] > 0]  # the front half: a 180-degree laser

    place, revisit = (0.0, 0.0, 0.0), (0.3, 0.1, math.radians(70))
    kfs = [_Kf(0, 0, se2_matrix(*place), half(place, 1))]
    for k in range(1, 30):  # elsewhere: the other room, far away in the estimate too
        kfs.append(_Kf(k, k * 2_000_000_000, se2_matrix(30.0 + k, 0.0, 0.0), half((0.5, 0.0, 0.1 * k), k + 10)))
    kfs.append(_Kf(30, 80_000_000_000, se2_matrix(*revisit) @ se2_matrix(0.1, -0.05, 0.01), half(revisit, 99)))
    assert sector_coverage(kfs[-1].points_base) < 0.6 < sector_coverage(room_scan(0, 0, 0))
    closer = LoopCloser(LoopClosureConfig(exclude_recent_s=1.0, place_recognition=False))
    d_ring = float(np.linalg.norm(closer.descriptor(kfs[0].points_base) - closer.descriptor(kfs[-1].points_base)))
    path = [1.0 * k for k in range(len(kfs))]
    cands = closer.candidates(kfs, path)
    assert cands and cands[0][0] == 0 and d_ring > 0.5  # 0.79 here: the old 0.5 filter dropped the place
    acc = [lc for lc in closer.detect(kfs, path) if lc.accepted]
    assert len(acc) == 1 and acc[0].i == 0
