"""The launcher's follower, fed messages directly in the orders the bus can deliver them (no bus).

Each journal line carries the facts and measures of its own state (facts, decisions and states
reach the launcher by three routes; a line must not take whatever state arrived last, or two
identical runs write different journals). The run's last decision is never lost to the
controller's final status overtaking it, a decision on facts sent twice is journaled once, and
the trace says what the sim's watchdog and the reasoner's theory events did (issue 19)."""

from __future__ import annotations

import json

import numpy as np

import protocol as p
from kbs import launcher
from kbs.launcher import RunConfig, TraceEvent, _Follower


def state(seq: int, in_destination: float | None = None) -> bytes:
    return p.State(
        robot="pr2",
        seq=seq,
        t=seq * 0.02,
        joint_names=["a"],
        q=np.zeros(1),
        qd=np.zeros(1),
        measures={"in_destination": float(seq) if in_destination is None else in_destination},
    ).encode()


def facts(seq: int, t: float | None = None) -> bytes:
    t = seq * 5 * 0.02 if t is None else t
    return p.Facts(robot="pr2", seq=seq, t=t, theory="pour", facts={"isTilted(cup)": 0.5}).encode()


def decision(
    facts_seq: int,
    t: float | None = None,
    perform: str = "increaseTilting(cup)",
    total_ms: float = 1.0,
) -> bytes:
    return p.Decision(
        robot="pr2",
        seq=facts_seq,
        t=facts_seq * 5 * 0.02 if t is None else t,
        facts_seq=facts_seq,
        theory="pour",
        version="v",
        perform=[perform],
        query=[],
        timing={"total_ms": total_ms},
    ).encode()


def done() -> bytes:
    return p.Status(robot="pr2", seq=9, t=1.0, phase="done", reason="goal reached").encode()


def cycle(follow: _Follower, seq: int, **kw) -> None:
    follow.handle("state", state(seq * 5))
    follow.handle("facts", facts(seq))
    follow.handle("decision", decision(seq, **kw))


def lines(path) -> list[dict]:
    return [json.loads(x) for x in path.read_text().splitlines()]


def test_the_last_decision_is_journaled_when_the_done_status_overtakes_it(tmp_path) -> None:
    journal = tmp_path / "j.jsonl"
    follow = _Follower(RunConfig(task="pour", journal=journal), lambda ev: None)
    for k in range(3):
        cycle(follow, k)
    # the last cycle: the facts, then the controller's done status before the decision
    follow.handle("state", state(15))
    follow.handle("facts", facts(3))
    follow.handle("status", done())
    assert follow.end is None, "the run waits for the decision on its last facts"
    follow.handle("state", state(16))  # after the final status: does not count
    follow.tick()
    assert follow.end is None
    follow.handle("decision", decision(3, perform="decreaseTilting(cup)"))
    assert follow.end == ("done", "goal reached")
    follow.close()
    assert [x["seq"] for x in lines(journal)] == [0, 1, 2, 3]
    assert follow.decisions[-1]["perform"] == ["decreaseTilting(cup)"]
    assert follow.sim_time == 15 * 0.02 and follow.measures["in_destination"] == 15


def test_the_final_status_ends_at_once_when_nothing_is_outstanding_and_waits_bounded(
    tmp_path,
) -> None:
    follow = _Follower(RunConfig(task="pour"), lambda ev: None)
    cycle(follow, 0)
    follow.handle("status", done())
    assert follow.end == ("done", "goal reached")  # its last decision was already in

    follow = _Follower(RunConfig(task="pour"), lambda ev: None)
    cycle(follow, 0)
    follow.handle("facts", facts(1))
    follow.handle("status", done())
    assert follow.end is None
    follow.tick(follow._ending_since + launcher.END_WAIT_S - 0.1)
    assert follow.end is None
    follow.tick(follow._ending_since + launcher.END_WAIT_S)  # the reasoner never answered
    assert follow.end == ("done", "goal reached")


def test_a_decision_on_facts_sent_twice_is_journaled_once(tmp_path) -> None:
    journal = tmp_path / "j.jsonl"
    follow = _Follower(RunConfig(task="pour", journal=journal), lambda ev: None)
    cycle(follow, 0)
    follow.handle("state", state(5))
    follow.handle("facts", facts(1))
    follow.handle("facts", facts(1))  # the lockstep resend after 0.3 s without an answer
    follow.handle("decision", decision(1))
    follow.handle("decision", decision(1))  # the reasoner answered both
    cycle(follow, 2)
    follow.close()
    assert [x["seq"] for x in lines(journal)] == [0, 1, 2]


def test_the_trace_says_refused_and_swapped_theories_and_the_sim_watchdog() -> None:
    events: list[TraceEvent] = []
    follow = _Follower(RunConfig(task="pour"), events.append)
    diag = "pour.dfl:80:17: unbalanced parentheses"
    follow.handle(
        "event",
        p.TheoryEvent(
            name="pour", kind="rejected", version="abc", previous="abc", diagnostics=[diag]
        ).encode(),
    )
    follow.handle(
        "event", p.TheoryEvent(name="pour", kind="swapped", version="def", previous="abc").encode()
    )
    follow.handle(
        "sim_status",
        p.SimStatus(robot="pr2", seq=3, t=0.06, watchdog=True, reason="no command").encode(),
    )
    texts = [ev.text for ev in events]
    assert any(diag in x for x in texts), texts
    assert any("abc -> def" in x for x in texts), texts
    assert any(ev.kind == "watchdog" and "no command" in ev.text for ev in events)


def test_the_trace_says_once_when_decisions_are_slower_than_the_period() -> None:
    events: list[TraceEvent] = []
    follow = _Follower(RunConfig(task="pour"), events.append)
    for k in range(3 * launcher.SLOW_WINDOW):
        cycle(follow, k, total_ms=410.0)
    slow = [ev.text for ev in events if ev.kind == "slow"]
    assert slow == ["reasoner: decisions every 0.41 s, slower than its 0.10 s period"]

    events.clear()
    follow = _Follower(RunConfig(task="pour"), events.append)
    for k in range(3 * launcher.SLOW_WINDOW):
        cycle(follow, k, total_ms=3.0)
    assert not [ev for ev in events if ev.kind == "slow"]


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


def _sim_state(seq: int, t: float, epoch: str = "e1") -> bytes:
    return p.State(
        robot="pr2",
        seq=seq,
        t=t,
        joint_names=["a"],
        q=np.zeros(1),
        qd=np.zeros(1),
        measures={"in_destination": 1.0},
        epoch=epoch,
    ).encode()


def test_a_foreign_or_forged_state_neither_ends_the_run_nor_moves_its_clock() -> None:
    events: list[TraceEvent] = []
    follow = _Follower(RunConfig(task="pour", max_sim_s=180.0), events.append)
    follow.handle("state", _sim_state(1, 0.02))
    follow.handle("state", _sim_state(10**6, 999.0))  # the sim's epoch copied, time forged
    follow.handle("state", _sim_state(2, 500.0, epoch="other"))  # another sim's run
    follow.handle("state", _sim_state(2, 0.04))
    assert follow.end is None and follow.sim_time == 0.04
    said = [e.text for e in events if "not from this run's sim" in e.text]
    assert len(said) == 1 and "999" in said[0]


def ruled(facts_seq: int, perform: str, rules: list[str]) -> bytes:
    d = p.Decision(
        robot="pr2",
        seq=facts_seq,
        t=facts_seq * 0.1,
        facts_seq=facts_seq,
        theory="pour",
        version="v",
        perform=[perform],
        query=[],
        rules={perform: rules},
    )
    return d.encode()


def test_a_change_of_only_the_rules_is_counted_and_traced_apart_from_primitive_changes() -> None:
    """The trace's ``decision`` lines are changes of primitives; the same primitives concluded by
    other rules (18 and 18c alternating) are ``rules`` events, counted, printed only with -v."""
    events: list[TraceEvent] = []
    follow = _Follower(RunConfig(task="pour"), events.append)
    tilt = "increaseTilting(cup)"
    for seq, (prim, rules) in enumerate(
        [(tilt, ["18"]), (tilt, ["18c"]), (tilt, ["18"]), ("moveLeft(cup)", ["23c"])], 1
    ):
        follow.handle("decision", ruled(seq, prim, rules))
    kinds = [ev.kind for ev in events if ev.kind in ("decision", "rules")]
    assert kinds == ["decision", "rules", "rules", "decision"]
    assert follow.rule_changes == 2
    assert len(follow.decisions) == 4  # the report's timeline keeps every change


def test_the_follower_hands_each_counted_message_to_its_tap_once() -> None:
    """What the recorder gets: states of the run's sim, facts, each decision once, statuses."""
    taken: list[tuple[str, int]] = []
    follow = _Follower(
        RunConfig(task="pour"), lambda ev: None, tap=lambda k, m: taken.append((k, m.seq))
    )
    cycle(follow, 1)
    follow.handle("decision", decision(1))  # the answer to facts sent twice: not again
    follow.handle("status", done())
    follow.handle("state", state(10))  # after the final status: not counted
    assert taken == [("state", 5), ("facts", 1), ("decision", 1), ("status", 9)]


def test_the_trace_names_each_robot_contact_once_with_its_deepest_depth() -> None:
    """A run that reports collisions says what touched what (issue 20): one trace line per pair
    of bodies, the first time it is deeper than the sim's collision depth; shallower touches are
    not collisions and are not traced."""
    seen: list[TraceEvent] = []
    follow = _Follower(RunConfig(task="pour"), seen.append)

    def contact_state(seq: int, depth: float, other: str = "bowl") -> bytes:
        c = {"robot": "r_gripper_l_finger_tip_link", "other": other, "kind": "env", "depth": depth}
        msg = p.decode(state(seq), p.State)
        msg.contacts = [c]
        return msg.encode()

    follow.handle("state", contact_state(1, 0.0004))  # under 1 mm: a touch, not a collision
    follow.handle("state", contact_state(2, 0.0021))
    follow.handle("state", contact_state(3, 0.0044))
    follow.handle("state", contact_state(4, 0.003, other="table"))
    said = [e.text for e in seen if e.kind == "contact"]
    assert said == [
        "r_gripper_l_finger_tip_link touches bowl (the world), 2.1 mm deep",
        "r_gripper_l_finger_tip_link touches table (the world), 3.0 mm deep",
    ]
    assert follow.contacts[("r_gripper_l_finger_tip_link", "bowl")] == 0.0044
