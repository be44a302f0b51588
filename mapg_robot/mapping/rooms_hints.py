"""Room labels from the objects in a room: the hint table (`mapping.rooms` names rooms with it).

Its own module so that naming rooms (grounding/graph_rooms.py) does not import the segmentation
(`mapping.rooms`, which imports scipy.ndimage and skimage: ≈ 0.35 s of a cold `mapg ground`).
"""

from __future__ import annotations

#: room label -> {object name: vote}; names are matched against an object's label and synonyms.
ROOM_HINTS: dict[str, dict[str, float]] = {
    "kitchen": {"fridge": 2, "refrigerator": 2, "oven": 2, "stove": 2, "microwave": 1.5, "dishwasher": 2,
                "kitchen island": 2, "counter": 1.5, "bar stool": 1, "dining table": 0.5, "sink": 0.5},
    "bedroom": {"bed": 3, "nightstand": 2, "wardrobe": 1.5, "dresser": 1.5, "table lamp": 0.5},
    "bathroom": {"toilet": 3, "bathtub": 3, "shower": 3, "washing machine": 1, "sink": 0.7, "mirror": 0.5},
    "living room": {"sofa": 2, "couch": 2, "l shaped sofa": 2, "2 seater sofa": 1.5, "tv": 1.5,
                    "tv stand": 1.5, "coffee table": 1.5, "armchair": 1, "piano": 1},
    "office": {"desk": 2, "office chair": 2, "monitor": 1.5, "computer": 1.5, "bookshelf": 0.5, "printer": 1},
    "hallway": {"shoe rack": 2, "coat rack": 2, "bicycle": 1},
}
#: a room needs this much hint weight for a semantic label
ROOM_HINT_MIN = 1.5
