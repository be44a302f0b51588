"""Fronts for boxes that have none: furniture backs onto walls.

A Hydra graph from a ZED camera holds axis-aligned boxes: no yaw, no front, so "in front of the
sofa" could only be read in the robot's (relative) frame, while the speaker means the sofa's own
front. Most furniture stands with its back to a wall or another object and its front to the room:
for each box without a front, the floor in a strip just outside each of its four sides is looked
up in the free space; when one side is mostly blocked (>= BLOCKED_MIN of the strip) and the side
opposite it mostly free (<= OPPOSITE_MAX), that opposite side is taken as the front, with
front_confidence FRONT_CONFIDENCE (a guess; the map source's notes say how many). Boxes standing free
(a table in the middle of a room) or boxed in keep no front. When the strips do not decide (the box
stands a little off its wall, or a neighbour half blocks its front), the free run straight out of each
side is measured: a side with something within RUN_BACK_MAX_M, the opposite side open for RUN_FRONT_MIN_M
and both other sides freer than the back make the open side the front. Nor do boxes of classes without a front
of their own (a plant, a bin, a lamp, a stool, a table: `FRONTLESS`), even against a wall: for a node
with a broad label the chance is summed over its fine-label posterior (`fine_posterior.posterior`),
and a box whose classes are more likely frontless than not keeps none ("in front of the plant" is
then read from the viewer, as for any object without a front).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from mapg_robot.grounding.context_prior import NEAR_M
from mapg_robot.grounding.freespace import FreeSpace
from mapg_robot.scenegraph.model import SceneGraph

STRIP_M = (0.08, 0.35)  # the strip's distances from the face (m)
BLOCKED_MIN = 0.6
OPPOSITE_MAX = 0.3
FRONT_CONFIDENCE = 0.6
#: second rule, free runs straight out from each side: back within RUN_BACK_MAX_M of something, front open
#: for RUN_FRONT_MIN_M, both sides freer than the back (a wardrobe a hand's width from its wall)
RUN_MAX_M, RUN_BACK_MAX_M, RUN_FRONT_MIN_M = 1.2, 0.25, 0.6
#: in a corner, a footprint at least this elongated says which open side is the front
CORNER_ELONGATION = 1.25
#: classes whose front is a short face of the footprint (most furniture faces out of a long face)
FRONT_ON_SHORT_FACE = frozenset({"bed", "bunk bed", "crib", "cot", "toilet", "bicycle", "car", "piano bench"})
#: classes whose objects have no front of their own (round or symmetric things, things one faces from anywhere)
FRONTLESS = frozenset({
    "plant", "houseplant", "potted plant", "flower", "vase", "tree", "trash can", "bin", "garbage can", "waste basket",
    "basket", "box", "crate", "container", "bucket", "lamp", "table lamp", "floor lamp", "standing lamp", "stool",
    "bar stool", "ottoman", "pouf", "table", "dining table", "coffee table", "side table", "end table",
    "kitchen island", "column", "pillar", "ball", "globe"})
_SIDES = ((0.0, 1, 0), (math.pi, 1, 0), (math.pi / 2, 0, 1), (-math.pi / 2, 0, 1))  # +x, -x, +y, -y
#: upright seats face the surface they are used at (a chair at a table or desk, a bar stool at a counter), and a
#: surface used from one chair (a desk) faces it, whatever stands behind them (the wall rules would read the
#: table a chair is tucked under as the wall it backs onto); a table with chairs on several sides keeps no
#: front. Lounge seats (armchairs, sofas) stand at coffee and side tables at any angle: the walls decide.
SEATS = frozenset({"chair", "dining chair", "office chair", "bar stool"})
CHAIRS = frozenset({"chair", "dining chair", "office chair"})
SURFACES = frozenset({"table", "dining table", "desk", "kitchen island", "counter"})
#: gap (m) between the footprints within which a seat is at a surface (a chair tucked in, a sofa's coffee table)
USED_AT_M = 0.6


def _blocked(fs: FreeSpace, cx: float, cy: float, half: tuple[float, float], side: int) -> float:
    """Fraction of the strip outside side `side` (index into _SIDES) of an axis-aligned box that is not free."""
    ang = _SIDES[side][0]
    ux, uy = round(math.cos(ang)), round(math.sin(ang))
    along = half[1] if ux else half[0]            # half length of the face
    face = half[0] if ux else half[1]             # distance from the center to the face
    t = np.linspace(-0.8 * along, 0.8 * along, 9)
    d = np.linspace(face + STRIP_M[0], face + STRIP_M[1], 4)
    tt, dd = np.meshgrid(t, d)
    xs = cx + ux * dd - uy * tt
    ys = cy + uy * dd + ux * tt
    return float(1.0 - _free_floor(fs, xs, ys).mean())


def _free_floor(fs: FreeSpace, xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
    """(N,) whether each point (xs, ys flattened) is free floor in `fs` outside every object's footprint."""
    cells = [fs.cell_of(float(x), float(y)) for x, y in zip(np.ravel(xs), np.ravel(ys))]
    r, c = np.array([rc[0] for rc in cells]), np.array([rc[1] for rc in cells])
    inside = (r >= 0) & (r < fs.shape[0]) & (c >= 0) & (c < fs.shape[1])
    free = np.zeros(len(r), bool)
    free[inside] = fs.free[r[inside], c[inside]] & ~fs.footprints()[r[inside], c[inside]]
    return free


def _free_runs(fs: FreeSpace, cx: float, cy: float, half: tuple[float, float], side: int) -> float:
    """Median over the face of how far (m, up to RUN_MAX_M) the floor stays free straight out from side `side`."""
    ang = _SIDES[side][0]
    ux, uy = round(math.cos(ang)), round(math.sin(ang))
    along = half[1] if ux else half[0]
    face = half[0] if ux else half[1]
    t = np.linspace(-0.7 * along, 0.7 * along, 7)
    step = max(float(fs.resolution), 0.05)
    d = face + step * (np.arange(int(RUN_MAX_M / step)) + 1.0)
    tt, dd = np.meshgrid(t, d)  # (steps, 7)
    xs, ys = cx + ux * dd - uy * tt, cy + uy * dd + ux * tt
    free = _free_floor(fs, xs, ys).reshape(dd.shape)
    blocked = ~free
    first = np.where(blocked.any(axis=0), blocked.argmax(axis=0), len(d))  # steps before the first blocked cell
    return float(np.median(first * step))


def _front_by_runs(fs: FreeSpace, o) -> int | None:
    """The side facing open floor when the opposite side faces a wall or furniture close by (free runs); in a
    corner (two adjacent sides closed, the other two open) the open side across the footprint's short axis,
    or across its long axis for classes whose front is a short face (a bed's foot); else None."""
    cx, cy = float(o.center[0]), float(o.center[1])
    half = (0.5 * float(o.size[0]), 0.5 * float(o.size[1]))
    runs = [_free_runs(fs, cx, cy, half, k) for k in range(4)]
    back = int(np.argmin(runs))
    front = back ^ 1
    if runs[back] <= RUN_BACK_MAX_M and runs[front] >= RUN_FRONT_MIN_M and \
            min(runs[k] for k in range(4) if k not in (back, front)) > runs[back]:
        return front
    closed = [k for k in range(4) if runs[k] <= RUN_BACK_MAX_M]
    open_ = [k for k in range(4) if runs[k] >= RUN_FRONT_MIN_M]
    return _corner_side(o, closed, open_)


def _corner_side(o, closed: list[int], open_: list[int]) -> int | None:
    """In a corner (two adjacent sides closed, the other two open) the open side across the footprint's short
    axis, or across its long axis for classes whose front is a short face (a bed's foot); None when it is no
    corner or the footprint is square (either open side may be the front)."""
    if len(closed) != 2 or len(open_) != 2 or closed[0] ^ 1 == closed[1]:
        return None
    sx, sy = float(o.size[0]), float(o.size[1])
    if max(sx, sy) < CORNER_ELONGATION * min(sx, sy):
        return None
    long_x = sx > sy
    along_long = front_on_short_face(o.label, o.size) > 0.5
    want_x = long_x if along_long else not long_x  # the front's normal along x (sides 0, 1) or y (2, 3)
    pick = [k for k in open_ if (k < 2) == want_x]
    return pick[0] if pick else None


def _front_by_strips(fs: FreeSpace, o) -> int | None:
    """The side opposite the one mostly blocked (strips just outside each side) when that one is mostly free; in a
    corner of two blocked sides `_corner_side` (a square footprint: the opposite of the more blocked one); a
    class whose front is a short face (a bed) with that face's opposite backing onto a wall faces out of it even
    when something stands a little in the way at its foot (a bench, a chest)."""
    half = (0.5 * float(o.size[0]), 0.5 * float(o.size[1]))
    b = [_blocked(fs, float(o.center[0]), float(o.center[1]), half, k) for k in range(4)]
    back = int(np.argmax(b))
    front = back ^ 1                          # +x <-> -x, +y <-> -y
    if b[back] < BLOCKED_MIN:
        return None
    corner = _corner_side(o, [k for k in range(4) if b[k] >= BLOCKED_MIN], [k for k in range(4) if b[k] <= OPPOSITE_MAX])
    if corner is not None:
        return corner
    if b[front] <= OPPOSITE_MAX:
        return front
    face_len = float(o.size[1]) if back < 2 else float(o.size[0])
    short = face_len <= min(float(o.size[0]), float(o.size[1]))
    if short and b[front] < BLOCKED_MIN and front_on_short_face(o.label, o.size) > 0.5:
        return front
    return None


def front_on_short_face(label: str, size: np.ndarray) -> float:
    """P(the object's front is one of its short faces, its normal along the long axis: a bed's foot)."""
    from mapg_robot.grounding import lexical
    from mapg_robot.grounding.fine_posterior import posterior

    post = posterior(label, size)
    if not post:
        return 1.0 if lexical.normalize(label) in FRONT_ON_SHORT_FACE else 0.0
    return float(sum(p for f, p in post.items() if f in FRONT_ON_SHORT_FACE))


def frontless_probability(label: str, size: np.ndarray, neighbours: Sequence[tuple[str, np.ndarray]] = ()) -> float:
    """P(the object has no front of its own): its label's, or summed over its fine-label posterior."""
    return class_probability(label, size, FRONTLESS, neighbours)


def class_probability(label: str, size: np.ndarray, classes: frozenset[str],
                      neighbours: Sequence[tuple[str, np.ndarray]] = ()) -> float:
    """P(the object is one of `classes`): its label's, or summed over its fine-label posterior (with the
    (label, size) of the boxes next to it as context, `context_prior`: an office chair says "desk")."""
    from mapg_robot.grounding import lexical
    from mapg_robot.grounding.fine_posterior import posterior

    post = posterior(label, size, neighbours)
    if not post:
        return 1.0 if lexical.normalize(label) in classes else 0.0
    return float(sum(p for f, p in post.items() if f in classes))


def _extent(o) -> np.ndarray:
    """(x, y) extent in the map of a box square to the map's axes (one that got a front along y has its sizes
    swapped with its axes)."""
    s = np.asarray(o.size[:2], float)
    return s[::-1] if abs(math.sin(float(o.yaw))) > 0.5 else s


def _toward(o, other) -> int:
    """The side (index into _SIDES) of axis-aligned box o that faces box `other` (the axis they are apart along)."""
    d = np.asarray(other.center[:2], float) - np.asarray(o.center[:2], float)
    gap = np.abs(d) - 0.5 * (_extent(other) + _extent(o))
    ax = int(np.argmax(gap))
    return (0 if d[0] > 0 else 1) if ax == 0 else (2 if d[1] > 0 else 3)


def _near(graph: SceneGraph, o, within: float) -> list[tuple[float, object]]:
    """(gap, node) of the other boxes whose footprints come within `within` m of o's."""
    from mapg_robot.grounding.context_prior import footprint_gaps

    others = [n for n in graph.objects.values() if n is not o]
    if not others:
        return []
    gaps = footprint_gaps(o.center, _extent(o), np.array([n.center for n in others]),
                          np.array([_extent(n) for n in others]))
    return [(float(g), n) for g, n in zip(gaps, others) if g <= within]


def _front_by_use(o, near: list[tuple[float, object]], context: Sequence[tuple[str, np.ndarray]]) -> int | None:
    """The side facing what the object is used at: a seat's nearest surface, a surface's one chair (USED_AT_M)."""
    close = [(g, n) for g, n in near if g <= USED_AT_M]
    if class_probability(o.label, o.size, SEATS, context) > 0.5:
        used = [(g, n) for g, n in close if class_probability(n.label, n.size, SURFACES) > 0.5]
        return _toward(o, min(used, key=lambda gn: gn[0])[1]) if used else None
    if class_probability(o.label, o.size, SURFACES, context) > 0.5:
        chairs = [n for _, n in close if class_probability(n.label, n.size, CHAIRS) > 0.5]
        return _toward(o, chairs[0]) if len(chairs) == 1 else None
    return None


def infer_fronts(graph: SceneGraph, fs: FreeSpace) -> int:
    """Give boxes without a front (and without a yaw) the front facing away from what they back onto;
    returns how many got one. Sizes are swapped with the axes, so the footprint stays the same."""
    n = 0
    for o in graph.objects.values():
        if o.has_front or abs(float(o.yaw)) > 1e-6:
            continue
        near = _near(graph, o, max(NEAR_M, USED_AT_M))
        context = [(nb.label, nb.size) for g, nb in near if g <= NEAR_M]
        front = _front_by_use(o, near, context)  # a desk is used from its chair, whatever its class says
        if front is None and frontless_probability(o.label, o.size) > 0.5:
            continue
        if front is None:
            front = _front_by_strips(fs, o)
        if front is None:
            front = _front_by_runs(fs, o)
        if front is None:
            continue
        yaw = _SIDES[front][0]
        if _SIDES[front][2]:                      # the front is along map y: the object's x axis turns to y
            o.size = np.array([o.size[1], o.size[0], o.size[2]], float)
        o.yaw, o.has_front, o.front_confidence = yaw, True, FRONT_CONFIDENCE
        n += 1
    return n
