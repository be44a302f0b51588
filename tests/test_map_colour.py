"""Object colours from the head camera: naming, box projection, occlusion, votes, and the mapping stack end to end."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from mapg_robot.mapping.colour import (ColourConfig, box_rect, colour_attributes, detection_colours, name_colour,
                                       srgb_to_linear)
from mapg_robot.mapping.objects import ObjectFusion, ObjectFusionError
from mapg_robot.msgs.detections import Detection
from tests.conftest import REPO

K = np.array([[100.0, 0.0, 79.5], [0.0, 100.0, 44.5], [0.0, 0.0, 1.0]])  # 160 x 90 pinhole
W, H = 160, 90


def box_at(x: float, y: float, z: float, size=(0.5, 0.5, 0.5), label: str = "chair", score: float = 0.9) -> Detection:
    """A detection whose box is axis-aligned in the camera optical frame (z forward)."""
    T = np.eye(4)
    T[:3, 3] = (x, y, z)
    return Detection([(label, score)], T, np.array(size, dtype=float))


@pytest.mark.parametrize("name", ["white", "black", "red", "blue", "green", "yellow", "brown", "grey"])
def test_a_table_colour_under_typical_shading_gets_its_own_name(name):
    from mapg_robot.grounding import lexical

    albedo = lexical._colors()["rgb"][name]
    cfg = ColourConfig()
    got = name_colour(albedo * cfg.exposure_gain, cfg)
    assert got is not None and got[0] == name and got[1] < 1e-6


def test_srgb_images_are_decoded_before_naming():
    assert srgb_to_linear(np.array([0.0, 0.04045, 1.0])) == pytest.approx([0.0, 0.04045 / 12.92, 1.0])
    mid = srgb_to_linear(np.array([0.5]))[0]
    assert mid == pytest.approx(0.214, abs=1e-3)  # sRGB 0.5 is ~21 % linear light
    cfg = ColourConfig(linear_image=False)
    grey = np.full(3, 0.50 * cfg.exposure_gain)
    assert name_colour(grey, ColourConfig())[0] == "grey"
    assert name_colour(grey, cfg)[0] != "grey"  # the same pixel read as sRGB is darker linear light


def test_a_colour_far_from_every_name_gets_none():
    assert name_colour(np.array([0.0, 1.0, 0.0]), ColourConfig(max_delta_e=5.0)) is None


def test_box_projection_is_the_pinhole_rectangle_of_its_corners():
    T = np.eye(4)
    T[:3, 3] = (0.0, 0.0, 2.0)
    rect, centre = box_rect(T, np.array([0.4, 0.2, 0.0]), K, W, H)
    # corners at x = +-0.2, y = +-0.1, z = 2 -> u = 79.5 +- 10, v = 44.5 +- 5
    assert rect == pytest.approx([69.5, 39.5, 89.5, 49.5])
    assert centre == pytest.approx([79.5, 44.5])
    T[2, 3] = 0.05  # a corner behind the image plane
    assert box_rect(T, np.array([0.4, 0.2, 0.4]), K, W, H) is None
    T[:3, 3] = (30.0, 0.0, 2.0)  # off the image
    assert box_rect(T, np.array([0.4, 0.2, 0.4]), K, W, H) is None


def paint(img: np.ndarray, det: Detection, rgb) -> None:
    rect, _ = box_rect(det.T_frame_box, det.size_xyz, K, W, H)
    u0, v0, u1, v1 = np.clip(np.round(rect).astype(int), 0, [W - 1, H - 1, W - 1, H - 1])
    img[v0:v1 + 1, u0:u1 + 1] = rgb


def test_each_detection_takes_the_median_colour_of_its_box_and_nearer_boxes_occlude():
    g = ColourConfig().exposure_gain
    from mapg_robot.grounding import lexical

    rgb = {n: np.round(lexical._colors()["rgb"][n] * g * 255).astype(np.uint8) for n in ("white", "red", "blue")}
    img = np.zeros((H, W, 3), np.uint8)
    img[:] = rgb["white"]  # the wall
    far = box_at(0.0, 0.0, 4.0, size=(1.6, 0.8, 0.4))  # a table, partly behind the chair
    near = box_at(0.1, 0.0, 2.0, size=(0.3, 0.3, 0.3))  # the chair, in front of the table's centre
    small = box_at(-1.2, 0.0, 3.0)
    paint(img, far, rgb["red"])
    paint(img, near, rgb["blue"])
    paint(img, small, rgb["blue"])
    img[42:47, 77:82] = rgb["white"]  # a small highlight on the chair: the median ignores it
    got = detection_colours(img, K, np.eye(4), [far, near, small, box_at(0.0, 0.0, -1.0)])
    assert got == ["red", "blue", "blue", None]
    # without the occlusion rule the chair would colour the table's centre blue
    hidden = detection_colours(img, K, np.eye(4), [far, box_at(0.0, 0.0, 2.0, size=(1.4, 0.7, 0.3))])
    assert hidden[0] is None  # every central pixel of the table is behind the nearer box


def render_lamp(rgb_lamp, rgb_wall):
    """A floor lamp 3 m ahead (optical frame: x right, y down, z forward): a 6 cm pole under a 30 cm
    shade, in front of a wall at 3.4 m; its detection box is 0.36 x 1.6 x 0.36 (y is down)."""
    img = np.empty((H, W, 3), np.uint8)
    img[:] = rgb_wall
    depth = np.full((H, W), 3.4, np.float32)
    v, u = np.mgrid[0:H, 0:W]
    x, y = (u - K[0, 2]) / K[0, 0] * 3.0, (v - K[1, 2]) / K[1, 1] * 3.0  # where a pixel's ray meets z = 3
    pole = (np.abs(x) <= 0.03) & (y > -0.5) & (y <= 0.8)
    shade = (np.abs(x) <= 0.18) & (y >= -0.8) & (y <= -0.5)
    img[pole | shade] = rgb_lamp
    depth[pole | shade] = 3.0
    return img, depth, box_at(0.0, 0.0, 3.0, size=(0.36, 1.6, 0.36))


def test_with_depth_a_thin_lamp_takes_its_own_colour_not_the_wall_behind_it():
    from mapg_robot.grounding import lexical

    g = ColourConfig().exposure_gain
    rgb = {n: np.round(lexical._colors()["rgb"][n] * g * 255).astype(np.uint8) for n in ("white", "black", "yellow")}
    for name in ("black", "yellow"):
        img, depth, lamp = render_lamp(rgb[name], rgb["white"])
        assert detection_colours(img, K, np.eye(4), [lamp]) == ["white"]  # the middle of its rectangle is wall
        assert detection_colours(img, K, np.eye(4), [lamp], depth_m=depth) == [name]
    # a stereo camera's holes: under half the rectangle with a depth -> the rectangle method
    holes = depth.copy()
    holes[:, ::4] = np.nan
    holes[::2, :] = np.nan
    assert detection_colours(img, K, np.eye(4), [lamp], depth_m=holes) == ["white"]
    # a depth image of another size (not registered to this image) is not used
    assert detection_colours(img, K, np.eye(4), [lamp], depth_m=depth[:-1]) == ["white"]


def test_with_depth_the_wall_in_the_far_part_of_a_noisy_box_is_left_out():
    """The lamp in a corner: the wall 12 cm behind the pole is inside the (shrunk) box, but beyond
    its center along the line of sight: the camera sees the lamp's near side."""
    from mapg_robot.grounding import lexical

    g = ColourConfig().exposure_gain
    rgb = {n: np.round(lexical._colors()["rgb"][n] * g * 255).astype(np.uint8) for n in ("white", "black")}
    img, depth, lamp = render_lamp(rgb["black"], rgb["white"])
    depth[depth > 3.0] = 3.12
    assert detection_colours(img, K, np.eye(4), [lamp], ColourConfig(far_side_margin=10.0), depth_m=depth) == ["white"]
    assert detection_colours(img, K, np.eye(4), [lamp], depth_m=depth) == ["black"]


def test_with_depth_the_floor_under_a_box_and_nearer_objects_are_left_out():
    from mapg_robot.grounding import lexical

    g = ColourConfig().exposure_gain
    rgb = {n: np.round(lexical._colors()["rgb"][n] * g * 255).astype(np.uint8) for n in ("white", "red", "blue", "grey")}
    img = np.empty((H, W, 3), np.uint8)
    img[:] = rgb["white"]
    depth = np.full((H, W), 5.0, np.float32)
    table = box_at(0.0, 0.0, 4.0, size=(1.6, 0.8, 0.4))
    rect, _ = box_rect(table.T_frame_box, table.size_xyz, K, W, H)
    u0, v0, u1, v1 = np.round(rect).astype(int)
    img[v0:v1 + 1, u0:u1 + 1] = rgb["red"]
    depth[v0:v1 + 1, u0:u1 + 1] = 4.0
    img[v0 + (v1 - v0) // 2:v1 + 1, u0:u1 + 1] = rgb["grey"]  # the lower half of the rectangle is floor far behind
    depth[v0 + (v1 - v0) // 2:v1 + 1, u0:u1 + 1] = 6.0
    img[v0:v1 + 1, u0:u0 + 30] = rgb["blue"]  # a nearer chair covers the table's left third
    depth[v0:v1 + 1, u0:u0 + 30] = 2.0
    assert detection_colours(img, K, np.eye(4), [table], depth_m=depth) == ["red"]


def test_with_depth_a_table_is_the_colour_of_its_top_and_up_comes_from_the_caller():
    """A table 4 m ahead seen edge-on by a level camera (optical y is down): a 6 cm red top over two
    black legs, the wall far behind; the top is within the box's upper end (no shrink there)."""
    from mapg_robot.grounding import lexical

    g = ColourConfig().exposure_gain
    rgb = {n: np.round(lexical._colors()["rgb"][n] * g * 255).astype(np.uint8) for n in ("white", "red", "black")}
    img = np.empty((H, W, 3), np.uint8)
    img[:] = rgb["white"]
    depth = np.full((H, W), 6.0, np.float32)
    v, u = np.mgrid[0:H, 0:W]
    x, y = (u - K[0, 2]) / K[0, 0] * 4.0, (v - K[1, 2]) / K[1, 1] * 4.0
    top = (np.abs(x) <= 0.8) & (y >= -0.4) & (y <= -0.34)
    legs = (np.abs(np.abs(x) - 0.62) <= 0.01) & (y > -0.34) & (y <= 0.4)  # one pixel column each
    img[top], img[legs] = rgb["red"], rgb["black"]
    depth[top | legs] = 4.0
    table = box_at(0.0, 0.0, 4.0, size=(1.6, 0.8, 0.8))
    assert detection_colours(img, K, np.eye(4), [table], depth_m=depth) == ["red"]
    # told that up is +y (a camera upside down), the red top is in the bottom's floor gap: the legs remain
    flipped = detection_colours(img, K, np.eye(4), [table], ColourConfig(floor_gap_m=0.1), depth_m=depth,
                                up=np.array([0.0, 1.0, 0.0]))
    assert flipped == ["black"]


def test_votes_need_a_majority_to_become_an_attribute():
    assert colour_attributes({"white": 2.0, "grey": 1.0}) == {"color": "white", "color_confidence": "0.67",
                                                             "color_votes": "white:0.67,grey:0.33"}
    # no majority: no colour, but the shares stay (grounding reads them as a distribution)
    assert colour_attributes({"white": 1.0, "grey": 1.0, "red": 1.0}) == {"color_votes": "grey:0.33,red:0.33,white:0.33"}
    assert colour_attributes({"red": 3.0}) == {"color": "red", "color_confidence": "1.00"}
    assert colour_attributes({"a": 5.0, "b": 4.0, "c": 3.0, "d": 2.0, "e": 1.0})["color_votes"].count(":") == 4
    assert colour_attributes({}) == {}


def test_fusion_votes_colours_across_views_and_checks_their_count():
    f = ObjectFusion()
    eye = np.eye(4)
    t0 = 1_700_000_000_000_000_000
    views = [["brown"], ["brown"], [None], ["white"], ["brown"]]
    for k, cols in enumerate(views):
        d = Detection([("chair", 0.8)], eye.copy(), np.array([0.5, 0.5, 0.9]))
        d.T_frame_box[:3, 3] = (2.0, 1.0, 0.45)
        f.add_detections(t0 + k * 500_000_000, 0, eye, eye, [d], colours=cols)
    (obj,) = f.objects()
    assert obj.attributes == {"color": "brown", "color_confidence": "0.75", "color_votes": "brown:0.75,white:0.25"}
    with pytest.raises(ObjectFusionError, match="2 colours for 1 detections"):
        f.add_detections(t0 + 9 * 500_000_000, 0, eye, eye, [d], colours=["red", "red"])


@pytest.fixture(scope="module")
def mapped(tmp_path_factory):
    """The mapping stack fed a 12 s simulated log in-process (RGB images decoded for colours)."""
    from mapg_robot.calibration import load_calibration
    from mapg_robot.config.app import load_config
    from mapg_robot.logio.reader import read_messages
    from mapg_robot.mapping.pipeline import Mapper
    from mapg_robot.msgs.typestore import deserialize

    log = tmp_path_factory.mktemp("colourlog") / "s5.mcap"
    subprocess.run([sys.executable, "-m", "mapg_robot", "sim", "--seed", "5", "--duration", "12", "--out", str(log)],
                   check=True, capture_output=True, cwd=REPO, timeout=300)
    cfg = load_config(None)
    mp = Mapper(cfg, load_calibration(cfg.robot.id))
    assert not mp.ignores(cfg.robot.camera.rgb_topic) and not mp.ignores(cfg.robot.camera.depth_topic)  # depth layer
    maps = cfg.mapping.maps.model_copy(update={"occupancy": cfg.mapping.maps.occupancy.model_copy(
        update={"depth": cfg.mapping.maps.occupancy.depth.model_copy(update={"enabled": False})})})
    no_depth = cfg.model_copy(update={"mapping": cfg.mapping.model_copy(update={"maps": maps})})
    assert Mapper(no_depth, load_calibration(cfg.robot.id)).ignores(cfg.robot.camera.depth_topic)
    for m in read_messages(log):
        if not mp.ignores(m.topic):
            mp.feed(m.topic, deserialize(m.cdr, m.msgtype), m.log_time_ns)
    graph = mp.finish()
    return mp, graph, json.loads(log.with_suffix(".gt.json").read_text())


def test_mapped_objects_carry_colours_that_match_the_simulator(mapped):
    from mapg_robot.eval.objects import aligned_object_quality
    from mapg_robot.scenegraph.groundtruth import from_groundtruth

    mp, graph, gt_doc = mapped
    gt = from_groundtruth(gt_doc)
    assert mp.stats.detections_coloured > 0.5 * mp.stats.detections_anchored
    assert all(0.5 <= float(o.attributes["color_confidence"]) <= 1.0 for o in graph.objects.values() if "color" in o.attributes)
    ref = np.array(gt_doc["trajectory"], dtype=float)
    q = aligned_object_quality(list(graph.objects.values()), mp.trajectory_tum(), list(gt.objects.values()), ref)
    named = [(graph.objects[m.mapped_id].attributes.get("color"), gt.objects[m.gt_id].attributes["color"])
             for m in q.matches]
    coloured = [(a, b) for a, b in named if a]
    assert len(coloured) >= 0.6 * len(named) and len(named) >= 5
    assert sum(a == b for a, b in coloured) >= 0.6 * len(coloured)


def test_each_lidar_casts_its_rays_from_its_own_mount_and_the_base_clears_its_path(mapped):
    mp, _, _ = mapped
    mounts = np.array(sorted(tuple(mp.static_tf.T_base(l.frame_id)[:2, 3]) for l in mp.cfg.robot.lidars_2d))
    assert np.linalg.norm(mounts[0] - mounts[1]) > 0.2  # two lidars, apart
    for kf in mp.keyframes[1:]:
        scans = [s for s in mp.occupancy._keyframes[kf.id][1] if not s.fill]  # looks (new_space.py) aside
        assert len(scans) == 2
        origins = np.array(sorted(tuple(s.origin_kf[:2]) for s in scans))
        assert np.abs(origins - mounts).max() < 0.05  # deskewed to the keyframe stamp: the base moves a few cm
    view = mp.occupancy.view()
    path = np.array([kf.T_map_base[:2, 3] for kf in mp.keyframes])
    assert np.all(view.values_at(path) == 0)  # every keyframe pose is free
