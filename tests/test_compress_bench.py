"""`mapg bench bandwidth`'s link on a few seconds of the default log: what crosses the relayed router pair."""

from __future__ import annotations


from tests.conftest import REPO

LOG = REPO / "logs" / "default.mcap"
RGB, DEPTH = "/zed/zed_node/rgb/image_rect_color", "/zed/zed_node/depth/depth_registered"


def test_compressed_mode_sends_no_raw_image_across_the_link_and_the_edge_gets_every_frame_back():
    from mapg_robot.bench.bandwidth import run_bench

    res = run_bench(LOG, modes={"raw": None, "compressed": {}}, rate=2.0, duration_s=4.0, quality=False)
    raw, comp = res["modes"]["raw"], res["modes"]["compressed"]
    assert raw["settled"] and comp["settled"]
    assert raw["topics"][RGB]["on_link"] and raw["topics"][RGB]["messages"] == raw["topics"][RGB]["sent"] > 0
    assert RGB not in comp["topics"] and DEPTH not in comp["topics"]  # the edge never asks for the raw camera
    link_rgb, link_depth = comp["topics"][f"{RGB}/compressed"], comp["topics"][f"{DEPTH}/compressedDepth"]
    back_rgb, back_depth = comp["topics"][f"/edge{RGB}"], comp["topics"][f"/edge{DEPTH}"]
    assert not back_rgb["on_link"] and back_rgb["messages"] == link_rgb["messages"] > 0
    assert back_depth["messages"] == link_depth["messages"] == comp["nodes"]["compress"][f"{DEPTH}.sent"]
    assert link_rgb["bytes"] * 5 < back_rgb["bytes"] and link_depth["bytes"] * 2 < back_depth["bytes"]
    for topic in ("/scan_left", "/scan_right", "/odom"):  # untouched, full rate: every message replayed arrived
        for run in (raw, comp):
            assert run["topics"][topic]["messages"] == run["topics"][topic]["sent"] > 0
    # the relay between the routers carries what the edge subscribed to, framing included, and no more
    assert raw["payload_bytes_per_s"] <= raw["link_down_bytes_per_s"] < 1.1 * raw["payload_bytes_per_s"] + 2e3
    assert comp["payload_bytes_per_s"] <= comp["link_down_bytes_per_s"] < 1.1 * comp["payload_bytes_per_s"] + 2e3
    assert comp["link_down_bytes_per_s"] < 0.6 * raw["link_down_bytes_per_s"]
