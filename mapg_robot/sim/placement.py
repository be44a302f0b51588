"""Furnishing the apartment: room programs of object groups placed by seeded rejection sampling.

A group is a main object placed by its category's rule (against a wall facing into the
room, in a corner, parallel to a wall, or free-standing) and satellites posed in the main
object's frame (chairs around a table facing it, nightstands beside a bed, a TV on its
stand). A candidate is kept only if it stays inside its room, overlaps nothing, keeps the
doorways clear and leaves every doorway reachable for the robot's footprint.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mapg_robot.sim.catalog import Category, category
from mapg_robot.sim.layout import WALL_THICKNESS, Door, Layout, Room
from mapg_robot.sim.objects import SimObject
from mapg_robot.sim.occupancy import GridSpec, clearance_m, connected_to, convex_overlap, obb_corners, rasterize


@dataclass
class Member:
    cat: Category
    size: np.ndarray
    rel: tuple[float, float, float]  # x, y, yaw in the main object's frame
    on: int | None = None  # index of the group member it stands on (None: on the floor)


# Room programs: (group or category key, probability, (min, max) count).
PROGRAMS: dict[str, list[tuple[str, float, tuple[int, int]]]] = {
    "living room": [("sofa_set", 1, (1, 1)), ("tv_set", 1, (1, 1)), ("two_seater_sofa", 0.85, (1, 1)),
                    ("armchair", 1, (1, 2)), ("bookshelf", 1, (1, 1)), ("lamp", 1, (1, 1)), ("plant", 1, (1, 2)),
                    ("piano", 0.5, (1, 1)), ("cabinet", 0.4, (1, 1)), ("stool", 0.4, (1, 1))],
    "kitchen": [("fridge", 1, (1, 1)), ("counter_set", 1, (1, 1)), ("oven", 1, (1, 1)), ("sink", 1, (1, 1)),
                ("dishwasher", 1, (1, 1)), ("dining_set", 1, (1, 1)), ("trash_can", 1, (1, 1)),
                ("island_set", 0.5, (1, 1)), ("plant", 0.3, (1, 1))],
    "bedroom": [("bed_set", 1, (1, 1)), ("wardrobe", 1, (1, 1)), ("dresser", 0.7, (1, 1)), ("mirror", 0.6, (1, 1)),
                ("armchair", 0.3, (1, 1)), ("plant", 0.5, (1, 1))],
    "bathroom": [("bathtub", 1, (1, 1)), ("toilet", 1, (1, 1)), ("sink", 1, (1, 1)), ("washing_machine", 0.7, (1, 1)),
                 ("trash_can", 1, (1, 1)), ("shelf", 0.4, (1, 1))],
    "office": [("desk_set", 1, (1, 1)), ("bookshelf", 1, (1, 1)), ("cabinet", 1, (1, 1)), ("plant", 1, (1, 1)),
               ("trash_can", 1, (1, 1)), ("shelf", 0.5, (1, 1)), ("lamp", 0.5, (1, 1))],
    "hallway": [("shoe_rack", 1, (1, 1)), ("bicycle", 1, (1, 1)), ("coat_rack", 1, (1, 1)), ("plant", 0.6, (1, 1)),
                ("mirror", 0.4, (1, 1))],
}
FALLBACK_ROOM = {"dining_set": "living room"}
DOOR_KEEPOUT = 1.0  # m either side of a doorway kept free
ATTEMPTS = 60


def _m(key: str, rng: np.random.Generator) -> Member:
    c = category(key)
    return Member(c, c.sample_size(rng), (0.0, 0.0, 0.0))


def make_group(name: str, rng: np.random.Generator) -> list[Member]:
    """Members of a group, main first; a plain category key gives a group of one."""
    if name == "sofa_set":
        main = _m("l_shaped_sofa" if rng.uniform() < 0.5 else "sofa", rng)
        ct = _m("coffee_table", rng)
        hx, hy = main.size[0] / 2, main.size[1] / 2
        if main.cat.shape == "l_sofa":
            ct.rel = (-hx + 0.92 + 0.40 + ct.size[0] / 2, hy - 0.92 - 0.15 - ct.size[1] / 2, 0.0)
        else:
            ct.rel = (hx + 0.40 + ct.size[0] / 2, 0.0, 0.0)
        return [main, ct]
    if name == "tv_set":
        main, tv = _m("tv_stand", rng), _m("tv", rng)
        tv.size[1] = min(tv.size[1], main.size[1] - 0.1)
        tv.rel, tv.on = (-main.size[0] / 2 + tv.size[0] / 2 + 0.05, 0.0, 0.0), 0
        return [main, tv]
    if name == "counter_set":
        main, mw = _m("counter", rng), _m("microwave", rng)
        room_y = main.size[1] / 2 - mw.size[1] / 2 - 0.05
        mw.rel, mw.on = (-main.size[0] / 2 + mw.size[0] / 2 + 0.03, float(rng.uniform(-room_y, room_y)), 0.0), 0
        return [main, mw]
    if name == "bed_set":
        main = _m("bed", rng)
        out = [main]
        for side in (-1.0, 1.0):
            ns = _m("nightstand", rng)
            ns.rel = (-main.size[0] / 2 + ns.size[0] / 2, side * (main.size[1] / 2 + ns.size[1] / 2 + 0.05), 0.0)
            out.append(ns)
            if side > 0 or rng.uniform() < 0.5:
                lamp = _m("table_lamp", rng)
                lamp.rel, lamp.on = (ns.rel[0], ns.rel[1], 0.0), len(out) - 1
                out.append(lamp)
        return out
    if name == "desk_set":
        main, ch = _m("desk", rng), _m("office_chair", rng)
        ch.rel = (main.size[0] / 2 + ch.size[0] / 2 - 0.15, float(rng.uniform(-0.2, 0.2)), np.pi)
        return [main, ch]
    if name == "dining_set":
        main = _m("dining_table", rng)
        hx, hy = main.size[0] / 2, main.size[1] / 2
        chair_size = category("chair").sample_size(rng)  # one set of matching chairs
        out = [main]
        for sx, yaw in ((1.0, np.pi), (-1.0, 0.0)):
            for y in (-hy / 2, hy / 2):
                out.append(Member(category("chair"), chair_size.copy(), (sx * (hx + chair_size[0] / 2 - 0.12), y, yaw)))
        for sy, yaw in ((1.0, -np.pi / 2), (-1.0, np.pi / 2)):
            if rng.uniform() < 0.4:
                out.append(Member(category("chair"), chair_size.copy(), (0.0, sy * (hy + chair_size[0] / 2 - 0.12), yaw)))
        return out
    if name == "island_set":
        main = _m("kitchen_island", rng)
        out = [main]
        n = int(rng.integers(2, 4))
        for y in np.linspace(-main.size[1] / 2 + 0.3, main.size[1] / 2 - 0.3, n):
            st = _m("bar_stool", rng)
            st.rel = (main.size[0] / 2 + st.size[0] / 2 + 0.02, float(y), np.pi)
            out.append(st)
        return out
    return [_m(name, rng)]


def _wall_frames(room: Room) -> list[tuple[np.ndarray, np.ndarray, float, float]]:
    """Per room side: (point at the side's start, inward normal, start, end) with tangent = normal turned +90 deg."""
    x0, y0, x1, y1 = room.rect
    return [(np.array([x1, y0]), np.array([0.0, 1.0]), 0.0, x1 - x0),   # south wall, tangent -x
            (np.array([x1, y1]), np.array([-1.0, 0.0]), 0.0, y1 - y0),  # east wall, tangent -y
            (np.array([x0, y1]), np.array([0.0, -1.0]), 0.0, x1 - x0),  # north wall, tangent +x
            (np.array([x0, y0]), np.array([1.0, 0.0]), 0.0, y1 - y0)]   # west wall, tangent +y


def _rot(yaw: float) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s], [s, c]])


class Placer:
    """Places groups room by room; keeps the occupancy used for the reachability check."""

    def __init__(self, layout: Layout, rng: np.random.Generator, grid: GridSpec, clearance: float):
        self.layout, self.rng, self.grid, self.clearance = layout, rng, grid, clearance
        self.objects: list[SimObject] = []
        self.counts: dict[str, int] = {}
        wall_polys = [np.array([[w[0], w[1]], [w[2], w[1]], [w[2], w[3]], [w[0], w[3]]]) for w in layout.walls]
        self.occ = rasterize(grid, wall_polys)
        self.keepout: list[np.ndarray] = []
        anchors = []
        for d in layout.doors:
            n = np.array([0.0, 1.0]) if d.along == "x" else np.array([1.0, 0.0])
            c = np.asarray(d.center)
            sx, sy = (d.width + 0.2, 2 * DOOR_KEEPOUT) if d.along == "x" else (2 * DOOR_KEEPOUT, d.width + 0.2)
            self.keepout.append(obb_corners(c[0], c[1], 0.0, sx, sy))
            for side, room in zip((-1.0, 1.0), d.rooms):
                if room is not None:
                    anchors.append(c + side * n * (0.9 if d.closed else 0.8))
        self.anchors_rc = grid.cell_of(np.array(anchors))

    def _new_id(self, cat: Category) -> str:
        self.counts[cat.key] = self.counts.get(cat.key, 0) + 1
        return f"{cat.key}_{self.counts[cat.key]}"

    def add(self, cat: Category, color: str, xy: np.ndarray, z: float, size: np.ndarray, yaw: float, room: str) -> SimObject:
        yaw = float(np.arctan2(np.sin(yaw), np.cos(yaw)))
        obj = SimObject(self._new_id(cat), cat, color, (round(float(xy[0]), 4), round(float(xy[1]), 4), round(float(z), 4)),
                        tuple(float(v) for v in size), round(yaw, 6), room)
        self.objects.append(obj)
        rasterize(self.grid, obj.part_footprints(), out=self.occ)
        return obj

    def _reachable(self, polys: list[np.ndarray]) -> bool:
        occ = rasterize(self.grid, polys, out=self.occ.copy())
        ok, _ = connected_to(clearance_m(occ, self.grid.resolution) >= self.clearance, self.anchors_rc)
        return ok

    def _poses(self, room: Room, members: list[Member]) -> tuple[np.ndarray, float] | None:
        """A candidate (xy, yaw) of the main member for its category's rule."""
        rule, rng = members[0].cat.placement, self.rng
        yaw_off = 0.0 if rule != "wall_parallel" else float(rng.choice([-np.pi / 2, np.pi / 2]))
        if rule == "free":
            x0, y0, x1, y1 = room.rect
            xy = np.array([rng.uniform(x0 + 0.3, x1 - 0.3), rng.uniform(y0 + 0.3, y1 - 0.3)])
            if len(members) == 1 and members[0].cat.has_front:
                to_c = room.center - xy
                return xy, float(np.arctan2(to_c[1], to_c[0]) + rng.normal(0.0, 0.3))
            return xy, float(rng.integers(4) * np.pi / 2 + rng.normal(0.0, 0.03))
        start, n, lo, hi = _wall_frames(room)[int(rng.integers(4))]
        t = np.array([-n[1], n[0]])
        # group corners in the wall frame (x = inward normal, y = tangent), main at the origin
        corners = []
        for m in members:
            c = np.array(m.rel[:2]) @ _rot(yaw_off).T
            corners.append(obb_corners(c[0], c[1], yaw_off + m.rel[2], m.size[0], m.size[1]))
        pts = np.vstack(corners)
        back, lat0, lat1 = pts[:, 0].min(), pts[:, 1].min(), pts[:, 1].max()
        a, b = lo - lat0 + 0.02, hi - lat1 - 0.02
        if b < a:
            return None
        u = (a if rng.uniform() < 0.5 else b) if rule == "corner" else rng.uniform(a, b)
        xy = start + t * u + n * (-back + 0.01)
        return xy, float(np.arctan2(n[1], n[0]) + yaw_off)

    def place_group(self, room: Room, members: list[Member]) -> bool:
        others = [o.footprint() for o in self.objects]
        for _ in range(ATTEMPTS):
            cand = self._poses(room, members)
            if cand is None:
                return False
            xy, yaw = cand
            R = _rot(yaw)
            poses = [(xy + R @ np.array(m.rel[:2]), yaw + m.rel[2]) for m in members]
            boxes = [obb_corners(p[0], p[1], y, m.size[0], m.size[1]) for m, (p, y) in zip(members, poses) if m.on is None]
            x0, y0, x1, y1 = room.rect
            pts = np.vstack(boxes)
            if pts[:, 0].min() < x0 - 1e-3 or pts[:, 0].max() > x1 + 1e-3 or pts[:, 1].min() < y0 - 1e-3 or pts[:, 1].max() > y1 + 1e-3:
                continue
            if any(convex_overlap(bx, o, 0.04) for bx in boxes for o in others):
                continue
            if any(convex_overlap(bx, k) for bx in boxes for k in self.keepout):
                continue
            if not self._reachable(boxes):
                continue
            for m, (p, y) in zip(members, poses):
                z = (0.0 if m.on is None else members[m.on].size[2]) + m.size[2] / 2
                self.add(m.cat, str(self.rng.choice(m.cat.colors)), p, z, m.size, y, room.id)
            return True
        return False

    def place_doors(self) -> None:
        """A closed front door in its gap; an open leaf against the wall beside each room doorway."""
        door = category("door")
        for d in self.layout.doors:
            color = str(self.rng.choice(door.colors))
            if d.closed:
                room = next(r for r in d.rooms if r is not None)
                n = d.normal_into(room)
                size = np.array([0.05, d.width, door.size[2]])
                self.add(door, color, np.asarray(d.center), size[2] / 2, size, float(np.arctan2(n[1], n[0])), room)
            elif d.leaf_room is not None:
                self._place_leaf(d, door, color)

    def _place_leaf(self, d: Door, door: Category, color: str) -> None:
        room = self.layout.room(d.leaf_room)
        n = d.normal_into(room.id)
        t = np.array([-n[1], n[0]])
        w = round(d.width - 0.1, 2)
        c = np.asarray(d.center) + n * (WALL_THICKNESS / 2 + 0.03)
        x0, y0, x1, y1 = room.rect
        for side in self.rng.permutation([-1.0, 1.0]):
            mid = c + t * side * (d.width / 2 + 0.02 + w / 2)
            box = obb_corners(mid[0], mid[1], float(np.arctan2(n[1], n[0])), 0.04, w)
            if box[:, 0].min() >= x0 and box[:, 0].max() <= x1 and box[:, 1].min() >= y0 and box[:, 1].max() <= y1:
                self.add(door, color, mid, door.size[2] / 2, np.array([0.04, w, door.size[2]]),
                         float(np.arctan2(n[1], n[0])), room.id)
                return

    def furnish(self) -> None:
        self.place_doors()
        for room in self.layout.rooms:
            for name, prob, (n0, n1) in PROGRAMS[room.label]:
                if self.rng.uniform() >= prob:
                    continue
                for _ in range(int(self.rng.integers(n0, n1 + 1))):
                    members = make_group(name, self.rng)
                    if self.place_group(room, members):
                        continue
                    fallback = FALLBACK_ROOM.get(name)
                    alt = next((r for r in self.layout.rooms if r.label == fallback), None)
                    if alt is not None:
                        self.place_group(alt, members)
