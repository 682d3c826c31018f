"""The closed loop in lockstep: reasoner, sim and controller as real processes on a Zenoh bus.

A small pour runs to completion through `kbs.launcher` (the code behind `kbs up`); the outcome
is read from the sim's ground truth, never from the controller's own counts.
"""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from kbs.launcher import Launcher, RunConfig
from kbs.outcome import summarize


@pytest.mark.timeout(600)
def test_lockstep_pour_reaches_a_small_goal(tmp_path) -> None:
    journal = tmp_path / "run.jsonl"
    cfg = RunConfig(task="pour", goal=5, seed=3, max_sim_s=150, max_wall_s=500, journal=journal)
    result = Launcher(cfg).run()
    rec = summarize("pour", 5, result)
    assert result.ended == "done", result.message
    assert rec["poured"] >= 5
    assert rec["leaked"] == 0
    performed = {p.split("(")[0] for d in result.decisions for p in d["perform"]}
    assert "increaseTilting" in performed and "decreaseTilting" in performed
    assert performed & {"moveLeft", "moveRight", "moveForward", "moveBack"}
    # every decision names the theory version that made it and the rules behind its primitives
    assert all(d["version"] for d in result.decisions)
    assert all(set(d["rules"]) >= set(d["perform"]) for d in result.decisions)
    # the journal has one line per reasoning cycle (every 0.1 s of sim time), each with the
    # facts it answered (values included) and the sim's counts at the time
    lines = [json.loads(line) for line in journal.read_text().splitlines()]
    assert len(lines) >= 0.9 * result.sim_time / 0.1
    assert [x["seq"] for x in lines] == sorted({x["seq"] for x in lines})
    assert all(x["facts"] and "in_destination" in x["measures"] for x in lines[1:-1])
    assert any(k.startswith("isTilted(") and v > 0 for x in lines for k, v in x["facts"].items())


@pytest.mark.timeout(120)
def test_kbs_up_reports_a_crashed_child_and_stops_the_others(tmp_path) -> None:
    """A sim that cannot start (unknown robot is refused by argparse) is reported, not waited on."""
    out = tmp_path / "o.json"
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "kbs.cli",
            "up",
            "pour",
            "--theories",
            str(tmp_path / "none"),
            "--json",
            str(out),
        ],
        capture_output=True,
        text=True,
        timeout=100,
    )
    assert proc.returncode == 2 and "no theory folder" in proc.stderr
    cfg = RunConfig(task="pour", max_wall_s=60, extra_sim_args=("--friction", "not-a-number"))
    launcher = Launcher(cfg)
    result = launcher.run()
    assert result.ended == "crashed"
    assert "sim exited" in result.message
    assert launcher.procs and all(p.poll() is not None for p in launcher.procs.values())


@pytest.mark.timeout(180)
def test_sigterm_to_kbs_up_stops_all_three_services(tmp_path) -> None:
    """`kbs up` ends its children cleanly when it is told to stop (as on Ctrl-C)."""
    import re
    import signal
    import time

    from protocol.session import alive_peers, open_session, wait_alive

    proc = subprocess.Popen(
        [sys.executable, "-m", "kbs.cli", "up", "pour", "--seed", "4"],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    endpoint = None
    try:
        assert proc.stdout is not None
        for line in proc.stdout:
            if m := re.search(r"bus\s+(tcp/\S+)", line):
                endpoint = m.group(1)
                break
        assert endpoint, "kbs up never reported its bus"
        with open_session(connect=[endpoint]) as s:
            # a fresh session needs a moment to be linked to every peer (gossip)
            assert all(
                wait_alive(s, role, timeout=15) for role in ("reasoner", "sim", "controller")
            )
            proc.send_signal(signal.SIGTERM)
            out, _ = proc.communicate(timeout=60)
            assert "outcome: interrupted" in out
            time.sleep(0.5)
            assert not any(alive_peers(s, role) for role in ("sim", "controller"))
    finally:
        if proc.poll() is None:
            proc.terminate()  # lets kbs up stop its children; they also die with it
            try:
                proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                proc.kill()
    assert proc.returncode == 1
