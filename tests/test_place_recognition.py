"""Place recognition (Scan Context + correlative matching) on ray-cast synthetic 2D worlds.

Known answers: worlds are line segments, scans are ray-cast from known poses, so the relative
pose T_i_j of two scans is exact. Run as a script to print timings:
    .venv/bin/python tests/test_place_recognition.py
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from mapg_robot.mapping.correlative_match import correlative_match
from mapg_robot.mapping.loop_closure import ring_key
from mapg_robot.mapping.place_recognition import (
    PlaceIndex,
    _sc_distances,
    _unit_columns,
    _view_contexts,
    sc_distance,
    scan_context,
    view_offsets,
)

# thresholds recommended in the module doc, checked here
SC_ACCEPT = 0.4
MIN_SCORE = 0.75
MAX_AMBIGUITY = 0.9
YAW_WINDOW = 0.2  # around the Scan Context yaw (sector quantisation + the revisit's offset)


# -- synthetic worlds ------------------------------------------------------------------------------
def box(x0: float, y0: float, x1: float, y1: float) -> list[tuple[float, float, float, float]]:
    return [(x0, y0, x1, y0), (x1, y0, x1, y1), (x1, y1, x0, y1), (x0, y1, x0, y0)]


def polygon(pts: list[tuple[float, float]]) -> list[tuple[float, float, float, float]]:
    return [(*pts[i], *pts[(i + 1) % len(pts)]) for i in range(len(pts))]


def l_room() -> np.ndarray:
    """An L-shaped 9 x 7 m room (3 x 3 m corner cut away) with a pillar, a cabinet and a table."""
    segs = polygon([(0, 0), (9, 0), (9, 4), (6, 4), (6, 7), (0, 7)])
    segs += box(2.0, 5.0, 2.6, 5.6) + box(7.5, 0.0, 9.0, 0.6) + box(3.5, 1.2, 4.7, 2.0)
    return np.array(segs, dtype=float)


def corridor(length: float = 80.0, width: float = 2.0) -> np.ndarray:
    return np.array(box(0.0, 0.0, length, width), dtype=float)


def random_room(rng: np.random.Generator) -> tuple[np.ndarray, tuple[float, float, float]]:
    """A rectangular room 3-12 m a side, maybe with a corner cut away, 0-4 boxes; a free pose in it."""
    w, h = rng.uniform(3, 12, size=2)
    if rng.random() < 0.5:
        cw, ch = rng.uniform(0.25, 0.5) * w, rng.uniform(0.25, 0.5) * h
        segs = polygon([(0, 0), (w, 0), (w, h - ch), (w - cw, h - ch), (w - cw, h), (0, h)])
        free = lambda x, y: not (x > w - cw - 0.3 and y > h - ch - 0.3)  # noqa: E731
    else:
        segs = box(0, 0, w, h)
        free = lambda x, y: True  # noqa: E731
    boxes = []
    for _ in range(rng.integers(0, 5)):
        bw, bh = rng.uniform(0.3, 1.2, size=2)
        bx, by = rng.uniform(0, w - bw), rng.uniform(0, h - bh)
        boxes.append((bx, by, bx + bw, by + bh))
        segs += box(bx, by, bx + bw, by + bh)
    for _ in range(1000):
        x, y = rng.uniform(0.5, w - 0.5), rng.uniform(0.5, h - 0.5)
        if free(x, y) and all(not (b[0] - 0.3 < x < b[2] + 0.3 and b[1] - 0.3 < y < b[3] + 0.3) for b in boxes):
            break
    return np.array(segs, dtype=float), (x, y, rng.uniform(-math.pi, math.pi))


def raycast(segs: np.ndarray, pose: tuple[float, float, float], beams: int = 360, max_range: float = 12.0,
            noise_m: float = 0.0, rng: np.random.Generator | None = None) -> np.ndarray:
    """(N, 3) base_link points (z = 0) of a 2D laser at pose (x, y, yaw); no return beyond max_range."""
    x, y, yaw = pose
    a = np.arange(beams) * 2 * math.pi / beams  # beam angles in the base frame
    d = np.stack([np.cos(a + yaw), np.sin(a + yaw)], axis=1)  # (B, 2) world directions
    p, e = segs[:, :2], segs[:, 2:] - segs[:, :2]  # (G, 2)
    w = p - [x, y]
    den = d[:, None, 0] * e[None, :, 1] - d[:, None, 1] * e[None, :, 0]  # cross(d, e)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (w[None, :, 0] * e[None, :, 1] - w[None, :, 1] * e[None, :, 0]) / den
        s = (w[None, :, 0] * d[:, None, 1] - w[None, :, 1] * d[:, None, 0]) / den
    t = np.where((np.abs(den) > 1e-12) & (t > 1e-6) & (s >= 0) & (s <= 1), t, np.inf).min(axis=1)
    if noise_m > 0:
        t = t + (rng or np.random.default_rng(0)).normal(0.0, noise_m, size=t.shape)
    keep = t < max_range
    return np.stack([t[keep] * np.cos(a[keep]), t[keep] * np.sin(a[keep]), np.zeros(keep.sum())], axis=1)


def compose(pose: tuple[float, float, float], dx: float, dy: float, dyaw: float) -> tuple[float, float, float]:
    x, y, yaw = pose
    return (x + math.cos(yaw) * dx - math.sin(yaw) * dy, y + math.sin(yaw) * dx + math.cos(yaw) * dy, yaw + dyaw)


def rel(pi: tuple[float, float, float], pj: tuple[float, float, float]) -> tuple[float, float, float]:
    """(x, y, yaw) of T_i_j = inv(T_map_i) @ T_map_j."""
    dx, dy = pj[0] - pi[0], pj[1] - pi[1]
    c, s = math.cos(pi[2]), math.sin(pi[2])
    return (c * dx + s * dy, -s * dx + c * dy, wrap(pj[2] - pi[2]))


def wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


POSE_A = (2.0, 2.6, 0.3)  # keyframe in the L room
POSE_B = compose(POSE_A, 0.35, -0.35, math.radians(40.0))  # revisit: 0.49 m away, turned 40 deg


def other_places(n: int = 50, seed: int = 1, beams: int = 360, noise_m: float = 0.0) -> list[np.ndarray]:
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        segs, pose = random_room(rng)
        out.append(raycast(segs, pose, beams, noise_m=noise_m, rng=rng))
    return out


# -- Scan Context ----------------------------------------------------------------------------------
def test_scan_context_bins():
    pts = np.array([[1.0, 0.0, 0.0], [0.0, 9.9, 0.0], [-3.0, -0.01, 0.0], [20.0, 0.0, 0.0]])
    sc = scan_context(pts, rings=20, sectors=60, max_range_m=10.0)
    assert sc.shape == (20, 60) and sc.sum() == 3  # the 20 m point is out of range
    assert sc[2, 30] == 1  # r = 1 m, angle 0 -> sector (0 + pi) / 2pi * 60 = 30
    assert sc[19, 45] == 1  # r = 9.9, angle pi/2 -> sector 45
    assert sc[6, 0] == 1  # angle just below pi (-pi + eps) -> sector 0


def test_sc_distance_matches_brute_force():
    """Mean of 1 - cos over the columns occupied in either descriptor, minimum over shifts."""
    rng = np.random.default_rng(3)
    a = (rng.random((20, 60)) < 0.1).astype(float)
    b = (rng.random((20, 60)) < 0.1).astype(float)
    b[:, :5] = 0  # empty columns
    au, bu = _unit_columns(a), _unit_columns(b)
    brute = []
    for k in range(60):
        bs = np.roll(bu, k, axis=1)  # bs[:, c] = b[:, c - k]
        both = (np.abs(au).sum(0) > 0) & (np.abs(bs).sum(0) > 0)
        either = (np.abs(au).sum(0) > 0) | (np.abs(bs).sum(0) > 0)  # a column in one only counts 1
        brute.append(1 - (au * bs).sum(0)[both].sum() / either.sum() if both.any() else 1.0)
    d, k = _sc_distances(au, bu[None])
    assert d[0] == pytest.approx(min(brute), abs=1e-9)
    assert brute[int(k[0])] == pytest.approx(min(brute), abs=1e-9)
    assert sc_distance(a, a)[:2] == (pytest.approx(0.0, abs=1e-12), 0)
    assert sc_distance(a, np.zeros_like(a))[0] == 1.0


def test_sc_yaw_sign_is_yaw_of_T_a_b():
    """Frame b = frame a turned by +36 deg (6 sectors): sc_distance(a, b) gives yaw +36 deg."""
    pa = raycast(l_room(), POSE_A)
    pb = raycast(l_room(), compose(POSE_A, 0.0, 0.0, math.radians(36.0)))
    d, k, yaw = sc_distance(scan_context(pa), scan_context(pb))
    assert k == 6 and yaw == pytest.approx(math.radians(36.0))
    assert d < 0.05
    d, k, yaw = sc_distance(scan_context(pb), scan_context(pa))
    assert k == 54 and yaw == pytest.approx(math.radians(-36.0))


def test_view_contexts_match_scan_context_and_ring_key():
    """The query's vectorised view descriptors equal scan_context / loop_closure.ring_key."""
    pts = raycast(l_room(), POSE_A)
    views = view_offsets((0.5, 1.0))
    assert views.shape == (17, 2) and np.allclose(np.hypot(*views[1:9].T), 0.5)
    occ = _view_contexts(pts[:, :2], views, 20, 60, 10.0)
    for a in (0, 5, 12):
        shifted = pts[:, :2] - views[a]
        assert np.array_equal(occ[a], scan_context(shifted))
        key = occ[a].mean(axis=1)
        assert np.allclose(key / np.linalg.norm(key), ring_key(shifted))


# -- retrieval -------------------------------------------------------------------------------------
@pytest.mark.parametrize("beams,noise_m", [(360, 0.0), (360, 0.01), (180, 0.01)])
def test_revisit_retrieved_top1_and_verified(beams, noise_m):
    """The L room seen again 0.49 m away and turned 40 deg: top-1 among 50 other places, SC yaw
    within a sector, correlative_match within 5 cm / 1 deg and passing the recommended gates."""
    rng = np.random.default_rng(7)
    index = PlaceIndex()
    others = other_places(50, beams=beams, noise_m=noise_m)
    for i, pts in enumerate(others):
        index.add(100 + i, pts)
    kf = raycast(l_room(), POSE_A, beams, noise_m=noise_m, rng=rng)
    index.add(7, kf)
    index.add(8, raycast(l_room(), POSE_A, beams, noise_m=noise_m, rng=rng))  # excluded below
    query = raycast(l_room(), POSE_B, beams, noise_m=noise_m, rng=rng)
    hits = index.query(query, exclude_ids={8})
    assert len(hits) == 5
    kf_id, d, yaw = hits[0]
    assert kf_id == 7 and d <= SC_ACCEPT
    assert [h[1] for h in hits] == sorted(h[1] for h in hits)
    x_t, y_t, yaw_t = rel(POSE_A, POSE_B)  # T_kf_query
    assert abs(wrap(yaw - yaw_t)) <= math.radians(6.0)

    m = correlative_match(query[:, :2], kf[:, :2], yaw0=yaw, search_yaw_rad=YAW_WINDOW, min_score=MIN_SCORE)
    assert math.hypot(m.x - x_t, m.y - y_t) <= 0.05
    assert abs(wrap(m.yaw - yaw_t)) <= math.radians(1.0)
    assert m.score >= MIN_SCORE and m.ambiguity <= MAX_AMBIGUITY
    T = m.T_i_j
    assert T.shape == (3, 3) and np.allclose(T[:2, :2] @ T[:2, :2].T, np.eye(2))
    assert np.allclose(T[:2, 2], [m.x, m.y]) and math.atan2(T[1, 0], T[0, 0]) == pytest.approx(m.yaw)
    T4 = m.matrix4()
    assert T4.shape == (4, 4) and np.allclose(T4[:2, 3], [m.x, m.y]) and T4[2, 3] == 0.0

    # the other candidates are other places: none passes the gates
    for other_id, d_o, yaw_o in hits[1:]:
        if d_o <= SC_ACCEPT:
            o = correlative_match(query[:, :2], others[other_id - 100][:, :2], yaw0=yaw_o,
                                  search_yaw_rad=YAW_WINDOW, min_score=MIN_SCORE)
            assert o.score < MIN_SCORE or o.ambiguity > MAX_AMBIGUITY


def test_different_room_not_accepted():
    """A place that is not in the index: no candidate passes SC_ACCEPT + MIN_SCORE + MAX_AMBIGUITY."""
    index = PlaceIndex()
    others = other_places(50)
    for i, pts in enumerate(others):
        index.add(i, pts)
    query = raycast(l_room(), POSE_B)
    hits = index.query(query, max_ring_key_distance=2.0, top_k=10)
    assert len(hits) == 10
    for kf_id, d, yaw in hits:
        m = correlative_match(query[:, :2], others[kf_id][:, :2], yaw0=yaw, search_yaw_rad=YAW_WINDOW,
                              min_score=MIN_SCORE)
        assert d > SC_ACCEPT or m.score < MIN_SCORE or m.ambiguity > MAX_AMBIGUITY, (kf_id, d, m)


def test_query_exclusions_replacement_and_growth():
    index = PlaceIndex()
    pts = raycast(l_room(), POSE_A)
    corr = raycast(corridor(), (40.0, 1.0, 0.0))
    index.add(1, pts)
    index.add(2, pts)
    assert [h[0] for h in index.query(pts, exclude_ids=[1])] == [2]
    assert index.query(pts, exclude_ids={1, 2}) == []
    assert index.query(pts, exclude_ids={99}, top_k=1)[0][1] == pytest.approx(0.0, abs=1e-6)
    index.add(2, corr)  # replaced
    assert len(index) == 2 and index.ids == [1, 2]
    assert [h[0] for h in index.query(pts)] == [1]  # the corridor's ring key is far off
    assert [h[0] for h in index.query(corr)] == [2]
    assert PlaceIndex().query(pts) == []
    for i in range(200):  # growth past the first capacity keeps the earlier rows
        index.add(1000 + i, corr)
    assert len(index) == 202
    hits = index.query(pts, top_k=3)
    assert hits[0][0] == 1 and hits[0][1] == pytest.approx(0.0, abs=1e-6)
    assert index.query(pts, max_sc_distance=0.1) == [hits[0]]


# -- correlative matching --------------------------------------------------------------------------
def test_branch_and_bound_equals_exhaustive_search():
    """The branch-and-bound best equals the best of scoring every pose of the same grid one by one."""
    kf = raycast(l_room(), POSE_A, noise_m=0.01)
    q = raycast(l_room(), POSE_B, noise_m=0.01)
    x_t, y_t, yaw_t = rel(POSE_A, POSE_B)
    yaw0 = yaw_t + 0.012
    m = correlative_match(q[:, :2], kf[:, :2], yaw0, search_xy_m=0.3, search_yaw_rad=0.03, refine=False,
                          center_xy=(0.3, -0.3))
    best, arg = -1.0, None
    for yi in range(-3, 4):
        for kx in range(-6, 7):
            for ky in range(-6, 7):
                s = correlative_match(q[:, :2], kf[:, :2], yaw0 + 0.01 * yi, 0.0, 0.0, refine=False,
                                      center_xy=(0.3 + 0.05 * kx, -0.3 + 0.05 * ky)).score
                if s > best:
                    best, arg = s, (yi, kx, ky)
    assert m.score == pytest.approx(best, abs=1e-5)
    assert (m.x, m.y, m.yaw) == pytest.approx((0.3 + 0.05 * arg[1], -0.3 + 0.05 * arg[2], yaw0 + 0.01 * arg[0]),
                                              abs=1e-9)
    assert math.hypot(m.x - x_t, m.y - y_t) <= 0.05


def test_correlative_match_known_transform_and_centroid_centre():
    kf = raycast(l_room(), POSE_A, noise_m=0.01)
    pose = compose(POSE_A, 1.6, 1.2, 0.05)  # 2 m away: still inside the +-3 m window
    q = raycast(l_room(), pose, noise_m=0.01)
    x_t, y_t, yaw_t = rel(POSE_A, pose)
    for centre in ("centroid", None):
        m = correlative_match(q[:, :2], kf[:, :2], yaw0=0.0, center_xy=centre)
        assert math.hypot(m.x - x_t, m.y - y_t) <= 0.05, centre
        assert abs(wrap(m.yaw - yaw_t)) <= math.radians(1.0), centre
        assert m.score >= MIN_SCORE and m.ambiguity <= MAX_AMBIGUITY
        assert m.n_points < len(q)  # voxel means
    # the ambiguity is exact from ambiguity_floor up; ambiguity_floor=0 gives it in any case
    full = correlative_match(q[:, :2], kf[:, :2], yaw0=0.0, ambiguity_floor=0.0)  # same grid as m
    assert full.ambiguity_exact and full.score == pytest.approx(m.score)
    if not m.ambiguity_exact:
        assert m.ambiguity <= full.ambiguity < 0.7
    else:
        assert m.ambiguity == pytest.approx(full.ambiguity)


def test_corridor_is_ambiguous():
    segs = corridor()
    pi_, pj = (40.0, 1.0, 0.0), (40.3, 0.9, 0.02)
    tgt, src = raycast(segs, pi_, noise_m=0.01), raycast(segs, pj, noise_m=0.01)
    m = correlative_match(src[:, :2], tgt[:, :2], yaw0=0.0)
    assert m.score >= MIN_SCORE  # fits well ...
    assert m.ambiguity_exact and m.ambiguity > 0.95 > MAX_AMBIGUITY  # ... and so does a pose 0.5 m along
    _, y_t, yaw_t = rel(pi_, pj)
    assert abs(m.y - y_t) <= 0.05 and abs(wrap(m.yaw - yaw_t)) <= math.radians(1.0)  # across is known


def test_min_score_prunes_a_wrong_place():
    query = raycast(l_room(), POSE_B)
    wrong = raycast(corridor(), (40.0, 1.0, 0.0))
    m = correlative_match(query[:, :2], wrong[:, :2], min_score=MIN_SCORE)
    full = correlative_match(query[:, :2], wrong[:, :2])
    assert m.score < MIN_SCORE and not m.ambiguity_exact
    assert m.score <= full.score + 1e-9 and full.score < MIN_SCORE
    assert m.n_evaluated <= full.n_evaluated


def test_empty_inputs():
    m = correlative_match(np.zeros((0, 2)), np.ones((5, 2)), yaw0=0.2)
    assert m.score == 0.0 and m.ambiguity == 1.0 and m.n_points == 0 and m.yaw == 0.2
    m = correlative_match(np.arange(15.0).reshape(5, 3), np.zeros((0, 3)))
    assert m.score == 0.0 and m.ambiguity == 1.0 and m.n_points == 5
    assert scan_context(np.zeros((0, 3))).sum() == 0
    assert PlaceIndex().describe(np.zeros((0, 3)))[0].sum() == 0


if __name__ == "__main__":  # timings (not asserted: the machine is shared)
    import time

    def timeit(f, n=30):
        f()
        ts = []
        for _ in range(n):
            t0 = time.perf_counter()
            f()
            ts.append(time.perf_counter() - t0)
        return f"min {1e3 * min(ts):.1f} ms, median {1e3 * float(np.median(ts)):.1f} ms"

    kf = raycast(l_room(), POSE_A, noise_m=0.01)
    q = raycast(l_room(), POSE_B, noise_m=0.01)
    yaw_t = rel(POSE_A, POSE_B)[2]
    for voxel in (0.1, None):
        for win in (0.1, YAW_WINDOW):
            for floor in (0.7, 0.5):
                def run():
                    return correlative_match(q[:, :2], kf[:, :2], yaw_t + 0.03, search_yaw_rad=win, src_voxel_m=voxel,
                                             ambiguity_floor=floor)
                m = run()
                print(f"correlative_match, L room, {m.n_points} src pts, +-3 m @ 5 cm, +-{win:.2f} rad @ 0.01, "
                      f"floor {floor}: {timeit(run)} (nodes {m.n_evaluated}, score {m.score:.2f}, "
                      f"ambiguity {m.ambiguity:.2f}{'' if m.ambiguity_exact else ' (lower bound)'})")
    c_t = raycast(corridor(), (40.0, 1.0, 0.0), noise_m=0.01)
    c_s = raycast(corridor(), (40.3, 0.9, 0.02), noise_m=0.01)
    m = correlative_match(c_s[:, :2], c_t[:, :2])
    print(f"correlative_match, corridor, {m.n_points} src pts, defaults: "
          f"{timeit(lambda: correlative_match(c_s[:, :2], c_t[:, :2]))} (nodes {m.n_evaluated}, "
          f"ambiguity {m.ambiguity:.2f})")
    wrong = raycast(corridor(), (40.0, 1.0, 0.0))
    print("correlative_match, wrong place, min_score 0.75: "
          f"{timeit(lambda: correlative_match(q[:, :2], wrong[:, :2], search_yaw_rad=YAW_WINDOW, min_score=0.75))}")

    index = PlaceIndex()
    scans = other_places(100)
    for i in range(3000):
        index.add(i, scans[i % 100])
    print(f"PlaceIndex.query over {len(index)} keyframes: {timeit(lambda: index.query(q), 50)}")
    print(f"PlaceIndex.add: {timeit(lambda: index.add(5000, q), 50)}")
