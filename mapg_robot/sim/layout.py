"""Apartment floor plan: rooms, walls with doorways, doors. Pure geometry, seeded, no I/O.

The plan is a hallway across the apartment with two rooms above it (living room and
kitchen, joined by an inner doorway, which gives the route a loop) and three below
(bedroom, bathroom, office in a seed-dependent order). The front door closes one end of
the hallway. Coordinates are `map` metres; walls are axis-aligned boxes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

WALL_THICKNESS = 0.10
WALL_HEIGHT = 2.50


@dataclass(frozen=True)
class Room:
    """`rect` is the interior (xmin, ymin, xmax, ymax), inside the wall faces."""

    id: str
    label: str
    rect: tuple[float, float, float, float]

    def polygon(self) -> list[list[float]]:
        x0, y0, x1, y1 = self.rect
        return [[x0, y0], [x1, y0], [x1, y1], [x0, y1]]

    def contains(self, x: float, y: float, margin: float = 0.0) -> bool:
        x0, y0, x1, y1 = self.rect
        return x0 - margin <= x <= x1 + margin and y0 - margin <= y <= y1 + margin

    @property
    def center(self) -> np.ndarray:
        x0, y0, x1, y1 = self.rect
        return np.array([(x0 + x1) / 2, (y0 + y1) / 2])


@dataclass(frozen=True)
class Door:
    """A doorway in a wall running along `along` ('x' or 'y'), centered at `center`.

    `rooms` = (room on the lower-coordinate side, room on the higher side); None is outside.
    `closed` doors (the front door) are filled by a door object; open ones get a door leaf
    standing against the wall of `leaf_room`, or none if `leaf_room` is None.
    """

    center: tuple[float, float]
    along: str
    width: float
    rooms: tuple[str | None, str | None]
    closed: bool = False
    leaf_room: str | None = None

    def normal_into(self, room_id: str) -> np.ndarray:
        """Unit normal of the door's wall pointing into `room_id`."""
        sign = 1.0 if self.rooms[1] == room_id else -1.0
        return np.array([0.0, sign]) if self.along == "x" else np.array([sign, 0.0])


@dataclass(frozen=True)
class Layout:
    rooms: tuple[Room, ...]
    walls: np.ndarray  # (K, 4) xmin, ymin, xmax, ymax of wall boxes
    doors: tuple[Door, ...]
    outline: tuple[float, float, float, float]  # outer face of the exterior walls
    wall_height: float = WALL_HEIGHT

    def room(self, room_id: str) -> Room:
        return next(r for r in self.rooms if r.id == room_id)

    def room_at(self, x: float, y: float) -> Room | None:
        for r in self.rooms:
            if r.contains(x, y):
                return r
        for r in self.rooms:  # inside a doorway: the nearest room
            if r.contains(x, y, margin=WALL_THICKNESS):
                return r
        return None


def _wall_line(fixed: float, a: float, b: float, along: str, gaps: list[tuple[float, float]]) -> list[tuple[float, ...]]:
    """Boxes of a wall whose centerline runs from a to b along `along` at `fixed`, minus door gaps."""
    h = WALL_THICKNESS / 2
    cuts = sorted(gaps)
    spans, cur = [], a - h
    for g0, g1 in cuts:
        spans.append((cur, g0))
        cur = g1
    spans.append((cur, b + h))
    out = []
    for s0, s1 in spans:
        if s1 - s0 < 1e-6:
            continue
        out.append((s0, fixed - h, s1, fixed + h) if along == "x" else (fixed - h, s0, fixed + h, s1))
    return out


def _splits(rng: np.random.Generator, x0: float, x1: float, fractions: list[float], jitter: float) -> list[float]:
    f = np.asarray(fractions) * (1.0 + jitter * rng.uniform(-1, 1, len(fractions)))
    f = f / f.sum()
    return [float(v) for v in np.round(x0 + (x1 - x0) * np.concatenate([[0.0], np.cumsum(f)]), 2)]


def _door_pos(rng: np.random.Generator, lo: float, hi: float, width: float, keep: float = 0.25) -> float:
    """A door center in the wall span [lo, hi] keeping `keep` m of wall at both ends."""
    a, b = lo + keep + width / 2, hi - keep - width / 2
    return float(np.round(rng.uniform(a, b) if b > a else (lo + hi) / 2, 3))


def generate_layout(rng: np.random.Generator) -> Layout:
    """A 6-room apartment (hallway, living room, kitchen, bedroom, bathroom, office)."""
    t = WALL_THICKNESS
    W = float(np.round(rng.uniform(10.4, 11.6), 2))
    y_bot = float(np.round(rng.uniform(3.7, 4.2), 2))           # bottom rooms | hallway wall
    y_top = float(np.round(y_bot + rng.uniform(1.85, 2.05), 2))  # hallway | top rooms wall
    H = float(np.round(y_top + rng.uniform(4.3, 4.9), 2))
    door_w = lambda: float(np.round(rng.uniform(1.25, 1.40), 2))  # noqa: E731  (wide: 0.88 m robot)

    top_labels = ["living room", "kitchen"] if rng.uniform() < 0.5 else ["kitchen", "living room"]
    top_frac = [0.58, 0.42] if top_labels[0] == "living room" else [0.42, 0.58]
    xs_top = _splits(rng, 0.0, W, top_frac, 0.08)
    bot_labels = [["bedroom", "bathroom", "office"][i] for i in rng.permutation(3)]
    bot_frac = [{"bedroom": 0.40, "bathroom": 0.26, "office": 0.34}[l] for l in bot_labels]
    xs_bot = _splits(rng, 0.0, W, bot_frac, 0.08)

    def rid(label: str) -> str:
        return label.replace(" ", "_") + "_1"

    h = t / 2
    rooms = [Room("hallway_1", "hallway", (h, y_bot + h, W - h, y_top - h))]
    for label, a, b in zip(top_labels, xs_top[:-1], xs_top[1:]):
        rooms.append(Room(rid(label), label, (a + h, y_top + h, b - h, H - h)))
    for label, a, b in zip(bot_labels, xs_bot[:-1], xs_bot[1:]):
        rooms.append(Room(rid(label), label, (a + h, h, b - h, y_bot - h)))

    doors: list[Door] = []
    gaps_bot, gaps_top = [], []
    for label, a, b in zip(bot_labels, xs_bot[:-1], xs_bot[1:]):
        w = door_w()
        c = _door_pos(rng, a, b, w)
        doors.append(Door((c, y_bot), "x", w, (rid(label), "hallway_1"), leaf_room=rid(label)))
        gaps_bot.append((c - w / 2, c + w / 2))
    for label, a, b in zip(top_labels, xs_top[:-1], xs_top[1:]):
        w = door_w()
        c = _door_pos(rng, a, b, w)
        doors.append(Door((c, y_top), "x", w, ("hallway_1", rid(label)), leaf_room=rid(label)))
        gaps_top.append((c - w / 2, c + w / 2))
    x_mid = xs_top[1]
    w_in = float(np.round(rng.uniform(1.30, 1.50), 2))
    y_in = _door_pos(rng, y_top, H, w_in, keep=0.4)
    doors.append(Door((x_mid, y_in), "y", w_in, (rid(top_labels[0]), rid(top_labels[1]))))
    front_left = bool(rng.uniform() < 0.5)
    x_front = 0.0 if front_left else W
    w_front = 1.0
    y_front = (y_bot + y_top) / 2
    doors.append(Door((x_front, y_front), "y", w_front, (None, "hallway_1") if front_left else ("hallway_1", None), closed=True))

    walls: list[tuple[float, ...]] = []
    walls += _wall_line(0.0, 0.0, W, "x", [])
    walls += _wall_line(H, 0.0, W, "x", [])
    front_gap = [(y_front - w_front / 2, y_front + w_front / 2)]
    walls += _wall_line(0.0, 0.0, H, "y", front_gap if front_left else [])
    walls += _wall_line(W, 0.0, H, "y", [] if front_left else front_gap)
    walls += _wall_line(y_bot, 0.0, W, "x", gaps_bot)
    walls += _wall_line(y_top, 0.0, W, "x", gaps_top)
    for x in xs_bot[1:-1]:
        walls += _wall_line(float(x), 0.0, y_bot, "y", [])
    walls += _wall_line(float(x_mid), y_top, H, "y", [(y_in - w_in / 2, y_in + w_in / 2)])
    return Layout(tuple(rooms), np.round(np.array(walls, dtype=float), 4), tuple(doors), (-h, -h, W + h, H + h))
