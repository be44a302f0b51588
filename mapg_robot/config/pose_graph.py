"""Keyframe pose graph (GTSAM iSAM2, SE(2)) and loop-closure settings.

Noise defaults are measured on the simulated apartment (seeds 1-3, 7; see
`configs/mapping_scan2d.yaml`): KISS-ICP on merged 2D scans has a ~4 mm / 1.5 mrad
non-cumulative error between frames plus ~0.3 % drift; the simulated wheels drift 0.5-2 %
(and ~0.4-1.2 deg/m in yaw). The wheel sigmas are ~2x the measured spread because wheel error
is systematic (scale, yaw bias), which white between-factors cannot represent.
"""

from __future__ import annotations

import math

from pydantic import BaseModel, ConfigDict, Field


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


class KeyframeConfig(_Strict):
    distance_m: float = Field(0.5, gt=0, le=50, description="New keyframe after this much travel (m)")
    angle_deg: float = Field(20.0, gt=0, le=360, description="... or this much rotation (deg)")
    max_interval_s: float = Field(0.0, ge=0, description="... or this long since the last one, if > 0 (s)")
    # Looks (mapping/new_space.py): 2D scans between keyframes that see floor none of them did also go into
    # the occupancy grid, attached to the newest keyframe. Pose graph, closures and trajectory are unchanged.
    look_new_area_m2: float = Field(
        0.25, ge=0, le=1e4,
        description="A 2D scan between keyframes whose rays cross at least this much floor no keyframe's or look's "
                    "rays did also goes into the occupancy grid (m²; 0 = keyframe scans only)")
    look_cell_m: float = Field(0.2, gt=0.01, le=2, description="Cell of the record of covered floor (m)")
    look_range_m: float = Field(8.0, gt=0.5, le=100, description="Rays count up to this range for looks (m)")
    look_spacing_m: float = Field(0.1, gt=0, le=50,
                                  description="A look needs this much travel since the newest keyframe or look (m)")
    look_spacing_deg: float = Field(5.0, gt=0, le=360, description="... or this much rotation (deg)")


class NoiseConfig(_Strict):
    """1-sigma models of the between-factors (sigmas add in quadrature: floor + per-metre + per-radian)."""

    frontend_xy_floor: float = Field(0.005, gt=0, description="Non-cumulative front-end error (m)")
    frontend_xy_per_m: float = Field(0.005, ge=0, description="Front-end drift per metre (m/m)")
    frontend_yaw_floor: float = Field(0.002, gt=0, description="(rad)")
    frontend_yaw_per_m: float = Field(0.002, ge=0, description="(rad/m)")
    frontend_yaw_per_rad: float = Field(0.005, ge=0, description="(rad/rad)")
    wheel_xy_floor: float = Field(0.002, gt=0, description="(m)")
    wheel_xy_per_m: float = Field(0.04, gt=0, description="Wheel drift per metre travelled (m/m)")
    wheel_yaw_floor: float = Field(0.001, gt=0, description="(rad)")
    wheel_yaw_per_m: float = Field(0.03, ge=0, description="(rad/m)")
    wheel_yaw_per_rad: float = Field(0.04, ge=0, description="(rad/rad)")
    estimate_wheel_noise: bool = Field(
        True, description="Inflate the wheel sigmas by how far the wheels are from a healthy front end (pose_graph.WheelNoiseEstimate)")
    wheel_noise_window: int = Field(200, ge=20, le=100000, description="Keyframes the wheel-noise estimate looks back over")
    use_wheel_factors: bool = Field(True, description="Add wheel-odometry between-factors next to the front end's")
    frontend_from_fit: bool = Field(
        True, description="Add the registration fit's covariance of consecutive keyframes (fit_information.py) to the "
                          "front-end factor: large along a corridor or at a misfit, so the wheels decide there")
    frontend_refine: bool = Field(
        False, description="Re-estimate each front-end factor by point-to-line registration of the two keyframes' clouds "
                           "(fit_information.refine_registration) before its covariance is taken (every accepted "
                           "loop closure is registered again both ways whatever this says: closure_refine.py)")
    fit_sensor_sigma_m: float = Field(0.01, gt=0, le=1.0, description="Least point-to-line residual sigma of a fit (m)")
    fit_max_corr_m: float = Field(0.2, gt=0, le=5.0, description="Pairs farther apart than this are not used by the fit (m)")
    fit_decorrelation_m: float = Field(0.2, ge=0, le=5.0, description="One source point per cell of this size counts (m)")
    fit_max_sigma_m: float = Field(1.0, gt=0, description="Cap of an unconstrained direction (m)")
    fit_max_sigma_rad: float = Field(0.5, gt=0, description="Cap of an unconstrained yaw (rad)")
    prior_xy: float = Field(1e-3, gt=0, description="Sigma of the first keyframe's prior (m)")
    prior_yaw: float = Field(1e-3, gt=0, description="(rad)")


class LoopClosureConfig(_Strict):
    enabled: bool = True
    search_radius_m: float = Field(3.0, gt=0, description="Candidates within this distance of the current estimate (m) ...")
    search_radius_per_m: float = Field(0.03, ge=0, description="... plus this much per metre travelled since the candidate")
    max_search_radius_m: float = Field(15.0, gt=0)
    exclude_recent_keyframes: int = Field(15, ge=1, description="Never close against the last N keyframes ...")
    exclude_recent_s: float = Field(20.0, ge=0, description="... nor keyframes younger than this (s)")
    min_travel_m: float = Field(5.0, ge=0, description="... nor keyframes less than this far back along the path (m)")
    max_candidates: int = Field(3, ge=1, description="Verify at most this many candidates per keyframe (best descriptor first)")
    max_global_per_keyframe: int = Field(1, ge=0, description="At most this many FPFH + RANSAC runs per keyframe")
    closure_slack_m: float = Field(10.0, ge=0, description="After an accepted closure, the estimate counts as this much path old (m)")
    every_n_keyframes: int = Field(1, ge=1, description="Search on every n-th keyframe")
    min_points: int = Field(60, ge=10)
    target_neighbours: int = Field(2, ge=0, le=20, description="The target cloud is keyframe i plus this many neighbours each side")
    # place similarity: rotation-invariant ring key (range histogram), see loop_closure.py
    descriptor_rings: int = Field(20, ge=4, le=200)
    descriptor_max_range_m: float = Field(10.0, gt=0)
    max_descriptor_distance: float = Field(0.5, gt=0, description="Reject candidates whose ring keys differ more (0 same .. ~1.4)")
    descriptor_min_coverage: float = Field(
        0.8, ge=0, le=1.01, description="Use the ring key only for scans covering this share of directions (a 180-degree "
                                        "laser's changes with heading: its candidates are ranked by overlap instead)")
    use_descriptor_search: bool = Field(False, description="Also consider keyframes outside the radius with a similar ring key (needs FPFH)")
    # verification
    # place recognition over the whole map for keyframes no local candidate closed (global_closure.py)
    place_recognition: bool = Field(True, description="Also look for the place anywhere in the map (Scan Context + correlative matching)")
    place_every_n_keyframes: int = Field(3, ge=1, description="Search globally on every n-th keyframe")
    place_max_candidates: int = Field(2, ge=1, description="Places verified per search (best Scan Context first)")
    place_max_sc_distance: float = Field(0.4, gt=0, le=1, description="Scan Context distance of a candidate place (0 same .. 1)")
    place_search_m: float = Field(3.0, gt=0, le=20, description="Correlative search half-window around zero offset (m)")
    place_min_score: float = Field(0.75, gt=0, le=1, description="Least correlative score (mean likelihood of the points)")
    place_search_yaw_rad: float = Field(0.2, gt=0, le=3.2, description="Correlative yaw half-window around the Scan Context yaw (rad; its yaw is sector-quantised)")
    place_max_ambiguity: float = Field(0.9, gt=0, le=1, description="Most second-best / best score (1 = a corridor fits anywhere)")
    prior_window_max_m: float = Field(3.0, gt=0, le=20, description="Cap of the correlative window around the current estimate after a failed local ICP (m; the window is the correction gate for the travel)")
    prior_window_max_rad: float = Field(0.35, gt=0, le=3.2, description="... and of its yaw half-window (rad)")
    prior_window_submap_m: float = Field(
        20.0, ge=0, le=500, description="The prior window matches against the keyframes within this much path of the "
                                        "candidate (m): a submap sees what a revisit from another heading sees")
    prior_window_min_score: float = Field(0.75, gt=0, le=1, description="Least correlative score in the prior window (as place_min_score: at 0.5 a corridor match 0.9 m off passed on fr-clinic)")
    voxel_m: float = Field(0.05, gt=0, description="Registration voxel (m)")
    icp_max_corr_m: float = Field(0.3, gt=0, description="ICP correspondence distance for the first pass (m)")
    icp_fine_corr_m: float = Field(0.1, gt=0, description="... and the refinement pass (m)")
    min_fitness: float = Field(0.5, gt=0, le=1, description="Inlier fraction of the query scan after ICP")
    max_rmse_m: float = Field(0.05, gt=0, description="Inlier RMSE after ICP (m)")
    expected_drift_per_m: float = Field(0.01, ge=0, description="Drift the estimate may carry per metre of path (m/m)")
    global_if_prior_worse_m: float = Field(0.3, ge=0, description="ICP from the prior failed and the expected drift exceeds this (m): FPFH + RANSAC")
    global_voxel_m: float = Field(0.1, gt=0, description="Voxel for FPFH + RANSAC (m)")
    fpfh_radius_m: float = Field(0.5, gt=0)
    ransac_max_iterations: int = Field(5000, ge=100)
    ransac_confidence: float = Field(0.999, gt=0, lt=1)
    slab_half_height_m: float = Field(0.15, ge=0, description="2D scans are lifted to z +- h for normals/FPFH")
    # consistency with the odometry prior: |correction| <= abs + per_m * path length between the keyframes
    max_correction_m: float = Field(0.3, gt=0)
    max_correction_per_m: float = Field(0.05, ge=0)
    max_correction_rad: float = Field(math.radians(5.0), gt=0)
    max_correction_rad_per_m: float = Field(math.radians(0.5), ge=0)
    fit_decorrelation_m: float = Field(0.2, ge=0, le=5.0, description="The closure's covariance from its fit counts one point per cell (m)")
    sigma_xy: float = Field(0.02, gt=0, description="Least sigma of an accepted closure (m); its fit's covariance adds to it")
    sigma_yaw: float = Field(0.01, gt=0, description="(rad)")
    gnc: bool = Field(True, description="Before the final optimisation, take out closures that GNC (truncated least squares) finds inconsistent")
    gnc_inlier_probability: float = Field(0.99, gt=0.5, lt=1.0, description="Chi-square probability bound of a GNC inlier (3 dof)")
    huber_k: float = Field(1.345, gt=0, description="Huber threshold on the whitened error (Cauchy discards good closures under drift)")


class PoseGraphConfig(_Strict):
    """`mapping.pose_graph`."""

    keyframes: KeyframeConfig = KeyframeConfig()
    noise: NoiseConfig = NoiseConfig()
    loop_closure: LoopClosureConfig = LoopClosureConfig()
    relinearize_threshold: float = Field(0.01, gt=0, description="iSAM2 relinearises a variable whose delta exceeds this; 10x smaller costs 2x time (PoseGraph2D.optimize converges fully)")
    relinearize_skip: int = Field(1, ge=1)
    refresh_recent: int = Field(20, ge=1, description="Without a closure, re-read only the newest N keyframes from iSAM2")
    big_correction_m: float = Field(0.05, gt=0, description="A closure moving the estimate more than this gets the extra iterations (m)")
    big_correction_rad: float = Field(math.radians(1.0), gt=0)
    extra_updates_after_closure: int = Field(10, ge=0, description="At most this many extra iSAM2 iterations after a closure (until none relinearises)")
