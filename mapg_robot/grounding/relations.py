"""Spatial kernels for relational modifiers ("the chair close to the door") and selectors
("the stool on the right", "the big sofa"): small, pure, vectorised functions on box arrays.

Every kernel returns a score in [0, 1] for each (candidate, anchor) pair, shape (Nc, Na).
Frames follow design.md section 3 and the Spatial Agent's `frames.py`: `intrinsic` uses the
anchor's front (+x of its frame, when its front confidence >= 0.5), `relative` the viewer's line
of sight to the anchor ("left of X" = the viewer's left side of X, "in front of X" = the side
facing the viewer), `absolute` the map seen with north (+y) up: "left" = west, "in front" = south.
The Spatial Agent may share these: `Boxes.from_nodes`, `relation_matrix`, `frame_directions`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from mapg_robot.scenegraph import geometry as geo
from mapg_robot.scenegraph.model import ObjectNode

DIRECTIONAL = ("left_of", "right_of", "in_front_of", "behind", "north_of", "south_of", "east_of", "west_of")
FRONT_CONFIDENCE_MIN = 0.5  # as the Spatial Agent's SpatialConfig.front_confidence_min
MIN_SIGHT_M = 0.05  # a viewer closer than this to the anchor gives no line of sight
COMPASS = {"north_of": (0.0, 1.0), "south_of": (0.0, -1.0), "east_of": (1.0, 0.0), "west_of": (-1.0, 0.0)}


@dataclass(frozen=True)
class KernelParams:
    near_sigma_m: float = 1.0  # near: Gaussian of the box-to-box gap
    direction_kappa: float = 3.0  # von Mises concentration of left/right/front/behind/compass
    direction_sigma_m: float = 2.5  # directional predicates prefer nearby anchors (gap falloff)
    on_tol_m: float = 0.08  # on: bottom-to-top height gap sigma
    on_xy_sigma_m: float = 0.10  # on: candidate center outside the support's footprint
    vertical_xy_sigma_m: float = 0.5  # above/below: horizontal offset tolerance
    rank_tau_m: float = 0.5  # closest_to / farthest_from: softness of the ranking
    room_sigma_m: float = 0.3  # in <room>: distance outside the polygon
    selector_tau_m: float = 0.3  # left/right/front/back selectors: softness of the ranking (min)


@dataclass(frozen=True)
class Viewer:
    """Where the directions of the `relative` frame are seen from: the robot (x, y, yaw in map)."""

    x: float
    y: float
    yaw: float = 0.0

    @property
    def xy(self) -> np.ndarray:
        return np.array([self.x, self.y])

    @property
    def forward(self) -> np.ndarray:
        return np.array([math.cos(self.yaw), math.sin(self.yaw)])

    @property
    def left(self) -> np.ndarray:
        return np.array([-math.sin(self.yaw), math.cos(self.yaw)])


@dataclass(frozen=True)
class Boxes:
    """Oriented boxes of N objects as arrays (map frame)."""

    ids: tuple[str, ...]
    center: np.ndarray  # (N, 3)
    size: np.ndarray  # (N, 3) along the object's x, y, z
    yaw: np.ndarray  # (N,)
    has_front: np.ndarray  # (N,) bool
    rooms: tuple[str | None, ...]

    @classmethod
    def from_nodes(cls, nodes: Sequence[ObjectNode]) -> "Boxes":
        n = len(nodes)
        return cls(tuple(o.id for o in nodes),
                   np.array([o.center for o in nodes], float).reshape(n, 3),
                   np.array([o.size for o in nodes], float).reshape(n, 3),
                   np.array([o.yaw for o in nodes], float),
                   np.array([o.has_front and (o.front_confidence or 0.0) >= FRONT_CONFIDENCE_MIN for o in nodes], bool),
                   tuple(o.room for o in nodes))

    def __len__(self) -> int:
        return len(self.ids)

    def take(self, idx: np.ndarray | Sequence[int]) -> "Boxes":
        idx = np.asarray(idx, int)
        return Boxes(tuple(self.ids[i] for i in idx), self.center[idx], self.size[idx], self.yaw[idx],
                     self.has_front[idx], tuple(self.rooms[i] for i in idx))

    @property
    def xy(self) -> np.ndarray:
        return self.center[:, :2]

    @property
    def extent_xy(self) -> np.ndarray:
        """(N, 2) each footprint's extent along the map's x and y (of its bounding box there: a box turned
        by 90 degrees, e.g. one given a front along y, has its sizes swapped)."""
        c, s = np.abs(np.cos(self.yaw)), np.abs(np.sin(self.yaw))
        return np.column_stack([c * self.size[:, 0] + s * self.size[:, 1], s * self.size[:, 0] + c * self.size[:, 1]])

    @property
    def z_min(self) -> np.ndarray:
        return self.center[:, 2] - 0.5 * self.size[:, 2]

    @property
    def z_max(self) -> np.ndarray:
        return self.center[:, 2] + 0.5 * self.size[:, 2]


# ---------------------------------------------------------------- pairwise geometry

def gap_xy(a: Boxes, b: Boxes) -> np.ndarray:
    """(Na, Nb) horizontal gap (m) between footprints; 0 when they touch or overlap."""
    na, nb = len(a), len(b)
    ia, ib = np.repeat(np.arange(na), nb), np.tile(np.arange(nb), na)
    gap, _ = geo.rect_pairs_gap_xy(a.xy[ia], a.yaw[ia], a.size[ia, :2], b.xy[ib], b.yaw[ib], b.size[ib, :2])
    return gap.reshape(na, nb)


def gap_z(a: Boxes, b: Boxes) -> np.ndarray:
    """(Na, Nb) gap (m) between the height intervals; 0 when they overlap."""
    return np.maximum(0.0, np.maximum(a.z_min[:, None] - b.z_max[None, :], b.z_min[None, :] - a.z_max[:, None]))


def gap_3d(a: Boxes, b: Boxes) -> np.ndarray:
    """(Na, Nb) surface distance sqrt(gap_xy^2 + gap_z^2) (the scene graph's "near" convention)."""
    return np.hypot(gap_xy(a, b), gap_z(a, b))


def center_to_rect_xy(a: Boxes, b: Boxes) -> np.ndarray:
    """(Na, Nb) distance from each candidate center to each anchor's footprint (0 inside)."""
    d = a.xy[:, None, :] - b.xy[None, :, :]
    c, s = np.cos(b.yaw)[None, :], np.sin(b.yaw)[None, :]
    local = np.stack([c * d[..., 0] + s * d[..., 1], -s * d[..., 0] + c * d[..., 1]], axis=-1)
    return np.linalg.norm(np.maximum(np.abs(local) - 0.5 * b.size[None, :, :2], 0.0), axis=-1)


# ---------------------------------------------------------------- kernels

def gaussian(x: np.ndarray, sigma: float) -> np.ndarray:
    return np.exp(-0.5 * (np.asarray(x, float) / max(sigma, 1e-9)) ** 2)


def near_kernel(gap: np.ndarray, sigma: float = 1.0) -> np.ndarray:
    """near / next to / by / close to: exp(-g/sigma - (g/sigma)^2 / 2) of the surface gap g: it
    keeps preferring the closer object at small gaps (a pure Gaussian is flat there) and falls
    off like a Gaussian far away."""
    x = np.maximum(np.asarray(gap, float), 0.0) / max(sigma, 1e-9)
    return np.exp(-x - 0.5 * x * x)


def rank_kernel(dist: np.ndarray, tau: float, largest: bool = False) -> np.ndarray:
    """closest_to / farthest_from: exp(-(d - d_best) / tau) per anchor column, over the candidates."""
    d = np.asarray(dist, float)
    if d.size == 0:
        return d
    best = d.max(axis=0, keepdims=True) if largest else d.min(axis=0, keepdims=True)
    return np.exp(-np.abs(d - best) / max(tau, 1e-9))


def direction_kernel(cand_xy: np.ndarray, anchor_xy: np.ndarray, dirs: np.ndarray, gap: np.ndarray,
                     kappa: float = 3.0, sigma_m: float = 2.5) -> np.ndarray:
    """von Mises on the bearing from each anchor to each candidate about the anchor's direction
    `dirs` (Na, 2 unit), exp(kappa (cos - 1)), times a Gaussian falloff of the gap."""
    u = cand_xy[:, None, :] - anchor_xy[None, :, :]
    norm = np.linalg.norm(u, axis=-1)
    cos = np.einsum("cak,ak->ca", u, dirs) / np.maximum(norm, 1e-9)
    cos = np.where(norm < 1e-6, 0.0, cos)
    return np.exp(kappa * (cos - 1.0)) * gaussian(gap, sigma_m)


def on_kernel(a: Boxes, b: Boxes, tol_m: float = 0.08, xy_sigma_m: float = 0.1) -> np.ndarray:
    """on (top of): the candidate's bottom at the anchor's top, its center over the footprint."""
    dz = a.z_min[:, None] - b.z_max[None, :]
    return gaussian(dz, tol_m) * gaussian(center_to_rect_xy(a, b), xy_sigma_m)


def vertical_kernel(a: Boxes, b: Boxes, above: bool, xy_sigma_m: float = 0.5, tol_m: float = 0.05) -> np.ndarray:
    """above / below: the candidate's box entirely higher (lower) than the anchor's, horizontally close."""
    dz = (a.z_min[:, None] - b.z_max[None, :]) if above else (b.z_min[None, :] - a.z_max[:, None])
    side = 1.0 / (1.0 + np.exp(-(dz + tol_m) / 0.03))
    return side * gaussian(center_to_rect_xy(a, b), xy_sigma_m)


def inside_kernel(a: Boxes, b: Boxes, sigma_m: float = 0.1) -> np.ndarray:
    """in (a container): the candidate's center inside the anchor's box."""
    zc = a.center[:, 2][:, None]
    dz = np.maximum(0.0, np.maximum(b.z_min[None, :] - zc, zc - b.z_max[None, :]))
    return gaussian(np.hypot(center_to_rect_xy(a, b), dz), sigma_m)


def room_kernel(cand: Boxes, room_id: str, polygon: np.ndarray, sigma_m: float = 0.3) -> np.ndarray:
    """(Nc,) in <room>: 1 for objects assigned to / centred in the room, else a falloff outside it."""
    assigned = np.array([r == room_id for r in cand.rooms], bool)
    inside = geo.polygon_contains_xy(polygon, cand.xy)
    dist = geo.polygon_distance_xy(polygon, cand.xy)
    return np.where(assigned | inside, 1.0, 0.5 * gaussian(dist, sigma_m))


# ---------------------------------------------------------------- frames

def frame_directions(predicate: str, anchors: Boxes, viewer: Viewer | None = None,
                     frame: str = "auto") -> tuple[np.ndarray, str]:
    """(Na, 2) unit directions of a directional predicate at each anchor, and the frame used.

    auto: in_front_of / behind intrinsic when the anchor has a front, left/right relative;
    relative without a viewer falls back to intrinsic (anchor with a front) or absolute."""
    n = len(anchors)
    if predicate in COMPASS:
        return np.tile(np.array(COMPASS[predicate]), (n, 1)), "absolute"
    front = np.stack([np.cos(anchors.yaw), np.sin(anchors.yaw)], axis=1)
    if frame == "auto":
        use_intrinsic = predicate in ("in_front_of", "behind") and bool(anchors.has_front.all())
        frame = "intrinsic" if use_intrinsic or viewer is None and bool(anchors.has_front.all()) else "relative"
    if frame == "relative" and (viewer is None or bool(
            (np.linalg.norm(anchors.xy - viewer.xy[None, :], axis=1) < MIN_SIGHT_M).any())):
        frame = "intrinsic" if bool(anchors.has_front.all()) else "absolute"
    if frame == "intrinsic":
        fwd = front
    elif frame == "relative":  # "front" of X = the side facing the viewer
        sight = anchors.xy - viewer.xy[None, :]
        fwd = -sight / np.linalg.norm(sight, axis=1, keepdims=True)
    else:  # absolute: the map seen by a viewer south of the anchor looking north (+y)
        fwd = np.tile(np.array([0.0, -1.0]), (n, 1))
    # intrinsic: the object's own left (+y of its frame); relative/absolute: the viewer's left,
    # which is the anchor's right when the anchor faces the viewer.
    sign = 1.0 if frame == "intrinsic" else -1.0
    left = sign * np.stack([-fwd[:, 1], fwd[:, 0]], axis=1)
    table = {"in_front_of": fwd, "behind": -fwd, "left_of": left, "right_of": -left}
    return table[predicate], frame


def relation_matrix(predicate: str, cands: Boxes, anchors: Boxes, viewer: Viewer | None = None,
                    frame: str = "auto", params: KernelParams = KernelParams()) -> tuple[np.ndarray, str | None]:
    """(Nc, Na) kernel of `predicate` for every candidate/anchor pair, and the frame used (or None).

    Unsupported predicates (between: needs two anchors) give None as the matrix."""
    p = params
    if predicate in ("near", "at_distance", "towards"):
        return near_kernel(gap_3d(cands, anchors), p.near_sigma_m), None
    if predicate == "closest_to":
        return rank_kernel(gap_3d(cands, anchors), p.rank_tau_m), None
    if predicate in ("farthest_from", "away_from"):
        return rank_kernel(gap_3d(cands, anchors), p.rank_tau_m, largest=True), None
    if predicate == "on":
        return on_kernel(cands, anchors, p.on_tol_m, p.on_xy_sigma_m), None
    if predicate in ("above", "below"):
        return vertical_kernel(cands, anchors, predicate == "above", p.vertical_xy_sigma_m), None
    if predicate == "in":
        return inside_kernel(cands, anchors), None
    if predicate in DIRECTIONAL:
        dirs, used = frame_directions(predicate, anchors, viewer, frame)
        return direction_kernel(cands.xy, anchors.xy, dirs, gap_xy(cands, anchors), p.direction_kappa,
                                p.direction_sigma_m), used
    return None, None  # type: ignore[return-value]


# ---------------------------------------------------------------- selectors (no anchor)

def selector_scores(kind: str, cands: Boxes, viewer: Viewer | None, tau_m: float = 0.3,
                    no_pose_softening: float = 3.0) -> tuple[np.ndarray, str]:
    """(Nc,) scores for "the X on the right / left / in front / at the back / in the middle /
    nearest / farthest", and how they were judged. With a robot pose, sides are in the robot's
    frame (its heading). Without one, sides fall back to the absolute frame (the map seen with
    north up: right = east, front = south), with a softer ranking, and nearest/farthest are neutral."""
    n = len(cands)
    if n == 0:
        return np.ones(0), "none"
    if kind in ("near", "far"):
        if viewer is None:
            return np.ones(n), "no robot pose: nearest/farthest not used"
        d = np.linalg.norm(cands.xy - viewer.xy[None, :], axis=1)
        return rank_kernel(d[:, None], max(tau_m, 0.5), largest=kind == "far")[:, 0], "distance to the robot"
    if viewer is not None:
        origin, fwd, how, soft = viewer.xy, viewer.forward, "robot frame", 1.0
    else:
        origin, fwd, soft = cands.xy.mean(axis=0), np.array([0.0, 1.0]), no_pose_softening
        how = "no robot pose: judged in the map frame (north up), weakly"
    rel = cands.xy - origin[None, :]
    lateral = rel @ np.array([-fwd[1], fwd[0]])  # + = left
    depth = rel @ fwd
    values = {"left": -lateral, "right": lateral, "front": depth, "back": -depth}.get(kind)
    if kind == "middle":
        values = np.abs(lateral - np.median(lateral))
    if values is None:
        return np.ones(n), f"unknown selector {kind!r}"
    spread = float(np.ptp(values)) if n > 1 else 0.0
    tau = soft * max(tau_m, 0.25 * spread)
    return np.exp(-(values - values.min()) / tau), how


def size_scores(measure: str, sign: int, superlative: bool, cands: Boxes) -> np.ndarray:
    """(Nc,) "big / small / tall / long / wide" relative to the other candidates of the class:
    1 for the extreme, 0.1 for the opposite end (superlatives sharper), 1 when sizes hardly differ."""
    s = cands.size
    v = {"volume": np.prod(np.maximum(s, 1e-3), axis=1), "height": np.maximum(s[:, 2], 1e-3),
         "length": np.maximum(np.maximum(s[:, 0], s[:, 1]), 1e-3),
         "width": np.maximum(np.minimum(s[:, 0], s[:, 1]), 1e-3)}[measure]
    lv = np.log(v)
    if len(v) < 2 or lv.max() - lv.min() < math.log(1.08):
        return np.ones(len(v))
    t = (lv - lv.min()) / (lv.max() - lv.min())
    t = t if sign > 0 else 1.0 - t
    return 0.1 + 0.9 * t ** (2.0 if superlative else 1.0)
