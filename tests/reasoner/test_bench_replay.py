"""`kbs bench reasoner --replay`: a journal's cycles through the decision path, reused and not."""

from __future__ import annotations

import json
from pathlib import Path

from reasoner.bench_replay import read_journal, run_replay
from reasoner.situations import load_suite

ROOT = Path(__file__).resolve().parents[2]


def test_a_journal_is_replayed_both_ways(tmp_path, capsys):
    suite = load_suite(ROOT / "theories" / "tests" / "pour.toml")
    situations = [list(s.facts) for s in suite.situations[:4]]
    cycles = [situations[0]] * 3 + [situations[1]] + [situations[2]] * 2 + [situations[0]]
    journal = tmp_path / "run.jsonl"
    with journal.open("w") as fh:
        for k, facts in enumerate(cycles):
            line = {"t": 0.1 * k, "seq": k + 1, "facts": dict.fromkeys(facts), "perform": []}
            fh.write(json.dumps(line) + "\n")
    assert read_journal(journal) == cycles
    f = run_replay(journal, [Path(p) for p in suite.theory], rounds=1)
    assert (f["cycles"], f["repeats"], f["reused"]) == (7, 3, 3)
    for way in ("recompute", "reuse"):
        for part in ("reason", "decision"):
            s = f[way][part]
            assert 0 < s["p50_ms"] <= s["p99_ms"]
        assert f[way]["reason"]["mean_ms"] <= f[way]["decision"]["mean_ms"]
