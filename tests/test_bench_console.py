"""`mapg bench console`'s command list (the browser run itself is the benchmark, not a test)."""

from __future__ import annotations

import pytest

from mapg_robot.bench.console_latency import default_commands
from mapg_robot.errors import MapgError


def test_commands_name_only_objects_the_map_holds_once():
    graph = {"objects": [{"label": "fridge"}, {"label": "chair"}, {"label": "chair"}, {"label": "sofa"}]}
    assert default_commands(graph, 5) == ["go to the fridge", "go one meter in front of the fridge",
                                          "go to the sofa", "go one meter in front of the sofa", "go to the fridge"]


def test_a_map_with_only_repeated_objects_is_one_sentence():
    with pytest.raises(MapgError, match="no object that appears only once"):
        default_commands({"objects": [{"label": "chair"}, {"label": "chair"}]}, 3)
