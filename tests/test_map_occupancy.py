"""Occupancy grid: ray casting known answers, height bands, rebuild, Nav2 PGM/YAML files, OccupancyGrid."""

from __future__ import annotations

import math

import numpy as np
import pytest
import yaml

from mapg_robot.config.mapping_maps import OccupancyConfig
from mapg_robot.mapping.occupancy import (
    PGM_FREE,
    PGM_OCCUPIED,
    PGM_UNKNOWN,
    GridView,
    OccupancyError,
    OccupancyGridMap,
    load_map,
    save_map,
)
from mapg_robot.msgs.geometry import se2_matrix
from mapg_robot.msgs.nav import occupancy_grid_to_numpy


def wall_scan(x_wall: float = 2.0, half_width: float = 0.5, n: int = 41) -> np.ndarray:
    """Returns of a beam fan from the origin hitting a wall x = x_wall over |y| <= half_width."""
    y = np.linspace(-half_width, half_width, n)
    return np.column_stack([np.full(n, x_wall), y])


def fixed_grid(**kw) -> OccupancyGridMap:
    return OccupancyGridMap(0.05, OccupancyConfig(**kw), origin_xy=(-1.0, -1.0), shape=(40, 80))  # x -1..3, y -1..1


def test_ray_casting_wall_at_2_m():
    m = fixed_grid()
    m.insert((0.025, 0.025), wall_scan(2.025))  # sensor at a cell centre, wall through the cell centres of x = 2.0..2.05
    g = m.view()
    row = g.cells_of([[0.0, 0.025]])[0][0]
    xs = g.origin_xy[0] + (np.arange(g.shape[1]) + 0.5) * g.resolution
    line = g.grid[row]
    assert np.all(line[(xs > 0.0) & (xs < 2.0)] == 0)  # before the wall: free
    assert line[np.argmin(np.abs(xs - 2.025))] == 100  # at the wall: occupied
    assert np.all(line[xs > 2.05] == -1)  # behind it: unknown
    assert np.all(line[xs < 0.0] == -1)  # behind the sensor: unknown
    assert np.all(g.grid[g.cells_of([[1.0, 0.9]])] == -1)  # outside the fan: unknown


def test_log_odds_accumulate_and_clamp():
    m = fixed_grid(hit_log_odds=1.0, miss_log_odds=-0.5, clamp_max=2.5, clamp_min=-1.0)
    for _ in range(5):
        m.insert((0.025, 0.025), wall_scan(2.025))
    r, c = m.view().cells_of([[2.025, 0.025], [1.0, 0.025]])
    assert m.log_odds[r[0], c[0]] == pytest.approx(2.5)  # clamped after 5 hits
    assert m.log_odds[r[1], c[1]] == pytest.approx(-1.0)  # one miss per scan per cell, clamped
    # a later miss through the wall cell wins back slowly
    m.insert((0.025, 0.025), np.array([[2.6, 0.025]]))
    assert m.log_odds[r[0], c[0]] == pytest.approx(2.0)


def test_height_bands_and_max_range():
    cfg = dict(floor_z=0.0, obstacle_min_height_m=0.05, obstacle_max_height_m=1.8, max_range_m=3.0)
    m = fixed_grid(**cfg)
    pts = np.array([[1.0, 0.025, 0.01],  # floor: free, no hit
                    [1.5, 0.525, 0.5],  # obstacle
                    [2.0, -0.475, 2.5],  # above the robot: ignored
                    [2.9, 0.025 - 0.3, 1.0]])  # obstacle
    m.insert(np.array([0.025, 0.025, 1.2]), pts)
    v = m.view()
    assert v.values_at([[1.0, 0.025], [1.5, 0.525], [2.0, -0.475], [2.9, -0.275]]).tolist() == [0, 100, -1, 100]
    far = fixed_grid(**cfg)
    far.insert((0.025, 0.025), np.array([[10.0, 0.025]]))  # beyond max range: clears space up to 3 m only
    assert far.view().values_at([[2.9, 0.025], [3.0 - 1e-6, 0.025]]).tolist() == [0, 0]
    assert np.count_nonzero(far.grid() == 100) == 0


def test_growing_grid_and_bad_input():
    m = OccupancyGridMap(0.05)
    assert m.shape == (0, 0)
    m.insert(se2_matrix(0.0, 0.0, 0.0), wall_scan(2.0))
    m.insert((-5.0, 3.01), np.array([[-7.0, 3.01]]))
    ox, oy = m.origin_xy
    assert ox <= -7.0 and oy <= -0.5 and ox + m.shape[1] * 0.05 >= 2.0
    # the return at x = -7.0 lies on a cell edge: the cell behind it (centre -7.025, inside the obstacle) is
    # occupied, the one in front (centre -6.975, on the ray's side of the surface) free
    assert list(m.view().values_at([[-7.025, 3.01], [-6.975, 3.01]])) == [100, 0]
    with pytest.raises(OccupancyError, match="shape"):
        m.insert((0, 0), np.zeros((3, 4)))
    m.insert((0, 0), np.array([[np.nan, 1.0], [np.inf, 0.0]]))  # non-finite returns are skipped
    with pytest.raises(OccupancyError):
        OccupancyGridMap(0.05, origin_xy=(0.0, 0.0))


def test_rebuild_follows_reoptimised_keyframes():
    m = OccupancyGridMap(0.05)
    scan_kf = wall_scan(2.0)  # wall 2 m ahead of the keyframe
    m.add_keyframe(3, se2_matrix(0.0, 0.0, 0.0), scan_kf, origin_keyframe=(0.1, 0.0, 0.3))
    assert m.view().values_at([[2.025, 0.0]])[0] == 100
    m.rebuild({3: se2_matrix(1.0, 0.0, math.pi / 2)})  # keyframe moved 1 m along x and turned left
    v = m.view()
    assert v.values_at([[1.025, 2.025]])[0] == 100  # the wall is now 2 m along +y of (1, 0)
    assert v.values_at([[2.025, 0.0]])[0] == -1  # and gone from its old place


def test_pgm_yaml_round_trip_and_nav2_semantics(tmp_path):
    g = np.full((3, 4), -1, dtype=np.int8)
    g[0, 0], g[0, 1], g[2, 3] = 0, 100, 0  # row 0 = lowest y
    pgm, yml = save_map(GridView(g, 0.05, (-1.5, 2.0)), tmp_path / "map")
    meta = yaml.safe_load(yml.read_text())
    assert meta["image"] == "map.pgm" and meta["mode"] == "trinary" and meta["origin"] == [-1.5, 2.0, 0.0]
    data = pgm.read_bytes()
    assert data.startswith(b"P5\n")
    img = np.frombuffer(data[-12:], dtype=np.uint8).reshape(3, 4)
    assert img[2, 0] == PGM_FREE and img[2, 1] == PGM_OCCUPIED and img[0, 3] == PGM_FREE  # first PGM row = top
    assert img[1, 1] == PGM_UNKNOWN
    # Nav2 map_server (trinary): occ = 1 - pixel / 255; occupied if occ > occupied_thresh, free if occ < free_thresh
    occ = 1.0 - np.array([PGM_FREE, PGM_OCCUPIED, PGM_UNKNOWN]) / 255.0
    assert occ[0] < meta["free_thresh"] and occ[1] > meta["occupied_thresh"]
    assert meta["free_thresh"] <= occ[2] <= meta["occupied_thresh"]  # 205 reads back as unknown
    back = load_map(yml)
    assert np.array_equal(back.grid, g) and back.resolution == 0.05 and back.origin_xy == (-1.5, 2.0)
    assert not list(tmp_path.glob(".*tmp"))  # atomic writes leave no temp files


def test_load_map_reads_other_map_server_files(tmp_path):
    (tmp_path / "m.pgm").write_bytes(b"P2\n# ascii\n3 1\n255\n0 128 255\n")
    (tmp_path / "m.yaml").write_text("image: m.pgm\nresolution: 0.1\norigin: [1, 2, 0]\nnegate: 1\n"
                                     "occupied_thresh: 0.65\nfree_thresh: 0.25\n")
    v = load_map(tmp_path / "m.yaml")  # negate: white = occupied
    assert v.grid.tolist() == [[0, -1, 100]]
    with pytest.raises(OccupancyError, match="map_server YAML"):
        (tmp_path / "bad.yaml").write_text("foo: 1\n")
        load_map(tmp_path / "bad.yaml")
    with pytest.raises(OccupancyError, match="truncated"):
        (tmp_path / "t.pgm").write_bytes(b"P5\n4 4\n255\n\x00\x00")
        (tmp_path / "t.yaml").write_text("image: t.pgm\nresolution: 0.1\norigin: [0, 0, 0]\n")
        load_map(tmp_path / "t.yaml")


def test_to_msg_is_a_ros_occupancy_grid(tmp_path):
    m = fixed_grid()
    m.insert((0.025, 0.025), wall_scan(2.025))
    msg = m.to_msg(1_700_000_000_000_000_000)
    assert msg.header.frame_id == "map" and msg.info.width == 80 and msg.info.height == 40
    grid, res, origin = occupancy_grid_to_numpy(msg)
    assert np.array_equal(grid, m.grid()) and res == pytest.approx(0.05) and origin == pytest.approx((-1.0, -1.0))
    assert set(np.unique(grid).tolist()) <= {-1, 0, 100}
    pgm, yml = m.save(tmp_path / "scan.yaml")
    assert pgm.name == "scan.pgm" and np.array_equal(load_map(yml).grid, m.grid())


def test_runaway_growth_and_malformed_files_are_errors(tmp_path):
    m = OccupancyGridMap(0.05, OccupancyConfig(max_cells=1_000_000))
    m.insert((0.0, 0.0), wall_scan(2.0))
    with pytest.raises(OccupancyError, match="max_cells"):
        m.insert((5000.0, 0.0), wall_scan(5002.0))  # a wrong pose far away
    (tmp_path / "m.yaml").write_text("image: m.pgm\nresolution: fine\norigin: [0, 0, 0]\n")
    with pytest.raises(OccupancyError, match="malformed"):
        load_map(tmp_path / "m.yaml")
    (tmp_path / "x.pgm").write_bytes(b"P5\nwide 4\n255\n")
    (tmp_path / "x.yaml").write_text("image: x.pgm\nresolution: 0.1\norigin: [0, 0, 0]\n")
    with pytest.raises(OccupancyError, match="not a PGM"):
        load_map(tmp_path / "x.yaml")


def test_map_configs_forbid_unknown_keys_and_check_order():
    from pydantic import ValidationError

    from mapg_robot.config.mapping_maps import MappingMapsConfig

    cfg = MappingMapsConfig.model_validate({"occupancy": {"resolution": 0.1}, "objects": {"min_observations": 3}})
    assert cfg.occupancy.resolution == 0.1 and cfg.objects.min_observations == 3 and cfg.rooms.door_ratio == 0.8
    with pytest.raises(ValidationError):
        MappingMapsConfig.model_validate({"occupancy": {"resolutoin": 0.1}})
    with pytest.raises(ValidationError, match="obstacle_min_height_m"):
        OccupancyConfig(obstacle_min_height_m=2.0, obstacle_max_height_m=1.0)


def test_the_swept_footprint_is_free_evidence_that_moves_with_its_keyframe():
    m = OccupancyGridMap(config=OccupancyConfig(), origin_xy=(-2.0, -2.0), shape=(80, 80))
    m.add_keyframe(0, np.eye(4), wall_scan(3.0), origin_keyframe=(0.3, 0.0, 0.0))  # a lidar at the base's front
    assert m.view().values_at([[0.0, 0.0]])[0] == -1  # its forward rays never see under the base
    path = np.column_stack([np.linspace(-1.0, 0.0, 11), np.zeros(11)])  # the base came from x = -1
    m.add_footprint(0, path, 0.3)
    v = m.view()
    assert np.all(v.values_at([[0.0, 0.0], [-1.0, 0.0], [-0.5, 0.2], [0.0, -0.2]]) == 0)
    assert np.all(v.values_at([[-0.5, 0.4], [0.0, -0.45], [-1.4, 0.0]]) == -1)  # outside the 0.3 m swept band
    m.rebuild({0: se2_matrix(0.0, 1.0, 0.0)})  # the keyframe moved 1 m in +y: the band follows it
    v = m.view()
    assert v.values_at([[-0.5, 1.0]])[0] == 0 and v.values_at([[-0.5, 0.0]])[0] == -1
    m.insert([0.0, 1.0], np.array([[-0.5 + 0.025, 1.0 + 0.025]]))  # one hit: the footprint's free evidence
    m.insert([0.0, 1.0], np.array([[-0.5 + 0.025, 1.0 + 0.025]]))  # is two misses, repeated hits win
    assert m.view().values_at([[-0.5, 1.0]])[0] == 100
    with pytest.raises(OccupancyError, match="keyframe 7 has no scan"):
        m.add_footprint(7, path, 0.3)


def test_walls_are_not_fattened_toward_the_robot():
    """A wall at x = w anywhere inside a cell: the occupied cells start where a map drawn from the geometry
    starts them (the first cell whose centre is behind the surface), so over many offsets the wall face
    is where it is on average; marking the cell holding each return put it 2.5 cm nearer on 5 cm cells."""
    bias = []
    for w in np.linspace(1.5, 1.55, 20, endpoint=False):
        m = fixed_grid()
        for _ in range(3):
            m.insert((0.0, 0.0), wall_scan(w, half_width=0.2, n=9))
        v = m.view()
        xs = np.arange(-0.975, 2.0, 0.05)
        row = v.values_at(np.column_stack([xs, np.full(xs.size, 0.01)]))
        face = xs[np.argmax(row == 100)] - 0.025  # the near edge of the first occupied cell along y = 0
        bias.append(w - face)
    assert abs(float(np.mean(bias))) < 0.006 and float(np.max(np.abs(bias))) <= 0.025 + 1e-9
