"""Object-map quality (mapg_robot.eval.objects): matching, P/R, errors, alignment — known answers."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from mapg_robot.errors import MapgError
from mapg_robot.eval.objects import alignment_to_reference, labels_compatible, object_map_quality
from mapg_robot.msgs.geometry import se2_matrix
from mapg_robot.scenegraph.model import ObjectNode


def obj(oid, label, x, y, z=0.5, yaw=0.0, front=True, synonyms=()):
    return ObjectNode(id=oid, labels={label: 1.0}, center=[x, y, z], size=[0.5, 0.5, 1.0], yaw=yaw, has_front=front,
                      synonyms=list(synonyms))


GT = [obj("sofa_1", "sofa", 1.0, 2.0, synonyms=("couch", "settee")),
      obj("plant_1", "plant", 4.0, 0.0, front=False, synonyms=("potted plant",)),
      obj("tv_1", "tv", -2.0, 3.0, z=1.2, yaw=math.pi / 2, synonyms=("television",))]


def test_identical_maps_are_perfect():
    q = object_map_quality(GT, GT)
    assert (q.n_matched, q.precision, q.recall, q.f1) == (3, 1.0, 1.0, 1.0)
    assert q.median_center_error_m == 0.0 and q.median_front_error_deg == 0.0
    assert q.n_front_pairs == 2  # the plant has no front
    assert q.label_accuracy == 1.0 and q.distance == "xyz"


def test_counts_give_precision_recall_f1():
    mapped = [obj("a", "sofa", 1.1, 2.0), obj("b", "tv", -2.0, 3.1, z=1.2, yaw=math.pi / 2),
              obj("fp", "chair", 8.0, 8.0), obj("fp2", "lamp", 4.1, 0.0)]  # lamp on the plant: wrong label
    q = object_map_quality(mapped, GT)
    assert q.n_matched == 2 and q.precision == pytest.approx(0.5) and q.recall == pytest.approx(2 / 3)
    assert q.f1 == pytest.approx(2 * 0.5 * (2 / 3) / (0.5 + 2 / 3))
    assert q.median_center_error_m == pytest.approx(0.1)
    # geometry-only pairs: sofa, tv, lamp~plant -> 2 of 3 have a compatible label
    assert q.n_geometric_pairs == 3 and q.label_accuracy == pytest.approx(2 / 3)
    assert {(m.mapped_id, m.gt_id) for m in q.matches} == {("a", "sofa_1"), ("b", "tv_1")}


def test_synonyms_count_and_confusables_do_not():
    q = object_map_quality([obj("c", "couch", 1.0, 2.0), obj("t", "television", -2.0, 3.0, z=1.2)], GT)
    assert q.n_matched == 2
    q = object_map_quality([obj("a", "armchair", 1.0, 2.0)], GT)
    assert q.n_matched == 0 and q.label_accuracy == 0.0
    assert labels_compatible("Sofas", "sofa")  # plural / case
    assert not labels_compatible("chair", "office chair")  # broader class, not a synonym
    assert labels_compatible("chair", "office chair", ["desk chair", "chair"])  # ... unless the truth lists it


def test_distance_gate_3d_and_xy():
    gt = [GT[0]]
    assert object_map_quality([obj("a", "sofa", 1.25, 2.0)], gt).n_matched == 1
    assert object_map_quality([obj("a", "sofa", 1.35, 2.0)], gt).n_matched == 0
    high = [obj("a", "sofa", 1.0, 2.0, z=0.9)]  # 0.4 m above the true center
    assert object_map_quality(high, gt).n_matched == 0
    q = object_map_quality(high, gt, use_z=False)
    assert q.n_matched == 1 and q.distance == "xy" and q.median_center_error_m == 0.0
    assert object_map_quality([obj("a", "sofa", 1.5, 2.0)], gt, max_center_dist_m=0.6).n_matched == 1


def test_hungarian_beats_greedy():
    gt = [obj("A", "chair", 0.0, 0.0), obj("B", "chair", 0.25, 0.0)]
    # m1 is nearest to A, but only m1 can reach B: the optimal matching pairs m1-B and m2-A
    mapped = [obj("m1", "chair", 0.12, 0.0), obj("m2", "chair", -0.1, 0.0)]
    q = object_map_quality(mapped, gt)
    assert q.n_matched == 2 and {(m.mapped_id, m.gt_id) for m in q.matches} == {("m1", "B"), ("m2", "A")}
    assert q.median_center_error_m == pytest.approx(0.115)


def test_front_errors():
    gt = [GT[0]]
    q = object_map_quality([obj("a", "sofa", 1.0, 2.0, yaw=math.radians(10))], gt)
    assert q.median_front_error_deg == pytest.approx(10.0)
    q = object_map_quality([obj("a", "sofa", 1.0, 2.0, yaw=math.pi)], gt)  # front flipped
    assert q.median_front_error_deg == pytest.approx(180.0)
    q = object_map_quality([obj("a", "sofa", 1.0, 2.0, yaw=1.0, front=False)], gt)  # no front: not scored
    assert q.n_matched == 1 and q.n_front_pairs == 0 and q.median_front_error_deg is None


def test_alignment_moves_the_map_into_the_truth_frame():
    T_gt_map = se2_matrix(3.0, -1.0, 0.6)
    T_map_gt = np.linalg.inv(T_gt_map)
    mapped = [obj(o.id, o.label, *(T_map_gt[:3, :3] @ o.center + T_map_gt[:3, 3]), yaw=o.yaw - 0.6,
                  front=o.has_front) for o in GT]
    assert object_map_quality(mapped, GT).n_matched == 0
    q = object_map_quality(mapped, GT, T_gt_map)
    assert q.n_matched == 3 and q.median_center_error_m == pytest.approx(0, abs=1e-9)
    assert q.median_front_error_deg == pytest.approx(0, abs=1e-6)


def test_empty_inputs_and_bad_arguments():
    q = object_map_quality([], GT)
    assert q.precision is None and q.recall == 0.0 and q.f1 is None and q.median_center_error_m is None
    q = object_map_quality(GT, [])
    assert q.precision == 0.0 and q.recall is None
    with pytest.raises(MapgError):
        object_map_quality(GT, GT, max_center_dist_m=0)
    with pytest.raises(MapgError):
        object_map_quality(GT, GT, np.eye(3))


def _tum(xy_yaw, t0=1.7e9):
    rows = []
    for k, (x, y, yaw) in enumerate(xy_yaw):
        rows.append([t0 + 0.1 * k, x, y, 0.0, *Rotation.from_euler("z", yaw).as_quat()])
    return np.array(rows)


def test_alignment_to_reference_recovers_the_transform():
    a = np.linspace(0, 1.5 * np.pi, 50)
    ref = _tum([(2 * math.cos(v), math.sin(v), v) for v in a])
    T_ref_est = se2_matrix(1.5, 2.0, -0.4)
    T_est_ref = np.linalg.inv(T_ref_est)
    est = ref.copy()
    est[:, 1:4] = ref[:, 1:4] @ T_est_ref[:3, :3].T + T_est_ref[:3, 3]
    assert np.allclose(alignment_to_reference(est, ref), T_ref_est, atol=1e-9)
    with pytest.raises(MapgError):
        alignment_to_reference(est, _tum([(0, 0, 0)] * 5, t0=1.0e9))
