"""Smoke test of the bus latency benchmark (small n; the numbers themselves are not asserted)."""

from mapg_robot.bench.bus import bench_bus_latency


def test_bench_bus_latency_returns_percentiles():
    out = bench_bus_latency(n=30, n_large=3, warmup=2)
    assert "RTT/2" in out["method"]
    assert set(out["results"]) == {"64B", "1MB"}
    for label, size in (("64B", 64), ("1MB", 1024 * 1024)):
        r = out["results"][label]
        assert r["payload_bytes"] == size and r["n"] + r["lost"] == (30 if label == "64B" else 3)
        assert 0 < r["one_way_p50_us"] <= r["one_way_p99_us"] <= r["one_way_max_us"]
        assert r["rtt_p50_us"] == 2 * r["one_way_p50_us"]
