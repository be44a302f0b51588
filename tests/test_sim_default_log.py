"""The committed default log (logs/default.mcap, `mapg sim --seed 7 --out logs/default.mcap`)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
LOG = REPO / "logs" / "default.mcap"
GT = REPO / "logs" / "default.gt.json"

TOPICS = {"/scan_left", "/scan_right", "/odom", "/tf", "/tf_static", "/clock", "/detections",
          "/zed/zed_node/rgb/image_rect_color", "/zed/zed_node/depth/depth_registered", "/zed/zed_node/rgb/camera_info"}


def test_default_log_exists_small_and_long_enough():
    from mcap.reader import make_reader

    assert LOG.is_file(), "generate it with: mapg sim --seed 7 --out logs/default.mcap"
    assert LOG.stat().st_size <= 10 * 1024 * 1024
    with open(LOG, "rb") as fh:
        reader = make_reader(fh)
        header = reader.get_header()
        summary = reader.get_summary()
    assert header.profile == "ros2"
    stats = summary.statistics
    duration_s = (stats.message_end_time - stats.message_start_time) * 1e-9
    assert duration_s >= 60.0
    assert stats.message_start_time == 1_700_000_000 * 10 ** 9
    topics = {ch.topic for ch in summary.channels.values()}
    assert topics == TOPICS
    counts = {summary.channels[cid].topic: n for cid, n in stats.channel_message_counts.items()}
    assert counts["/scan_left"] >= 9 * 60 and counts["/odom"] >= 20 * 60 and counts["/tf_static"] == 1
    assert all(c.compression == "zstd" for c in summary.chunk_indexes)
    assert {s.encoding for s in summary.schemas.values()} == {"ros2msg"}


def test_default_ground_truth_matches_the_log():
    doc = json.loads(GT.read_text())
    assert doc["schema"] == "mapg-sim-gt/1" and doc["seed"] == 7
    assert len(doc["objects"]) >= 25 and len(doc["rooms"]) >= 5
    assert (GT.parent / doc["occupancy"]["pgm"]).is_file()
    t = [row[0] for row in doc["trajectory"]]
    assert t[0] == pytest.approx(1_700_000_000.0) and t[-1] - t[0] >= 60.0
