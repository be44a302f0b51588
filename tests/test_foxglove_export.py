"""foxglove_msgs definitions and `mapg export foxglove`: the MCAP read back decodes to the scene graph.

Every message is decoded twice: with the project's typestore (rosbags) and with Foxglove's
own ros2msg parser and CDR decoder (mcap_ros2), which knows nothing of our .msg files except
the schema text written into the MCAP, as Foxglove itself reads it.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest

from mapg_robot.calibration import load_calibration
from mapg_robot.eval.trajectory import load_tum, write_tum
from mapg_robot.logio.reader import read_messages
from mapg_robot.mapping.map_store import write_map_dir
from mapg_robot.mapping.occupancy import load_map, save_map
from mapg_robot.msgs.geometry import ns_from_stamp, pose_to_matrix, yaw_of
from mapg_robot.msgs.nav import occupancy_grid_to_numpy
from mapg_robot.msgs.typestore import MSG_DEFS_DIR, deserialize, msg_class, msgdef, rihs01, serialize
from mapg_robot.scenegraph import ObjectNode, RoomNode, SceneGraph, from_groundtruth
from mapg_robot.viz.foxglove_export import NO_ROOM_RGBA, export_foxglove, room_colours, scene_update_msg
from tests.conftest import REPO
from tests.test_cli import one_sentence_error, run

GT = REPO / "logs" / "default.gt.json"
FOXGLOVE_TYPES = sorted(f"foxglove_msgs/msg/{p.stem}" for p in (MSG_DEFS_DIR / "foxglove_msgs").glob("*.msg"))


def _angle_diff(a: float, b: float) -> float:
    return abs(math.atan2(math.sin(a - b), math.cos(a - b)))


# --------------------------------------------------------------------------- bundled definitions
def test_bundled_foxglove_types_are_the_ones_the_scene_needs():
    need = {"SceneUpdate", "SceneEntity", "SceneEntityDeletion", "ArrowPrimitive", "CubePrimitive",
            "SpherePrimitive", "CylinderPrimitive", "LinePrimitive", "TriangleListPrimitive", "TextPrimitive",
            "ModelPrimitive", "KeyValuePair", "Color", "Grid", "PackedElementField", "Vector2", "Point2"}
    assert {t.rsplit("/", 1)[1] for t in FOXGLOVE_TYPES} == need


@pytest.mark.parametrize("msgtype", FOXGLOVE_TYPES)
def test_foxglove_type_hash_and_schema(msgtype):
    assert re.fullmatch(r"RIHS01_[0-9a-f]{64}", rihs01(msgtype))
    assert msgdef(msgtype).strip()


def test_foxglove_hashes_are_pinned():
    # Computed by rosbags from the verbatim upstream files (rosbags' RIHS01 is checked against
    # ROS's own value in test_msgs_typestore). Any edit of a field, type or order changes these.
    assert rihs01("foxglove_msgs/msg/SceneUpdate") == (
        "RIHS01_48c640ae3c3c25188e497ddea0ea11c2e189b50db3ef425f2c518d2355e5ff60")
    assert len({rihs01(t) for t in FOXGLOVE_TYPES}) == len(FOXGLOVE_TYPES)
    entity = [f for f in msg_class("foxglove_msgs/msg/SceneEntity").__dataclass_fields__ if not f.startswith("__")]
    assert entity == ["timestamp", "frame_id", "id", "lifetime", "frame_locked", "metadata", "arrows", "cubes",
                      "spheres", "cylinders", "lines", "triangles", "texts", "models"]


def _decode_independently(msgtype: str, cdr: bytes):
    """Decode CDR with Foxglove's mcap_ros2 parser, given only our ros2msg schema text."""
    from mcap.records import Schema
    from mcap_ros2.decoder import DecoderFactory

    schema = Schema(id=1, name=msgtype, encoding="ros2msg", data=msgdef(msgtype).encode())
    return DecoderFactory().decoder_for("cdr", schema)(cdr)


def test_every_primitive_round_trips_through_cdr():
    T = lambda n: msg_class(f"foxglove_msgs/msg/{n}")  # noqa: E731
    G = lambda n: msg_class(f"geometry_msgs/msg/{n}")  # noqa: E731
    pose = G("Pose")(position=G("Point")(x=1.5, y=-2.0, z=0.25),
                     orientation=G("Quaternion")(x=0.0, y=0.0, z=math.sin(0.3), w=math.cos(0.3)))
    red = T("Color")(r=1.0, g=0.0, b=0.0, a=0.5)
    v3 = G("Vector3")(x=0.4, y=0.5, z=0.6)
    pts = [G("Point")(x=float(i), y=2.0 * i, z=-1.0) for i in range(3)]
    Line = T("LinePrimitive")
    entity = T("SceneEntity")(
        timestamp=msg_class("builtin_interfaces/msg/Time")(sec=12, nanosec=345),
        frame_id="map", id="e/1", lifetime=msg_class("builtin_interfaces/msg/Duration")(sec=3, nanosec=0),
        frame_locked=True, metadata=[T("KeyValuePair")(key="k", value="v")],
        arrows=[T("ArrowPrimitive")(pose=pose, shaft_length=0.2, shaft_diameter=0.03, head_length=0.1,
                                    head_diameter=0.08, color=red)],
        cubes=[T("CubePrimitive")(pose=pose, size=v3, color=red)],
        spheres=[T("SpherePrimitive")(pose=pose, size=v3, color=red)],
        cylinders=[T("CylinderPrimitive")(pose=pose, size=v3, bottom_scale=1.0, top_scale=0.5, color=red)],
        lines=[Line(type=Line.LINE_LIST, pose=pose, thickness=0.05, scale_invariant=False, points=pts, color=red,
                    colors=[red, red, red], indices=np.array([0, 1, 1, 2], dtype=np.uint32))],
        triangles=[T("TriangleListPrimitive")(pose=pose, points=pts, color=red, colors=[],
                                              indices=np.zeros(0, dtype=np.uint32))],
        texts=[T("TextPrimitive")(pose=pose, billboard=True, font_size=0.2, scale_invariant=False, color=red,
                                  text="fridge 0.93")],
        models=[T("ModelPrimitive")(pose=pose, scale=v3, color=red, override_color=False, url="",
                                    media_type="model/gltf-binary", data=np.arange(5, dtype=np.uint8))])
    Del = T("SceneEntityDeletion")
    update = T("SceneUpdate")(
        deletions=[Del(timestamp=msg_class("builtin_interfaces/msg/Time")(sec=1, nanosec=0), type=Del.ALL, id="")],
        entities=[entity])
    cdr = serialize(update, "foxglove_msgs/msg/SceneUpdate")
    back = deserialize(cdr, "foxglove_msgs/msg/SceneUpdate")
    assert serialize(back, "foxglove_msgs/msg/SceneUpdate") == cdr
    e = back.entities[0]
    assert (e.id, e.frame_locked, e.lifetime.sec, e.texts[0].text) == ("e/1", True, 3, "fridge 0.93")
    assert e.lines[0].indices.tolist() == [0, 1, 1, 2] and e.models[0].data.tolist() == [0, 1, 2, 3, 4]
    assert back.deletions[0].type == 1
    other = _decode_independently("foxglove_msgs/msg/SceneUpdate", cdr)
    oe = other.entities[0]
    assert (oe.id, oe.timestamp.nanosec, oe.cylinders[0].top_scale, oe.arrows[0].head_length) == ("e/1", 345, 0.5, 0.1)
    assert (oe.cubes[0].pose.orientation.z, oe.cubes[0].size.y) == (math.sin(0.3), 0.5)
    assert [p.y for p in oe.triangles[0].points] == [0.0, 2.0, 4.0] and oe.metadata[0].value == "v"

    grid = T("Grid")(timestamp=msg_class("builtin_interfaces/msg/Time")(sec=0, nanosec=0), frame_id="map", pose=pose,
                     column_count=2, cell_size=T("Vector2")(x=0.05, y=0.05), row_stride=2, cell_stride=1,
                     fields=[T("PackedElementField")(name="occupancy", offset=0, type=T("PackedElementField").INT8)],
                     data=np.array([0, 100, 255, 0], dtype=np.uint8))
    g = _decode_independently("foxglove_msgs/msg/Grid", serialize(grid, "foxglove_msgs/msg/Grid"))
    assert (g.column_count, g.fields[0].name, g.fields[0].type, bytes(g.data)) == (2, "occupancy", 2, b"\x00\x64\xff\x00")


# --------------------------------------------------------------------------- export of the GT scene
@pytest.fixture(scope="module")
def gt_scene():
    return (from_groundtruth(GT), load_map(REPO / "logs" / "default.gt.yaml"), load_tum(GT)[::20])


@pytest.fixture(scope="module")
def gt_export(gt_scene, tmp_path_factory):
    graph, view, traj = gt_scene
    out = tmp_path_factory.mktemp("fox") / "scene.mcap"
    res = export_foxglove(out, graph, view, traj, static_tf=load_calibration("ai_worker").edges())
    return res, [(m, deserialize(m.cdr, m.msgtype)) for m in read_messages(out)]


def test_mcap_schemas_and_encodings(gt_export):
    from mcap.reader import make_reader

    res, _ = gt_export
    with open(res.path, "rb") as fh:
        reader = make_reader(fh)
        header, summary = reader.get_header(), reader.get_summary()
    assert header.profile == "ros2"
    types = {summary.channels[c].topic: summary.schemas[summary.channels[c].schema_id].name for c in summary.channels}
    assert types == {"/scene": "foxglove_msgs/msg/SceneUpdate", "/map": "nav_msgs/msg/OccupancyGrid",
                     "/trajectory": "nav_msgs/msg/Path", "/tf": "tf2_msgs/msg/TFMessage",
                     "/tf_static": "tf2_msgs/msg/TFMessage"}
    assert {s.encoding for s in summary.schemas.values()} == {"ros2msg"}
    assert {c.message_encoding for c in summary.channels.values()} == {"cdr"}


def test_every_message_decodes_with_foxglove_decoder(gt_export, gt_scene):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    res, msgs = gt_export
    graph, _, traj = gt_scene
    counts: dict[str, int] = {}
    with open(res.path, "rb") as fh:
        for _, channel, _, decoded in make_reader(fh, decoder_factories=[DecoderFactory()]).iter_decoded_messages():
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
            if channel.topic == "/scene":
                assert len(decoded.entities) == len(graph.objects) + len(graph.rooms)
    assert counts == res.messages == {"/tf_static": 1, "/map": 1, "/scene": 1, "/trajectory": 1, "/tf": len(traj)}
    assert len(msgs) == sum(counts.values())


def test_scene_entities_match_the_scene_graph(gt_export, gt_scene):
    res, msgs = gt_export
    graph, _, traj = gt_scene
    (m, scene), = [(m, msg) for m, msg in msgs if m.topic == "/scene"]
    t0 = int(round(traj[0, 0] * 1e9))
    assert m.log_time_ns == res.stamp_ns == t0
    assert res.entities == len(scene.entities) == len(graph.objects) + len(graph.rooms) == 59
    by_id = {e.id: e for e in scene.entities}
    assert set(by_id) == {f"object/{k}" for k in graph.objects} | {f"room/{k}" for k in graph.rooms}
    colours = room_colours(graph)
    fronts = 0
    for obj in graph.objects.values():
        e = by_id[f"object/{obj.id}"]
        assert e.frame_id == "map" and ns_from_stamp(e.timestamp) == t0 and e.lifetime.sec == 0
        (cube,) = e.cubes
        T = pose_to_matrix(cube.pose)
        np.testing.assert_allclose(T[:3, 3], obj.center, atol=1e-9)
        assert _angle_diff(yaw_of(T), obj.yaw) < 1e-9 and abs(T[2, 2] - 1.0) < 1e-12  # yaw only, z up
        assert (cube.size.x, cube.size.y, cube.size.z) == tuple(float(v) for v in obj.size)
        assert (cube.color.r, cube.color.g, cube.color.b) == colours[obj.room][:3]
        assert e.texts[0].text == f"{obj.label} {obj.label_confidence:.2f}" and e.texts[0].billboard
        assert e.texts[0].pose.position.z > obj.z_max
        meta = {kv.key: kv.value for kv in e.metadata}
        assert meta["id"] == obj.id and meta["room"] == obj.room and meta["has_front"] == str(obj.has_front).lower()
        assert len(e.arrows) == int(obj.has_front)
        if obj.has_front:
            fronts += 1
            A = pose_to_matrix(e.arrows[0].pose)  # tail on the front face, pointing along the object's +x
            np.testing.assert_allclose(A[:3, 3], obj.center + 0.5 * obj.size[0] * obj.front_dir_map, atol=1e-9)
            np.testing.assert_allclose(A[:3, 0], obj.front_dir_map, atol=1e-9)
    assert 0 < fronts < len(graph.objects)
    for room in graph.rooms.values():
        e = by_id[f"room/{room.id}"]
        (line,) = e.lines
        assert line.type == msg_class("foxglove_msgs/msg/LinePrimitive").LINE_LOOP
        np.testing.assert_allclose([[p.x, p.y] for p in line.points], room.polygon)
        assert e.texts[0].text == room.label and (line.color.r, line.color.g, line.color.b) == colours[room.id][:3]


def test_map_path_and_tf_match_their_sources(gt_export, gt_scene):
    _, msgs = gt_export
    _, view, traj = gt_scene
    by_topic: dict[str, list] = {}
    for m, msg in msgs:
        by_topic.setdefault(m.topic, []).append((m, msg))
    grid, res, origin = occupancy_grid_to_numpy(by_topic["/map"][0][1])
    assert np.array_equal(grid, view.grid) and res == pytest.approx(view.resolution) and origin == view.origin_xy
    path = by_topic["/trajectory"][0][1]
    assert path.header.frame_id == "map" and len(path.poses) == len(traj)
    for ps, row in zip(path.poses, traj):
        assert ns_from_stamp(ps.header.stamp) == int(round(row[0] * 1e9))
        np.testing.assert_allclose(pose_to_matrix(ps.pose)[:3, 3], row[1:4], atol=1e-12)
    tfs = by_topic["/tf"]
    assert [m.log_time_ns for m, _ in tfs] == [int(round(t * 1e9)) for t in traj[:, 0]]
    last = tfs[-1][1].transforms[0]
    assert (last.header.frame_id, last.child_frame_id) == ("map", "base_link")
    assert abs(last.transform.translation.x - traj[-1, 1]) < 1e-12
    static = {t.child_frame_id: t.header.frame_id for t in by_topic["/tf_static"][0][1].transforms}
    assert static == {c: p for p, c, _ in load_calibration("ai_worker").edges()}


def test_scene_only_export_and_unassigned_objects(tmp_path):
    graph = SceneGraph(metadata={"created_ns": 42})
    graph.add_room(RoomNode("r0", "hall", [[0, 0], [4, 0], [4, 3], [0, 3]]))
    graph.add_object(ObjectNode("box_0", {"box": 0.75, "crate": 0.25}, [9.0, 9.0, 0.2], [0.4, 0.3, 0.4], yaw=2.5))
    res = export_foxglove(tmp_path / "s.mcap", graph)
    assert res.messages == {"/scene": 1} and res.stamp_ns == 42
    (m,) = list(read_messages(res.path))
    scene = deserialize(m.cdr, m.msgtype)
    obj = next(e for e in scene.entities if e.id == "object/box_0")
    c = obj.cubes[0].color
    assert (c.r, c.g, c.b) == NO_ROOM_RGBA[:3] and obj.texts[0].text == "box 0.75" and not obj.arrows
    assert _angle_diff(yaw_of(pose_to_matrix(obj.cubes[0].pose)), 2.5) < 1e-9
    assert len(scene_update_msg(graph, 0).entities) == 2


# --------------------------------------------------------------------------- CLI
@pytest.fixture(scope="module")
def map_folder(gt_scene, tmp_path_factory):
    """A map folder as `mapg map` lays it out, built from the simulator's ground truth."""
    from mapg_robot.config.app import dump_config, load_config

    graph, view, traj = gt_scene
    out = tmp_path_factory.mktemp("maps") / "gt"

    def files(d: Path) -> None:
        graph.save(d / "scene_graph.json")
        save_map(view, d / "map")
        write_tum(d / "trajectory.tum", traj)
        np.savez(d / "pose_graph.npz", keyframe_ids=np.arange(len(traj)))  # required by the layout; not exported
        (d / "config.resolved.yaml").write_text(dump_config(load_config(None)))
        (d / "summary.json").write_text('{"format": "mapg-map/1"}')

    return write_map_dir(out, files)


def test_cli_exports_map_folder_and_info_reads_it(map_folder, gt_scene):
    graph = gt_scene[0]
    p = run("export", "foxglove", str(map_folder))
    assert p.returncode == 0, p.stderr
    out = map_folder / "scene.mcap"
    assert f"{len(graph.objects) + len(graph.rooms)} scene entities" in p.stdout and str(out) in p.stdout
    info = run("info", str(out))
    assert info.returncode == 0, info.stderr
    for text in ("/scene", "foxglove_msgs/msg/SceneUpdate", "/map", "nav_msgs/msg/OccupancyGrid", "/tf_static"):
        assert text in info.stdout


def test_cli_bad_input_is_one_sentence_and_keeps_old_file(map_folder, tmp_path):
    assert "does not exist" in one_sentence_error(run("export", "foxglove", str(tmp_path / "nope")))
    (tmp_path / "half").mkdir()
    (tmp_path / "half" / "scene_graph.json").write_text("{}")
    assert "not a mapg map folder" in one_sentence_error(run("export", "foxglove", str(tmp_path / "half")))

    bad = tmp_path / "bad"
    bad.mkdir()
    for f in map_folder.iterdir():
        (bad / f.name).write_bytes(f.read_bytes())
    out = tmp_path / "keep.mcap"
    assert run("export", "foxglove", str(bad), "--out", str(out)).returncode == 0
    before = out.read_bytes()
    (bad / "scene_graph.json").write_text('{"schema": "mapg-scene-graph/1", "objects": [{"id": "x"}]}')
    p = run("export", "foxglove", str(bad), "--out", str(out))
    assert p.returncode == 1 and "scene_graph.json" in one_sentence_error(p)
    assert out.read_bytes() == before and not list(tmp_path.glob("*.tmp"))
