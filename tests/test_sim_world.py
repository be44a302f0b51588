"""Simulated world: catalog, seeded apartment layout, furniture placement, occupancy."""

from __future__ import annotations

import numpy as np
import pytest

from mapg_robot.sim.catalog import CATALOG, COLORS, parts
from mapg_robot.sim.occupancy import GridSpec, convex_overlap, obb_corners, rasterize, read_pgm, pgm_bytes
from mapg_robot.sim.world import build_world

# satellites that are tucked under / pushed against their main object on purpose
_TUCKED = {frozenset({"chair", "dining_table"}), frozenset({"office_chair", "desk"}),
           frozenset({"bar_stool", "kitchen_island"})}


@pytest.fixture(scope="module")
def world():
    return build_world(7)


def test_catalog_has_30_plus_categories_with_complete_entries():
    assert len(CATALOG) >= 30
    keys = [c.key for c in CATALOG]
    assert len(set(keys)) == len(keys)
    labels = {c.label for c in CATALOG}
    for needed in ("sofa", "L shaped sofa", "2 seater sofa", "armchair", "chair", "dining table", "desk", "bed",
                   "fridge", "oven", "microwave", "sink", "toilet", "bathtub", "tv", "lamp", "plant", "trash can",
                   "bookshelf", "cabinet", "bicycle", "door", "nightstand", "wardrobe", "coffee table", "bar stool",
                   "washing machine", "dishwasher", "shelf", "mirror", "piano"):
        assert needed in labels, needed
    for c in CATALOG:
        assert c.synonyms and c.rooms and c.colors and all(col in COLORS for col in c.colors)
        assert all(s > 0 for s in c.size)
        assert c.placement in {"wall", "wall_parallel", "corner", "free", "on", "door"}
        boxes = parts(c.shape, np.asarray(c.size))
        lo, hi = np.min([b[0] for b in boxes], axis=0), np.max([b[1] for b in boxes], axis=0)
        np.testing.assert_allclose(hi - lo, c.size, atol=1e-9)  # parts span exactly the box


def test_world_is_deterministic_per_seed():
    a, b, c = build_world(11), build_world(11), build_world(12)
    assert [o.gt_dict() for o in a.objects] == [o.gt_dict() for o in b.objects]
    assert np.array_equal(a.occupied, b.occupied)
    assert [o.gt_dict() for o in a.objects] != [o.gt_dict() for o in c.objects]


def test_apartment_rooms_objects_and_duplicates(world):
    labels = sorted(r.label for r in world.layout.rooms)
    assert labels == ["bathroom", "bedroom", "hallway", "kitchen", "living room", "office"]
    assert len(world.objects) >= 25
    counts = world.category_counts()
    assert max(counts.values()) >= 2 and counts["chair"] >= 4
    ids = [o.id for o in world.objects]
    assert len(set(ids)) == len(ids) and "chair_2" in ids
    room_ids = {r.id for r in world.layout.rooms}
    assert {o.room for o in world.objects} <= room_ids
    assert len({o.room for o in world.objects}) == len(room_ids)  # every room is furnished


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_other_seeds_also_give_rich_worlds(seed):
    w = build_world(seed)
    assert len(w.objects) >= 25 and len(w.layout.rooms) == 6


def test_objects_inside_their_room_and_not_overlapping(world):
    for o in world.objects:
        room = world.layout.room(o.room)
        fp = o.footprint()
        x0, y0, x1, y1 = room.rect
        tol = 0.11 if o.category.key == "door" else 1e-3  # the front door fills a gap of the outer wall
        assert fp[:, 0].min() >= x0 - tol and fp[:, 0].max() <= x1 + tol, o.id
        assert fp[:, 1].min() >= y0 - tol and fp[:, 1].max() <= y1 + tol, o.id
    floor = [o for o in world.objects if o.category.placement != "on"]
    for i, a in enumerate(floor):
        for b in floor[i + 1:]:
            if frozenset({a.category.key, b.category.key}) in _TUCKED:
                continue
            assert not convex_overlap(a.footprint(), b.footprint()), (a.id, b.id)


def test_wall_objects_face_into_their_room(world):
    for o in world.objects:
        if o.category.placement not in ("wall", "corner") or not o.category.has_front:
            continue
        front = np.array([np.cos(o.yaw), np.sin(o.yaw)])
        to_mid = world.layout.room(o.room).center - np.asarray(o.center[:2])
        assert front @ to_mid > 0, o.id


def test_objects_on_supports_stand_on_them(world):
    for o in world.objects:
        if o.category.placement != "on":
            continue
        below = [s for s in world.objects if s is not o and s.category.placement != "on"
                 and convex_overlap(s.footprint(), o.footprint())]
        assert below, o.id
        top = max(s.center[2] + s.size[2] / 2 for s in below)
        assert o.center[2] - o.size[2] / 2 == pytest.approx(top, abs=1e-3), o.id


def test_rasterize_and_pgm_roundtrip():
    grid = GridSpec((0.0, 0.0), 0.05, (40, 60))
    occ = rasterize(grid, [obb_corners(1.0, 1.0, 0.3, 0.5, 0.2)])
    assert occ.any() and occ[20, 20] and not occ[0, 0]
    known = np.ones_like(occ)
    known[:, :5] = False
    img = read_pgm(pgm_bytes(occ, known))
    assert img.shape == occ.shape
    assert set(np.unique(img)) == {0, 205, 254}
    assert np.array_equal(img == 0, occ) and np.all(img[~occ & ~known] == 205)
