"""Frames of reference (design.md section 3): which frame each clause uses, and its direction.

Each frame is a horizontal frame placed at the anchor, given by the map yaw of its +x axis:
- intrinsic: the object frame, +x = the object's front, +y = its left (REP-103).
- relative: the viewer's orientation at the anchor: +x = the line of sight (viewer -> anchor),
  +y = the viewer's left. "in front of X" is the side facing the viewer (θ0 = π).
- absolute: the map seen from above with north up, i.e. the relative frame of a viewer
  south of the anchor looking north: +x = north, +y = west ("left" = west, "in front" =
  south); compass directions use the same frame (north θ0 = 0, west π/2, east −π/2).
θ0 is the mean direction's azimuth in that frame, φ0 its elevation; the map direction is
R(frame_yaw) m(θ0, φ0) — the R_o m(θ0, φ0) of the paper's vMF kernel.
`AnchorGeom` is the referent geometry every kernel uses (object box or room polygon).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from mapg_robot.config.spatial import SpatialConfig
from mapg_robot.scenegraph.model import ObjectNode, RoomNode

_EPS = 1e-9


@dataclass(frozen=True)
class AnchorGeom:
    """The geometry a kernel needs of a referent: an object box or a room polygon, in `map`.

    `size` is along the object's own axes (x = its front); `polygon` is the footprint
    (object) or the room outline; `has_front` already includes the confidence threshold."""

    id: str
    label: str
    kind: str  # "object" | "room"
    center: np.ndarray  # (3,)
    size: np.ndarray  # (3,)
    yaw: float
    has_front: bool
    polygon: np.ndarray  # (K, 2)

    @classmethod
    def from_object(cls, o: ObjectNode, front_confidence_min: float = 0.5) -> "AnchorGeom":
        front = bool(o.has_front) and float(o.front_confidence or 0.0) >= front_confidence_min
        return cls(o.id, o.label, "object", np.asarray(o.center, float).copy(), np.asarray(o.size, float).copy(),
                   float(o.yaw), front, o.footprint_polygon())

    @classmethod
    def from_room(cls, r: RoomNode, floor_z: float = 0.0, height: float = 2.5) -> "AnchorGeom":
        c = r.centroid_xy
        lo, hi = r.polygon.min(axis=0), r.polygon.max(axis=0)
        return cls(r.id, r.label, "room", np.array([c[0], c[1], floor_z + 0.5 * height]),
                   np.array([hi[0] - lo[0], hi[1] - lo[1], height]), 0.0, False, np.asarray(r.polygon, float))

    @property
    def xy(self) -> np.ndarray:
        return self.center[:2]

    @property
    def z_min(self) -> float:
        return float(self.center[2] - 0.5 * self.size[2])

    @property
    def z_max(self) -> float:
        return float(self.center[2] + 0.5 * self.size[2])

    @property
    def front_dir(self) -> np.ndarray:
        return np.array([math.cos(self.yaw), math.sin(self.yaw)])

    def bounds_xy(self) -> tuple[float, float, float, float]:
        lo, hi = self.polygon.min(axis=0), self.polygon.max(axis=0)
        return float(lo[0]), float(hi[0]), float(lo[1]), float(hi[1])

    def ray_exit(self, u: np.ndarray) -> float:
        """Distance (m) from the center to the footprint boundary along horizontal unit vector u
        (rooms: to their axis-aligned bounding box)."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        lx, ly = c * u[0] + s * u[1], -s * u[0] + c * u[1]
        t = [0.5 * self.size[k] / abs(v) for k, v in ((0, lx), (1, ly)) if abs(v) > _EPS]
        return float(min(t)) if t else 0.0

    def half_extent(self, axis: int) -> float:
        return 0.5 * float(self.size[axis])


class GeomCache:
    """`AnchorGeom.from_object` of recent nodes, by everything it reads of the node (and its identity):
    a corrective retry builds the same anchors' geometry again. The cached arrays are read-only."""

    def __init__(self, size: int = 256) -> None:
        self.size = size
        self._geoms: dict[tuple, AnchorGeom] = {}

    def get(self, o: ObjectNode, front_confidence_min: float = 0.5) -> AnchorGeom:
        key = (id(o), o.id, tuple(o.labels.items()), o.center.tobytes(), o.size.tobytes(), o.yaw, o.has_front,
               o.front_confidence, front_confidence_min)
        a = self._geoms.get(key)
        if a is None:
            a = AnchorGeom.from_object(o, front_confidence_min)
            for arr in (a.center, a.size, a.polygon):
                arr.setflags(write=False)
            if len(self._geoms) >= self.size:
                self._geoms.clear()
            self._geoms[key] = a
        return a


def unit_direction(theta: float, phi: float = 0.0) -> np.ndarray:
    """m(θ, φ): (3,) unit vector with azimuth θ (from +x, ccw) and elevation φ."""
    return np.array([math.cos(phi) * math.cos(theta), math.cos(phi) * math.sin(theta), math.sin(phi)])


HORIZONTAL = ("left_of", "right_of", "in_front_of", "behind")
COMPASS = ("north_of", "south_of", "east_of", "west_of")
VERTICAL = ("above", "below")
#: θ0 of each horizontal predicate per frame.
THETA0: dict[str, dict[str, float]] = {
    "intrinsic": {"in_front_of": 0.0, "behind": math.pi, "left_of": math.pi / 2, "right_of": -math.pi / 2},
    "relative": {"behind": 0.0, "in_front_of": math.pi, "left_of": math.pi / 2, "right_of": -math.pi / 2},
}
THETA0["absolute"] = THETA0["relative"]
COMPASS_THETA0 = {"north_of": 0.0, "west_of": math.pi / 2, "south_of": math.pi, "east_of": -math.pi / 2}
#: Closer than this (m) to the anchor's center, a viewer defines no line of sight.
MIN_SIGHT_M = 0.05


@dataclass
class FrameChoice:
    """The frame used for one clause and anchor, with the numbers the ledger records."""

    frame: str | None  # "intrinsic" | "relative" | "absolute"; None for predicates without direction
    reason: str
    frame_yaw: float = 0.0
    theta0: float = 0.0
    phi0: float = 0.0
    direction: np.ndarray = field(default_factory=lambda: np.zeros(3))  # (3,) unit, map
    ambiguous: bool = False  # intrinsic and relative differ by > ambiguity_deg, nothing decided
    alternative: dict | None = None  # {"frame", "direction", "angle_deg"} of the other reading

    def to_json(self) -> dict:
        return {"frame": self.frame, "reason": self.reason, "frame_yaw": round(self.frame_yaw, 6),
                "theta0": round(self.theta0, 6), "phi0": round(self.phi0, 6),
                "direction": [round(float(v), 6) for v in self.direction], "ambiguous": self.ambiguous,
                "alternative": self.alternative}


def absolute_yaw(cfg: SpatialConfig) -> float:
    """Map yaw of the absolute frame's +x axis: north."""
    return cfg.north_heading


def relative_yaw(anchor_xy: np.ndarray, viewer_xy: np.ndarray | None) -> float | None:
    """Map yaw of the line of sight viewer -> anchor; None without a usable viewer."""
    if viewer_xy is None:
        return None
    d = np.asarray(anchor_xy[:2], float) - np.asarray(viewer_xy[:2], float)
    if float(np.hypot(d[0], d[1])) < MIN_SIGHT_M:
        return None
    return math.atan2(d[1], d[0])


def frame_direction(frame_yaw: float, theta0: float, phi0: float = 0.0) -> np.ndarray:
    """R(frame_yaw) m(θ0, φ0): the (3,) map mean direction."""
    return unit_direction(frame_yaw + theta0, phi0)


def angle_deg(u: np.ndarray, v: np.ndarray) -> float:
    c = float(np.dot(u, v) / max(np.linalg.norm(u) * np.linalg.norm(v), 1e-12))
    return math.degrees(math.acos(max(-1.0, min(1.0, c))))


def _choice(frame: str, predicate: str, yaw: float, reason: str) -> FrameChoice:
    th = THETA0[frame][predicate]
    return FrameChoice(frame, reason, yaw, th, 0.0, frame_direction(yaw, th))


def choose_frame(predicate: str, requested: str, anchor: AnchorGeom, viewer_xy: np.ndarray | None,
                 cfg: SpatialConfig | None = None) -> FrameChoice:
    """The frame for a left/right/front/behind clause (design.md §3), its direction and the ambiguity flag.

    `requested` is the clause's frame ("auto" unless a cue decided it). Intrinsic needs a front,
    relative a viewer (robot pose) away from the anchor; each falls back to the other, then absolute."""
    cfg = cfg or SpatialConfig()
    name = anchor.label or anchor.id
    rel = relative_yaw(anchor.xy, viewer_xy)
    front = anchor.has_front
    if requested == "absolute":
        return _choice("absolute", predicate, absolute_yaw(cfg), "requested by the command")
    intr_c = _choice("intrinsic", predicate, anchor.yaw, "") if front else None
    rel_c = _choice("relative", predicate, rel, "") if rel is not None else None
    if requested == "intrinsic":
        if intr_c:
            intr_c.reason = "requested by the command"
            return intr_c
        why = f"requested intrinsic but the {name} has no front"
        if rel_c:
            rel_c.reason = why + "; relative frame used"
            return rel_c
        return _choice("absolute", predicate, absolute_yaw(cfg), why + " and there is no viewer pose; map frame used")
    if requested == "relative":
        if rel_c:
            rel_c.reason = "requested by the command"
            return rel_c
        why = "requested relative but there is no viewer pose"
        if intr_c:
            intr_c.reason = why + f"; the {name}'s own frame used"
            return intr_c
        return _choice("absolute", predicate, absolute_yaw(cfg), why + "; map frame used")
    # auto: design.md §3 defaults
    if predicate in ("in_front_of", "behind"):
        order = [(intr_c, f"default for {predicate} when the anchor has a front"),
                 (rel_c, f"default for {predicate}: the {name} has no front")]
    else:
        order = [(rel_c, f"default for {predicate}"),
                 (intr_c, f"default for {predicate} without a viewer pose: the {name}'s own frame")]
    chosen = None
    for c, why in order:
        if c is not None:
            c.reason = why
            chosen = c
            break
    if chosen is None:
        return _choice("absolute", predicate, absolute_yaw(cfg),
                       f"the {name} has no front and there is no viewer pose; map frame used")
    if intr_c is not None and rel_c is not None:
        other = rel_c if chosen is intr_c else intr_c
        ang = angle_deg(chosen.direction[:2], other.direction[:2])
        chosen.alternative = {"frame": other.frame, "theta0": round(other.theta0, 6),
                              "direction": [round(float(v), 6) for v in other.direction], "angle_deg": round(ang, 2)}
        chosen.ambiguous = ang > cfg.ambiguity_deg + 1e-6
    return chosen


def compass_choice(predicate: str, cfg: SpatialConfig | None = None) -> FrameChoice:
    cfg = cfg or SpatialConfig()
    yaw = absolute_yaw(cfg)
    th = COMPASS_THETA0[predicate]
    return FrameChoice("absolute", "compass directions are map directions", yaw, th, 0.0, frame_direction(yaw, th))


def vertical_choice(predicate: str) -> FrameChoice:
    phi = math.pi / 2 if predicate == "above" else -math.pi / 2
    return FrameChoice("absolute", "vertical: gravity", 0.0, 0.0, phi, unit_direction(0.0, phi))


def towards_choice(predicate: str, anchor_xy: np.ndarray, target_xy: np.ndarray | None, target_name: str,
                   viewer_xy: np.ndarray | None) -> FrameChoice | None:
    """towards / away_from: the map direction from the anchor to a second referent (else to the viewer)."""
    ref, what = (target_xy, target_name) if target_xy is not None else (viewer_xy, "the viewer")
    if ref is None:
        return None
    d = np.asarray(ref[:2], float) - np.asarray(anchor_xy[:2], float)
    if float(np.hypot(d[0], d[1])) < MIN_SIGHT_M:
        return None
    yaw = math.atan2(d[1], d[0])
    th = 0.0 if predicate == "towards" or target_xy is None else math.pi
    verb = "towards" if th == 0.0 else "away from"
    return FrameChoice("absolute", f"direction {verb} {what}", yaw, th, 0.0, frame_direction(yaw, th))


def frame_for_clause(predicate: str, requested: str, anchor: AnchorGeom, viewer_xy: np.ndarray | None,
                     cfg: SpatialConfig | None = None, target: AnchorGeom | None = None) -> FrameChoice:
    """Frame choice for any predicate; predicates without a direction get frame None."""
    if predicate in HORIZONTAL:
        return choose_frame(predicate, requested, anchor, viewer_xy, cfg)
    if predicate in COMPASS:
        return compass_choice(predicate, cfg)
    if predicate in VERTICAL:
        return vertical_choice(predicate)
    if predicate in ("towards", "away_from"):
        c = towards_choice(predicate, anchor.xy, None if target is None else target.xy,
                           "" if target is None else (target.label or target.id), viewer_xy)
        if c is not None:
            return c
        return FrameChoice(None, f"{predicate} without a second referent or viewer: no direction")
    return FrameChoice(None, f"{predicate} has no direction")
