"""`kbs bench service` runs end to end on a tiny budget and reports every figure it promises."""

from __future__ import annotations

import argparse

from kbs.bench.service import add_bench_arguments, run_bench


def test_service_bench_small_run() -> None:
    parser = argparse.ArgumentParser()
    add_bench_arguments(parser)
    args = parser.parse_args(["--requests", "30", "--seconds", "0.3", "--clients", "2"])
    args.swaps = 1
    f = run_bench(args)
    assert f["rules"] > 10 and f["facts"] > 5
    for key in ("infer_round_trip", "decision_round_trip", "server_reason_ms"):
        assert f[key]["n"] == 30 and 0 < f[key]["p50_ms"] <= f[key]["p99_ms"]
    assert f["throughput"]["clients"] == 2 and f["throughput"]["queries_per_s"] > 0
    assert f["swap_to_effect"]["n"] == 1 and f["swap_to_effect"]["p50_ms"] > 0
    assert f["swap_parse_ms"]["n"] >= 1
