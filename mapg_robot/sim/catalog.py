"""The object catalog of the simulated apartment: labels, synonyms, sizes, rooms, colours, shapes.

Sizes are (sx, sy, sz) along the object's own axes: +x is the object's front (the seat side
of a sofa, the door of a fridge, the screen of a TV, the front wheel of a bicycle), +z up.
`parts()` gives the boxes that make an object's shape in its own frame (center origin).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Colour names (the `attributes.color` values) -> linear RGB in [0, 1].
COLORS: dict[str, tuple[float, float, float]] = {
    "white": (0.92, 0.92, 0.90), "black": (0.08, 0.08, 0.09), "grey": (0.50, 0.50, 0.52),
    "dark grey": (0.25, 0.25, 0.27), "beige": (0.85, 0.78, 0.62), "brown": (0.52, 0.34, 0.18),
    "dark brown": (0.30, 0.19, 0.10), "red": (0.78, 0.12, 0.12), "blue": (0.15, 0.30, 0.75),
    "navy": (0.08, 0.12, 0.38), "green": (0.20, 0.60, 0.25), "dark green": (0.10, 0.35, 0.15),
    "yellow": (0.92, 0.80, 0.15), "orange": (0.92, 0.50, 0.12), "silver": (0.75, 0.76, 0.78),
    "cream": (0.95, 0.92, 0.80), "pink": (0.90, 0.55, 0.65), "purple": (0.45, 0.22, 0.60),
    "teal": (0.10, 0.50, 0.50),
}

#: Surfaces that are not objects.
WALL_COLOR = (0.88, 0.86, 0.82)
FLOOR_COLOR = (0.55, 0.42, 0.30)
CEILING_COLOR = (0.95, 0.95, 0.95)


@dataclass(frozen=True)
class Category:
    """One kind of object. `placement`: wall (back to a wall, facing into the room), wall_parallel
    (long side along a wall, front along it: bicycle), corner, free, on (on top of a support), door."""

    key: str
    label: str
    synonyms: tuple[str, ...]
    size: tuple[float, float, float]
    rooms: tuple[str, ...]
    colors: tuple[str, ...]
    has_front: bool
    placement: str
    shape: str = "box"
    confusable: tuple[str, ...] = ()
    size_jitter: float = 0.08

    def sample_size(self, rng: np.random.Generator) -> np.ndarray:
        """(3,) size with a relative jitter, rounded to the centimetre."""
        f = 1.0 + self.size_jitter * rng.uniform(-1.0, 1.0, 3)
        return np.round(np.asarray(self.size) * f, 2)


def _c(key: str, label: str, syn: str, size: tuple[float, float, float], rooms: str, colors: str,
       front: bool, placement: str, shape: str = "box", confusable: str = "", jitter: float = 0.08) -> Category:
    split = lambda s: tuple(x.strip() for x in s.split(",") if x.strip())  # noqa: E731
    return Category(key, label, split(syn), size, split(rooms), split(colors), front, placement, shape,
                    split(confusable), jitter)


CATALOG: tuple[Category, ...] = (
    _c("sofa", "sofa", "couch, settee, 3 seater sofa", (0.92, 2.10, 0.85), "living room", "grey, blue, beige, green, dark grey", True, "wall", "sofa", "armchair, 2 seater sofa"),
    _c("l_shaped_sofa", "L shaped sofa", "sectional sofa, corner sofa, sofa, couch", (1.70, 2.60, 0.85), "living room", "grey, beige, navy, dark grey", True, "wall", "l_sofa", "sofa", 0.05),
    _c("two_seater_sofa", "2 seater sofa", "loveseat, small sofa, couch, sofa", (0.88, 1.50, 0.85), "living room, office, bedroom", "red, teal, grey, beige", True, "wall", "sofa", "sofa, armchair"),
    _c("armchair", "armchair", "easy chair, lounge chair, club chair", (0.85, 0.85, 0.90), "living room, bedroom, office", "red, green, beige, brown, blue", True, "free", "sofa", "chair, 2 seater sofa"),
    _c("chair", "chair", "dining chair, seat", (0.50, 0.46, 0.92), "kitchen, living room", "brown, white, black, dark brown", True, "free", "chair", "armchair, stool"),
    _c("office_chair", "office chair", "desk chair, swivel chair, chair", (0.62, 0.62, 1.05), "office", "black, grey, blue", True, "free", "chair", "chair, armchair"),
    _c("dining_table", "dining table", "kitchen table, table", (0.90, 1.60, 0.75), "kitchen, living room", "brown, white, dark brown, black", False, "free", "table", "desk, coffee table"),
    _c("coffee_table", "coffee table", "low table, table, cocktail table", (0.60, 1.10, 0.45), "living room", "brown, white, black, dark brown", False, "free", "table", "dining table, stool"),
    _c("desk", "desk", "writing desk, computer desk, work desk, table", (0.70, 1.40, 0.75), "office, bedroom", "white, brown, black, grey", True, "wall", "table", "dining table, table"),
    _c("bed", "bed", "double bed, queen bed", (2.05, 1.60, 1.00), "bedroom", "white, grey, blue, beige", True, "wall", "bed", "sofa", 0.05),
    _c("nightstand", "nightstand", "bedside table, night table", (0.40, 0.45, 0.55), "bedroom", "white, brown, dark brown", True, "wall", "box", "cabinet, dresser"),
    _c("wardrobe", "wardrobe", "closet, armoire", (0.60, 1.20, 2.00), "bedroom", "white, brown, dark brown, grey", True, "wall", "box", "cabinet, bookshelf"),
    _c("dresser", "dresser", "chest of drawers, drawers", (0.50, 1.10, 0.85), "bedroom", "white, brown, cream", True, "wall", "box", "cabinet, nightstand"),
    _c("fridge", "fridge", "refrigerator, freezer", (0.70, 0.72, 1.85), "kitchen", "white, silver, black", True, "wall", "box", "cabinet, wardrobe", 0.05),
    _c("oven", "oven", "stove, cooker, range", (0.62, 0.60, 0.90), "kitchen", "silver, black, white", True, "wall", "box", "dishwasher, microwave", 0.03),
    _c("microwave", "microwave", "microwave oven", (0.40, 0.50, 0.30), "kitchen", "silver, black, white", True, "on", "box", "oven"),
    _c("sink", "sink", "basin, washbasin, wash basin", (0.55, 0.80, 0.90), "kitchen, bathroom", "white, silver", True, "wall", "box", "counter, toilet"),
    _c("counter", "counter", "kitchen counter, countertop, worktop", (0.62, 1.80, 0.90), "kitchen", "white, grey, brown, black", True, "wall", "box", "cabinet, kitchen island", 0.15),
    _c("dishwasher", "dishwasher", "dish washer", (0.60, 0.60, 0.85), "kitchen", "silver, white", True, "wall", "box", "oven, washing machine", 0.03),
    _c("kitchen_island", "kitchen island", "island, island counter", (0.90, 1.60, 0.90), "kitchen", "white, grey, brown", False, "free", "box", "counter, dining table"),
    _c("bar_stool", "bar stool", "stool, counter stool", (0.40, 0.40, 0.75), "kitchen", "black, silver, brown", False, "free", "box", "chair, stool"),
    _c("toilet", "toilet", "wc, loo, commode", (0.70, 0.40, 0.80), "bathroom", "white", True, "wall", "box", "sink", 0.05),
    _c("bathtub", "bathtub", "bath, tub, bath tub", (0.75, 1.70, 0.60), "bathroom", "white, cream", True, "corner", "box", "sink", 0.05),
    _c("washing_machine", "washing machine", "washer, laundry machine", (0.60, 0.60, 0.85), "bathroom, kitchen", "white, silver", True, "wall", "box", "dishwasher, oven", 0.03),
    _c("mirror", "mirror", "standing mirror, looking glass", (0.05, 0.60, 1.60), "bathroom, bedroom, hallway", "silver", True, "wall", "box", "door, picture"),
    _c("tv", "tv", "television, tv screen, flat screen", (0.08, 1.20, 0.70), "living room, bedroom", "black", True, "on", "box", "monitor, mirror"),
    _c("tv_stand", "tv stand", "tv cabinet, media console, tv bench", (0.45, 1.50, 0.50), "living room, bedroom", "black, white, brown", True, "wall", "box", "cabinet, dresser"),
    _c("lamp", "lamp", "floor lamp, standing lamp, light", (0.35, 0.35, 1.60), "living room, bedroom, office", "white, black, yellow", False, "corner", "lamp", "coat rack, plant"),
    _c("table_lamp", "table lamp", "lamp, bedside lamp, desk lamp", (0.25, 0.25, 0.45), "bedroom", "white, yellow, cream", False, "on", "box", "lamp, vase"),
    _c("plant", "plant", "potted plant, houseplant, flower pot", (0.45, 0.45, 1.00), "living room, hallway, office, bedroom, kitchen", "green, dark green", False, "corner", "plant", "lamp, trash can", 0.2),
    _c("trash_can", "trash can", "bin, garbage can, waste basket, trash bin", (0.30, 0.30, 0.50), "kitchen, office, bathroom", "grey, black, silver, white", False, "wall", "box", "plant, stool"),
    _c("bookshelf", "bookshelf", "bookcase, book shelf", (0.35, 0.90, 1.90), "living room, office", "brown, white, dark brown, black", True, "wall", "box", "shelf, cabinet, wardrobe"),
    _c("shelf", "shelf", "shelving unit, open shelf, rack", (0.32, 0.80, 1.20), "office, kitchen, bathroom", "white, brown, grey", True, "wall", "box", "bookshelf, cabinet"),
    _c("cabinet", "cabinet", "cupboard, storage cabinet, sideboard", (0.45, 0.80, 1.00), "office, living room, kitchen", "white, brown, grey, black", True, "wall", "box", "wardrobe, dresser, bookshelf"),
    _c("bicycle", "bicycle", "bike, cycle", (1.70, 0.56, 1.00), "hallway", "red, blue, black, green, yellow", True, "wall_parallel", "bicycle", "scooter", 0.04),
    _c("door", "door", "doorway, door leaf", (0.04, 0.90, 2.05), "hallway, living room, kitchen, bedroom, bathroom, office", "white, brown", True, "door", "box", "mirror, wardrobe", 0.0),
    _c("piano", "piano", "upright piano, keyboard", (0.60, 1.50, 1.25), "living room", "black, brown", True, "wall", "box", "cabinet, dresser"),
    _c("shoe_rack", "shoe rack", "shoe cabinet, shoe shelf", (0.32, 0.80, 0.50), "hallway", "white, brown, black", True, "wall", "box", "shelf, cabinet"),
    _c("coat_rack", "coat rack", "coat stand, hat stand", (0.40, 0.40, 1.80), "hallway", "black, brown", False, "corner", "lamp", "lamp, plant"),
    _c("stool", "stool", "footstool, ottoman", (0.40, 0.40, 0.45), "living room, bedroom", "beige, brown, grey", False, "free", "box", "bar stool, coffee table"),
)

_BY_KEY = {c.key: c for c in CATALOG}


def category(key: str) -> Category:
    return _BY_KEY[key]


def _box(x0: float, x1: float, y0: float, y1: float, z0: float, z1: float) -> np.ndarray:
    return np.array([[x0, y0, z0], [x1, y1, z1]], dtype=float)


def parts(shape: str, size: np.ndarray) -> list[np.ndarray]:
    """Boxes [[xmin, ymin, zmin], [xmax, ymax, zmax]] (2, 3) in the object frame (origin at the box center)."""
    sx, sy, sz = (float(v) for v in size)
    hx, hy, hz = sx / 2, sy / 2, sz / 2
    if shape == "table":
        top, leg, inset = 0.04, 0.05, 0.04
        out = [_box(-hx, hx, -hy, hy, hz - top, hz)]
        for px in (-hx + inset, hx - inset - leg):
            for py in (-hy + inset, hy - inset - leg):
                out.append(_box(px, px + leg, py, py + leg, -hz, hz - top))
        return out
    if shape == "chair":
        seat_z, th, leg = -hz + 0.5 * sz, 0.06, 0.04
        out = [_box(-hx, hx, -hy, hy, seat_z - th, seat_z), _box(-hx, -hx + th, -hy, hy, seat_z, hz)]
        for px in (-hx, hx - leg):
            for py in (-hy, hy - leg):
                out.append(_box(px, px + leg, py, py + leg, -hz, seat_z - th))
        return out
    if shape == "sofa":
        seat, back, arm = -hz + 0.53 * sz, 0.22, 0.16
        return [_box(-hx, hx, -hy, hy, -hz, seat), _box(-hx, -hx + back, -hy, hy, seat, hz),
                _box(-hx + back, hx, -hy, -hy + arm, seat, seat + 0.2), _box(-hx + back, hx, hy - arm, hy, seat, seat + 0.2)]
    if shape == "l_sofa":
        seat, back, d = -hz + 0.53 * sz, 0.22, 0.92
        return [_box(-hx, -hx + d, -hy, hy, -hz, seat), _box(-hx, -hx + back, -hy, hy, seat, hz),
                _box(-hx + d, hx, hy - d, hy, -hz, seat), _box(-hx + back, hx, hy - back, hy, seat, hz)]
    if shape == "bed":
        head = 0.08
        return [_box(-hx + head, hx, -hy, hy, -hz, -hz + 0.55), _box(-hx, -hx + head, -hy, hy, -hz, hz)]
    if shape == "bicycle":
        w = min(0.66, sx / 2.2)
        return [_box(-hx, -hx + w, -0.03, 0.03, -hz, -hz + w), _box(hx - w, hx, -0.03, 0.03, -hz, -hz + w),
                _box(-hx + w / 2, hx - w / 2, -0.03, 0.03, -hz + w * 0.7, hz - 0.12),
                _box(hx - w / 2 - 0.04, hx - w / 2 + 0.04, -hy, hy, hz - 0.06, hz)]
    if shape == "lamp":
        return [_box(-0.6 * hx, 0.6 * hx, -0.6 * hy, 0.6 * hy, -hz, -hz + 0.04),
                _box(-0.03, 0.03, -0.03, 0.03, -hz + 0.04, hz - 0.3), _box(-hx, hx, -hy, hy, hz - 0.3, hz)]
    if shape == "plant":
        pot = min(0.4, 0.35 * sz)
        return [_box(-0.6 * hx, 0.6 * hx, -0.6 * hy, 0.6 * hy, -hz, -hz + pot), _box(-hx, hx, -hy, hy, -hz + pot, hz)]
    return [_box(-hx, hx, -hy, hy, -hz, hz)]
