"""Simulated open-vocabulary 3D object detector on the head camera.

An object is a candidate only if enough of it is actually visible in this exposure (its
pixels in the camera's geometry-id image, so objects behind the camera, outside the
field of view or occluded never count). Candidates are then missed with a probability,
reported with label noise (synonyms, confusable classes with the true label as second
hypothesis), pose noise (position growing with range, yaw, occasional 180-degree front
flips, and a random quarter-turn for objects without a front) and size noise. False
positives are boxes of a random catalog class on a random visible surface point.
Boxes are in the camera optical frame; box +x is the object's front when it has one.
"""

from __future__ import annotations

import numpy as np

from mapg_robot.config.sim import DetectorConfig
from mapg_robot.msgs.detections import Detection
from mapg_robot.msgs.geometry import se2_matrix
from mapg_robot.sim.camera import CameraFrame
from mapg_robot.sim.catalog import CATALOG
from mapg_robot.sim.objects import SimObject
from mapg_robot.sim.scene import Scene


def visible_pixels(frame: CameraFrame, scene: Scene, n_objects: int) -> np.ndarray:
    """(n_objects,) count of pixels in which each object is the first surface hit."""
    idx = scene.object_index[frame.gid]
    return np.bincount(idx[idx >= 0], minlength=n_objects)[:n_objects]


def _labels(obj: SimObject, cfg: DetectorConfig, rng: np.random.Generator, score: float) -> list[tuple[str, float]]:
    cat = obj.category
    u = rng.uniform()
    second = None
    if u < cfg.synonym_prob and cat.synonyms:
        top = str(rng.choice(cat.synonyms))
    elif u < cfg.synonym_prob + cfg.confusion_prob and cat.confusable:
        top, second = str(rng.choice(cat.confusable)), cat.label
    else:
        top = cat.label
    if second is None and cat.confusable and rng.uniform() < cfg.second_hypothesis_prob:
        second = str(rng.choice([c for c in cat.confusable if c != top] or [cat.label]))
    hyps = [(top, round(score, 3))]
    if second is not None and second != top:
        hyps.append((second, round(score * float(rng.uniform(0.35, 0.85)), 3)))
    return hyps


def _noisy_box(obj: SimObject, cfg: DetectorConfig, rng: np.random.Generator, rng_m: float) -> tuple[np.ndarray, np.ndarray]:
    """(T_map_box (4, 4), size (3,)) with pose and size noise."""
    size = np.asarray(obj.size, dtype=float) * (1.0 + cfg.size_rel_std * rng.standard_normal(3))
    size = np.maximum(size, 0.02)
    yaw = obj.yaw + np.radians(cfg.yaw_std_deg) * rng.standard_normal()
    if obj.category.has_front:
        if rng.uniform() < cfg.front_flip_prob:
            yaw += np.pi
    elif cfg.symmetric_yaw:
        k = int(rng.integers(4))  # no front: any of the box's symmetric headings
        yaw += k * np.pi / 2
        if k % 2:
            size[[0, 1]] = size[[1, 0]]
    sigma = cfg.position_std + cfg.position_std_per_m * rng_m
    c = np.asarray(obj.center) + sigma * rng.standard_normal(3)
    yaw = float(np.arctan2(np.sin(yaw), np.cos(yaw)))
    return se2_matrix(c[0], c[1], yaw, c[2]), size


def detect(frame: CameraFrame, scene: Scene, objects: tuple[SimObject, ...], cfg: DetectorConfig,
           rng: np.random.Generator) -> list[Detection]:
    """Detections (camera optical frame) for one exposure. Every draw comes from `rng`."""
    T_cam_map = np.linalg.inv(frame.T_map_cam)
    counts = visible_pixels(frame, scene, len(objects))
    min_px = max(cfg.min_pixels, int(np.ceil(cfg.min_area_fraction * frame.gid.size)))
    out: list[Detection] = []
    cam_xyz = frame.T_map_cam[:3, 3]
    for i in np.flatnonzero(counts >= min_px):
        obj = objects[int(i)]
        rng_m = float(np.linalg.norm(np.asarray(obj.center) - cam_xyz))
        p_cam = T_cam_map[:3, :3] @ np.asarray(obj.center) + T_cam_map[:3, 3]
        if rng_m > cfg.max_range or p_cam[2] <= 0:
            continue
        u_miss = rng.uniform()
        T_map_box, size = _noisy_box(obj, cfg, rng, rng_m)
        vis = min(1.0, counts[i] / (4.0 * min_px))
        score = float(np.clip(0.5 + 0.4 * vis + 0.05 * rng.standard_normal() - 0.02 * rng_m, 0.3, 0.99))
        hyps = _labels(obj, cfg, rng, score)
        if u_miss < cfg.miss_prob:
            continue
        sigma = cfg.position_std + cfg.position_std_per_m * rng_m
        cov = np.diag([sigma ** 2] * 3 + [0.01, 0.01, np.radians(cfg.yaw_std_deg) ** 2])
        out.append(Detection(hyps, T_cam_map @ T_map_box, size, "", cov))
    n_fp = int(rng.poisson(cfg.false_positives_per_frame))
    hit = np.isfinite(frame.depth_m) & (frame.depth_m < cfg.max_range)
    if n_fp and np.any(hit):
        pts = frame.points_map(hit)
        for _ in range(n_fp):
            p = pts[int(rng.integers(len(pts)))]
            cat = CATALOG[int(rng.integers(len(CATALOG)))]
            T_map_box = se2_matrix(p[0], p[1], float(rng.uniform(-np.pi, np.pi)), p[2])
            size = np.asarray(cat.size) * (1.0 + cfg.size_rel_std * rng.standard_normal(3))
            score = round(float(rng.uniform(0.3, 0.55)), 3)
            out.append(Detection([(cat.label, score)], T_cam_map @ T_map_box, np.maximum(size, 0.02), "",
                                 np.diag([0.09, 0.09, 0.09, 0.1, 0.1, 0.3])))
    return out


def perfect_detector() -> DetectorConfig:
    """A detector without misses, false positives, label or pose errors (tests, ground-truth runs)."""
    return DetectorConfig(miss_prob=0.0, false_positives_per_frame=0.0, synonym_prob=0.0, confusion_prob=0.0,
                          second_hypothesis_prob=0.0, front_flip_prob=0.0, position_std=0.0,
                          position_std_per_m=0.0, yaw_std_deg=0.0, size_rel_std=0.0, symmetric_yaw=False)
