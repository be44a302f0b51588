"""SE(2) path planning for the base with OMPL over a `Costmap`, falling back down a list of goals.

State space: `ob.SE2StateSpace` for a holonomic / swerve base, with the SO(2) weight set to 0
because yaw does not change what a circular footprint touches (the objective is then planar
path length, and the returned yaw turns evenly from the start's to the goal's with distance
travelled); Reeds-Shepp (default) or Dubins curves with `turning_radius_m` for `kind: diff`,
whose yaw is the curves' own. Bounds = the map's extent.

Validity: the footprint (`robot.base.footprint_radius` + `inflation_m`) fits where the
costmap's bilinear clearance is at least that radius; states are checked with a margin of
step / sqrt 2 (the clearance field's gradient is at most sqrt 2) so that points between checks
keep the radius too. Both numbers come from `costmap.required_clearance_m`, which the
grounding's nav-pose search uses as well (so grounded nav poses need no snapping). Straight SE(2) motions are checked by a Python ob.MotionValidator that
sphere-traces the clearance field (long steps in open space, half a cell near obstacles);
Reeds-Shepp / Dubins motions by OMPL's discrete checker every half cell.

Planner: RRT* (default), Informed RRT* or BIT* with the path-length objective. It stops
`refine_s` after its first exact solution or at `time_budget_s`, whichever comes first; with
no solution yet it keeps searching up to `max_time_s`. Then og.PathSimplifier (shortcuts and
B-spline smoothing, all collision-checked) and densification to `densify_step_m`. Every
returned point is re-checked against the costmap (clearance >= footprint + inflation) before
the result is accepted.

Goals are tried in order. One that is blocked moves to the nearest valid pose within
`goal_snap_m` that is connected to the start; one that is outside the map, blocked farther
than that, not connected to the start through a corridor wide enough for the footprint
(8-connected components of the cell centres that keep the clearance, so it costs no
planning time), or not solved in time is skipped with its reason in `PlanResult.tried`; one
that only a narrow passage leads to (not connected, or connected cell by cell but not solved at
the full margin) is planned at `narrow_inflation_m` (`motion.narrow`). A start in collision moves
to the nearest valid pose within `start_escape_m` (the path then begins with that short
straight escape segment); beyond, `PlanningError`. Before that, unseen cells within the check
radius + ROBOT_FREE_MARGIN_M of the start are taken as free: the cells under and around the robot
are free by definition (a robot that has not moved yet stands on cells its sensors never saw).
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from mapg_robot.config.motion import PlannerConfig
from mapg_robot.config.robot import BaseConfig
from mapg_robot.motion.costmap import (CELL_NAMES, CHECK_STEP_CELLS, FREE, ROBOT_FREE_MARGIN_M, Costmap,
                                      required_clearance_m)
from mapg_robot.motion.ompl_support import (densify, endpoint_states, se2_space, segment_validator_class,
                                            states_xyyaw)
from mapg_robot.motion.plan_types import GoalCandidate, PlanningError, PlanResult, as_goal
from mapg_robot.scenegraph.geometry import wrap_angle

_SQRT2 = math.sqrt(2.0)


WALL_CAP = 20.0  # a search starved of CPU stops after this many times planner.max_time_s of wall time


class Planner:
    """OMPL planning on one costmap for one base; `plan(start, goals)` -> PlanResult."""

    def __init__(self, costmap: Costmap, cfg: PlannerConfig | None = None, base: BaseConfig | None = None):
        self.costmap = costmap
        self.cfg = cfg or PlannerConfig()
        self.base = base or BaseConfig()
        if costmap.unknown_is_free != self.cfg.unknown_is_free:
            raise PlanningError(f"the costmap treats unknown space as {'free' if costmap.unknown_is_free else 'blocked'} "
                                f"but planner.unknown_is_free is {self.cfg.unknown_is_free}; build it with "
                                "cfg.costmap_kwargs()")
        self.radius_m = required_clearance_m(self.base, self.cfg)  # footprint + inflation
        self.step_m = CHECK_STEP_CELLS * costmap.resolution
        # between two checked points step_m apart the bilinear clearance (gradient <= sqrt 2) drops
        # at most step_m / sqrt 2 below theirs: check with that margin so every point keeps radius_m
        self.check_radius_m = required_clearance_m(self.base, self.cfg, costmap.resolution)
        self.clearance_at = costmap.point_clearance_fn()
        self._narrow: Planner | None = None

    @property
    def narrow(self) -> "Planner | None":
        """The planner of this costmap for narrow passages (`PlannerConfig.narrowed`); None when they are off."""
        tight = self.cfg.narrowed()
        if tight is not None and self._narrow is None:
            self._narrow = Planner(self.costmap, tight, self.base)
        return self._narrow

    def is_valid(self, x: float, y: float) -> bool:
        """The footprint (plus inflation and the check margin) fits at (x, y) in `map`."""
        return self.clearance_at(x, y) >= self.check_radius_m

    def segment_valid(self, x1: float, y1: float, x2: float, y2: float) -> bool:
        """The straight motion (x1, y1) -> (x2, y2) keeps clearance >= radius_m everywhere.

        Sphere tracing on the clearance field: from a point with clearance c the next
        (c - check_radius) / sqrt 2 metres cannot drop below check_radius, so open space is
        crossed in a few long steps and only the stretches near obstacles in step_m steps."""
        clear, need, step = self.clearance_at, self.check_radius_m, self.step_m
        dx, dy = x2 - x1, y2 - y1
        length = math.hypot(dx, dy)
        if length == 0.0:
            return clear(x2, y2) >= need
        ux, uy = dx / length, dy / length
        d = 0.0
        while d < length:
            c = clear(x1 + ux * d, y1 + uy * d)
            if c < need:
                return False
            d += max((c - need) / _SQRT2, step)
        return clear(x2, y2) >= need

    def _label(self, x: float, y: float) -> int:
        return self.costmap.label_of(x, y, self.check_radius_m)

    def _free_cell(self, x: float, y: float) -> bool:
        """(x, y) lies in a cell the base may stand in: free (or unknown, when unknown space counts as free)."""
        cls = int(self.costmap.cell_class([(x, y)])[0])
        return cls != -1 and (cls == FREE or (self.costmap.unknown_is_free and CELL_NAMES[cls] == "unknown"))

    def _why_blocked(self, x: float, y: float) -> str:
        cls = int(self.costmap.cell_class([(x, y)])[0])
        if cls == -1:
            return "outside the map"
        if not self._free_cell(x, y):
            return "inside an obstacle" if CELL_NAMES[cls] == "occupied" else "in unknown space"
        c = float(self.costmap.clearance([(x, y)])[0])
        return f"too close to an obstacle (clearance {max(c, 0.0):.2f} m < {self.check_radius_m:.2f} m)"

    @classmethod
    def for_map(cls, path: str | Path, cfg: PlannerConfig | None = None, base: BaseConfig | None = None) -> "Planner":
        """A planner on a Nav2 map folder / YAML, the costmap built with the config's thresholds."""
        cfg = cfg or PlannerConfig()
        return cls(Costmap.from_map(path, **cfg.costmap_kwargs()), cfg, base)

    @classmethod
    def for_msg(cls, msg: Any, cfg: PlannerConfig | None = None, base: BaseConfig | None = None) -> "Planner":
        """A planner on a nav_msgs/OccupancyGrid, the costmap built with the config's thresholds."""
        cfg = cfg or PlannerConfig()
        return cls(Costmap.from_msg(msg, **cfg.costmap_kwargs()), cfg, base)

    # ---------------------------------------------------------------- planning
    def plan(self, start_xyyaw: Sequence[float], goals: Sequence[GoalCandidate | Sequence[float]],
             narrow_first: bool = False) -> PlanResult:
        """Plan from `start_xyyaw` (x, y m, yaw rad in `map`) to the first reachable goal.

        A goal reachable only through a narrow passage (see `motion.narrow`) is planned with the
        narrow margin; such a goal earlier in the list wins over a later one reachable with the
        full margin (the list is in the grounding's order of preference). `narrow_first`: try the
        narrow margin before the full one (a replan of a goal that was planned narrow: the full margin
        would spend its `max_time_s` again on the way it could not find)."""
        t0 = time.perf_counter()
        start = tuple(float(v) for v in start_xyyaw)
        if len(start) != 3 or not all(math.isfinite(v) for v in start):
            raise PlanningError(f"the start pose must be three finite numbers (x, y, yaw), got {start_xyyaw!r}")
        cands = [as_goal(g, k) for k, g in enumerate(goals)][: self.cfg.max_goals]
        if not cands:
            raise PlanningError("no goal was given to plan to")
        if not self.is_valid(start[0], start[1]):  # unseen cells under the robot are free by definition
            patched, n = self.costmap.with_robot_cells_free(start[0], start[1],
                                                            self.check_radius_m + ROBOT_FREE_MARGIN_M)
            if n:
                res = Planner(patched, self.cfg, self.base).plan(start, cands)
                res.notes.insert(0, f"{n} unseen cells around the robot taken as free")
                return res
        tight = self.narrow
        if tight is not None and narrow_first:
            try:
                return self._mark_narrow(tight._plan(start, cands, t0), list(range(len(cands))), [])
            except PlanningError:
                pass
        if tight is not None and not self.is_valid(start[0], start[1]) and tight.is_valid(start[0], start[1]):
            try:  # the robot stands in a narrow passage: leave it slowly rather than by an escape jump
                return self._mark_narrow(tight._plan(start, cands, t0), list(range(len(cands))), [])
            except PlanningError:
                pass
        unadmitted: list[int] = []
        try:
            res, err = self._plan(start, cands, t0, unadmitted), None
        except PlanningError as exc:
            res, err = None, exc
        # goals the full margin could not reach or stand at, ahead of the one planned, at the narrow margin
        retry = [k for k in unadmitted if res is None or k < res.goal_index] if tight is not None else []
        if retry:
            try:
                return self._mark_narrow(tight._plan(start, [cands[k] for k in retry], t0), retry,
                                         (err.tried if err is not None else res.tried))
            except PlanningError as exc:
                if err is not None:
                    raise PlanningError(str(err), err.tried + [(p, f"{r} (footprint + {tight.cfg.inflation_m:.2f} m)")
                                                               for p, r in exc.tried]) from None
        if err is not None:
            raise err
        return res

    def _mark_narrow(self, res: PlanResult, indices: list[int],
                     tried_full: list[tuple[tuple[float, float, float], str]]) -> PlanResult:
        """A narrow planner's result for the goals `indices` of the list, renumbered and marked narrow."""
        full, tight = self.cfg.inflation_m, self.cfg.narrow_inflation_m
        res.narrow = True
        res.goal_index = indices[res.goal_index]
        res.status = "planned" if res.goal_index == 0 else "fallback"
        res.tried = [(p, f"{r} (footprint + {full:.2f} m)") for p, r in tried_full] + res.tried
        res.notes.insert(0, f"no way keeps footprint + {full:.2f} m: planned through a narrow passage at footprint "
                            f"+ {tight:.2f} m, driven at {self.cfg.narrow_speed_scale:g} x the speed limit")
        return res

    def _plan(self, start: tuple[float, ...], cands: list[GoalCandidate], t0: float,
              unadmitted: list[int] | None = None) -> PlanResult:
        """Plan with this planner's margin from a start whose unseen cells are already taken as free;
        the indices of goals in free cells it refused (too close, not connected) or found no path to are
        added to `unadmitted` (the narrow margin's retry list)."""
        notes: list[str] = []
        sx, sy = self._free_start(start[0], start[1], notes)
        syaw = start[2]
        start_label = self._label(sx, sy)
        tried: list[tuple[tuple[float, float, float], str]] = []
        for k, g in enumerate(cands):
            pose = (g.x, g.y, wrap_angle(g.yaw if g.yaw is not None else math.atan2(g.y - sy, g.x - sx)))
            goal, reason = self._admit_goal(g, pose, start_label, notes)
            if goal is None:
                tried.append((pose, f"{g.label}: {reason}"))
                if unadmitted is not None and self._free_cell(g.x, g.y):  # too close, or not connected
                    unadmitted.append(k)
                continue
            if math.hypot(goal[0] - sx, goal[1] - sy) < 1e-3:  # already there: turn in place
                solved = np.array([(sx, sy, syaw), goal]), np.array([(sx, sy, syaw), goal])
            else:
                solved, reason = self._solve((sx, sy, syaw), goal)
            if solved is None:
                tried.append((pose, f"{g.label}: {reason}"))
                if unadmitted is not None:  # connected cell by cell, but no continuous way keeps this margin
                    unadmitted.append(k)
                continue
            path, vertices = solved
            min_clear = float(self.costmap.clearance(path[:, :2]).min())
            if min_clear < self.radius_m - 1e-9:
                tried.append((pose, f"{g.label}: the planned path comes within {min_clear:.2f} m of an obstacle"))
                continue
            if (sx, sy) != start[:2]:  # the escape segment leaves the collision the robot is in
                path = np.vstack([np.array([start]), path])
                vertices = np.vstack([np.array([start]), vertices])
            seg = np.hypot(np.diff(path[:, 0]), np.diff(path[:, 1]))
            return PlanResult(path, vertices, k, goal, self.cfg.planner, time.perf_counter() - t0, float(seg.sum()),
                              "planned" if k == 0 else "fallback", tried, g.label, start, min_clear, notes)
        lines = "; ".join(r for _, r in tried)
        raise PlanningError(f"no goal is reachable from ({sx:.2f}, {sy:.2f}): {lines}", tried)

    def _free_start(self, sx: float, sy: float, notes: list[str]) -> tuple[float, float]:
        """The start, or the nearest valid pose within start_escape_m when it is in collision."""
        if self.is_valid(sx, sy):
            return sx, sy
        why = self._why_blocked(sx, sy)
        esc = None
        if self.cfg.start_escape_m > 0:
            esc = self.costmap.nearest_clear(sx, sy, self.check_radius_m, self.cfg.start_escape_m)
        if esc is None:
            raise PlanningError(f"the start ({sx:.2f}, {sy:.2f}) is {why} and no collision-free pose lies within "
                                f"start_escape_m = {self.cfg.start_escape_m:.2f} m")
        notes.append(f"the start was {why}; escaped {math.hypot(esc[0] - sx, esc[1] - sy):.2f} m to "
                     f"({esc[0]:.2f}, {esc[1]:.2f})")
        return esc

    def _admit_goal(self, g: GoalCandidate, pose: tuple[float, float, float], start_label: int,
                    notes: list[str]) -> tuple[tuple[float, float, float] | None, str]:
        """(goal pose to plan to, "") — possibly snapped to fit the footprint — or (None, why not)."""
        if not all(math.isfinite(v) for v in pose):
            return None, "not a finite pose"
        gx, gy = g.x, g.y
        valid = self.is_valid(gx, gy)
        if valid and self._label(gx, gy) == start_label:
            return (gx, gy, pose[2]), ""
        why = None if valid else self._why_blocked(gx, gy)
        snap = None
        if why != "outside the map" and self.cfg.goal_snap_m > 0:
            snap = self.costmap.nearest_clear(gx, gy, self.check_radius_m, self.cfg.goal_snap_m, start_label)
        if snap is None:
            return None, why or (f"not reachable from the start: no corridor wide enough for the "
                                 f"{self.base.footprint_radius:.2f} m footprint")
        notes.append(f"{g.label} was {why or 'in another free region'}; moved "
                     f"{math.hypot(snap[0] - gx, snap[1] - gy):.2f} m to ({snap[0]:.2f}, {snap[1]:.2f})")
        return (snap[0], snap[1], pose[2]), ""

    def _solve(self, start: tuple[float, float, float], goal: tuple[float, float, float]
               ) -> tuple[tuple[np.ndarray, np.ndarray] | None, str]:
        """One OMPL query: ((path (N, 3), vertices (M, 3)), "") or (None, reason)."""
        from ompl import base as ob, geometric as og, util as ou

        cfg, cm = self.cfg, self.costmap
        ou.setLogLevel(ou.LOG_ERROR)
        if cfg.seed is not None:
            ou.setLogLevel(ou.LOG_NONE)  # re-seeding works, but OMPL logs an error once RNGs exist
            ou.RNG.setSeed(int(cfg.seed))
            ou.setLogLevel(ou.LOG_ERROR)
        space = se2_space(self.base.kind, cfg.diff_space, cfg.turning_radius_m, cm.bounds)
        ss = og.SimpleSetup(space)
        clear, need = self.clearance_at, self.check_radius_m

        def is_valid(s: Any) -> bool:
            return clear(s.getX(), s.getY()) >= need

        ss.setStateValidityChecker(is_valid)
        si = ss.getSpaceInformation()
        si.setStateValidityCheckingResolution(min(self.step_m / space.getMaximumExtent(), 0.5))
        validator = None
        if self.base.kind != "diff":  # straight xy segments: sphere-traced on the clearance field
            validator = segment_validator_class()(si, self.segment_valid)
            si.setMotionValidator(validator)
        s0, s1 = endpoint_states(space)
        for st, (x, y, yaw) in ((s0, start), (s1, goal)):
            st.setX(x)
            st.setY(y)
            st.setYaw(yaw)
        ss.setStartAndGoalStates(s0, s1)
        objective = ob.PathLengthOptimizationObjective(si)
        objective.setCostThreshold(ob.Cost(1.01 * si.distance(s0, s1)))  # stop early at a near-straight path
        ss.setOptimizationObjective(objective)
        planner = {"rrtstar": og.RRTstar, "informed_rrtstar": og.InformedRRTstar, "bitstar": og.BITstar}[cfg.planner](si)
        if cfg.planner != "bitstar":
            planner.setRange(cfg.range_m)
        ss.setPlanner(planner)
        ss.setup()
        # the budgets are CPU time of this thread: on a loaded machine (or with the GIL held by other
        # threads) the search still gets its time; the wall clock only caps a starved search
        t_begin, wall_end = time.thread_time(), time.perf_counter() + WALL_CAP * cfg.max_time_s
        first: list[float] = []

        def done() -> bool:
            now = time.thread_time() - t_begin
            if time.perf_counter() > wall_end:
                return True
            if not first:  # RRT* posts its solution to pdef only at the end: ask the planner
                if math.isfinite(planner.bestCost().value()):
                    first.append(now)
                return now >= cfg.max_time_s
            return now >= cfg.time_budget_s or now - first[0] >= cfg.refine_s

        ss.solve(ob.PlannerTerminationCondition(done))
        if not ss.haveExactSolutionPath():
            return None, f"no path found within {cfg.max_time_s:.2f} s ({cfg.planner})"
        if cfg.simplify:
            ss.simplifySolution(cfg.simplify_s)
        path = ss.getSolutionPath()
        vertices = states_xyyaw(path)
        xyyaw = densify(og, si, path.getStates(), cfg.densify_step_m)
        xyyaw[-1] = goal  # exact final pose (OMPL returns the goal state itself; guard rounding)
        if self.base.kind != "diff":  # the disc footprint makes yaw free: turn evenly along the way
            for arr in (xyyaw, vertices):
                _blend_yaw(arr, start[2], goal[2])
        return (xyyaw, vertices), ""


def _blend_yaw(xyyaw: np.ndarray, yaw0: float, yaw1: float) -> None:
    """In place: yaw from yaw0 to yaw1 (the shorter way) in proportion to the distance travelled."""
    s = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(xyyaw[:, 0]), np.diff(xyyaw[:, 1])))])
    frac = s / s[-1] if s[-1] > 0 else np.linspace(0.0, 1.0, len(s))
    xyyaw[:, 2] = np.array([wrap_angle(v) for v in yaw0 + wrap_angle(yaw1 - yaw0) * frac])
