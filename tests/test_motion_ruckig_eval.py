"""motion/ruckig_eval: ruckig trajectories sampled in one numpy pass, equal to `Trajectory.at_time` bit for bit,
and the smoothing built on it (the clearance check, `Trajectory.sample_grid`) unchanged.

The old per-sample implementations are kept here, as the reference only: `_ref_segment_min_clearance` and
`_ref_sample_grid` are the code trajectory.py had before (one `at_time` call per sample). Equality is
exact (the float64 bit patterns, -0.0 included), not approximate.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from ruckig import InputParameter, Ruckig, Synchronization
from ruckig import Trajectory as RuckigTrajectory

from mapg_robot.config.motion import PlannerConfig
from mapg_robot.config.robot import BaseConfig
from mapg_robot.config.trajectory import TrajectoryConfig
from mapg_robot.motion import trajectory as tr
from mapg_robot.motion.costmap import Costmap
from mapg_robot.motion.narrow import drive_settings
from mapg_robot.motion.ruckig_eval import LOOP_BELOW, positions_at, states_at

RES = 0.05
SWERVE, DIFF = BaseConfig(), BaseConfig(kind="diff")
PLANNER = PlannerConfig()


def bits(x) -> np.ndarray:
    return np.ascontiguousarray(np.asarray(x, dtype=np.float64)).view(np.uint64)


def _ref_segment_min_clearance(seg, costmap, v_max):  # trajectory.segment_min_clearance before ruckig_eval
    traj = seg.ruckig_traj
    dt = min(1.0 / tr.CLEARANCE_HZ, tr.CLEARANCE_STEP_M / v_max if v_max > 0 else math.inf)
    n = max(int(math.ceil(seg.duration / dt)), 1)
    raw = np.array([traj.at_time(seg.duration * k / n)[0] for k in range(n + 1)])
    xy = seg.origin + raw[:, :2] @ np.stack([seg.e, seg.n])
    return float(costmap.clearance(xy).min())


def _ref_sample_grid(traj, hz):  # Trajectory.sample_grid before ruckig_eval
    t = np.arange(int(math.floor(traj.duration * hz + 1e-9)) + 1) / hz
    if t[-1] < traj.duration - 1e-9:
        t = np.append(t, traj.duration) if traj.duration - t[-1] > 0.25 / hz else np.append(t[:-1], traj.duration)
    if not traj._segments:
        return t, np.tile(traj.waypoints_map[-1], (len(t), 1)), np.zeros((len(t), 3)), np.zeros((len(t), 3))
    k = np.clip(np.searchsorted(traj._starts, t, side="right") - 1, 0, len(traj._segments) - 1)
    pose, vel, acc = np.empty((len(t), 3)), np.empty((len(t), 3)), np.empty((len(t), 3))
    for i, seg in enumerate(traj._segments):
        idx = np.flatnonzero(k == i)
        if idx.size == 0:
            continue
        raw = np.array([seg.ruckig_traj.at_time(min(ti - seg.t0, seg.duration)) for ti in t[idx]])
        frame = np.stack([seg.e, seg.n])
        pose[idx, :2] = seg.origin + raw[:, 0, :2] @ frame
        vel[idx, :2], acc[idx, :2] = raw[:, 1, :2] @ frame, raw[:, 2, :2] @ frame
        pose[idx, 2], vel[idx, 2], acc[idx, 2] = raw[:, 0, 2], raw[:, 1, 2], raw[:, 2, 2]
    return t, pose, vel, acc


# --------------------------------------------------------------------------- states_at vs at_time


def random_ruckig(rng: np.random.Generator, sync: bool = True):
    """A solved 3-DoF ruckig trajectory from a random state: often outside the limits (brake phases), some DoFs
    not moving; without `sync` (Synchronization.No) DoFs finish their profiles before the trajectory ends."""
    otg, inp = Ruckig(3), InputParameter(3)
    inp.synchronization = Synchronization.Time if sync else Synchronization.No
    while True:
        vmax, amax, jmax = rng.uniform(0.05, 1.0, 3), rng.uniform(0.05, 2.0, 3), rng.uniform(0.1, 5.0, 3)
        inp.current_position = list(rng.normal(0, 1, 3))
        inp.target_position = list(np.asarray(inp.current_position) + rng.normal(0, 1, 3) * rng.choice([0, 0.01, 1, 3], 3))
        inp.current_velocity = list(rng.normal(0, 1, 3) * vmax * rng.choice([0, 0.5, 1.5], 3))
        inp.target_velocity = list(rng.uniform(-1, 1, 3) * vmax * rng.choice([0, 0.9], 3))
        inp.current_acceleration = list(rng.normal(0, 1, 3) * amax * rng.choice([0, 0, 1.5], 3))
        inp.target_acceleration = [0.0, 0.0, 0.0]
        inp.max_velocity, inp.max_acceleration, inp.max_jerk = list(vmax), list(amax), list(jmax)
        traj = RuckigTrajectory(3)
        try:
            if int(otg.calculate(inp, traj)) >= 0:
                return traj
        except (RuntimeError, ValueError):
            pass


def probe_times(rng: np.random.Generator, traj) -> np.ndarray:
    """Uniform and random times, every phase boundary (and its neighbouring doubles), the end and beyond."""
    d = traj.duration
    ts = [d * k / 40 for k in range(41)] + list(rng.uniform(0, d, 40)) + [d + 0.1, d + 2.0]
    for p in traj.profiles[0]:
        ends = np.cumsum(p.t)
        b = p.brake.duration
        ts += [b, p.brake.t[0], b + ends[6]] + list(ends) + [b + e for e in ends]
    ts = np.array(ts + [np.nextafter(x, -1.0) for x in ts] + [np.nextafter(x, 1e9) for x in ts])
    return ts[ts >= 0.0]


def test_states_at_is_at_time_bit_for_bit_on_random_trajectories() -> None:
    rng = np.random.default_rng(14)
    braking = finishing_early = 0
    for k in range(400):
        traj = random_ruckig(rng, sync=k % 4 != 0)
        braking += any(p.brake.duration > 0 for p in traj.profiles[0])
        finishing_early += any(p.brake.duration + sum(p.t) < traj.duration * (1 - 1e-9) for p in traj.profiles[0])
        t = probe_times(rng, traj)
        ref = np.array([traj.at_time(float(x)) for x in t])  # (M, 3, 3)
        np.testing.assert_array_equal(bits(states_at(traj, t)), bits(ref))
        np.testing.assert_array_equal(bits(positions_at(traj, t, (0, 1))), bits(ref[:, 0, :2]))
        np.testing.assert_array_equal(bits(positions_at(traj, t, (2,))), bits(ref[:, 0, 2:]))
        few = t[:: max(len(t) // 5, 1)][:5]  # below LOOP_BELOW: through at_time
        assert len(t) >= LOOP_BELOW > len(few)
        np.testing.assert_array_equal(bits(states_at(traj, few)), bits([traj.at_time(float(x)) for x in few]))
        np.testing.assert_array_equal(bits(positions_at(traj, few, (1, 0))),
                                      bits([traj.at_time(float(x))[0][1::-1] for x in few]))
    assert braking > 100 and finishing_early > 50  # the branches were exercised


def test_states_at_of_a_rest_trajectory_and_of_no_times() -> None:
    otg, inp, traj = Ruckig(3), InputParameter(3), RuckigTrajectory(3)
    inp.current_position = inp.target_position = [1.0, -2.0, 0.5]
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = [1.0] * 3, [1.0] * 3, [1.0] * 3
    otg.calculate(inp, traj)
    for t in (np.array([0.0, 0.5, 3.0]), np.linspace(0.0, 3.0, LOOP_BELOW)):  # through at_time; vectorised
        np.testing.assert_array_equal(bits(states_at(traj, t)), bits([traj.at_time(x) for x in t]))
    assert states_at(traj, np.array([])).shape == (0, 3, 3) and positions_at(traj, [], (0, 1)).shape == (0, 2)


# --------------------------------------------------------------------------- smoothing unchanged


def random_room(rng: np.random.Generator) -> Costmap:
    """A 7 x 6 m room with 1-4 random boxes and a wall with a door 0.9-1.3 m wide (narrow for some)."""
    g = np.zeros((120, 140), np.int8)
    g[0, :] = g[-1, :] = g[:, 0] = g[:, -1] = 100
    c = int(rng.integers(50, 90))
    g[:, c:c + 2] = 100
    lo = int(rng.integers(20, 80))
    g[lo:lo + int(round(rng.uniform(0.9, 1.3) / RES)), c:c + 2] = 0
    for _ in range(int(rng.integers(1, 5))):
        r, q = int(rng.integers(5, 110)), int(rng.integers(5, 130))
        g[r:r + int(rng.integers(2, 10)), q:q + int(rng.integers(2, 10))] = 100
    return Costmap.from_array(g, RES, (0.0, 0.0))


def random_path(rng: np.random.Generator, cm: Costmap | None = None, keep: float = 0.0) -> np.ndarray:
    """A dense polyline of 2-6 corners (5 cm steps, mm jitter) in the room, yaw blended along it; with `cm`, one
    whose points keep `keep` (m) clearance on it (as a planned path does), when such is found in 300 tries."""
    for _ in range(300):
        corners = rng.uniform((0.6, 0.6), (6.4, 5.4), (int(rng.integers(2, 7)), 2))
        pts = [corners[0]]
        for a, b in zip(corners[:-1], corners[1:]):
            m = max(int(np.hypot(*(b - a)) / 0.05), 1)
            pts += [a + (b - a) * (i / m) for i in range(1, m + 1)]
        xy = np.array(pts) + rng.normal(0.0, 0.002, (len(pts), 2))
        if cm is None or cm.clearance(xy).min() >= keep:
            break
    yaw = np.linspace(*rng.uniform(-math.pi, math.pi, 2), len(xy))
    return np.column_stack([xy, yaw])


def both(monkeypatch, path, base, cfg, **kw):
    """(outcome with the reference clearance check, outcome with trajectory.py's): a Trajectory or the error text.
    While the reference runs, every candidate segment's new clearance is checked against the reference's."""
    def run():
        try:
            return tr.time_parameterize(path, base, cfg, **kw)
        except tr.TrajectoryError as exc:
            return str(exc)

    checked = []
    new = tr.segment_min_clearance

    def reference(seg, costmap, v_max):
        ref = _ref_segment_min_clearance(seg, costmap, v_max)
        checked.append(bits(new(seg, costmap, v_max)) == bits(ref))
        return ref

    with monkeypatch.context() as m:
        m.setattr(tr, "segment_min_clearance", reference)
        old = run()
    assert all(checked)
    return old, run(), len(checked)


def assert_same(old, cur) -> None:
    if isinstance(old, str) or isinstance(cur, str):
        assert old == cur
        return
    for name in ("path_map", "waypoints_map", "corner_speeds", "segment_start_times"):
        np.testing.assert_array_equal(bits(getattr(cur, name)), bits(getattr(old, name)))
    assert bits(cur.duration) == bits(old.duration) and cur.kind == old.kind
    for hz in (100.0, 37.0):
        for got, ref in zip(cur.sample_grid(hz), _ref_sample_grid(old, hz)):
            np.testing.assert_array_equal(bits(got), bits(ref))
    for t in (0.0, 0.3 * cur.duration, cur.duration):
        for got, ref in zip(cur.sample(t), old.sample(t)):
            np.testing.assert_array_equal(bits(got), bits(ref))


def l_corridor(width_cells: int) -> Costmap:
    """An L corridor `width_cells` * 5 cm wide: along x from y 0.5 m, then up along y to x 5.5 m (26 cells: 1.3 m)."""
    g = np.full((120, 120), 100, dtype=np.int8)
    g[10:10 + width_cells, 10:110] = 0
    g[10:110, 110 - width_cells:110] = 0
    return Costmap.from_array(g, RES, (0.0, 0.0))


def planned_path(rng: np.random.Generator, cm: Costmap, seed: int):
    """(path, narrow) of an OMPL plan between random open points of the room (as the planner node gets them), or
    None when 5 tries find none."""
    from mapg_robot.motion.planner import Planner, PlanningError

    planner = Planner(cm, PlannerConfig(seed=seed), SWERVE)
    for _ in range(5):
        start, goal = (np.append(rng.uniform((0.6, 0.6), (6.4, 5.4)), rng.uniform(-3, 3)) for _ in range(2))
        try:
            res = planner.plan(start, [goal])
        except PlanningError:
            continue
        return res.path_xyyaw, res.narrow
    return None


def test_smoothing_is_unchanged_on_random_paths_and_costmaps(monkeypatch) -> None:
    """Random rooms, with OMPL plans in them (some through a door only the narrow margin fits), random paths that
    keep the clearance and random paths through boxes and walls, each smoothed as the planner node does (full or
    narrow drive settings, the clearance it needs), also with a diff base, corner stops, larger deviation budgets
    (bulging corners the clearance check slows) and moving starts."""
    rng = np.random.default_rng(1414)
    outcomes, segments = {"ok": 0, "refused": 0, "slowed": 0, "narrow": 0}, 0
    for case in range(72):
        cm, narrow = random_room(rng), bool(case % 5 == 0)
        if case % 3 == 0:
            got = planned_path(rng, cm, case)
            if got is None:
                continue
            path, narrow = got
        drive = drive_settings(narrow, SWERVE, PLANNER, TrajectoryConfig())
        need = float(drive.min_clearance_m if case % 7 else rng.uniform(0.1, 0.5))
        if case % 3 == 1:
            path = random_path(rng, cm, need + rng.uniform(0.0, 0.04))
        elif case % 6 == 2:
            path = random_path(rng)
        else:  # along the middle of an L corridor: a passed corner bulges toward its outer wall
            w = int(rng.integers(22, 29))
            cm, mid = l_corridor(w), 0.5 + w * RES / 2 + rng.uniform(-0.05, 0.05)
            path = np.array([(1.0, mid, 0.0), (6.0 - mid, mid, 0.0), (6.0 - mid, 5.0, rng.uniform(0.0, 1.5))])
        base, cfg, kw = drive.base, drive.trajectory, {}
        if case % 4 == 1:
            base = DIFF.model_copy(update={"linear": drive.base.linear})
        if case % 8 == 2:
            cfg = cfg.model_copy(update={"corner_speed": "stop"})
        if case % 4 in (0, 3) or case % 6 == 5:  # corners that bulge far: the clearance check slows them
            cfg = cfg.model_copy(update={"max_deviation_m": float(rng.uniform(0.1, 0.3) + 0.1 * (case % 6 == 5))})
        if case % 5 == 3:
            kw["start_velocity"] = np.array([*rng.uniform(-0.4, 0.4, 2), rng.uniform(-0.5, 0.5)])
        old, cur, n = both(monkeypatch, path, base, cfg, costmap=cm, min_clearance_m=need, **kw)
        assert_same(old, cur)
        segments += n
        outcomes["narrow"] += narrow
        if isinstance(cur, str):
            outcomes["refused"] += 1
        else:
            outcomes["ok"] += 1
            free = tr.time_parameterize(path, base, cfg, **kw)  # the same without the clearance check
            outcomes["slowed"] += cur.duration > free.duration + 1e-9
    assert min(outcomes.values()) >= 3 and segments > 300, outcomes  # each kind of outcome seen


def test_planned_narrow_door_smoothing_is_unchanged(monkeypatch) -> None:
    """A planned path through a door only footprint + narrow_inflation_m fits, smoothed with the narrow budget."""
    from mapg_robot.motion.planner import Planner

    g = np.zeros((120, 160), np.int8)
    g[0, :] = g[-1, :] = g[:, 0] = g[:, -1] = 100
    g[:, 79:81] = 100
    g[80:102, 79:81] = 0  # a 1.1 m door
    cm = Costmap.from_array(g, RES, (0.0, 0.0))
    res = Planner(cm, PlannerConfig(seed=3, time_budget_s=2.0, max_time_s=5.0)).plan((2.0, 3.0, 0.0), [(6.0, 3.0, 0.0)])
    assert res.narrow
    drive = drive_settings(True, SWERVE, PlannerConfig(), TrajectoryConfig())
    for need in (drive.min_clearance_m, drive.min_clearance_m + 0.08):  # kept; more than the door's 0.525 m
        old, cur, n = both(monkeypatch, res.path_xyyaw, drive.base, drive.trajectory, costmap=cm, min_clearance_m=need)
        assert n > 0
        assert_same(old, cur)
    assert isinstance(cur, str) and "clearance" in cur


# --------------------------------------------------------------------------- known answers


def test_a_corner_that_would_cut_into_the_wall_is_refused() -> None:
    cm = l_corridor(26)
    path = np.array([(1.0, 1.15, 0.0), (4.85, 1.15, 0.0), (4.85, 5.0, 0.0)])
    loose = TrajectoryConfig(max_deviation_m=0.4, simplify_tolerance_m=0.0)
    free = tr.time_parameterize(path, SWERVE, loose)
    seg = free._segments[0]  # passes the corner fast: its bulge reaches within 0.4 m of the outer wall (x 5.5)
    assert free.corner_speeds[1] > 0.1 and tr.segment_min_clearance(seg, cm, SWERVE.linear.velocity) < 0.44
    checked = tr.time_parameterize(path, SWERVE, loose, costmap=cm)
    assert checked.corner_speeds[1] < free.corner_speeds[1]
    _, pose, _, _ = checked.sample_grid(200.0)
    assert cm.clearance(pose[:, :2]).min() >= SWERVE.footprint_radius
    with pytest.raises(tr.TrajectoryError, match="^no trajectory stays within max_deviation_m of the path and keeps "
                       "the footprint's clearance on the costmap, even stopping at every corner$"):
        tr.time_parameterize(path, SWERVE, loose, costmap=cm, min_clearance_m=0.7)  # the path itself keeps 0.65


def test_segment_min_clearance_sees_an_obstacle_between_the_ends() -> None:
    """A straight rest-to-rest segment along y = 3.025 m (a row of cell centres): one occupied cell on its middle
    gives a negative clearance, the same cell 0.975 m off the line (y 4.0 to 4.05) 0.975 m, though both ends
    keep more than 1.4 m."""
    path = np.array([(1.5, 3.025, 0.0), (4.5, 3.025, 0.0)])
    seg = tr.time_parameterize(path, SWERVE, TrajectoryConfig(corner_speed="stop"))._segments[0]
    for row, low, high in ((60, -RES, -0.01), (80, 0.975 - 0.005, 0.975 + 0.005)):
        g = np.zeros((120, 120), np.int8)
        g[row, 60] = 100  # x 3.0..3.05, y row * 5 cm
        cm = Costmap.from_array(g, RES, (0.0, 0.0))
        assert cm.clearance(path[:, :2]).min() > 1.4
        assert low <= tr.segment_min_clearance(seg, cm, SWERVE.linear.velocity) <= high
