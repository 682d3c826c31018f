"""The controller service loop on a fake bus: facts, decisions, safe stop, unknown primitives, done.

The bus is replaced by an in-memory fake (subscribers are channels the test fills, publishers
record); states are real ``protocol.State`` messages of the PR2 holding a cup of particles next
to a bowl. ``test_loop.py`` drives the same rules on ``controller.loop`` without any bus.
"""

from __future__ import annotations

import collections
import dataclasses
import logging
import time

import numpy as np
import pinocchio as pin
import pytest

protocol = pytest.importorskip("protocol.messages")
from pour_states import ROBOT, decision, make_state  # noqa: E402

from controller.config import Safety, load_task  # noqa: E402
from controller.service import ControllerService, Options  # noqa: E402
from protocol import Command, Facts, Status, decode, keys  # noqa: E402


def pour_task():
    """The pour task with the safe stop alone (zero velocity; ``test_loop`` tests the posture)."""
    return dataclasses.replace(load_task("pour"), safety=Safety())


class _Entity:
    def __init__(self, bus, key):
        self.bus, self.key = bus, key

    def put(self, payload, encoding=None):
        self.bus.puts.append((self.key, payload))

    def undeclare(self):
        pass


class _Channel:
    """Just enough of a Zenoh channel handler: a FIFO read with ``try_recv``."""

    def __init__(self):
        self.items: collections.deque = collections.deque()

    def try_recv(self):
        return self.items.popleft() if self.items else None


class _Subscriber(_Entity):
    def __init__(self, bus, key, handler):
        super().__init__(bus, key)
        self.asked, self.handler = handler, _Channel()  # the Zenoh handler it was declared with


class _Payload:
    def __init__(self, data: bytes):
        self.data = data

    def to_bytes(self) -> bytes:
        return self.data


class _Sample:
    """A received sample: key, kind (put or delete) and payload."""

    def __init__(self, key, kind="put", payload=b""):
        import zenoh

        self.key_expr = key
        self.kind = zenoh.SampleKind.PUT if kind == "put" else zenoh.SampleKind.DELETE
        self.payload = _Payload(payload)


class FakeBus:
    """Just enough of a Zenoh session: publishers record, subscribers are channels to fill."""

    def __init__(self):
        self.puts: list[tuple[str, bytes]] = []
        self.subs: dict[str, _Subscriber] = {}

    def declare_subscriber(self, key, handler, history=False):
        self.subs[key] = _Subscriber(self, key, handler)
        return self.subs[key]

    def declare_publisher(self, key):
        return _Entity(self, key)

    def declare_token(self, key):
        return _Entity(self, key)

    def liveliness(self):
        return self

    def deliver(self, key, sample):
        """A sample arrives on the subscriber of ``key``."""
        self.subs[key].handler.items.append(sample)

    def sent(self, suffix, cls):
        return [decode(p, cls) for k, p in self.puts if k.endswith(suffix)]


def reasoner_token(service, present: bool):
    sample = _Sample("kbs/alive/reasoner/r1", "put" if present else "delete")
    service.session.deliver(keys.alive_any("reasoner"), sample)


def deliver(service, key, payload: bytes):
    service.session.deliver(key, _Sample(key, "put", payload))


@pytest.fixture()
def rig(pr2, hold_q):
    q = hold_q(pr2)
    pr2.update(q)
    cup = pr2.placement(pr2.tool_frames["right"]) * pin.SE3(np.eye(3), np.array([0.0, 0, -0.08]))
    bowl = cup.translation + np.array([0.05, 0.3, -0.3])
    bus = FakeBus()
    opts = Options(robot=ROBOT, task=pour_task(), theory="pour", lockstep=False)
    service = ControllerService(bus, pr2, opts)
    reasoner_token(service, True)

    def state(seq, t, in_bowl=0):
        return make_state(pr2, q, seq, t, cup, bowl, in_bowl)

    return service, bus, state


def decide(service, facts_seq, perform, query=(), rules=None):
    msg = decision(facts_seq, perform, query, rules, epoch=service.loop.epoch)
    deliver(service, keys.decision(ROBOT), msg.encode())


def test_facts_on_reasoning_ticks_and_stop_before_the_first_decision(rig):
    service, bus, state = rig
    for k in range(5):  # 5 states at 50 Hz = one reasoning period
        service.handle(state(k, k * 0.02))
    facts = bus.sent("/facts", Facts)
    assert len(facts) == 1 and facts[0].theory == "pour" and facts[0].goal == {"particles": 40}
    lits = facts[0].facts
    assert "SourceRole(cup)" in lits and "Container(bowl)" in lits
    assert "-goalReached(bowl)" in lits and lits["-goalReached(bowl)"] == 0
    assert any(k.endswith("near(cup,bowl)") for k in lits)
    cmds = bus.sent("/sim/command", Command)
    assert len(cmds) == 5 and all(c.stop and not np.any(c.qd) for c in cmds)
    assert [c.state_seq for c in cmds] == [0, 1, 2, 3, 4]
    assert "no decision" in cmds[0].reason
    assert bus.sent("/controller/status", Status)[-1].phase == "safe_stop"


def test_decision_moves_the_robot_and_queries_drive_the_next_facts(rig, caplog):
    service, bus, state = rig
    service.handle(state(0, 0.0))
    rules = {"increaseTilting(cup)": ["18b"]}
    decide(service, 1, ["increaseTilting(cup)"], ["movesUpIn(particles,bowl)"], rules)
    with caplog.at_level(logging.INFO, logger="kbs.controller"):
        for k in range(1, 6):
            service.handle(state(k, k * 0.02))
    assert "increaseTilting(cup) <- 18b" in caplog.text
    cmds = bus.sent("/sim/command", Command)
    assert not cmds[-1].stop and np.linalg.norm(cmds[-1].qd) > 1e-3
    facts = bus.sent("/facts", Facts)
    assert len(facts) == 2 and facts[1].queries == ["movesUpIn(particles,bowl)"]
    assert "-movesUpIn(particles,bowl)" in facts[1].facts
    assert bus.sent("/controller/status", Status)[-1].phase == "running"


def test_safe_stop_when_the_token_goes_and_resume_when_it_is_back(rig):
    service, bus, state = rig
    service.handle(state(0, 0.0))
    decide(service, 1, ["moveLeft(cup)"])
    service.handle(state(1, 0.02))
    assert not bus.sent("/sim/command", Command)[-1].stop
    reasoner_token(service, False)
    service.handle(state(2, 0.04))
    last = bus.sent("/sim/command", Command)[-1]
    assert last.stop and not np.any(last.qd) and "liveliness" in last.reason
    status = bus.sent("/controller/status", Status)[-1]
    assert status.phase == "safe_stop" and "liveliness" in status.reason
    reasoner_token(service, True)
    decide(service, 2, ["moveLeft(cup)"])
    service.handle(state(3, 0.06))
    assert not bus.sent("/sim/command", Command)[-1].stop
    assert bus.sent("/controller/status", Status)[-1].phase == "running"


def test_safe_stop_after_three_silent_reasoner_periods(rig):
    service, bus, state = rig
    service.handle(state(0, 0.0))
    decide(service, 1, ["moveLeft(cup)"])
    service.handle(state(1, 0.02))
    service.loop.progress.decision_wall = time.monotonic() - 0.31  # 3.1 periods of 0.1 s ago
    service.handle(state(2, 0.04))
    last = bus.sent("/sim/command", Command)[-1]
    assert last.stop and "no decision for" in last.reason


def test_unknown_primitive_is_logged_once_and_ignored(rig, caplog):
    service, bus, state = rig
    service.handle(state(0, 0.0))
    decide(service, 1, ["juggle(cup)", "moveUp(cup)"])
    with caplog.at_level(logging.WARNING, logger="kbs.controller"):
        for k in range(1, 4):
            service.handle(state(k, k * 0.02))
    assert caplog.text.count("unknown primitive juggle(cup)") == 1
    cmd = bus.sent("/sim/command", Command)[-1]
    assert not cmd.stop and np.linalg.norm(cmd.qd) > 1e-4


def test_done_when_the_goal_is_reached_and_no_primitive_remains(rig):
    service, bus, state = rig
    service.handle(state(0, 0.0, in_bowl=40))
    decide(service, 1, [])
    assert service.handle(state(1, 0.02, in_bowl=40)) is True
    last = bus.sent("/sim/command", Command)[-1]
    assert last.done and not np.any(last.qd)
    status = bus.sent("/controller/status", Status)[-1]
    assert status.phase == "done" and status.outcome["in_destination"] == 40


def test_lockstep_waits_for_the_decision_of_its_facts(pr2, hold_q):
    q = hold_q(pr2)
    pr2.update(q)
    cup = pr2.placement(pr2.tool_frames["right"])
    bus = FakeBus()
    opts = Options(robot=ROBOT, task=pour_task(), theory="pour", lockstep=True)
    service = ControllerService(bus, pr2, opts)
    reasoner_token(service, True)
    decide(service, 1, ["moveUp(cup)"])  # already queued: the wait ends with it
    service.handle(make_state(pr2, q, 0, 0.0, cup, cup.translation + [0, 0.3, -0.3]))
    cmd = bus.sent("/sim/command", Command)[-1]
    assert not cmd.stop and cmd.state_seq == 0 and np.linalg.norm(cmd.qd) > 0


def test_a_repeated_state_gets_the_same_answer_and_a_new_run_starts_over(rig):
    service, bus, state = rig
    service.handle(state(0, 0.0))
    decide(service, 1, ["moveUp(cup)"])
    service.handle(state(1, 0.02))
    service.handle(state(1, 0.02))  # the sim repeats a state it thinks unanswered
    cmds = [p for k, p in bus.puts if k.endswith("/sim/command")]
    assert len(cmds) == 3 and cmds[1] == cmds[2]
    assert len(bus.sent("/facts", Facts)) == 1
    service.handle(state(0, 0.0))  # seq back to 0: a new run
    assert len(bus.sent("/facts", Facts)) == 2 and service.loop.progress.facts_seq == 1


def test_lockstep_safe_stop_when_the_decision_on_its_facts_never_comes(pr2, hold_q):
    q = hold_q(pr2)
    pr2.update(q)
    cup = pr2.placement(pr2.tool_frames["right"])
    bus = FakeBus()
    opts = Options(
        robot=ROBOT, task=pour_task(), theory="pour", lockstep=True, decision_timeout=0.5
    )
    service = ControllerService(bus, pr2, opts)
    reasoner_token(service, True)
    t0 = time.monotonic()
    service.handle(make_state(pr2, q, 0, 0.0, cup, cup.translation + [0, 0.3, -0.3]))
    assert time.monotonic() - t0 >= 0.45  # it did wait for the decision, up to the timeout
    # The facts were published again while waiting (every three reasoner periods).
    assert len(bus.sent("/facts", Facts)) >= 2
    cmd = bus.sent("/sim/command", Command)[-1]
    assert cmd.stop and "no decision" in cmd.reason


def test_a_state_it_cannot_use_is_reported_and_the_service_keeps_serving(rig):
    import threading

    service, bus, state = rig
    bad = state(0, 0.0)
    bad.scene = {"roles": {"destination": "bowl"}}  # no source

    def wait_until(pred):
        deadline = time.monotonic() + 5
        while time.monotonic() < deadline and not pred():
            time.sleep(0.01)
        return pred()

    def failed():
        return [s for s in bus.sent("/controller/status", Status) if s.phase == "failed"]

    worker = threading.Thread(target=service.run)
    worker.start()
    try:
        deliver(service, keys.state(ROBOT), bad.encode())
        assert wait_until(failed) and "source" in failed()[0].reason
        deliver(service, keys.state(ROBOT), b"not msgpack at all")
        deliver(service, keys.state(ROBOT), state(1, 0.02).encode())
        assert wait_until(lambda: bus.sent("/sim/command", Command))
        assert bus.sent("/sim/command", Command)[-1].state_seq == 1  # the good state answered
    finally:
        service.stop_event.set()
        worker.join(timeout=5)
    assert not worker.is_alive()


@pytest.fixture()
def upright_rig(pr2, hold_q):
    """The rig with the cup standing upright (the hand's own frame tilts it by 100 degrees)."""
    q = hold_q(pr2)
    pr2.update(q)
    hand = pr2.placement(pr2.tool_frames["right"])
    cup = pin.SE3(np.eye(3), hand.translation)
    bowl = cup.translation + np.array([0.05, 0.3, -0.3])
    bus = FakeBus()
    opts = Options(robot=ROBOT, task=pour_task(), theory="pour", lockstep=False)
    service = ControllerService(bus, pr2, opts)
    reasoner_token(service, True)
    return service, bus, lambda seq, t: make_state(pr2, q, seq, t, cup, bowl, in_bowl=20)


def run_empty(service, bus, state, periods, primitive_at=None, upright=True):
    """Handle states, answering every facts message with an empty decision (or, on the
    ``primitive_at``-th, with moveUp); the step at which the controller finished, or None."""
    n = 0
    for k in range(5 * periods):
        seen = len(bus.sent("/facts", Facts))
        if service.handle(state(k, k * 0.02)):
            return k
        facts = bus.sent("/facts", Facts)
        if len(facts) > seen:
            n += 1
            assert ("upright(cup)" in facts[-1].facts) == upright
            decide(service, facts[-1].seq, ["moveUp(cup)"] if n == primitive_at else [])
    return None


def test_done_short_of_the_goal_after_eleven_empty_decisions_upright(upright_rig):
    """The authors' end: more than 10 empty decisions (draining stops with a few left)."""
    service, bus, state = upright_rig
    assert run_empty(service, bus, state, periods=20) is not None
    assert len(bus.sent("/facts", Facts)) == 11  # done once the 11th empty decision came
    status = bus.sent("/controller/status", Status)[-1]
    assert status.phase == "done" and status.outcome["result"] == "theory_done"
    assert status.outcome["in_destination"] == 20 and "11 empty decisions" in status.reason
    assert bus.sent("/sim/command", Command)[-1].done


def test_a_primitive_restarts_the_count_of_empty_decisions(upright_rig):
    service, bus, state = upright_rig
    assert run_empty(service, bus, state, periods=15, primitive_at=8) is None
    assert service.loop.progress.idle == 7  # decisions 9-15


def test_a_tilted_source_holding_still_is_not_done(rig):
    """A theory may hold a pouring angle with no primitive (pour_precise near the goal)."""
    service, bus, state = rig  # the rig's cup is tilted by 100 degrees
    assert run_empty(service, bus, state, periods=15, upright=False) is None
    assert service.loop.progress.idle == 0


def test_the_service_reads_the_bus_through_zenoh_channels(pr2):
    """Lockstep states in a FIFO (each is answered), realtime ones in a ring of one (only the
    newest matters); decisions and liveliness in FIFOs (each counts, in order)."""
    import zenoh

    fifo, ring = zenoh.handlers.FifoChannel, zenoh.handlers.RingChannel
    for lockstep, states in ((True, fifo), (False, ring)):
        bus = FakeBus()
        opts = Options(robot=ROBOT, task=pour_task(), theory="pour", lockstep=lockstep)
        ControllerService(bus, pr2, opts)
        assert isinstance(bus.subs[keys.state(ROBOT)].asked, states)
        assert isinstance(bus.subs[keys.decision(ROBOT)].asked, fifo)
        assert isinstance(bus.subs[keys.alive_any("reasoner")].asked, fifo)
