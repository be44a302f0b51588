"""Map consistency without ground truth (mapg_robot/eval/map_quality.py): known answers on synthetic maps."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mapg_robot.errors import MapgError
from mapg_robot.eval.map_quality import _blocks, map_consistency, other_time_matches, quality_from_map_dir
from mapg_robot.msgs.geometry import se2_matrix

SIGMA = 0.01  # range noise of the synthetic scans (m)


def wall_points(segments, spacing: float, rng) -> np.ndarray:
    """Points sampled at random along 2D segments [(x0, y0, x1, y1)], about one per `spacing`."""
    out = []
    for x0, y0, x1, y1 in segments:
        n = max(2, int(math.hypot(x1 - x0, y1 - y0) / spacing))
        u = rng.uniform(0, 1, n)
        out.append(np.column_stack([x0 + u * (x1 - x0), y0 + u * (y1 - y0)]))
    return np.concatenate(out)


ROOM = [(0, 0, 6, 0), (6, 0, 6, 6), (6, 6, 0, 6), (0, 6, 0, 0)]  # a 6 m square room


def keyframe(world_xy: np.ndarray, pose: tuple[float, float, float], rng, sigma: float = SIGMA):
    """(T_map_base, base-frame points (N, 3)) of a scan of `world_xy` taken at `pose` (x, y, yaw), with noise."""
    T = se2_matrix(*pose)
    noisy = world_xy + rng.normal(0, sigma, world_xy.shape)
    p = np.column_stack([noisy, np.zeros(len(noisy))])
    base = (np.linalg.inv(T) @ np.column_stack([p, np.ones(len(p))]).T).T[:, :3]
    return T, base


def build(kfs, stamps_s):
    """Arrays as in pose_graph.npz from [(T, points)] and stamps in seconds."""
    T = np.array([k[0] for k in kfs])
    pts = np.concatenate([k[1] for k in kfs]).astype(np.float32)
    offsets = np.cumsum([0] + [len(k[1]) for k in kfs]).astype(np.int64)
    stamps = (1_700_000_000 + np.asarray(stamps_s, dtype=float)) * 1e9
    return T, pts, offsets, stamps.astype(np.int64)


def room_seen_twice(shift=(0.0, 0.0), dt=100.0, seed=1):
    """The room from two poses `dt` s apart; the second map pose is off by `shift` (a doubled wall)."""
    rng = np.random.default_rng(seed)
    a = keyframe(wall_points(ROOM, 0.04, rng), (2.0, 3.0, 0.3), rng)
    # the second keyframe saw the room from (4, 2.5, 2.0), but the map puts it `shift` away
    T_true, base = keyframe(wall_points(ROOM, 0.04, rng), (4.0, 2.5, 2.0), rng)
    T_est = se2_matrix(4.0 + shift[0], 2.5 + shift[1], 2.0)
    return build([a, (T_est, base)], [0.0, dt])


def test_consistent_room_gives_the_point_noise():
    q = map_consistency(*room_seen_twice())
    assert q.keyframes == 2 and q.dims == 2
    assert q.reobserved_fraction > 0.98 and q.keyframes_revisiting == 2
    # point-to-wall distance of two noisy points: |N(0, 2 sigma^2)|, mean 2 sigma / sqrt(pi) = 1.13 sigma
    assert q.mean_m == pytest.approx(2 * SIGMA / math.sqrt(math.pi), rel=0.25)
    assert q.median_m < q.mean_m < q.p90_m < 3 * SIGMA
    assert q.wall_points > 0.9 * q.points  # walls have normals (corners and segment ends do not)
    # point-to-point carries the sampling on top: larger, never smaller
    assert q.point_mean_m > q.mean_m
    assert q.crisp_fraction > 0.98 and q.crisp_mean_m == pytest.approx(q.mean_m, rel=0.3)


def test_doubled_walls_give_their_separation():
    # shifted 0.2 m along both axes: every wall of the second pass lies 0.2 m beside the first pass's
    q = map_consistency(*room_seen_twice(shift=(0.2, 0.2)))
    assert q.reobserved_fraction > 0.95
    assert q.mean_m == pytest.approx(0.2, abs=0.02)
    assert q.median_m == pytest.approx(0.2, abs=0.02)
    # only the walls across x are doubled: half the points at 0.2 m, the others slide along their wall
    q = map_consistency(*room_seen_twice(shift=(0.2, 0.0)))
    assert q.mean_m == pytest.approx(0.1, abs=0.02) and q.p90_m == pytest.approx(0.2, abs=0.02)


def test_the_number_rises_with_the_misalignment():
    means = [map_consistency(*room_seen_twice(shift=(s, s))).mean_m for s in (0.0, 0.05, 0.1, 0.2, 0.3)]
    assert all(b > a for a, b in zip(means, means[1:])), means


def test_beyond_the_cap_is_not_reobserved():
    q = map_consistency(*room_seen_twice(shift=(0.8, 0.8)))  # walls 0.8 m apart > the 0.5 m cap
    assert q.reobserved_fraction < 0.2
    q2 = map_consistency(*room_seen_twice(shift=(0.8, 0.8)), cap_m=1.5)
    assert q2.reobserved_fraction > 0.9 and q2.mean_m == pytest.approx(0.8, abs=0.1)


CORRIDOR = [(0, -1, 20, -1), (0, 1, 20, 1)]  # 20 m, 2 m wide


def corridor_seen_twice(bend_deg: float):
    """The corridor driven twice, 200 s apart; on the second pass the map bends it by `bend_deg` after
    10 m (a yaw error at the middle), as an unclosed loop does."""
    rng = np.random.default_rng(4)
    kfs, stamps = [], []
    for pass_i, t0 in enumerate((0.0, 200.0)):
        for j, x in enumerate(np.arange(0.5, 20.0, 2.0)):
            seg = [(max(0, x - 3), y0, min(20, x + 3), y1) for (_, y0, _, y1) in CORRIDOR]
            T_true, base = keyframe(wall_points(seg, 0.03, rng), (x, 0.0, 0.0), rng)
            x_m, y_m, yaw_m = x, 0.0, 0.0
            if pass_i == 1 and x > 10:
                b = math.radians(bend_deg)  # rotate the second pass's pose about (10, 0)
                x_m, y_m, yaw_m = 10 + (x - 10) * math.cos(b), (x - 10) * math.sin(b), b
            kfs.append((se2_matrix(x_m, y_m, yaw_m), base))
            stamps.append(t0 + 5.0 * j)
    return build(kfs, stamps)


def test_bent_corridor_rises():
    straight = map_consistency(*corridor_seen_twice(0.0))
    bent = map_consistency(*corridor_seen_twice(1.5))
    assert straight.reobserved_fraction > 0.95 and straight.mean_m < 2 * SIGMA
    # offsets grow from 0 at 10 m to ~0.26 m at 20 m: about half the corridor is off by ~0.1 m on average
    assert bent.mean_m > straight.mean_m + 0.03
    assert bent.p90_m > 0.15
    worst = bent.worst_keyframes(3)
    assert all(k >= 15 or 5 <= k < 10 for k, _ in worst)  # the far ends of the bend, either pass


def test_a_place_never_revisited():
    # a corridor driven once: consecutive keyframes overlap, but they are all temporal neighbours
    rng = np.random.default_rng(2)
    kfs = [keyframe(wall_points([(x - 2, -1, x + 2, -1), (x - 2, 1, x + 2, 1)], 0.05, rng), (x, 0, 0), rng)
           for x in np.arange(0, 100, 1.0)]
    q = map_consistency(*build(kfs, np.arange(100) * 4.0))  # 0.25 m/s
    s = q.summary()
    assert q.reobserved_fraction == 0.0 and q.reobserved_points == 0 and q.keyframes_revisiting == 0
    assert q.mean_m is None and q.median_m is None and q.p90_m is None
    assert not any(isinstance(v, float) and math.isnan(v) for v in s.values())
    assert q.crisp_fraction > 0.9 and q.crisp_mean_m < 3 * SIGMA  # its neighbours agree, though
    assert np.isnan(q.per_keyframe_mean_m).all() and q.worst_keyframes() == []


def test_temporal_window_and_keyframe_order():
    T, pts, offs, stamps = room_seen_twice(shift=(0.2, 0.2), dt=10.0)
    assert map_consistency(T, pts, offs, stamps).reobserved_fraction == 0.0  # 10 s apart: neighbours
    q = map_consistency(T, pts, offs, stamps, window_s=5.0)
    assert q.mean_m == pytest.approx(0.2, abs=0.02)
    # keyframes given out of stamp order: the same answer
    n0 = offs[1]
    swapped = map_consistency(T[::-1], np.concatenate([pts[n0:], pts[:n0]]),
                              np.array([0, len(pts) - n0, len(pts)]), stamps[::-1], window_s=5.0)
    assert swapped.mean_m == pytest.approx(q.mean_m) and swapped.reobserved_points == q.reobserved_points


def test_the_two_faces_of_a_thin_wall_are_not_a_doubled_wall():
    # a 0.1 m partition seen from the left at t = 0 and from the right at t = 100 s
    rng = np.random.default_rng(5)
    left = keyframe(wall_points([(0, 0, 0, 4)], 0.04, rng), (-1.5, 2.0, 0.0), rng)
    right = keyframe(wall_points([(0.1, 0, 0.1, 4)], 0.04, rng), (1.6, 2.0, 3.1), rng)
    arrays = build([left, right], [0.0, 100.0])
    q = map_consistency(*arrays)
    assert q.reobserved_fraction == 0.0 and q.mean_m is None  # other surfaces, not a revisit
    blind = map_consistency(*arrays, side_weight=0.0)  # by position alone they look like a 0.1 m doubled wall
    assert blind.reobserved_fraction > 0.95 and blind.mean_m == pytest.approx(0.1, abs=0.01)
    # the same face seen again from the same side still matches
    again = keyframe(wall_points([(0.02, 0, 0.02, 4)], 0.04, rng), (-1.0, 1.0, 0.5), rng)
    q = map_consistency(*build([left, right, again], [0.0, 100.0, 200.0]))
    assert q.mean_m == pytest.approx(0.02, abs=0.01) and q.reobserved_fraction == pytest.approx(2 / 3, abs=0.05)


@pytest.mark.parametrize("k_first", [1, 3, 16])
@pytest.mark.parametrize("window_s", [0.0, 40.0])
def test_matching_is_exact(k_first, window_s):
    # the first-k shortcut + segment-tree search equal the plain search over all allowed pairs
    rng = np.random.default_rng(9)
    n_kf = 37
    sizes = rng.integers(0, 60, n_kf)
    kf = np.repeat(np.arange(n_kf), sizes)
    stamps = np.sort(rng.uniform(0, 300, n_kf))
    stamps[5] = stamps[4]  # equal stamps are neighbours at any window
    offsets = np.concatenate([[0], np.cumsum(sizes)])
    pts = rng.uniform(0, 3, (len(kf), 2))
    ang = rng.uniform(-np.pi, np.pi, len(kf))
    normals = np.column_stack([np.cos(ang), np.sin(ang)])
    search = np.column_stack([pts, 0.2 * normals])
    m = other_time_matches(search, pts, kf, offsets, stamps, window_s, 0.3, normals, k_first=k_first)
    d = np.linalg.norm(search[:, None] - search[None], axis=2)
    other = (np.abs(stamps[kf][:, None] - stamps[kf][None]) > window_s) & (kf[:, None] != kf[None])
    d = np.where(other & (d <= 0.3), d, np.inf)
    expect = np.where(np.isfinite(d.min(1)), d.argmin(1), -1)
    assert (m.index >= 0).sum() > 100 and np.array_equal(m.index, expect)
    hit = expect >= 0
    assert np.allclose(m.point_m[hit], np.linalg.norm(pts[hit] - pts[expect[hit]], axis=1))
    assert np.allclose(m.surface_m[hit], np.abs(np.sum(normals[expect[hit]] * (pts[hit] - pts[expect[hit]]), 1)))
    assert np.isinf(m.point_m[~hit]).all()


def test_blocks_cover_ranges_exactly():
    for lo, hi in [(0, 0), (0, 1), (0, 13), (3, 17), (5, 6), (7, 64), (1, 1000)]:
        covered = [i for s, n in _blocks(lo, hi) for i in range(s, s + n)]
        assert covered == list(range(lo, hi))
        assert all(s % n == 0 for s, n in _blocks(lo, hi))
        assert len(_blocks(lo, hi)) <= 2 * max(1, (hi - lo)).bit_length()


def test_degenerate_input():
    q = map_consistency(np.zeros((0, 4, 4)), np.zeros((0, 3)), np.array([0]), np.zeros(0, dtype=np.int64))
    assert q.keyframes == 0 and q.reobserved_fraction == 0.0 and q.mean_m is None
    T, pts, offs, st = room_seen_twice()
    pts = pts.copy()
    pts[:5] = np.nan  # non-finite points are dropped, not propagated
    q = map_consistency(T, pts, offs, st)
    assert q.points == len(pts) - 5 and math.isfinite(q.mean_m)
    with pytest.raises(MapgError, match="points_offsets"):
        map_consistency(T, pts, offs[:-1], st)
    with pytest.raises(MapgError, match="stamps"):
        map_consistency(T, pts, offs, st[:1])


def test_quality_from_map_dir(tmp_path):
    T, pts, offs, st = room_seen_twice(shift=(0.2, 0.2))
    np.savez_compressed(tmp_path / "pose_graph.npz", kf_T_map_base=T, points=pts, points_offsets=offs,
                        kf_stamp_ns=st, meta=np.frombuffer(b"{}", dtype=np.uint8))
    q = quality_from_map_dir(tmp_path)
    assert q.mean_m == pytest.approx(0.2, abs=0.02)
    with pytest.raises(MapgError, match="no pose_graph.npz"):
        quality_from_map_dir(tmp_path / "missing")
    (tmp_path / "bad").mkdir()
    (tmp_path / "bad" / "pose_graph.npz").write_bytes(b"not a zip")
    with pytest.raises(MapgError, match="not a readable"):
        quality_from_map_dir(tmp_path / "bad")
