"""The ground-truth sidecar of a simulated log (design.md section 6, schema `mapg-sim-gt/1`).

`<log>.gt.json` holds rooms, objects, the base_link trajectory in `map` and a reference to
the occupancy PGM `<log>.gt.pgm` (Nav2 map_server trinary values; `<log>.gt.yaml` is its
map_server YAML). All three files are written atomically and deterministically.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from mapg_robot.fsutil import atomic_write_bytes
from mapg_robot.sim.motion import Trajectory
from mapg_robot.sim.occupancy import pgm_bytes
from mapg_robot.sim.world import World

SCHEMA = "mapg-sim-gt/1"
GT_KEYS = ("schema", "seed", "floor_z", "rooms", "objects", "trajectory", "occupancy")


def gt_paths(out_mcap: Path) -> tuple[Path, Path, Path]:
    """(json, pgm, yaml) paths next to a log: logs/x.mcap -> logs/x.gt.json, x.gt.pgm, x.gt.yaml."""
    base = Path(out_mcap).with_suffix("")
    return (base.with_name(base.name + ".gt.json"), base.with_name(base.name + ".gt.pgm"),
            base.with_name(base.name + ".gt.yaml"))


def trajectory_rows(traj: Trajectory, t0_s: float, duration_s: float, rate_hz: float) -> list[list[float]]:
    """[[t, x, y, z, qx, qy, qz, qw], ...] with t in seconds (the log's stamps), at rate_hz."""
    n = int(np.floor(duration_s * rate_hz + 1e-9)) + 1
    t = np.arange(n) / rate_hz
    p = traj.pose_at(t)
    yaw = np.arctan2(np.sin(p[:, 2]), np.cos(p[:, 2]))
    rows = np.stack([np.round(t0_s + t, 4), np.round(p[:, 0], 4), np.round(p[:, 1], 4), np.zeros(n),
                     np.zeros(n), np.zeros(n), np.round(np.sin(yaw / 2), 6), np.round(np.cos(yaw / 2), 6)], axis=1)
    return [[float(v) for v in r] for r in rows]


def gt_document(world: World, traj: Trajectory, t0_s: float, duration_s: float, pgm_name: str,
                rate_hz: float = 50.0) -> dict:
    return {
        "schema": SCHEMA,
        "seed": int(world.seed),
        "floor_z": float(world.floor_z),
        "rooms": [{"id": r.id, "label": r.label, "polygon": [[round(x, 4), round(y, 4)] for x, y in r.polygon()]}
                  for r in world.layout.rooms],
        "objects": [o.gt_dict() for o in world.objects],
        "trajectory": trajectory_rows(traj, t0_s, duration_s, rate_hz),
        "occupancy": {"resolution": float(world.grid.resolution),
                      "origin": [float(world.grid.origin[0]), float(world.grid.origin[1])], "pgm": pgm_name},
    }


def dumps(doc: dict) -> str:
    """JSON with one room / object / trajectory row per line (diff- and human-friendly)."""
    parts = []
    for key, value in doc.items():
        if isinstance(value, list) and value:
            inner = ",\n  ".join(json.dumps(v, separators=(", ", ": ")) for v in value)
            parts.append(f"{json.dumps(key)}: [\n  {inner}\n ]")
        else:
            parts.append(f"{json.dumps(key)}: {json.dumps(value, separators=(', ', ': '))}")
    return "{\n " + ",\n ".join(parts) + "\n}\n"


def map_yaml(pgm_name: str, resolution: float, origin: tuple[float, float]) -> str:
    return (f"image: {pgm_name}\nmode: trinary\nresolution: {resolution}\n"
            f"origin: [{origin[0]}, {origin[1]}, 0.0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n")


def write_ground_truth(world: World, traj: Trajectory, out_mcap: Path, t0_s: float, duration_s: float,
                       rate_hz: float = 50.0) -> tuple[Path, Path, Path]:
    """Write the sidecar JSON, the PGM and its YAML next to `out_mcap`; returns their paths."""
    json_path, pgm_path, yaml_path = gt_paths(out_mcap)
    doc = gt_document(world, traj, t0_s, duration_s, pgm_path.name, rate_hz)
    atomic_write_bytes(pgm_path, pgm_bytes(world.occupied, world.known))
    atomic_write_bytes(yaml_path, map_yaml(pgm_path.name, world.grid.resolution, world.grid.origin).encode())
    atomic_write_bytes(json_path, dumps(doc).encode())
    return json_path, pgm_path, yaml_path
