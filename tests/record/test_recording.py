"""The Rerun recording of a short lockstep pour, read back with Rerun's own API.

Real processes on a real bus: the launcher's follower feeds the recorder, the file is read with
``rerun.chunk.RrdReader``, and every entity of the recording is there with one row per state
(world, plots) or per decision (reasoner). The same run without a recording writes the same
journal, byte for byte: recording changes nothing in a lockstep run.
"""

from __future__ import annotations

import collections
from pathlib import Path

import pytest

pytest.importorskip("rerun")

from kbs.launcher import Launcher, RunConfig  # noqa: E402
from kbs.record.sinks import RerunTarget  # noqa: E402

#: A short pour: 3 s of sim time is 150 states and 30 reasoning cycles.
SIM_S = 3.0


def short_pour(tmp: Path, name: str, record: bool):
    journal = tmp / f"{name}.jsonl"
    rrd = tmp / f"{name}.rrd"
    cfg = RunConfig(
        task="pour",
        goal=5,
        seed=3,
        max_sim_s=SIM_S,
        max_wall_s=300,
        journal=journal,
        log_dir=tmp,
        rerun=RerunTarget(save=rrd) if record else None,
    )
    result = Launcher(cfg).run()
    return result, journal, rrd


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("rec")
    plain = short_pour(tmp, "plain", record=False)
    recorded = short_pour(tmp, "recorded", record=True)
    return plain, recorded


def by_seq(journal: Path) -> dict[int, bytes]:
    """A journal's lines, as written, by the seq of the facts they answer."""
    import json

    return {json.loads(line)["seq"]: line for line in journal.read_bytes().splitlines()}


def rows_by_entity(rrd: Path) -> dict[str, int]:
    from rerun.chunk import RrdReader

    rows: dict[str, int] = collections.Counter()
    for chunk in RrdReader(rrd).stream():
        if not chunk.is_static:
            rows[chunk.entity_path] += chunk.num_rows
        else:
            rows[chunk.entity_path] += 0
    return rows


@pytest.mark.timeout(600)
def test_recording_does_not_change_a_lockstep_run(runs) -> None:
    (plain, plain_journal, _), (recorded, recorded_journal, rrd) = runs
    assert plain.ended == recorded.ended == "timeout"  # the sim-time budget, as asked
    assert rrd.exists() and rrd.stat().st_size > 0
    assert (plain.sim_time, plain.measures) == (recorded.sim_time, recorded.measures)
    # every cycle both followers saw is the same, byte for byte (facts with their values,
    # decision, rules, counts); under load a follower can join the bus after the run's very
    # first decision (seen once in about 10 runs here, with and without a recording alike)
    a, b = by_seq(plain_journal), by_seq(recorded_journal)
    assert set(a) ^ set(b) <= {1}, sorted(set(a) ^ set(b))
    assert all(a[k] == b[k] for k in set(a) & set(b))


@pytest.mark.timeout(600)
def test_a_recorded_pour_has_each_entity_with_a_row_per_state_or_decision(runs) -> None:
    _, (result, journal, rrd) = runs
    rows = rows_by_entity(rrd)
    cycles = len(journal.read_text().splitlines())
    states = rows["/world/particles"]
    assert abs(states - (SIM_S / 0.02 + 1)) <= 2, states  # every state the follower counted
    per_state = [
        "/world/particles",
        "/world/containers/cup",
        "/world/containers/bowl",
        "/world/pr2/joints/base_x",
        "/world/pr2/joints/r_wrist_flex_joint",
        "/plots/particles/in_destination",
        "/plots/particles/spilled",
        "/plots/particles/goal",
        "/plots/source/tilt_deg",
    ]
    assert {e: rows[e] for e in per_state} == {e: states for e in per_state}
    per_decision = ["/reasoner/decision", "/reasoner/facts", "/reasoner/proof"]
    assert {e: rows[e] for e in per_decision} == {e: cycles for e in per_decision}
    assert rows["/plots/reasoner/decision_ms"] == cycles
    # the controller's status on each reasoning tick: its tick time, task frame and twist
    for e in ("/plots/controller/tick_ms", "/world/task/source", "/world/twist/source"):
        assert cycles - 2 <= rows[e] <= cycles + 2, (e, rows[e])
    # static: the robot's meshes from the URDF, the table, the containers' shapes
    assert "/world/statics/table_top" in rows
    assert "/world/containers/cup/shape" in rows and "/world/containers/bowl/shape" in rows
    assert sum(1 for e in rows if e.startswith("/world/pr2/visual_geometries/")) > 20


@pytest.mark.timeout(600)
def test_the_proof_graph_names_the_rules_behind_the_primitives(runs) -> None:
    """The last proof's nodes include a rule of the last decision (as in the SVGs)."""
    import json

    from rerun.chunk import RrdReader

    _, (_, journal, rrd) = runs
    last = json.loads(journal.read_text().splitlines()[-1])
    rules = {r for rs in last["rules"].values() for r in rs}
    labels: list[str] = []
    for chunk in RrdReader(rrd).stream():
        if chunk.entity_path == "/reasoner/proof":
            batch = chunk.to_record_batch()
            for name in batch.schema.names:
                if name.endswith("labels") or name.endswith(":text"):
                    labels += [str(x) for x in batch.column(name).to_pylist()]
    assert rules and last["perform"]
    assert any(f"{r}:" in text for r in rules for text in labels), labels[-3:]


def kbs(*args: str, **kw):
    import subprocess
    import sys

    return subprocess.run(
        [sys.executable, "-m", "kbs.cli", *args], capture_output=True, text=True, **kw
    )


@pytest.mark.timeout(600)
def test_kbs_view_converts_a_journal_to_a_recording_of_its_cycles(runs, tmp_path) -> None:
    """A journal (runs from before the recording existed) becomes decisions, facts, proofs."""
    _, (_, journal, _) = runs
    out = tmp_path / "from-journal.rrd"
    p = kbs("view", str(journal), "--save", str(out), timeout=300)
    assert p.returncode == 0, p.stderr
    cycles = len(journal.read_text().splitlines())
    rows = rows_by_entity(out)
    for e in ("/reasoner/decision", "/reasoner/facts", "/reasoner/proof"):
        assert rows[e] == cycles, (e, rows[e])
    assert rows["/plots/particles/in_destination"] == cycles


@pytest.mark.timeout(600)
def test_kbs_view_window_keeps_the_static_world_and_only_the_rows_of_that_sim_time(
    runs, tmp_path
) -> None:
    """``--window 1:2 --save`` writes the rows of sim time 1-2 s, the same rows as the whole."""
    from rerun.chunk import RrdReader

    _, (_, _, rrd) = runs
    out = tmp_path / "stage.rrd"
    p = kbs("view", str(rrd), "--window", "1:2", "--save", str(out), timeout=300)
    assert p.returncode == 0, p.stderr
    whole, part = rows_by_entity(rrd), rows_by_entity(out)
    assert set(part) == set(whole)  # every entity, static ones included
    times = []
    for chunk in RrdReader(out).stream():
        if not chunk.is_static:
            times += [t.value / 1e9 for t in chunk.to_record_batch().column("sim_time")]
    assert times and min(times) >= 1.0 and max(times) <= 2.0
    # a state every 20 ms, so 1-2 s holds about 50 of the 150 states
    assert 45 <= part["/world/particles"] <= 51 < whole["/world/particles"]
    bad = kbs("view", str(rrd), "--window", "5", timeout=60)
    assert bad.returncode == 2 and "START:END" in bad.stderr


@pytest.mark.timeout(300)
def test_kbs_view_refuses_a_missing_or_garbage_file_with_exit_2(tmp_path) -> None:
    missing = kbs("view", str(tmp_path / "none.rrd"), timeout=60)
    assert missing.returncode == 2 and "no such file" in missing.stderr
    garbage = tmp_path / "garbage.rrd"
    garbage.write_bytes(b"\x00\x01 not a recording\n{]")
    bad = kbs("view", str(garbage), timeout=60)
    assert bad.returncode == 2 and "neither a recording" in bad.stderr
    half = tmp_path / "half.jsonl"
    half.write_text('{"t": 0.1, "seq": 1}\n')
    bad = kbs("view", str(half), timeout=60)
    assert bad.returncode == 2 and "missing" in bad.stderr


@pytest.mark.timeout(600)
def test_rerun_connect_streams_the_run_to_a_viewer_already_listening(tmp_path) -> None:
    """``--rerun-connect PORT``: a Rerun server started first (``rerun --save``, which writes what
    it receives, in place of a window) gets the run's world, plots and decisions."""
    import signal
    import subprocess
    import sys

    from protocol.session import free_port

    port, saved = free_port(), tmp_path / "received.rrd"
    server = subprocess.Popen(
        [sys.executable, "-m", "rerun", "--bind", "127.0.0.1", "--port", str(port)]
        + ["--save", str(saved)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        import socket
        import time

        end = time.monotonic() + 60
        while time.monotonic() < end:
            with socket.socket() as sock:
                if sock.connect_ex(("127.0.0.1", port)) == 0:
                    break
            time.sleep(0.2)
        cfg = RunConfig(
            task="pour",
            goal=5,
            seed=3,
            max_sim_s=1.0,
            max_wall_s=300,
            log_dir=tmp_path,
            rerun=RerunTarget(connect=str(port)),
        )
        Launcher(cfg).run()
    finally:
        server.send_signal(signal.SIGINT)  # Ctrl-C: the server finishes its file
        try:
            server.wait(timeout=30)
        except subprocess.TimeoutExpired:
            server.kill()
            server.wait()
    rows = rows_by_entity(saved)
    # 1 s of sim time: 50 states and 10 reasoning cycles
    assert rows["/world/particles"] >= 45 and rows["/plots/particles/in_destination"] >= 45
    assert rows["/reasoner/decision"] >= 8


@pytest.mark.timeout(600)
def test_the_web_viewer_shows_the_recording_to_headless_chromium(runs, tmp_path) -> None:
    """``kbs view --web`` serves the recording; Chromium (software WebGL) loads and draws it."""
    import subprocess
    import sys

    from PIL import Image, ImageStat

    from kbs.record.browser import chromium_path, screenshot
    from protocol.session import free_port

    if chromium_path() is None:
        pytest.skip("no chromium (Debian: apt-get install chromium; .ci/run installs it)")
    _, (_, _, rrd) = runs
    port = free_port()
    proc = subprocess.Popen(
        [sys.executable, "-m", "kbs.cli", "view", str(rrd), "--web", "--web-port", str(port)],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:
        url = ""
        for line in proc.stdout:
            if "web viewer at " in line:
                url = line.split("web viewer at ", 1)[1].split()[0]
                break
        assert url.startswith(f"http://127.0.0.1:{port}/?url=rerun"), url
        shot = tmp_path / "viewer.png"
        page = screenshot(url, shot, wait_s=30)
        assert page["title"] == "Rerun Viewer" and page["canvas"] >= 1, page
        with Image.open(shot) as im:
            assert im.size[0] >= 1200
            spread = ImageStat.Stat(im.convert("L")).stddev[0]
        assert spread > 10  # a drawn viewer, not a blank or single-colour page
    finally:
        proc.terminate()
        proc.wait(timeout=30)
