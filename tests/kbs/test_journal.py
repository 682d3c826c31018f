"""The run journal and trace: each line carries the facts and measures of its own state.

Facts, decisions and states reach the launcher by three routes; a journal line must not take
whatever state happened to arrive last, or two identical runs write different journals.
"""

from __future__ import annotations

import json

import numpy as np

import protocol as p
from kbs.launcher import RunConfig, _Follower


def state(seq: int, in_destination: float) -> bytes:
    return p.State(
        robot="pr2",
        seq=seq,
        t=seq * 0.02,
        joint_names=["a"],
        q=np.zeros(1),
        qd=np.zeros(1),
        measures={"in_destination": in_destination},
    ).encode()


def facts(seq: int, t: float) -> bytes:
    return p.Facts(robot="pr2", seq=seq, t=t, theory="pour", facts={"isTilted(cup)": 0.5}).encode()


def decision(facts_seq: int, t: float) -> bytes:
    return p.Decision(
        robot="pr2",
        seq=facts_seq,
        t=t,
        facts_seq=facts_seq,
        theory="pour",
        version="v",
        perform=["increaseTilting(cup)"],
        query=[],
    ).encode()


def test_journal_lines_take_the_measures_of_their_own_state(tmp_path) -> None:
    journal = tmp_path / "j.jsonl"
    follow = _Follower(RunConfig(task="pour", journal=journal), lambda event: None)
    # the facts and decision of state 5 arrive before state 5 itself, and state 6 right after
    follow.handle("state", state(4, 1.0))
    follow.handle("facts", facts(1, 5 * 0.02))
    follow.handle("decision", decision(1, 5 * 0.02))
    follow.handle("state", state(5, 2.0))
    follow.handle("state", state(6, 3.0))
    # state 10 comes first this time; its facts later
    follow.handle("state", state(10, 7.0))
    follow.handle("state", state(11, 8.0))
    follow.handle("decision", decision(2, 10 * 0.02))
    follow.handle("facts", facts(2, 10 * 0.02))
    follow.close()
    lines = [json.loads(line) for line in journal.read_text().splitlines()]
    assert [x["seq"] for x in lines] == [1, 2]
    assert [x["measures"]["in_destination"] for x in lines] == [2.0, 7.0]
    assert lines[0]["facts"] == {"isTilted(cup)": 0.5}


def test_a_trace_entry_gets_its_facts_when_they_come_after_the_decision() -> None:
    follow = _Follower(RunConfig(task="pour"), lambda event: None)
    follow.handle("decision", decision(3, 0.1))
    assert follow.decisions[0]["facts"] == {}
    follow.handle("facts", facts(3, 0.1))
    # the report's reasoning graphs skip entries without facts, so this one must be filled in
    assert follow.decisions[0]["facts"] == {"isTilted(cup)": 0.5}
