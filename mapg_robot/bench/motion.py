"""`mapg bench motion`: the closed loop's task success rate and the motion stack's numbers.

- TSR: the grounding benchmark's object-to-world queries (bench/grounding/, GT nav poses for the
  simulator seeds) run through the closed loop (bench/closed_loop.py): the robot is put at the
  query's pose, the text goes out on the command topic, and the run succeeds when the robot
  (its true pose) ends within `SUCCESS_M` of the reference nav pose with no collision.
  Protocols (`--localisation`), all through the real nodes over Zenoh:
  `tour` (default): one loop per seed; an operator (bench/tour.py, teleop on the true pose)
  drives the simulator's mapping route through every room with a turn in place in each while
  the mapping node maps live (told the start pose, `mapping.start_pose`, so map = world); then
  for each query the operator drives the robot to the query's start pose and the text goes out:
  grounding, planning and control run on the live map and the mapping node's pose.
  `turn`: a fresh loop per query (the simulator started at the query's pose, the mapping node
  mapping from scratch during one turn in place) — objects out of sight are rightly unknown.
  `gt`: grounding and planning on the simulator's GT map with the true pose, the robot
  teleported between queries (no mapping node, which would rightly see a teleport as a kidnapping).
- Plan + smooth: OMPL plan (Planner.plan) + ruckig time parameterisation (with the clearance
  check) over random start/goal pairs on one map (bench/motion_plan.sample_pairs); p50/p95 wall ms.
- Command -> first trajectory on Zenoh: bench/motion_live.measure (default log replayed, 20 commands).
- Limit violations: every produced trajectory sampled at 100 Hz against robot.base limits
  (planar speed / acceleration / jerk norms, yaw rate / acceleration / jerk; jerk by finite
  differences): the plan+smooth trajectories exactly (ruckig), the closed-loop and latency runs'
  trajectories as received (MultiDOFJointTrajectory, rebuilt with SampledTrajectory).
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from mapg_robot.bench.stats import percentile
from mapg_robot.errors import MapgError

SUCCESS_M = 0.25
SAMPLE_HZ = 100.0
TOL = 1e-6
DEFAULT_SEEDS = (100, 101, 102)
PROTOCOLS = ("tour", "turn", "gt")
STALE_S, DEADLINE_S = 0.6, 0.3  # the closed loop's safety limits on a shared machine (see closed_loop_tsr)


def limit_violations(t: np.ndarray, vel: np.ndarray, acc: np.ndarray, base, tol: float = TOL) -> list[str]:
    """Names of the robot limits the samples exceed: t (M,) s, vel / acc (M, 3) vx, vy, wz in map."""
    lin, ang = base.linear, base.angular
    norm = lambda x: np.hypot(x[:, 0], x[:, 1])  # noqa: E731
    dt = np.maximum(np.diff(t), 1e-12)
    checks = {"speed": (norm(vel), lin.velocity), "acceleration": (norm(acc), lin.acceleration),
              "yaw_rate": (np.abs(vel[:, 2]), ang.velocity), "yaw_acceleration": (np.abs(acc[:, 2]), ang.acceleration)}
    if len(t) > 1:
        checks["jerk"] = (norm(np.diff(acc, axis=0)) / dt, lin.jerk)
        checks["yaw_jerk"] = (np.abs(np.diff(acc[:, 2])) / dt, ang.jerk)
    return [name for name, (v, lim) in checks.items() if v.size and float(v.max()) > lim + tol]


def message_violations(msg: Any, base, hz: float = SAMPLE_HZ) -> list[str]:
    """limit_violations of a received MultiDOFJointTrajectory, rebuilt and sampled at `hz`."""
    from mapg_robot.msgs.trajectory import SampledTrajectory

    traj = SampledTrajectory.from_msg(msg)
    t = np.arange(int(math.floor(traj.duration * hz)) + 1) / hz
    samples = [traj.sample(ti) for ti in t]
    vel, acc = np.array([s[1] for s in samples]), np.array([s[2] for s in samples])
    return limit_violations(t, vel, acc, base)


def _pct(v: list[float], q: float) -> float | None:
    return percentile(v, q, 2) if v else None


def plan_smooth(cfg, map_path: str | Path = "logs/default.gt.yaml", pairs: int = 50, seed: int = 0) -> dict[str, Any]:
    """OMPL plan + ruckig smoothing over random pairs on one map: times (ms), lengths, violations."""
    from mapg_robot.bench.motion_plan import sample_pairs
    from mapg_robot.motion.costmap import Costmap
    from mapg_robot.motion.narrow import drive_settings
    from mapg_robot.motion.planner import Planner, PlanningError
    from mapg_robot.motion.trajectory import TrajectoryError, time_parameterize

    base = cfg.robot.base
    cm = Costmap.from_map(map_path, **cfg.planner.costmap_kwargs())
    planner = Planner(cm, cfg.planner, base)
    jobs = sample_pairs(planner, pairs, seed)
    plan_ms, smooth_ms, total_ms, lengths, failures, violations = [], [], [], [], [], 0
    for k, (s, g) in enumerate([jobs[0]] + jobs):  # the first one again as warm-up (imports, allocations)
        t0 = time.perf_counter()
        try:
            r = planner.plan(s, [g])
            t1 = time.perf_counter()
            drive = drive_settings(r.narrow, base, cfg.planner, cfg.trajectory)
            traj = time_parameterize(r.path_xyyaw, drive.base, drive.trajectory, costmap=cm,
                                     min_clearance_m=drive.min_clearance_m)
        except (PlanningError, TrajectoryError) as exc:
            failures.append(str(exc)) if k else None
            continue
        t2 = time.perf_counter()
        if k == 0:
            continue
        plan_ms.append(1e3 * (t1 - t0))
        smooth_ms.append(1e3 * (t2 - t1))
        total_ms.append(1e3 * (t2 - t0))
        lengths.append(r.length_m)
        t, _, vel, acc = traj.sample_grid(SAMPLE_HZ)
        violations += bool(limit_violations(t, vel, acc, base))
    return {"map": str(map_path), "pairs": len(jobs), "solved": len(total_ms), "failures": failures[:5],
            "planner": cfg.planner.planner, "plan_ms": {"p50": _pct(plan_ms, 50), "p95": _pct(plan_ms, 95)},
            "smooth_ms": {"p50": _pct(smooth_ms, 50), "p95": _pct(smooth_ms, 95)},
            "plan_smooth_ms": {"p50": _pct(total_ms, 50), "p95": _pct(total_ms, 95), "max": _pct(total_ms, 100)},
            "length_m_mean": round(float(np.mean(lengths)), 3) if lengths else None,
            "trajectories": len(total_ms), "violating_trajectories": violations}


LOOK_AROUND = [((0.0, 0.0, 0.8), 8.5)]  # pipeline mode: one turn in place (~6.8 rad) before the command


def _run_query(loop, q, base, timeout_s: float, scene=None, probe=None, miss_dir: Path | None = None) -> dict[str, Any]:
    """One query on a loop whose robot stands at the query's pose; the result row. With `scene` (the
    seed's GtScene) and `probe` (motion_diag.LiveProbe) the row gets `diag` (bench/motion_diag.py)."""
    from mapg_robot.bench.motion_diag import diagnose
    from mapg_robot.bench.motion_queries import reference_nav_pose

    nav_gt = reference_nav_pose(scene, q)
    row: dict[str, Any] = {"id": q.id, "seed": q.seed, "category": q.category, "text": q.text,
                           "nav_pose_gt": nav_gt}
    if nav_gt != q.nav_pose:
        row["nav_pose_query"] = q.nav_pose  # the generated query's (full margin only)
    res, seen = None, {}
    if probe is not None:
        seen.update(gt_pose=loop.gt_pose_map(), live_pose=probe.pose(), mapping=probe.mapping_status())
    try:
        res = loop.command(q.text, timeout_s=20.0)
        if probe is not None:  # the map and objects the command was grounded on
            seen.update(live_grid=probe.grid(), live_graph=probe.graph())
        run = loop.wait_arrival(res, timeout_s=timeout_s)
    except MapgError as exc:
        row.update(status="error", message=str(exc), success=False)
        if probe is not None and scene is not None and seen.get("gt_pose") is not None:
            seen.setdefault("live_grid", probe.grid())
            seen.setdefault("live_graph", None)
            row["diag"] = diagnose(scene, q, res, **seen)
            _explain_miss(loop, q, row, seen, miss_dir)
        return row
    if probe is not None and scene is not None:
        row["diag"] = diagnose(scene, q, res, plan_results=run.plan_results, **seen)
    end, ref = run.final_pose_map, loop.world_to_map(nav_gt)
    err = math.hypot(end[0] - ref[0], end[1] - ref[1])
    row["final_xy"] = [round(float(end[0]), 4), round(float(end[1]), 4)]
    bad = [v for m in run.trajectories for v in message_violations(m, base)]
    row.update(status=run.status, message=run.message, error_gt_m=round(err, 4),
               error_grounded_m=None if run.position_error_m is None else round(run.position_error_m, 4),
               collisions=run.collisions, length_m=round(run.path_length_m, 3), duration_s=round(run.duration_s, 2),
               trajectories=len(run.trajectories), violations=sorted(set(bad)),
               success=err <= SUCCESS_M and run.collisions == 0)
    first = res.get("nav_pose")
    if first is not None and run.nav_pose_map is not None and math.dist(first[:2], run.nav_pose_map[:2]) > 0.01:
        row["nav_pose_refined"] = [round(float(v), 4) for v in run.nav_pose_map]  # nodes/goal_refine.py
    if run.contacts:  # world frame: [sim t, x, y, yaw, commanded vx, vy, wz, speed before] (sim/live_status.py)
        row["contacts"] = run.contacts
    if "diag" in row and not row["success"]:
        _explain_miss(loop, q, row, seen, miss_dir)
    if run.status == "timeout":
        loop.command("stop")
    return row


def _explain_miss(loop, q, row: dict[str, Any], seen: dict[str, Any], miss_dir: Path | None) -> None:
    """A miss's reachability record (bench/motion_reach.py) in its diag, and with `miss_dir` the live
    scene graph and map it was grounded on, as MISS_DIR/ID.graph.json and ID.pgm + .yaml."""
    import json

    from mapg_robot.bench.motion_reach import reach_report
    from mapg_robot.config.grounding import GroundingConfig
    from mapg_robot.mapping.occupancy import save_map

    graph, grid = seen.get("live_graph"), seen.get("live_grid")
    if q.nav_pose is not None:
        ref = loop.world_to_map(q.nav_pose)
        row["diag"]["reach"] = reach_report(graph, grid, seen.get("live_pose"), ref[:2],
                                            GroundingConfig.from_app(loop.cfg), loop.cfg.planner)
    if miss_dir is not None and graph is not None and grid is not None:
        miss_dir.mkdir(parents=True, exist_ok=True)
        (miss_dir / f"{q.id}.graph.json").write_text(json.dumps(graph))
        save_map(grid, miss_dir / q.id)


def save_live_map(loop, path: Path, timeout_s: float = 5.0) -> None:
    """The nodes' live /map (the mapping node republishes it) as Nav2 PGM + YAML at `path`."""
    import threading

    from mapg_robot.mapping.occupancy import GridView, save_map
    from mapg_robot.msgs.nav import occupancy_grid_to_numpy

    got: list[Any] = []
    ready = threading.Event()

    def on_map(msg, _info) -> None:
        got.append(msg)
        ready.set()

    sub = loop.bus.subscribe(loop.cfg.mapping_node.map_topic, "nav_msgs/msg/OccupancyGrid", on_map)
    try:
        if not ready.wait(timeout_s):
            raise MapgError(f"no {loop.cfg.mapping_node.map_topic} within {timeout_s:g} s to save")
    finally:
        sub.close()
    grid, res, origin = occupancy_grid_to_numpy(got[-1])
    path.parent.mkdir(parents=True, exist_ok=True)
    save_map(GridView(grid, res, origin), path)


def closed_loop_tsr(cfg, queries: list, localisation: str = "tour", timeout_s: float = 60.0,
                    gt_dir: str | Path = "cache/bench_motion",
                    on_run: Callable[[dict], None] | None = None, maps_dir: Path | None = None) -> dict[str, Any]:
    """Run each query through the closed loop (protocols in the module docstring); TSR and rows.

    `tour`: one loop per seed, mapped during the operator's tour, the robot driven to each query's
    pose. `turn`: a fresh loop per query (sim subprocess at the query's pose, mapping node from
    scratch, control in its own process), one turn in place, then the command. `gt`: one loop per
    seed on the GT map and pose, the robot put at each query's pose (in-process simulator, reset)."""
    from mapg_robot.bench.closed_loop import ClosedLoop

    base, rows = cfg.robot.base, []
    # the benchmark's texts are navigation targets, some phrased as questions ("where is the spot ...?")
    cfg = cfg.model_copy(update={"grounding_node": cfg.grounding_node.model_copy(update={"drive_on_questions": True})})
    # simulator, four nodes and the harness share the cores: the stale-pose and loop-deadline limits get
    # the same headroom as in tests/test_e2e_closed_loop.py (0.3 s -> STALE_S, 0.25 s -> DEADLINE_S)
    cfg = cfg.model_copy(update={
        "control": cfg.control.model_copy(update={"stale_after_s": max(cfg.control.stale_after_s, STALE_S)}),
        "control_node": cfg.control_node.model_copy(update={"deadline_s": max(cfg.control_node.deadline_s, DEADLINE_S)})})

    def done(row: dict) -> None:
        rows.append(row)
        if on_run is not None:
            on_run(row)

    from mapg_robot.bench.grounding.generate import load_scenes
    from mapg_robot.bench.motion_diag import LiveProbe

    scenes = {s.seed: s for s in load_scenes(sorted({q.seed for q in queries}))} if localisation != "gt" else {}

    if localisation == "tour":
        from mapg_robot.bench.tour import Operator
        from mapg_robot.sim.world import build_world

        # the head camera's RGB too (lite profile: 160x90 at 2 Hz), as on the robot: objects get colours
        cfg = cfg.model_copy(update={"sim": cfg.sim.model_copy(update={
            "live": cfg.sim.live.model_copy(update={"rgbd": True})})})

        for seed in sorted({q.seed for q in queries}):
            world = build_world(seed)
            with ClosedLoop(cfg, seed=seed, gt_dir=gt_dir) as loop:
                probe = LiveProbe.of(loop)
                op = Operator(loop, world, cfg.robot.base.footprint_radius)
                try:
                    op.tour()
                except MapgError as exc:  # the operator got stuck: this seed's queries are misses, the rest runs
                    for q in (q for q in queries if q.seed == seed):
                        done({"id": q.id, "seed": q.seed, "category": q.category, "text": q.text,
                              "status": "error", "message": f"tour: {exc}", "success": False})
                    probe.close()
                    continue
                if maps_dir is not None:  # what the nodes mapped, to look at next to the world's GT
                    save_live_map(loop, Path(maps_dir) / f"s{seed}")
                for q in (q for q in queries if q.seed == seed):
                    try:
                        op.place(tuple(q.robot_pose))
                    except MapgError as exc:
                        done({"id": q.id, "seed": q.seed, "category": q.category, "text": q.text,
                              "status": "error", "message": str(exc), "success": False})
                        continue
                    time.sleep(0.5)  # the pose of the new place reaches the nodes
                    done(_run_query(loop, q, base, timeout_s, scenes.get(seed), probe,
                                    None if maps_dir is None else Path(maps_dir) / "misses"))
                probe.close()
    elif localisation == "turn":
        for q in queries:
            try:
                with ClosedLoop(cfg, seed=q.seed, start_pose=tuple(q.robot_pose), gt_dir=gt_dir) as loop:
                    probe = LiveProbe.of(loop)
                    loop.drive(LOOK_AROUND)
                    done(_run_query(loop, q, base, timeout_s, scenes.get(q.seed), probe))
                    probe.close()
            except MapgError as exc:
                done({"id": q.id, "seed": q.seed, "category": q.category, "text": q.text, "status": "error",
                      "message": str(exc), "success": False})
    elif localisation == "gt":
        for seed in sorted({q.seed for q in queries}):
            with ClosedLoop(cfg, seed=seed, localisation="gt", gt_dir=gt_dir) as loop:
                for q in (q for q in queries if q.seed == seed):
                    loop.sim.reset(tuple(q.robot_pose))
                    loop.wait_rest(3.0)
                    time.sleep(0.5)  # the true pose of the new place reaches the nodes
                    done(_run_query(loop, q, base, timeout_s))
    else:
        raise MapgError(f"--localisation must be one of {', '.join(PROTOCOLS)} (got '{localisation}')")
    ok = [r for r in rows if r["success"]]
    lengths = [r["length_m"] for r in rows if r.get("length_m") is not None and r["status"] == "arrived"]
    return {"localisation": localisation, "queries": len(rows), "successes": len(ok),
            "stale_after_s": cfg.control.stale_after_s, "deadline_s": cfg.control_node.deadline_s,
            "tsr": round(len(ok) / len(rows), 4) if rows else None,
            "length_m_mean": round(float(np.mean(lengths)), 3) if lengths else None,
            "collisions": sum(r.get("collisions", 0) for r in rows),
            "trajectories": sum(r.get("trajectories", 0) for r in rows),
            "violating_trajectories": sum(bool(r.get("violations")) for r in rows), "runs": rows}


def run_bench(cfg, n_queries: int = 20, seeds: tuple[int, ...] = DEFAULT_SEEDS, pairs: int = 50,
              latency: bool = True, localisation: str = "tour", on_run: Callable[[dict], None] | None = None,
              gt_dir: str | Path = "cache/bench_motion", maps_dir: Path | None = None, runs: int = 1,
              only_seeds: tuple[int, ...] = ()) -> dict[str, Any]:
    """The whole report (JSON-able): tsr (pooled over `runs` independent runs of the same queries,
    see pool_runs), plan_smooth, latency (None when skipped), meta. With `maps_dir` the tour protocol
    saves each seed's live map there (sSEED.pgm + .yaml; runK/ per run when runs > 1). `only_seeds`:
    of the `n_queries` picked from `seeds`, run those of these seeds only (the same queries as in
    the whole run, to look at one world again)."""
    if n_queries < 0 or pairs < 1 or runs < 1:
        raise MapgError("--queries must be >= 0, --pairs >= 1 and --runs >= 1")
    if set(only_seeds) - set(seeds):
        raise MapgError(f"--seed must be one of the benchmark's seeds {', '.join(map(str, seeds))}")
    t0 = time.perf_counter()
    report: dict[str, Any] = {"plan_smooth": plan_smooth(cfg, pairs=pairs)}
    report["tsr"] = None
    if n_queries:
        from mapg_robot.bench.motion_queries import pick_queries

        queries, skipped = pick_queries(seeds, n_queries, cfg.robot.base.footprint_radius)
        per_run = []
        queries = [q for q in queries if q.seed in only_seeds] if only_seeds else queries
        for k in range(runs):
            hook = None if on_run is None else (lambda row, k=k: on_run({**row, "run": k}))
            per_run.append(closed_loop_tsr(cfg, queries, localisation, gt_dir=gt_dir, on_run=hook,
                                           maps_dir=None if maps_dir is None else
                                           (Path(maps_dir) if runs == 1 else Path(maps_dir) / f"run{k}")))
        report["tsr"] = {**pool_runs(per_run), "skipped_unreachable_start": skipped}
    report["latency"] = None
    if latency:
        from mapg_robot.bench.motion_live import measure

        lat = measure(cfg=cfg)
        report["latency"] = {k: v for k, v in lat.items() if k != "per_command"}
    report["meta"] = {"seeds": list(seeds), "success_m": SUCCESS_M, "sample_hz": SAMPLE_HZ,
                      "wall_s": round(time.perf_counter() - t0, 1), "load_average": [round(v, 2) for v in os.getloadavg()],
                      "cpus": os.cpu_count()}
    return report


def pool_runs(per_run: list[dict[str, Any]]) -> dict[str, Any]:
    """Several closed_loop_tsr results as one: totals over all rows (each row tagged with its `run`),
    `per_run` (tsr, successes, queries, collisions of each) and the spread of the per-run TSR
    (`tsr_mean`, `tsr_min`, `tsr_max`)."""
    rows = [{**r, "run": k} for k, res in enumerate(per_run) for r in res["runs"]]
    ok = [r for r in rows if r["success"]]
    lengths = [r["length_m"] for r in rows if r.get("length_m") is not None and r["status"] == "arrived"]
    tsrs = [res["tsr"] for res in per_run if res["tsr"] is not None]
    first = per_run[0]
    return {"localisation": first["localisation"], "queries": len(rows), "successes": len(ok),
            "stale_after_s": first["stale_after_s"], "deadline_s": first["deadline_s"],
            "tsr": round(len(ok) / len(rows), 4) if rows else None,
            "tsr_mean": round(float(np.mean(tsrs)), 4) if tsrs else None,
            "tsr_min": min(tsrs) if tsrs else None, "tsr_max": max(tsrs) if tsrs else None,
            "per_run": [{k: res[k] for k in ("tsr", "successes", "queries", "collisions")} for res in per_run],
            "length_m_mean": round(float(np.mean(lengths)), 3) if lengths else None,
            "collisions": sum(res["collisions"] for res in per_run),
            "trajectories": sum(res["trajectories"] for res in per_run),
            "violating_trajectories": sum(res["violating_trajectories"] for res in per_run), "runs": rows}


def summary_rows(report: dict[str, Any]) -> list[tuple[str, str, str]]:
    """(metric, value, target) rows for the printed table."""
    f = lambda v, d=1, u="": "-" if v is None else f"{v:.{d}f}{u}"  # noqa: E731
    ps, tsr, lat = report["plan_smooth"], report.get("tsr"), report.get("latency")
    viol = ps["violating_trajectories"] + (tsr or {}).get("violating_trajectories", 0)
    n_traj = ps["trajectories"] + (tsr or {}).get("trajectories", 0)
    rows = []
    if tsr is not None:
        per = tsr.get("per_run") or []
        rows += [(f"TSR (closed loop, {tsr['queries']} O-W queries, localisation {tsr['localisation']})",
                  f"{tsr['successes']}/{tsr['queries']} = {f(tsr['tsr'], 2)}", "paper best 0.98")]
        if len(per) > 1:
            rows += [(f"TSR per run ({len(per)} runs of {per[0]['queries']})",
                      ", ".join(f(p["tsr"], 2) for p in per), ""),
                     ("TSR mean (min-max)", f"{f(tsr['tsr_mean'], 2)} ({f(tsr['tsr_min'], 2)}-{f(tsr['tsr_max'], 2)})",
                      ">= 0.95")]
        rows += [("average trajectory length (driven, arrived runs)", f(tsr["length_m_mean"], 2, " m"), ""),
                  ("collisions", str(tsr["collisions"]), "0")]
    rows += [(f"plan + smooth p50 / p95 ({ps['solved']}/{ps['pairs']} random pairs)",
              f"{f(ps['plan_smooth_ms']['p50'])} / {f(ps['plan_smooth_ms']['p95'])} ms", "p95 <= 100 ms"),
             ("average planned length (random pairs)", f(ps["length_m_mean"], 2, " m"), "")]
    if lat is not None:
        c = lat["command_to_trajectory_ms"]
        rows.append((f"command -> first trajectory p50 / p95 ({lat['trajectories']}/{lat['commands']} commands)",
                     f"{f(c['p50'])} / {f(c['p95'])} ms", "p95 <= 200 ms"))
    rows.append((f"trajectories violating a limit (100 Hz samples, {n_traj} trajectories)", str(viol), "0"))
    return rows
