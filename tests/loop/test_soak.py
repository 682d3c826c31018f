"""The two-minute chaos soak of CI (issue 19, part 7): `kbs soak --minutes 2` with real processes.

Seed 0's first episodes inject a reasoner kill and restart, a controller kill, a good and a bad
hot swap, a sim kill and a burst of bad messages. Every fault injected must be survived or
reported, every episode's count must agree with the judge on the sim's own measures, and the
report must hold resident-memory figures of the three roles. The memory-growth target is the
60-minute run's (BENCHMARKS.md): two minutes are too short to judge it, so it is only reported.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from kbs.outcome import judge


@pytest.mark.timeout(330)
def test_a_two_minute_soak_survives_or_reports_every_fault_and_counts_every_episode_right(
    tmp_path: Path,
) -> None:
    out = tmp_path / "soak.json"
    proc = subprocess.run(
        [sys.executable, "-m", "kbs.cli", "soak", "--minutes", "2", "--seed", "0"]
        + ["--json", str(out), "--log-dir", str(tmp_path / "logs")],
        capture_output=True,
        text=True,
        timeout=320,
    )
    print(proc.stdout[-4000:], proc.stderr[-2000:])
    rep = json.loads(out.read_text())
    assert rep["episodes"] >= 2, rep["ended"]
    faults = [f for e in rep["runs"] for f in e["faults"]]
    injected = [f for f in faults if f["verdict"] != "not injected"]
    assert len(injected) >= 3, faults
    assert {f["verdict"] for f in injected} <= {"survived", "reported"}, rep["missed"]
    assert rep["targets"]["every_fault_survived_or_reported"]
    assert rep["targets"]["no_episode_counted_wrongly"], [e["count_check"] for e in rep["runs"]]
    for e in rep["runs"]:
        rec = {"ended": e["ended"], "poured": e["poured"], "goal": 10.0}
        assert e["success"] == judge("pour", rec), e
        if any(f["kind"] in ("sim_kill", "controller_kill") for f in injected if f in e["faults"]):
            assert e["ended"] == "crashed"
    for role in ("reasoner", "sim", "controller"):
        assert rep["memory"][role]["max_kb"], rep["memory"]
        assert any(s["role"] == role for s in rep["rss"])
    assert "target every fault survived or reported: met" in proc.stdout
    assert proc.returncode == (0 if rep["ok"] else 1)
