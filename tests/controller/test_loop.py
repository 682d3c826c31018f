"""The controller's loop without a bus: decisions accepted or dropped, stale and lost reasoner,
safe stop and resume, the lockstep wait, the done rule, and what is commanded.

``controller.loop.ControlLoop`` runs with the real PR2 model, servo, QP and SEMINT; its inputs
are real ``protocol`` messages, and the wall clock is the ``now`` each call takes, so nothing
here waits. No bus and no process: ``test_service.py`` checks the Zenoh side on a fake bus.
"""

from __future__ import annotations

import dataclasses
import logging
import subprocess
import sys

import numpy as np
import pinocchio as pin
import pytest
from pour_states import ROBOT, decision, make_state

from controller.config import Safety, load_task
from controller.loop import (
    DECISION_AGE_PERIODS,
    IDLE_DECISIONS,
    SIM_SILENCE_S,
    STALE_PERIODS,
    ControlLoop,
    Options,
    Step,
)
from controller.twist import TILT_BACK_MIN_RATE, n_t_tilt_back_rate, tilt_back_axis
from protocol import Command

TOKEN = "kbs/alive/reasoner/r1"
DT = 0.02  # 50 Hz: a reasoning tick (10 Hz) every 5 states


class Rig:
    """A loop with a reasoner alive, and the states of its scene (cup in the right hand)."""

    def __init__(
        self, model, q, lockstep=False, upright=False, in_bowl=0, posture=False, moves=False, **opts
    ):
        model.update(q)
        hand = model.placement(model.tool_frames["right"])
        if upright:
            self.cup = pin.SE3(np.eye(3), hand.translation)
        else:  # the hand's own frame: the cup tilted by 100 degrees
            self.cup = hand * pin.SE3(np.eye(3), np.array([0.0, 0, -0.08]))
        self.bowl = self.cup.translation + np.array([0.05, 0.3, -0.3])
        self.model, self.q, self.lockstep, self.in_bowl = model, q, lockstep, in_bowl
        #: the joints follow each command for one period, the cup with the hand (else they stand)
        self.moves, self._grasp = moves, hand.inverse() * self.cup
        task = load_task("pour")
        if not posture:  # the safe stop alone: zero velocity (the posture's tests turn it on)
            task = dataclasses.replace(task, safety=Safety())
        self.loop = ControlLoop(
            model, Options(robot=ROBOT, task=task, theory="pour", lockstep=lockstep, **opts)
        )
        self.loop.on_reasoner(TOKEN, True)

    def decision(self, *args, **kw):
        """A decision echoing this loop's epoch (as the reasoner does)."""
        return decision(*args, epoch=self.loop.epoch, **kw)

    def state(self, seq, in_bowl=None):
        """State ``seq`` at sim time ``seq * DT``."""
        n = self.in_bowl if in_bowl is None else in_bowl
        if self.moves:
            self.model.update(self.q)
            self.cup = self.model.placement(self.model.tool_frames["right"]) * self._grasp
        return make_state(
            self.model, self.q, seq, seq * DT, self.cup, self.bowl, n, lockstep=self.lockstep
        )

    def answer(self, seq, now=0.0, in_bowl=None):
        """One state that needs no wait, from arrival to command: (first step, command step)."""
        first = self.loop.on_state(self.state(seq, in_bowl), now)
        assert not self.loop.waiting(now)
        last = self.loop.command(now)
        if self.moves and last.command is not None:
            self.q = self.q + np.asarray(last.command.qd) * DT
        return first, last


@pytest.fixture()
def rig(pr2, hold_q):
    return Rig(pr2, hold_q(pr2))


def moving(step: Step) -> bool:
    c = step.command
    return c is not None and not c.stop and not c.done and float(np.linalg.norm(c.qd)) > 1e-4


def stopped(step: Step, why: str) -> bool:
    c = step.command
    return c is not None and c.stop and not np.any(c.qd) and why in c.reason


# --- facts -------------------------------------------------------------------------------------


def test_facts_on_reasoning_ticks_and_a_safe_stop_before_the_first_decision(rig):
    steps = [rig.answer(k) for k in range(6)]
    facts = [first.facts for first, _ in steps]
    assert [f is not None for f in facts] == [True, False, False, False, False, True]
    assert (facts[0].seq, facts[0].t, facts[5].seq) == (1, 0.0, 2)
    assert facts[0].theory == "pour" and facts[0].goal == {"particles": 40}
    assert "SourceRole(cup)" in facts[0].facts and "-goalReached(bowl)" in facts[0].facts
    cmds = [cmd.command for _, cmd in steps]
    assert [c.state_seq for c in cmds] == [0, 1, 2, 3, 4, 5]
    assert all(stopped(cmd, "no decision yet") for _, cmd in steps)
    # the status goes out when the phase changes and on reasoning ticks, not on every state
    statuses = [cmd.status for _, cmd in steps]
    assert [s is not None for s in statuses] == [True, False, False, False, False, True]
    assert statuses[0].phase == "safe_stop" and statuses[0].reason == "no decision yet"


def test_the_decisions_queries_drive_the_next_facts(rig):
    rig.answer(0)
    rig.loop.on_decision(rig.decision(1, ["moveUp(cup)"], ["movesUpIn(particles,bowl)"]), 0.0)
    facts = [rig.answer(k)[0].facts for k in range(1, 6)]
    assert facts[:4] == [None] * 4
    assert facts[4].queries == ["movesUpIn(particles,bowl)"]
    assert "-movesUpIn(particles,bowl)" in facts[4].facts


# --- decisions ---------------------------------------------------------------------------------


def send_facts(rig, n):
    """Answer states until facts 1..n are sent (a reasoning tick every 5 states)."""
    for k in range(5 * n - 4):
        rig.answer(k)
    assert rig.loop.progress.facts_seq == n


def test_which_decisions_are_accepted_and_which_dropped(rig, caplog):
    loop = rig.loop
    send_facts(rig, 3)
    assert not loop.on_decision(rig.decision(1, ["moveUp(cup)"], robot="tiago"), 0.0)
    assert loop.progress.decision is None  # another robot's
    assert loop.on_decision(rig.decision(2, ["moveUp(cup)"], ["upright(cup)"]), 1.0)
    assert not loop.on_decision(rig.decision(1, ["moveLeft(cup)"]), 2.0)  # older facts: late
    lp = loop.progress
    assert (lp.decision.facts_seq, lp.perform, lp.decision_wall) == (2, ("moveUp(cup)",), 1.0)
    assert lp.queries == ["upright(cup)"]
    assert loop.on_decision(rig.decision(2, ["moveUp(cup)"]), 3.0)  # the same facts answered again
    assert lp.decision_wall == 3.0 and lp.queries == []
    with caplog.at_level(logging.WARNING, logger="kbs.controller"):
        assert loop.on_decision(rig.decision(3, [], error="unknown_theory: no pour"), 4.0)
    assert "reasoner error on facts 3: unknown_theory" in caplog.text
    assert lp.decision.facts_seq == 3 and lp.perform == ()  # used: it has no primitive


def test_decision_changes_are_logged_with_their_rules(rig, caplog):
    rules = {"increaseTilting(cup)": ["18b"]}
    send_facts(rig, 2)
    with caplog.at_level(logging.INFO, logger="kbs.controller"):
        rig.loop.on_decision(rig.decision(1, ["increaseTilting(cup)"], rules=rules), 0.0)
        rig.loop.on_decision(rig.decision(2, ["increaseTilting(cup)"]), 0.0)  # no change: no line
    assert caplog.text.count("decision ") == 1
    assert "increaseTilting(cup) <- 18b" in caplog.text


# --- safe stop: stale and lost reasoner ----------------------------------------------------------


def test_realtime_safe_stop_when_decisions_go_stale_and_resume(rig):
    period = STALE_PERIODS / 10.0  # three reasoner periods at 10 Hz: 0.3 s
    rig.answer(0, now=0.0)
    rig.loop.on_decision(rig.decision(1, ["moveUp(cup)"]), 0.0)
    assert moving(rig.answer(1, now=period - 0.01)[1])
    _, late = rig.answer(2, now=period + 0.01)
    assert stopped(late, "no decision for 0.31 s (> 3 reasoner periods)")
    assert late.pause == 0.0  # realtime: nobody waits for us
    assert late.status.phase == "safe_stop"
    rig.loop.on_decision(rig.decision(1, ["moveUp(cup)"]), 0.35)
    _, back = rig.answer(3, now=0.36)
    assert moving(back) and back.status.phase == "running"


def test_safe_stop_while_no_reasoner_token_is_seen_and_resume(rig):
    loop = rig.loop
    rig.answer(0)
    loop.on_decision(rig.decision(1, ["moveUp(cup)"]), 0.0)
    loop.on_reasoner("kbs/alive/reasoner/r2", True)
    loop.on_reasoner(TOKEN, False)  # one of two reasoners went: still alive
    assert moving(rig.answer(1)[1])
    loop.on_reasoner("kbs/alive/reasoner/r2", False)
    _, gone = rig.answer(2)
    assert not loop.reasoner_alive
    assert stopped(gone, "reasoner liveliness token gone") and gone.status.phase == "safe_stop"
    _, still = rig.answer(3)
    assert stopped(still, "liveliness") and still.status is None  # said once, not every state
    loop.on_reasoner(TOKEN, True)
    _, back = rig.answer(4)
    assert moving(back) and back.status.phase == "running"


# --- the lockstep wait ---------------------------------------------------------------------------


@pytest.fixture()
def lockstep(pr2, hold_q):
    return Rig(pr2, hold_q(pr2), lockstep=True, decision_timeout=5.0)


def test_lockstep_waits_for_the_decision_on_its_facts(lockstep):
    loop = lockstep.loop
    first = loop.on_state(lockstep.state(0), 10.0)
    assert first.facts.seq == 1 and first.command is None  # no command before the decision
    assert loop.waiting(10.0) and loop.wait_s(10.0) == 0.05
    assert loop.due_facts(10.29) is None
    assert loop.due_facts(10.3) is first.facts  # the same facts again, three periods later
    assert loop.due_facts(10.5) is None and loop.wait_s(10.5999) == pytest.approx(1e-3)
    loop.on_decision(lockstep.decision(1, ["moveUp(cup)"]), 10.4)
    assert not loop.waiting(10.4)
    cmd = loop.command(10.4)
    assert moving(cmd) and cmd.command.state_seq == 0 and cmd.pause == 0.0
    for k in range(1, 5):  # between reasoning ticks there is nothing to wait for
        assert loop.on_state(lockstep.state(k), 11.0).facts is None
        assert not loop.waiting(11.0)
        assert moving(loop.command(11.0))


def test_lockstep_safe_stop_when_the_decision_on_its_facts_never_comes(lockstep):
    loop = lockstep.loop
    loop.on_state(lockstep.state(0), 0.0)
    assert loop.waiting(0.0) and loop.waiting(4.99) and not loop.waiting(5.0)
    none_yet = loop.command(5.0)
    assert stopped(none_yet, "no decision yet")
    assert none_yet.pause == DT  # the sim waits for us: sim time keeps close to wall time
    loop.on_decision(lockstep.decision(1, ["moveUp(cup)"]), 6.0)
    for k in range(1, 5):
        loop.on_state(lockstep.state(k), 6.0)
        assert moving(loop.command(6.0))
    loop.on_state(lockstep.state(5), 7.0)  # facts 2
    assert loop.waiting(7.0) and not loop.waiting(12.0)
    late = loop.command(12.0)
    assert stopped(late, "no decision on facts 2 within 5 s") and late.status.phase == "safe_stop"


def test_lockstep_wait_ends_at_once_when_the_reasoner_goes(lockstep):
    loop = lockstep.loop
    loop.on_state(lockstep.state(0), 0.0)
    assert loop.waiting(0.0)
    loop.on_reasoner(TOKEN, False)
    assert not loop.waiting(0.01)
    assert stopped(loop.command(0.01), "reasoner liveliness token gone")


# --- the done rule -------------------------------------------------------------------------------


def test_done_when_the_goal_is_reached_and_the_latest_decision_has_no_primitive(pr2, hold_q):
    rig = Rig(pr2, hold_q(pr2), moves=True)  # moving up since facts 1: a decision on them is old
    rig.answer(0)
    rig.loop.on_decision(rig.decision(1, ["moveUp(cup)"]), 0.0)
    for k in range(1, 5):
        rig.answer(k)
    first, _ = rig.answer(5, in_bowl=40)  # facts 2: the goal is reached
    assert "goalReached(bowl)" in first.facts.facts
    rig.loop.on_decision(rig.decision(1, []), 0.0)  # no primitive, but on the older facts 1
    _, not_yet = rig.answer(6, in_bowl=40)
    assert not not_yet.done and not not_yet.command.done
    rig.loop.on_decision(rig.decision(2, []), 0.0)
    _, done = rig.answer(7, in_bowl=40)
    assert done.done and done.command.done and not np.any(done.command.qd)
    assert done.command.reason == "goal reached"
    assert done.status.phase == "done" and done.status.reason == "goal reached, no primitive"
    outcome = done.status.outcome
    assert outcome["result"] == "goal_reached" and outcome["in_destination"] == 40
    assert outcome["goal"] == 40.0 and outcome["t"] == 7 * DT


def run_empty(rig, periods, primitive_at=None):
    """Answer every facts with an empty decision (the ``primitive_at``-th with moveUp); the
    step that ended the task, or None."""
    n = 0
    for k in range(5 * periods):
        first, last = rig.answer(k)
        if last.done:
            return last
        if first.facts is not None:
            n += 1
            perform = ["moveUp(cup)"] if n == primitive_at else []
            rig.loop.on_decision(rig.decision(first.facts.seq, perform), 0.0)
    return None


def test_theory_done_after_more_than_ten_empty_decisions_with_the_source_upright(pr2, hold_q):
    rig = Rig(pr2, hold_q(pr2), upright=True, in_bowl=20)
    done = run_empty(rig, periods=20)
    assert done is not None and rig.loop.progress.facts_seq == IDLE_DECISIONS + 1
    assert done.command.reason == f"upright, {IDLE_DECISIONS + 1} empty decisions"
    assert done.status.outcome["result"] == "theory_done"
    assert done.status.outcome["in_destination"] == 20


def test_a_primitive_restarts_the_count_and_a_tilted_source_is_never_done(pr2, hold_q):
    upright = Rig(pr2, hold_q(pr2), upright=True, in_bowl=20)
    assert run_empty(upright, periods=15, primitive_at=8) is None
    assert upright.loop.progress.idle == 7  # decisions 9-15
    tilted = Rig(pr2, hold_q(pr2), in_bowl=20)  # a theory may hold a pouring angle
    assert run_empty(tilted, periods=15) is None and tilted.loop.progress.idle == 0


# --- what is commanded ---------------------------------------------------------------------------


def test_the_command_moves_the_robot_as_the_decision_says(rig, pr2, caplog):
    rig.answer(0)
    rig.loop.on_decision(rig.decision(1, ["juggle(cup)", "moveUp(cup)"]), 0.0)
    with caplog.at_level(logging.WARNING, logger="kbs.controller"):
        cmds = [rig.answer(k)[1] for k in range(1, 4)]
    assert caplog.text.count("unknown primitive juggle(cup)") == 1  # logged once, ignored
    c: Command = cmds[-1].command
    assert [s.command.seq for s in cmds] == [2, 3, 4]  # one command per state, numbered
    assert (c.robot, c.state_seq, c.t) == (ROBOT, 3, 3 * DT)
    assert c.joint_names == list(pr2.joint_names) and c.qd.shape == (pr2.nv,)
    assert np.all(np.abs(c.qd) <= pr2.v_max + 1e-9)
    tool = pr2.tool_frames["right"]
    pr2.update(rig.q)
    z0 = pr2.placement(tool).translation[2]
    pr2.update(rig.q + c.qd * DT)
    assert pr2.placement(tool).translation[2] > z0  # moveUp: the held cup goes up
    status = cmds[0].status
    assert status.phase == "running" and status.perform == ["juggle(cup)", "moveUp(cup)"]


def test_a_repeated_state_gets_the_same_command_and_a_new_run_starts_over(rig):
    rig.answer(0)
    rig.loop.on_decision(rig.decision(1, ["moveUp(cup)"]), 0.0)
    _, answered = rig.answer(1)
    again = rig.loop.on_state(rig.state(1), 0.0)
    assert again.command is answered.command and again.facts is None and again.status is None
    assert rig.loop.pending is None  # nothing else to do for a repeat
    first, _ = rig.answer(0)  # seq back to 0: a new sim run
    assert first.facts.seq == 1 and rig.loop.progress.decision is None


def test_a_state_it_cannot_use_fails_once_per_distinct_error(rig):
    bad = rig.state(0)
    bad.scene = {"roles": {"destination": "bowl"}}  # no source
    with pytest.raises(ValueError) as err:
        rig.loop.on_state(bad, 0.0)
    failed = rig.loop.failed(bad, err.value)
    assert failed.status.phase == "failed" and "source" in failed.status.reason
    assert rig.loop.failed(bad, err.value) == Step()  # the same error again: said once
    _, cmd = rig.answer(1)  # a good state is served
    assert cmd.command.state_seq == 1


def test_the_loop_needs_no_zenoh():
    code = "import sys, controller.loop; sys.exit('zenoh' in sys.modules)"
    assert subprocess.run([sys.executable, "-c", code], timeout=120).returncode == 0


# --- issue 19: states of its sim only, decisions on its own facts only ---------------------------


def test_a_state_whose_joints_are_not_the_robots_is_refused_and_nothing_changes(rig, caplog):
    """O1: one msgpack-valid state with one joint name and a large seq raised IndexError and
    ended the run (the next real state then looked like a new sim run)."""
    loop = rig.loop
    rig.answer(0)
    loop.on_decision(rig.decision(1, ["moveUp(cup)"]), 0.0)
    rig.answer(1)
    bad = rig.state(1_000_000)
    bad.joint_names, bad.q, bad.qd = ["base_x"], np.zeros(1), np.zeros(1)
    with caplog.at_level(logging.WARNING, logger="kbs.controller"):
        for now in (0.1, 0.2, 1.3):
            assert loop.on_state(bad, now) == Step() and loop.pending is None
    # refused, logged with the key and the reason, at most once a second
    assert caplog.text.count("refused on kbs/pr2/sim/state") == 2
    assert "1 names (base_x), not this robot's controlled joints" in caplog.text
    assert loop.refused[("kbs/pr2/sim/state", "joints")] == 3
    moved = rig.state(1_000_001)  # the robot's joints in another order: refused as well
    moved.joint_names = moved.joint_names[::-1]
    assert loop.on_state(moved, 1.4) == Step()
    _, cmd = rig.answer(2)  # no state change: the run goes on where it was
    assert moving(cmd) and cmd.command.state_seq == 2
    assert loop.progress.decision.facts_seq == 1 and loop.progress.facts_seq == 1


def test_another_robots_joint_order_is_mapped_at_the_start(pr2, hold_q):
    rig = Rig(pr2, hold_q(pr2))
    first = rig.state(0)
    order = list(range(len(first.joint_names)))[::-1]
    first.joint_names = [first.joint_names[i] for i in order]
    first.q, first.qd = first.q[order], first.qd[order]
    assert rig.loop.on_state(first, 0.0).facts is not None  # admitted: the mapping is fixed
    assert np.allclose(rig.loop.pending.q, rig.q)


def epoch_state(rig, seq, epoch, t=None):
    s = rig.state(seq)
    s.epoch = epoch
    if t is not None:
        s.t = t
    return s


def test_seq_and_t_move_forward_within_a_sim_epoch_and_a_restarted_sim_is_followed(rig, caplog):
    """O1/O2: a replayed or foreign state neither restarts nor freezes the run; a new sim epoch
    after the old one fell silent is a restarted sim, followed from its first state."""
    loop = rig.loop
    for k in range(6):
        loop.on_state(epoch_state(rig, k, "simA"), 0.01 * k)
        if k == 0:
            loop.on_decision(rig.decision(1, ["moveUp(cup)"]), 0.0)
        assert moving(loop.command(0.01 * k))
    ours = loop.epoch
    with caplog.at_level(logging.WARNING, logger="kbs.controller"):
        assert loop.on_state(epoch_state(rig, 3, "simA"), 0.06) == Step()  # seq went back
        assert loop.on_state(epoch_state(rig, 6, "simA", t=0.01), 0.06) == Step()  # t went back
        assert loop.on_state(epoch_state(rig, 0, "simB"), 0.07) == Step()  # a foreign sim
    assert "seq: 3 after 5 within epoch 'simA'" in caplog.text
    assert "t: 0.01 s after 0.1 s" in caplog.text
    assert "'simB' is not the sim's followed ('simA')" in caplog.text
    assert loop.epoch == ours and loop.progress.facts_seq == 2  # nothing changed
    again = loop.on_state(epoch_state(rig, 5, "simA"), 0.08)  # a repeat is answered again
    assert again.command is not None and again.command.state_seq == 5
    assert again.command.epoch == "simA"  # the command names the sim run it answers
    loop.on_state(epoch_state(rig, 6, "simA"), 0.08)
    assert moving(loop.command(0.08))
    # simA falls silent (the sim was restarted): simB is followed, the run starts over
    first = loop.on_state(epoch_state(rig, 0, "simB"), 0.08 + SIM_SILENCE_S)
    assert first.facts is not None and first.facts.seq == 1
    assert loop.epoch != ours and first.facts.epoch == loop.epoch  # a new run, a new epoch
    assert stopped(loop.command(3.0), "no decision yet")


def test_decisions_count_only_on_facts_sent_in_this_epoch(rig, caplog):
    """O2: forged facts with seq 1000001 were answered by the reasoner, and the controller then
    dropped every real decision as older: the robot stood still."""
    loop = rig.loop
    rig.answer(0)
    with caplog.at_level(logging.WARNING, logger="kbs.controller"):
        assert not loop.on_decision(rig.decision(1_000_001, ["moveLeft(cup)"]), 0.0)
        assert not loop.on_decision(decision(1, ["moveLeft(cup)"], epoch="foreign"), 0.0)
        assert not loop.on_decision(decision(1, ["moveLeft(cup)"]), 0.0)  # an old reasoner's
    assert "facts 1000001 were not sent in this epoch" in caplog.text
    assert "epoch 'foreign' is not this run's" in caplog.text
    assert loop.progress.decision is None
    assert loop.on_decision(rig.decision(1, ["moveUp(cup)"]), 0.05)
    for k in range(1, 6):
        rig.answer(k, now=0.1)
    assert loop.on_decision(rig.decision(2, ["moveDown(cup)"]), 0.15)  # each real one counts
    assert loop.progress.perform == ("moveDown(cup)",)
    old = loop.epoch
    rig.answer(0, now=0.2)  # a new sim run (an old sim: seq back to 0): a new epoch
    assert loop.epoch != old
    assert not loop.on_decision(decision(1, ["moveUp(cup)"], epoch=old), 0.2)  # a replay


# --- issue 19: the safe posture, and decisions too old -------------------------------------------


def tilt_deg(model, q, loop):
    """The held cup's tilt from upright (degrees) at joint positions ``q``."""
    model.update(q)
    task = loop.servo.tasks["source"][0]
    z = task.placement(model).rotation[2, 2]
    return float(np.degrees(np.arccos(np.clip(z, -1, 1))))


def test_the_safe_posture_turns_the_source_upright_when_the_reasoner_is_lost(pr2, hold_q):
    """O4: on reasoner loss the robot stopped with the cup tilted, and it kept pouring."""
    rig = Rig(pr2, hold_q(pr2), posture=True)
    loop = rig.loop
    assert loop.task.safety.posture == ("decreaseTilting({source})",)
    rig.answer(0)
    loop.on_decision(rig.decision(1, ["increaseTilting(cup)"]), 0.0)
    rig.answer(1)
    loop.on_reasoner(TOKEN, False)
    before = tilt_deg(pr2, rig.q, loop)
    for k in range(2, 40):  # the QP ramps up at its acceleration limit
        _, step = rig.answer(k)
    c = step.command
    assert not c.stop and "safe posture: reasoner liveliness token gone" in c.reason
    assert step.status is None or step.status.phase == "safe_stop"
    assert loop.progress.phase == "safe_stop"
    after = tilt_deg(pr2, rig.q + c.qd * DT, loop)
    assert after < before - 0.1  # back towards upright
    upright = Rig(pr2, hold_q(pr2), upright=True, posture=True)
    upright.answer(0)
    upright.loop.on_decision(upright.decision(1, ["moveUp(cup)"]), 0.0)
    upright.loop.on_reasoner(TOKEN, False)
    assert stopped(upright.answer(1)[1], "liveliness")  # upright: hold still


def test_the_safe_posture_turns_straight_back_up_where_n_t_no_longer_does(pr2, hold_q):
    """Pour keeps the paper's fixed tilt axis while it follows the theory, but its safe posture
    turns about the axis that brings the cup upright once n_t no longer does (here, a cup
    turned 100 degrees in the hand's frame): about n_t a cup leaning out of n_t's plane would
    stop short of upright (the posture ends when it passes its least tilt)."""
    rig = Rig(pr2, hold_q(pr2), posture=True)
    loop = rig.loop
    assert loop.task.frames[0].tilt_back_axis == "n_t"
    rig.answer(0)
    loop.on_decision(rig.decision(1, ["increaseTilting(cup)"]), 0.0)
    rig.answer(1)
    loop.on_reasoner(TOKEN, False)
    _, step = rig.answer(2)
    assert step.command.reason.startswith("safe posture: ")
    w = loop._twists["source"][3:]
    z = loop.servo.frame_placement_c("source").rotation[:, 2]
    assert n_t_tilt_back_rate(z, loop.servo.n_t) < TILT_BACK_MIN_RATE  # n_t has done its part
    n_b = tilt_back_axis(z)
    assert n_b is not None and abs(float(n_b @ loop.servo.n_t)) < 0.99  # the two axes differ here
    np.testing.assert_allclose(w, loop.task.gains.gamma * n_b, atol=1e-12)


def test_the_safe_posture_is_each_tasks_own():
    from controller.config import load_task as load

    assert load("pour").safety.posture == ("decreaseTilting({source})",)
    assert load("drain").safety.posture == ("decreaseTilting({source})",)
    assert load("scrape").safety.posture == ()  # stop pushing: hold still
    from controller.config import parse_task

    raw = {"frames": [{"name": "f", "arms": ["right"], "primitives": {"moveUp": "z+"}}]}
    assert (
        parse_task({**raw, "safety": {"max_decision_age_s": 0.8}}).safety.max_decision_age_s == 0.8
    )
    with pytest.raises(ValueError, match="max_decision_age_s"):
        parse_task({**raw, "safety": {"max_decision_age_s": 0}})
    stepped = parse_task({**raw, "safety": {"step_rad": 0.1, "step_m": 0.02}}).safety
    assert (stepped.step_rad, stepped.step_m, stepped.old_decision) == (0.1, 0.02, "step")
    with pytest.raises(ValueError, match="step_m must be positive"):
        parse_task({**raw, "safety": {"step_m": -1}})
    with pytest.raises(ValueError, match="old_decision must be one of"):
        parse_task({**raw, "safety": {"old_decision": "run"}})


def with_old_decision(rig: Rig, old: str) -> Rig:
    """``rig`` with ``[safety].old_decision = old``."""
    task = rig.loop.task
    rig.loop.task = dataclasses.replace(
        task, safety=dataclasses.replace(task.safety, old_decision=old)
    )
    return rig


def test_realtime_acts_only_on_decisions_within_their_age(rig):
    """O8: a reasoner slower than its period: the robot acted on stale decisions and spilled."""
    loop = with_old_decision(rig, "hold").loop
    limit = DECISION_AGE_PERIODS / 10.0
    assert loop.max_decision_age_s == pytest.approx(limit)
    rig.answer(0, now=100.0)  # facts 1 sent at wall 100.0, sim time 0
    loop.on_decision(rig.decision(1, ["moveUp(cup)"]), 100.0 + limit + 0.01)  # a slow answer
    _, old = rig.answer(1, now=100.0 + limit + 0.01)
    assert stopped(old, f"decision on facts 1 is {limit + 0.01 + DT:.2f} s old")
    assert old.status.phase == "safe_stop"
    assert old.status.reason == f"decisions older than {limit:.2f} s"
    timing = old.status.timing
    assert timing["answer_s"] == pytest.approx(limit + 0.01) and timing["slow"] == 1.0
    assert timing["max_decision_age_s"] == pytest.approx(limit)
    for k in range(2, 6):
        rig.answer(k, now=100.6)
    loop.on_decision(rig.decision(2, ["moveUp(cup)"], timing={"total_ms": 40.0}), 100.65)
    _, fresh = rig.answer(6, now=100.65)  # facts 2 (sent at 100.6) answered in 0.05 s
    assert moving(fresh) and fresh.status.phase == "running"
    assert fresh.status.timing["answer_s"] == pytest.approx(0.05)
    assert fresh.status.timing["reasoner_ms"] == 40.0
    # the age grows with sim time since those facts: acted on while within the limit, no longer
    ticks = int(limit / DT)
    _, last = rig.answer(5 + ticks - 3, now=100.66)
    assert moving(last)
    for k in range(5 + ticks - 1, 5 + ticks + 2):
        _, late = rig.answer(k, now=100.67)
    assert stopped(late, "s old")


def test_a_slow_reasoner_paces_the_robot_a_step_on_each_decision(pr2, hold_q):
    """O8, the default ``step``: a decision older than the limit moves the tool frames half a
    step after it came and at most one step from where its facts saw them (a step: ``step_m``
    of travel or ``step_rad`` of turn, measured from the joints), then the robot holds (running,
    not a safe stop) until the next; a silence of 3 times its own pace is a lost reasoner
    (before: a decision too old was never acted on, and a reasoner of 0.5 s a cycle never
    poured a particle)."""
    rig = Rig(pr2, hold_q(pr2), moves=True)
    loop = rig.loop
    safety = loop.task.safety
    assert safety.old_decision == "step" and (safety.step_m, safety.step_rad) == (0.01, 0.2)
    pace = "decisions older than 0.50 s: a step of 0.2 rad or 0.01 m each"

    def run(k0: int, k1: int, now: float) -> list[bool]:
        return [moving(rig.answer(k, now=now)[1]) for k in range(k0, k1)]

    def one_step(moves: list[bool]) -> int:
        """How many states a step moved: all at the start, then none."""
        n = moves.index(False) if False in moves else len(moves)
        assert moves == [True] * n + [False] * (len(moves) - n), moves
        return n

    first, _ = rig.answer(0, now=100.0)  # facts 1 at sim time 0, nothing moved yet
    assert first.facts.seq == 1 and loop.moved == 0.0
    loop.on_decision(rig.decision(1, ["moveUp(cup)"]), 101.0)  # answered 1 s later
    _, one = rig.answer(1, now=101.0)
    assert moving(one) and (one.status.phase, one.status.reason) == ("running", pace)
    n = one_step([True] + run(2, 60, 101.0))
    assert 10 < n < 55  # 5 mm at up to 0.02 m/s: at least 0.25 s, with the ramp up
    assert loop.moved == pytest.approx(0.5, abs=0.1)  # half a step, and a state's motion
    _, held = rig.answer(60, now=101.0)
    assert stopped(held, f"{pace}, waiting for the next") and loop.progress.phase == "running"
    # facts taken after that step (state 60, facts 13): half a step again
    loop.on_decision(rig.decision(13, ["moveUp(cup)"]), 102.0)
    assert loop.step_left() == pytest.approx(0.5)
    before = loop.moved
    one_step(run(61, 121, 102.0))
    assert loop.moved - before == pytest.approx(0.5, abs=0.1)
    # facts taken during that step (state 65, facts 14): only the rest of one step from them
    behind = loop.moved - loop._sent[14][2]
    assert 0.2 < behind < 0.6
    loop.on_decision(rig.decision(14, ["moveUp(cup)"]), 103.0)
    assert loop.step_left() == pytest.approx(min(0.5, 1.0 - behind))
    one_step(run(121, 181, 103.0))
    assert stopped(rig.answer(181, now=103.0)[1], "waiting for the next")
    # a slow reasoner (its pace: facts 14 answered 1 s after they went out) is not lost
    # before 3 times its pace: a hold...
    _, waiting = rig.answer(182, now=105.9)
    assert stopped(waiting, "waiting for the next") and loop.progress.phase == "running"
    _, lost = rig.answer(183, now=106.1)  # ...then the task's safe stop (here: none, hold)
    assert stopped(lost, "no decision for 3.10 s (> 3 times its 1.00 s)")
    assert lost.status.phase == "safe_stop"
    assert lost.status.reason == "no decision for more than 3 times its 1.00 s"


def test_a_decision_grown_old_moves_no_further_than_a_step_from_its_facts(pr2, hold_q):
    """Followed while young (its facts at most 0.5 s old), then old: a decision that has moved
    the frame more than half a step since it came moves no more."""
    rig = Rig(pr2, hold_q(pr2), moves=True)
    rig.answer(0, now=0.0)
    rig.loop.on_decision(rig.decision(1, ["moveUp(cup)"]), 0.0)  # answered at once
    moves = [moving(rig.answer(k, now=0.0)[1]) for k in range(1, 80)]
    n = moves.index(False)
    assert moves == [True] * n + [False] * (79 - n)
    assert n == 25 and 0.5 < rig.loop.moved < 1.1  # young for 25 states (0.5 s)
    assert rig.loop.step_left() < 0.0


def test_an_old_decision_steps_in_distance_so_a_fast_tilt_back_cannot_turn_past_upright(
    pr2, hold_q
):
    """A step is a distance: an old decision to tilt at beta (0.03 rad/s) goes on for seconds,
    one to tilt back at gamma (1 rad/s) for a few control periods. (Followed for the 0.6 s of a
    slow reasoner's cycle, a stale decreaseTilting turned the cup 34 degrees past upright and
    dumped 119 particles.)"""
    for primitive in ("increaseTilting(cup)", "decreaseTilting(cup)"):
        rig = Rig(pr2, hold_q(pr2), moves=True)
        rig.answer(0, now=0.0)
        rig.loop.on_decision(rig.decision(1, [primitive]), 1.0)
        hand = pr2.tool_frames["right"]
        pr2.update(rig.q)
        start = pr2.placement(hand).rotation
        moves = [moving(rig.answer(k, now=1.0)[1]) for k in range(1, 51)]
        pr2.update(rig.q)
        turn = float(np.linalg.norm(pin.log3(start.T @ pr2.placement(hand).rotation)))
        if primitive.startswith("increase"):
            assert all(moves) and turn < 0.1  # 1 s at 0.03 rad/s, and still going
        else:
            n = moves.index(False)
            assert moves == [True] * n + [False] * (50 - n) and n < 20
            assert 0.08 < turn < 0.2  # half a step, not the 1 rad of a second at gamma


def test_a_slow_empty_decision_on_facts_the_robot_has_not_moved_since_ends_the_task(rig):
    """Realtime, a slow reasoner answers facts that are never the latest sent (they come every
    period): an empty decision on facts since which the robot stood still ends the task, as one
    on the latest facts would (before: never done, the run ran out of time)."""
    first, _ = rig.answer(0, now=0.0, in_bowl=40)
    assert "goalReached(bowl)" in first.facts.facts
    for k in range(1, 8):
        rig.answer(k, now=0.02 * k, in_bowl=40)  # facts 2 at state 5, no decision: stopped
    assert rig.loop.progress.facts_seq == 2 and rig.loop.moved < 0.01
    rig.loop.on_decision(rig.decision(1, []), 1.0)
    _, done = rig.answer(8, now=1.0, in_bowl=40)
    assert done.done and done.status.phase == "done"


def test_a_decision_too_old_holds_the_posture_or_stands_still_as_configured(pr2, hold_q):
    for old, expect_posture in (("posture", True), ("hold", False)):
        rig = with_old_decision(Rig(pr2, hold_q(pr2), posture=True), old)
        rig.answer(0, now=0.0)
        rig.loop.on_decision(rig.decision(1, ["increaseTilting(cup)"]), 0.6)  # 0.6 s > 0.5 s
        _, step = rig.answer(1, now=0.6)
        if expect_posture:
            assert not step.command.stop and step.command.reason.startswith("safe posture: ")
        else:
            assert stopped(step, "s old")
        assert step.status.reason == "decisions older than 0.50 s"
        rig.loop.on_decision(rig.decision(1, ["increaseTilting(cup)"]), 0.6)  # again: now young
        _, stale = rig.answer(2, now=1.0)  # no decision for 0.4 s: alive but slow
        if expect_posture:
            assert stale.command.reason.startswith("safe posture: no decision for 0.40 s")
        else:
            assert stopped(stale, "no decision for 0.40 s")
        rig.loop.on_reasoner(TOKEN, False)  # lost: the posture whatever the setting
        _, lost = rig.answer(3, now=1.0)
        assert not lost.command.stop and "safe posture: reasoner liveliness" in lost.command.reason


def test_the_safe_posture_ends_when_the_source_passes_its_most_upright(pr2, hold_q, caplog):
    """A tilt not about the posture's axis has a least above upright_deg: past it, the posture
    would turn the source over the other way (seen once: the cup emptied after a kill -9)."""
    rig = Rig(pr2, hold_q(pr2), posture=True)
    loop = rig.loop
    rig.answer(0)
    loop.on_decision(rig.decision(1, ["increaseTilting(cup)"]), 0.0)
    rig.answer(1)
    loop.on_reasoner(TOKEN, False)
    base = rig.cup
    with caplog.at_level(logging.WARNING, logger="kbs.controller"):
        for k, deg in enumerate((40.0, 39.0, 38.0, 38.5, 39.5, 38.0, 10.0), start=2):
            rig.cup = pin.SE3(pin.utils.rpyToMatrix(np.radians(deg), 0, 0), base.translation)
            _, step = rig.answer(k)
            if deg == 39.5:
                assert stopped(step, "liveliness")  # 1.5 deg past its least: ended
            elif k < 6:
                assert not step.command.stop and "safe posture" in step.command.reason
        assert stopped(step, "liveliness")  # and it stays ended, even if the tilt shrinks again
    assert "safe posture ended 39.5 deg from upright" in caplog.text
    loop.on_reasoner(TOKEN, True)
    loop.on_decision(rig.decision(2, ["moveUp(cup)"]), 0.0)
    assert moving(rig.answer(9)[1])
    loop.on_reasoner(TOKEN, False)
    rig.cup = pin.SE3(pin.utils.rpyToMatrix(np.radians(30.0), 0, 0), base.translation)
    assert "safe posture" in rig.answer(10)[1].command.reason  # a new posture starts afresh


def test_lockstep_waits_for_a_reasoner_still_starting(pr2, hold_q):
    """Before the first token, lockstep waits (its decision may even come first): a run must not
    depend on which process was up first."""
    rig = Rig(pr2, hold_q(pr2), lockstep=True)
    loop = rig.loop
    loop.on_reasoner(TOKEN, False)
    loop.reasoner_seen = False  # as a loop that never saw a token
    loop.on_state(rig.state(0), 0.0)
    assert loop.waiting(0.0) and loop.waiting(4.0)
    loop.on_decision(rig.decision(1, ["moveUp(cup)"]), 4.1)
    assert loop.waiting(4.2)  # the decision alone: still waiting for the token
    loop.on_reasoner(TOKEN, True)
    assert not loop.waiting(4.3)
    assert moving(loop.command(4.3))
    # once seen, a token that goes ends the wait at once (the safe stop)
    loop.on_state(rig.state(5), 5.0)
    loop.on_reasoner(TOKEN, False)
    assert not loop.waiting(5.0)
    assert stopped(loop.command(5.0), "reasoner liveliness token gone")


def test_lockstep_gives_up_on_a_reasoner_that_never_comes(pr2, hold_q):
    rig = Rig(pr2, hold_q(pr2), lockstep=True)
    loop = rig.loop
    loop.on_reasoner(TOKEN, False)
    loop.reasoner_seen = False
    loop.on_state(rig.state(0), 0.0)
    assert loop.waiting(0.0) and loop.waiting(4.99) and not loop.waiting(5.0)
    assert stopped(loop.command(5.0), "reasoner liveliness token gone")


def test_statuses_carry_the_tick_time_and_the_task_frames_for_viewers(rig):
    """``Status.timing["tick_ms"]`` (the latest tick) and ``Status.frames`` (pose, twist)."""
    rig.answer(0)
    rig.loop.on_decision(rig.decision(1, ["moveUp(cup)"], []), 0.0)
    steps = [rig.answer(k) for k in range(1, 11)]
    status = [cmd.status for _, cmd in steps if cmd.status is not None][-1]
    assert status.timing["tick_ms"] > 0
    (frame,) = status.frames.values()
    assert len(frame["pos"]) == 3 and len(frame["quat"]) == 4 and len(frame["twist"]) == 6
    assert frame["twist"][2] > 0  # moveUp: up in the world
