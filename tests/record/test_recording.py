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
    assert plain_journal.read_bytes() == recorded_journal.read_bytes()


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
