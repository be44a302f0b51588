"""Settings of the map layers: object fusion, label table, occupancy grid, voxel heights, rooms.

Defaults live here; a YAML `mapping:` section (wired by the pipeline's config) overrides them.
Units: metres, radians unless a name says `_deg`, log-odds as plain numbers.
"""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict, Field, model_validator


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


class LabelTableConfig(_Strict):
    """Label equivalences used for association and voting (merged with the built-in indoor table).

    `synonyms`: {canonical: [other names]}; `confusable`: groups of classes a detector mixes up;
    `frontless`: classes without a meaningful front (plant, table): their fused yaw is only a box axis."""

    use_builtin: bool = True
    synonyms: dict[str, list[str]] = Field(default_factory=dict)
    confusable: list[list[str]] = Field(default_factory=list)
    frontless: list[str] = Field(default_factory=list)


class ObjectFusionConfig(_Strict):
    """Multi-view fusion of Detection3DArray boxes into scene-graph objects."""

    labels: LabelTableConfig = LabelTableConfig()
    min_score: float = Field(0.25, ge=0, le=1, description="Hypotheses scored below this are ignored")
    max_range_m: float = Field(10.0, gt=0, description="Detections farther than this from the camera are ignored")
    # noise model of a detection's center when its pose covariance is empty
    position_sigma_m: float = Field(0.05, gt=0, description="Center 1-sigma at 0 m range")
    position_sigma_per_m: float = Field(0.02, ge=0, description="Center 1-sigma growth per metre of range")
    extent_sigma_rel: float = Field(0.1, ge=0, le=1, description="Extra center sigma per metre of half extent")
    track_sigma_floor_m: float = Field(0.04, gt=0, description="A fused center is never more certain than this")
    # association
    gate_chi2: float = Field(14.16, gt=0, description="Mahalanobis gate on center distance (3 dof, 99.7 %)")
    min_iou: float = Field(0.25, ge=0, le=1, description="3D box IoU that associates even outside the gate")
    min_label_compat: float = Field(0.4, ge=0, le=1, description="Label compatibility needed to associate")
    synonym_compat: float = Field(1.0, ge=0, le=1)
    broader_compat: float = Field(0.7, ge=0, le=1, description="'chair' vs 'office chair' (head noun / broader class)")
    confusable_compat: float = Field(0.5, ge=0, le=1)
    specific_bonus: float = Field(0.5, ge=0, le=1,
                                  description="Share of a broader class's votes credited to a narrower one")
    merge_iou: float = Field(0.3, ge=0, le=1, description="Two tracks overlapping this much (compatible labels) merge")
    merge_chi2: float = Field(7.0, ge=0,
                              description="Two compatible tracks whose centers are this close (Mahalanobis^2) merge")
    young_track_cost: float = Field(0.3, ge=0,
                                    description="Association cost added for a track with one observation (/ n)")
    max_observations_per_object: int = Field(200, ge=2, description="Older observations are thinned beyond this")
    # confirmation / pruning
    min_observations: int = Field(2, ge=1, description="Objects need this many observations to be output")
    min_detection_rate: float = Field(0.2, ge=0, le=1, description="An object is output only while it was detected in "
                                      "at least this share of the depth-camera views that could see it (in view, in "
                                      "range, unoccluded: mapping/camera_view.py); 0 = no negative evidence")
    miss_min_extent_px: float = Field(8.0, ge=0, description="A view counts as a miss only when the object spans this "
                                      "many pixels (smaller / farther objects escape any detector)")
    single_view_min_score: float = Field(0.95, ge=0, le=1.01,
                                         description="A single observation this confident is output anyway (> 1: never)")
    # geometry
    yaw_outlier_deg: float = Field(25.0, gt=0, le=45,
                                   description="Observations off the fused box axis by more are down-weighted")
    huber_k: float = Field(2.0, gt=0, description="Huber threshold (sigmas) of the robust center fit")
    # front
    front_min_confidence: float = Field(0.5, ge=0, le=1, description="has_front when the front confidence reaches this")
    front_prior_weight: float = Field(1.0, ge=0, description="Pseudo-observations against a front in the detector vote")
    free_space_depth_m: float = Field(0.6, gt=0, description="Depth of the strip counted in front of each box side")
    free_space_gap_m: float = Field(0.05, ge=0, description="Gap between a box side and its strip")


class DepthObstaclesConfig(_Strict):
    """The head depth camera's obstacle layer: what a 2D lidar's plane misses (a bicycle's handlebar,
    a table top, a lamp shade) marked in the occupancy grid (mapping/depth_layer.py). Used with the
    2D-lidar front end when the robot has a camera; 3D front ends sort their points into heights already."""

    enabled: bool = Field(True, description="Mark obstacles seen by the depth camera (robot.camera) at each keyframe")
    min_height_m: float = Field(0.10, ge=0, description="Depth points below floor_z + this are floor: above the "
                                "lidar's obstacle_min_height_m, so a head tilt off by 2 degrees at max_range_m "
                                "does not turn the floor into obstacles")
    max_range_m: float = Field(3.0, gt=0, le=20, description="Depth returns farther than this are dropped (noise grows with range)")
    min_range_m: float = Field(0.3, ge=0, description="Depth returns nearer than this are dropped")
    target_points: int = Field(2000, ge=100, le=100_000, description="Pixels sampled per image (a regular stride)")
    max_age_s: float = Field(0.6, gt=0, le=5, description="A keyframe takes the newest depth image at most this old")
    hit_log_odds: float = Field(0.6, gt=0, description="Per sighting; one sighting marks a cell (>= occupied_log_odds)")
    miss_log_odds: float = Field(-0.4, lt=0, description="Per depth ray through the height span seen in a marked cell")
    clear_tolerance_m: float = Field(0.05, ge=0, le=1, description="A ray clears a marked cell when it crosses "
                                     "the cell within this of the span of heights seen there (rays passing over "
                                     "or under an obstacle do not clear it)")
    self_filter_m: float = Field(0.05, ge=0, description="Points within footprint radius + this of base_link are "
                                 "the robot's own body (arms, grippers) and dropped")

    @model_validator(mode="after")
    def _ranges(self) -> "DepthObstaclesConfig":
        if not self.min_range_m < self.max_range_m:
            raise ValueError("min_range_m must be below max_range_m")
        return self


class OccupancyConfig(_Strict):
    """2D log-odds occupancy grid (ROS OccupancyGrid semantics on output)."""

    resolution: float = Field(0.05, gt=0, le=1.0)
    hit_log_odds: float = Field(0.85, gt=0)
    miss_log_odds: float = Field(-0.4, lt=0)
    clamp_min: float = Field(-2.0, lt=0)
    clamp_max: float = Field(3.5, gt=0)
    occupied_log_odds: float = Field(0.5, gt=0, description="Cells at or above are occupied (100)")
    free_log_odds: float = Field(-0.2, lt=0, description="Cells at or below are free (0); in between unknown (-1)")
    max_range_m: float = Field(20.0, gt=0, description="Returns farther than this only clear space up to it")
    floor_z: float = 0.0
    obstacle_min_height_m: float = Field(0.05, ge=0, description="3D points below floor_z + this are floor (free)")
    obstacle_max_height_m: float = Field(1.8, gt=0,
                                         description="3D points above floor_z + this are ignored (robot height)")
    grow_margin_m: float = Field(2.0, gt=0, description="The grid grows by at least this much when points fall outside")
    max_cells: int = Field(50_000_000, gt=0, description="A grid growing beyond this many cells is an error")
    depth: DepthObstaclesConfig = Field(default_factory=DepthObstaclesConfig)

    @model_validator(mode="after")
    def _ordered(self) -> "OccupancyConfig":
        if not self.obstacle_min_height_m < self.obstacle_max_height_m:
            raise ValueError("obstacle_min_height_m must be below obstacle_max_height_m")
        if not self.clamp_min <= self.free_log_odds < self.occupied_log_odds <= self.clamp_max:
            raise ValueError("log-odds must satisfy clamp_min <= free_log_odds < occupied_log_odds <= clamp_max")
        return self


class VoxelConfig(_Strict):
    voxel_size_m: float = Field(0.05, gt=0, le=1.0)
    min_points: int = Field(1, ge=1, description="Points a voxel needs to count as occupied")


class RoomSegmentationConfig(_Strict):
    """Rooms from free space: distance transform + watershed + merging of over-segmented regions."""

    peak_min_distance_m: float = Field(0.6, gt=0, description="Minimum spacing of watershed seeds")
    peak_min_clearance_m: float = Field(0.25, ge=0, description="Seeds need this clearance to the nearest wall")
    door_max_width_m: float = Field(1.6, gt=0, description="Openings wider than this never separate rooms")
    door_ratio: float = Field(0.8, gt=0, le=1,
                              description="Regions merge when opening half-width / smaller clearance peak exceeds this")
    constriction_ratio: float = Field(0.5, gt=0, le=1,
                                      description="door_ratio for openings that are no gap in a wall line")
    door_probe_m: float = Field(0.3, gt=0, description="Obstacles this far beyond an opening's half-width are probed")
    door_wall_tolerance_m: float = Field(0.15, gt=0, description="Distance from the wall line a door's sides may have")
    door_line_fraction: float = Field(0.75, gt=0, le=1,
                                      description="Share of probed obstacles on the wall line, one side")
    door_line_fraction_other: float = Field(0.35, ge=0, le=1, description="The same share on the other side")
    wall_max_thickness_m: float = Field(0.2, gt=0, description="Non-free structures thinner than this are walls")
    furniture_max_area_m2: float = Field(4.0, ge=0,
                                         description="Compact free-standing blobs up to this size count as floor")
    outline_margin_m: float = Field(0.15, ge=0,
                                    description="Thin cells this close to a blob's thick part are its outline")
    wall_min_length_m: float = Field(0.5, ge=0,
                                     description="A blob with more thin cells than this (as length) is a wall")
    speck_max_area_m2: float = Field(0.05, ge=0, description="Isolated non-free specks up to this size count as floor")
    min_room_area_m2: float = Field(2.0, ge=0, description="Smaller regions join a neighbour or are dropped")
    polygon_tolerance_m: float = Field(0.1, ge=0, description="Douglas-Peucker tolerance of room outlines")
    # with the robot's path (keyframe positions) given: which regions are rooms at all
    path_min_keyframes: int = Field(1, ge=1, description="A region holding this many keyframe positions is a room "
                                                         "(the robot was in it)")
    unvisited_max_open_boundary: float = Field(0.5, ge=0, le=1,
                                               description="A region the path never entered is a room only when at "
                                                           "most this share of its outline faces unknown or stray free "
                                                           "cells (the rest: walls or other rooms)")
    unvisited_min_solid_fraction: float = Field(0.8, ge=0, le=1,
                                                description="... and at least this share of its free cells is solid "
                                                            "free space, not thin ray fans (through a window)")
    solid_radius_m: float = Field(0.15, gt=0, description="Free cells covered by a free disk of this radius are solid")
    stray_min_open_boundary: float = Field(0.5, ge=0, le=1,
                                           description="Before merging, an unvisited region with more of its outline "
                                                       "open than this is stray free space and joins no room")
    outline_wall_tolerance_m: float = Field(0.1, ge=0, le=0.5,
                                            description="Outline cells this close to an occupied cell count as wall "
                                                        "(the gaps between a wall's hits)")


class MappingMapsConfig(_Strict):
    """The map-layer settings as one section."""

    objects: ObjectFusionConfig = ObjectFusionConfig()
    occupancy: OccupancyConfig = OccupancyConfig()
    voxels: VoxelConfig = VoxelConfig()
    rooms: RoomSegmentationConfig = RoomSegmentationConfig()
