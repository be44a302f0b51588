"""Fronts for axis-aligned boxes (grounding/infer_front.py): a box against a wall faces the room."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mapg_robot.grounding.freespace import FreeSpace
from mapg_robot.grounding.infer_front import infer_fronts
from mapg_robot.grounding.kernels import AnchorGeom
from mapg_robot.scenegraph.model import ObjectNode, SceneGraph


def _room(*objects: ObjectNode) -> tuple[SceneGraph, FreeSpace]:
    """A 6 x 4 m room (walls 0.1 m thick) at 0.05 m cells."""
    occ = np.zeros((80, 120), bool)
    occ[:2, :] = occ[-2:, :] = occ[:, :2] = occ[:, -2:] = True
    g = SceneGraph()
    for o in objects:
        g.add_object(o)
    fs = FreeSpace.from_masks((0.0, 0.0), 0.05, occ, np.ones_like(occ), [AnchorGeom.from_object(o) for o in objects])
    return g, fs


def test_boxes_against_walls_face_the_room_and_a_free_standing_one_has_no_front() -> None:
    sofa = ObjectNode("O0", {"seating": 1.0}, [3.0, 0.55, 0.42], [2.0, 0.9, 0.85])   # back to the y = 0 wall
    fridge = ObjectNode("O1", {"appliance": 1.0}, [5.55, 2.5, 0.9], [0.7, 0.7, 1.8])  # back to the x = 6 wall
    table = ObjectNode("O2", {"table": 1.0}, [2.5, 2.4, 0.37], [1.2, 0.8, 0.75])      # in the middle
    g, fs = _room(sofa, fridge, table)
    assert infer_fronts(g, fs) == 2
    s, f, t = (g.objects[k] for k in ("O0", "O1", "O2"))
    assert s.has_front and s.yaw == pytest.approx(math.pi / 2) and s.front_confidence == pytest.approx(0.6)
    assert s.size[:2] == pytest.approx([0.9, 2.0])          # footprint unchanged: x is now along map y
    assert np.allclose(s.footprint_polygon().min(axis=0), [2.0, 0.1], atol=1e-9)
    assert f.has_front and f.yaw == pytest.approx(math.pi)
    assert not t.has_front and t.yaw == 0.0


def test_chairs_face_the_table_they_stand_at_and_a_desk_its_one_chair() -> None:
    # a desk against nothing with its office chair tucked in at +x (the wall rules read the desk as the wall the
    # chair backs onto); a dining table in the open with four chairs: each faces it, the table keeps no front
    desk = ObjectNode("D", {"table": 1.0}, [1.2, 1.4, 0.38], [0.7, 1.4, 0.76])
    chair = ObjectNode("C", {"seating": 1.0}, [1.9, 1.4, 0.52], [0.62, 0.64, 1.05])
    table = ObjectNode("T", {"table": 1.0}, [4.2, 2.3, 0.38], [1.5, 0.9, 0.76])
    seats = [ObjectNode(f"S{k}", {"seating": 1.0}, [x, y, 0.47], [0.47, 0.47, 0.93])
             for k, (x, y) in enumerate(((3.8, 1.5), (4.6, 1.5), (3.8, 3.1), (4.6, 3.1)))]
    g, fs = _room(desk, chair, table, *seats)
    infer_fronts(g, fs)
    d, c, t = (g.objects[k] for k in ("D", "C", "T"))
    assert c.has_front and c.yaw == pytest.approx(math.pi)        # towards the desk (-x)
    assert d.has_front and d.yaw == pytest.approx(0.0)            # towards its chair (+x)
    assert not t.has_front
    for k, want in zip(range(4), (math.pi / 2, math.pi / 2, -math.pi / 2, -math.pi / 2)):
        s = g.objects[f"S{k}"]
        assert s.has_front and s.yaw == pytest.approx(want), (k, s.yaw)


def test_a_long_box_in_a_corner_faces_out_of_its_long_side_and_a_bed_out_of_its_foot() -> None:
    # a bathtub in the (0, 0) corner: both walls block a side; its front is the long side (+y), not the short
    # end the first blocked wall happens to face; a bed with its head against the y = 4 wall and a chest
    # 0.1 m off its foot (42 % of the foot's strip blocked) still faces out of its foot (-y)
    tub = ObjectNode("B", {"sanitary": 1.0}, [0.97, 0.495, 0.28], [1.7, 0.75, 0.56])
    bed = ObjectNode("D", {"bed": 1.0}, [3.6, 2.83, 0.5], [1.6, 2.1, 1.0])
    chest = ObjectNode("C", {"storage": 1.0}, [3.6, 1.5, 0.25], [0.9, 0.4, 0.5])
    g, fs = _room(tub, bed, chest)
    infer_fronts(g, fs)
    b, d = g.objects["B"], g.objects["D"]
    assert b.has_front and b.yaw == pytest.approx(math.pi / 2) and b.size[:2] == pytest.approx([0.75, 1.7])
    assert d.has_front and d.yaw == pytest.approx(-math.pi / 2)
