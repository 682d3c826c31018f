"""The controller's loop without the bus: states and decisions in; facts, commands, status out.

:class:`ControlLoop` is the state machine of one controller. ``controller.service`` owns Zenoh:
it decodes what arrives, hands it over here and publishes the :class:`Step` that comes back.
Nothing here touches the bus, blocks, sleeps or reads a clock: every input that depends on
time carries ``now`` (wall seconds, ``time.monotonic()`` in the service), so tests drive the
loop alone, state by state.

One state, from its arrival to its command:

1. :meth:`ControlLoop.on_state`. A repeat of the state answered last (the sim repeats a state it
   thinks unanswered) gets the same command again; a sequence number going back is a new sim
   run, started over (:meth:`ControlLoop.reset`). Otherwise the state becomes *pending* and, on
   reasoning ticks (``reason_hz`` of sim time), SEMINT turns it into ``Facts``, driven by the
   current decision's queries.
2. Lockstep, on a reasoning tick: :meth:`ControlLoop.waiting` stays true until the decision
   echoing those facts is accepted, the reasoner's liveliness token is gone, or
   ``decision_timeout`` wall seconds have passed; :meth:`ControlLoop.due_facts` asks for the
   same facts again every ``STALE_PERIODS`` reasoner periods meanwhile (a reasoner that started
   late missed them). Sim time stands still while the sim waits for the command, so a slow
   answer changes nothing in the run. Realtime never waits: the latest decision is used.
3. :meth:`ControlLoop.command`: the pending state's command and, when something changed or on
   reasoning ticks, the status.

The rules it enforces:

- **Decisions** (:meth:`ControlLoop.on_decision`): one for another robot is dropped; one
  answering older facts than the current decision's is dropped (a late answer); any other
  becomes the current decision (its queries drive the next facts). A decision with ``error`` is
  logged and used all the same: it has no primitive.
- **Safe stop**: zero velocity, ``stop`` set and the reason in the command and the status while
  no reasoner liveliness token is seen (``kbs/alive/reasoner/*``), before the first decision,
  in lockstep while the decision on the latest facts has not come (the wait gave up), in
  realtime when no decision came for ``STALE_PERIODS`` reasoner periods of wall time (of the
  reasoner's own pace when it is slower, with ``step``). It resumes by itself when decisions
  come back. The task's ``[safety]`` may drive a safe posture instead of zero velocity. In
  lockstep the stop command goes out after one control period of wall time (:attr:`Step.pause`):
  the sim waits for it, so sim time keeps close to wall time while stopped.
- **Old decisions** (realtime): a decision whose facts are older than ``max_decision_age_s``
  is not followed as it is. With ``[safety].old_decision = "step"`` (the default) it moves the
  controlled frames half a step after it came, and no further than one step from where its
  facts saw them (a step: ``[safety].step_rad`` of turn or ``step_m`` of travel, measured in
  the states, :meth:`ControlLoop.step_left`), then the robot holds still (``running``, the
  reason in the status) until the next. A slow reasoner so slows the task down, the more the
  faster its primitives move: a slow tilt goes on nearly without pause, a fast tilt back comes
  in short steps that cannot turn the source past upright on stale facts. ``posture`` and
  ``hold`` treat an old decision as a lost reasoner or as a reason to stand still.
- **Done**: the goal is reached, or the theory concluded no primitive for more than
  ``IDLE_DECISIONS`` decisions in a row with the source upright (the authors' controller stopped
  after 10 empty decisions; upright, so that a theory holding a pouring angle is not taken for
  done: draining's few-left stop ends short of the goal), and the decision on the latest facts
  (realtime: or on facts since which the robot has not moved) has no primitive: a zero command
  with ``done`` set, and the outcome in the status.
- A primitive no frame knows, or a query SEMINT has no family for, is logged once and ignored.
"""

from __future__ import annotations

import logging
import math
import secrets
import time
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
import pinocchio as pin

from controller.config import TaskConfig
from controller.model import RobotModel
from controller.scene_geometry import (
    Setup,
    gripper_points,
    read_setup,
    servo_hints,
    static_facts,
)
from controller.semint import Interpreter
from controller.semint.adapter import placement, scene_from_state
from controller.semint.counts import count
from controller.semint.relative import relative_to_scene
from controller.semint.scene import Scene
from controller.servo import Servo
from protocol import Command, Decision, Facts, State, Status, keys

log = logging.getLogger("kbs.controller")

#: Safe stop after this many reasoner periods without a decision (realtime); lockstep: the
#: facts are published again after this many periods without their decision.
STALE_PERIODS = 3.0
#: Empty decisions in a row, the source upright, after which the theory is done (the authors': 10).
IDLE_DECISIONS = 10
#: Realtime: the oldest decision acted on, in reasoner periods, unless the task's
#: ``[safety].max_decision_age_s`` says otherwise.
DECISION_AGE_PERIODS = 5.0
#: Realtime: motion (in ``[safety]`` steps, 0.1 mm or 0.002 rad at the defaults) below which
#: the robot counts as not having moved since a decision's facts (the done rule).
STILL = 0.01
#: Wall seconds the current sim epoch must have been silent before states of another epoch are
#: followed (a restarted sim); meanwhile they are refused (a foreign publisher, a replay).
SIM_SILENCE_S = 2.0
#: Refused inputs are logged at most once per this many wall seconds per key and reason.
REFUSAL_LOG_S = 1.0
#: Facts sent and not yet answered that are remembered (realtime: the reasoner skips some).
SENT_FACTS = 64
#: The safe posture also ends once the source's tilt has grown this much (degrees) above the
#: least seen in this posture: it passed its most upright (a tilt not about the posture's axis),
#: and going on would turn it over the other way.
POSTURE_PAST_DEG = 1.0


def new_epoch() -> str:
    """A run's random tag (``Facts.epoch``): 16 hex digits."""
    return secrets.token_hex(8)


@dataclass
class Options:
    """Run options of one controller (from the command line)."""

    robot: str
    task: TaskConfig
    theory: str
    goal: float | None = None
    rate_hz: float = 50.0
    reason_hz: float = 10.0
    lockstep: bool = True
    max_seconds: float | None = None  # wall-clock limit of the whole run (None: until done)
    ident: str = "0"
    #: Lockstep: longest wall time to wait for the decision on one's facts while the reasoner
    #: is alive (a loaded machine may take longer than three periods; sim time does not move).
    decision_timeout: float = 5.0

    def __post_init__(self) -> None:
        if not 0 < self.reason_hz <= self.rate_hz:
            raise ValueError("need 0 < --reason-hz <= --rate-hz (the reasoner runs slower)")


@dataclass
class Progress:
    """What the loop knows between states of one run (decisions, phase, counters)."""

    decision: Decision | None = None
    #: wall time (the service's ``now``) at which ``decision`` was accepted
    decision_wall: float = 0.0
    #: (wall time sent, sim time, the robot's motion so far) of the facts ``decision`` answers
    decision_facts: tuple[float, float, float] | None = None
    #: wall seconds from sending those facts to receiving their first answer
    answer_s: float = math.inf
    #: the loop's ``moved`` when ``decision`` was accepted (its step starts there)
    decision_moved: float = 0.0
    #: wall seconds between the last two decisions on new facts
    interval_s: float = 0.0
    perform: tuple[str, ...] = ()
    queries: list[str] = field(default_factory=list)
    facts_seq: int = 0
    next_facts_t: float = -1.0
    phase: str = "starting"
    reason: str = ""
    goal_reached: bool = False
    upright: bool = False
    #: consecutive decisions with no primitive while the source stood upright
    idle: int = 0
    command_seq: int = 0
    last_literals: dict[str, float | None] = field(default_factory=dict)


@dataclass
class Pending:
    """The state being answered: what its command needs, and the lockstep wait for its facts."""

    state: State
    q: np.ndarray
    scene: Scene
    #: a reasoning tick: ``facts`` were computed from this state
    reasoning: bool
    facts: Facts | None = None
    #: lockstep wait (wall times), started by the first :meth:`ControlLoop.waiting`
    deadline: float | None = None
    next_repeat: float | None = None


@dataclass(frozen=True)
class Step:
    """What the service publishes after an input, in this order (None: nothing)."""

    facts: Facts | None = None
    #: wall seconds to let pass before the command (lockstep safe stop)
    pause: float = 0.0
    command: Command | None = None
    status: Status | None = None
    #: the task is over (the command has ``done`` set)
    done: bool = False


class ControlLoop:
    """The controller of one robot, one task and one theory, fed by the service."""

    def __init__(self, model: RobotModel, opts: Options) -> None:
        self.model, self.opts = model, opts
        self.task = opts.task
        self.dt = 1.0 / opts.rate_hz
        self.servo = Servo(model, self.task, self.dt)
        #: the thresholds as configured; each run's first state scales the geometric ones to
        #: its scene (``controller.semint.relative``)
        self._semint_configured = self.task.semint_for(opts.theory)
        self.semint = self._semint_configured
        self.interp = Interpreter(self.semint, always=self.task.always_for(opts.theory))
        self.progress = Progress()
        #: the substance of the run; a run's first state may name another one (kept across runs)
        self.substance = "cubes" if self.task.name == "scrape" else "particles"
        self.setup: Setup | None = None
        #: the state waiting for its command (None between states)
        self.pending: Pending | None = None
        self._reasoners: set[str] = set()
        #: whether a reasoner token was ever seen: lockstep waits for the first (see waiting)
        self.reasoner_seen = False
        self._answered: Command | None = None
        self._unknown_logged: set[str] = set()
        self._last_error = ""
        #: the least tilt (degrees) seen while driving the safe posture; None: not in it.
        #: ``math.inf`` once it ended: hold until decisions are followed again
        self._posture_least: float | None = None
        #: this run's epoch, sent in every Facts; a new one at each reset (a new sim run)
        self.epoch = new_epoch()
        #: facts seq -> (wall time sent, sim time, ``moved``), sent in this epoch, not yet answered
        self._sent: dict[int, tuple[float, float, float]] = {}
        #: realtime: how far the task's controlled frames moved in this run, in ``[safety]``
        #: steps: each state adds the larger of a frame's turn over ``step_rad`` and its travel
        #: over ``step_m`` since the state before (measured in the state, not commanded)
        self.moved = 0.0
        self._poses: list[pin.SE3] = []
        #: the sim epoch followed, the wall time its last state came, its last seq and t
        self._sim_epoch: str | None = None
        self._sim_seen = -math.inf
        self._sim_last: tuple[int, float] | None = None
        self._joint_set = frozenset(model.joint_names)
        #: wall seconds of the current state's ``on_state``, and the latest tick's total (ms):
        #: ``Status.timing["tick_ms"]``, measured, never acted on
        self._state_s = 0.0
        self._tick_ms: float | None = None
        #: the twists (in C, per frame) of the latest servo tick: ``Status.frames``
        self._twists: dict[str, np.ndarray] = {}
        #: refusals by (key, reason kind): how many, and when one was last logged
        self.refused: dict[tuple[str, str], int] = {}
        self._refusal_logged: dict[tuple[str, str], float] = {}
        safety = self.task.safety
        self.max_decision_age_s = (
            safety.max_decision_age_s
            if safety.max_decision_age_s is not None
            else DECISION_AGE_PERIODS / opts.reason_hz
        )

    # --- inputs --------------------------------------------------------------------------------

    def on_reasoner(self, token: str, alive: bool) -> None:
        """A reasoner liveliness token appeared (``alive``) or went away."""
        if alive:
            self._reasoners.add(token)
            self.reasoner_seen = True
        else:
            self._reasoners.discard(token)

    @property
    def reasoner_alive(self) -> bool:
        """At least one reasoner holds its liveliness token."""
        return bool(self._reasoners)

    def on_decision(self, msg: Decision, now: float) -> bool:
        """A decoded decision arrived; True when it became the current decision."""
        if msg.robot != self.opts.robot:
            return False
        key = keys.decision(self.opts.robot)
        if msg.epoch != self.epoch:
            self.refuse(key, "epoch", f"epoch {msg.epoch!r} is not this run's", now)
            return False
        lp = self.progress
        current = lp.decision.facts_seq if lp.decision is not None else None
        sent = self._sent.get(msg.facts_seq)
        if sent is None and msg.facts_seq != current:
            why = f"facts {msg.facts_seq} were not sent in this epoch or are answered already"
            self.refuse(key, "facts_seq", why, now)
            return False
        if msg.error:
            log.warning("reasoner error on facts %d: %s", msg.facts_seq, msg.error)
        if lp.decision is not None and msg.facts_seq < lp.decision.facts_seq:
            return False  # an older answer arriving late
        perform = tuple(sorted(msg.perform))
        if lp.decision is None or msg.facts_seq > lp.decision.facts_seq:
            lp.idle = lp.idle + 1 if not perform and lp.upright else 0
        if sent is not None:  # the first answer to these facts: the age starts from their sending
            if lp.decision is not None:
                lp.interval_s = now - lp.decision_wall
            lp.decision_facts, lp.answer_s = sent, now - sent[0]
            for seq in [s for s in self._sent if s <= msg.facts_seq]:
                del self._sent[seq]
        if perform != lp.perform or lp.decision is None:
            why = "; ".join(f"{p} <- {','.join(msg.rules.get(p, [])) or '?'}" for p in perform)
            log.info("decision %d (%s): %s", msg.facts_seq, msg.theory, why or "no primitive")
        if lp.decision is None or msg.facts_seq != lp.decision.facts_seq:
            lp.decision_moved = self.moved
        lp.decision, lp.decision_wall, lp.perform = msg, now, perform
        lp.queries = list(msg.query)
        return True

    def repeat(self, state: State) -> Step | None:
        """The answer again if ``state`` is the one answered last, else None.

        A sequence number going back means a new sim run: the loop starts over from this state.
        """
        if self._answered is None or state.epoch != self._answered.epoch:
            return None
        seq = self._answered.state_seq
        if int(state.seq) == seq:
            return Step(command=self._answered)
        if int(state.seq) < seq and not state.epoch:  # an old sim (no epoch): a new run
            log.info(
                "state seq went back (%d after %d): a new sim run, starting over", state.seq, seq
            )
            self.reset()
        return None

    def on_state(self, state: State, now: float) -> Step:
        """A decoded state arrived: a repeat's answer, or this state's facts (it is then pending).

        A state that is not its sim's (:meth:`admit`) is refused: logged, nothing changes, and
        the step is empty. Raises when the state cannot be used (no roles, an object missing,
        ...): the service reports it with :meth:`failed` and goes on with the next state.
        """
        start = time.perf_counter()
        try:
            return self._on_state(state, now)
        finally:
            self._state_s = time.perf_counter() - start

    def _on_state(self, state: State, now: float) -> Step:
        """:meth:`on_state` without its timing."""
        why = self.admit(state, now)
        if why:
            self.refuse(keys.state(self.opts.robot), why.split(":")[0], why, now)
            return Step()
        again = self.repeat(state)
        if again is not None:
            return again
        if not self.servo.started:
            self._start(state)
        assert self.setup is not None
        q = self.setup.joint_positions(state)
        self.model.update(q)
        scene = scene_from_state(
            state,
            self.servo.R_wc,
            self.substance,
            self.opts.goal,
            self.setup.total,
            gripper_points(self.model, self.task),
        )
        t = float(state.t)
        if not self.opts.lockstep:
            self._measure_motion(state)
        lp = self.progress
        reasoning = t + 1e-9 >= lp.next_facts_t
        self.pending = Pending(state, q, scene, reasoning)
        if reasoning:
            lp.next_facts_t = t + 1.0 / self.opts.reason_hz
            self.pending.facts = self._reason(state, scene)
            self._sent[lp.facts_seq] = (now, t, self.moved)
            while len(self._sent) > SENT_FACTS:
                del self._sent[min(self._sent)]
        return Step(facts=self.pending.facts)

    def admit(self, state: State, now: float) -> str:
        """Why ``state`` is not one of its sim's to use ('' when it is); follows a new epoch.

        Refused: joint names that are not this robot's controlled joints (any order: the first
        state of a run fixes the mapping); another epoch than the sim's followed, unless that one
        has been silent for ``SIM_SILENCE_S`` (then it is a restarted sim: followed, the run
        starts over); within one epoch, ``seq`` or ``t`` going back (a repeat of the state
        answered last is no going back). An empty epoch (an old sim) keeps the old rule: ``seq``
        going back is a new run.
        """
        names = state.joint_names
        if len(names) != len(self._joint_set) or not self._joint_set.issuperset(names):
            shown = ", ".join(names[:3]) + (", ..." if len(names) > 3 else "")
            return f"joints: {len(names)} names ({shown}), not this robot's controlled joints"
        if self.setup is not None and list(names) != self.setup.joint_names:
            return "joints: the joint order changed within a run"
        epoch, seq, t = state.epoch, int(state.seq), float(state.t)
        if self._sim_epoch is not None and epoch != self._sim_epoch:
            silent = now - self._sim_seen
            if silent < SIM_SILENCE_S:
                return f"epoch: {epoch!r} is not the sim's followed ({self._sim_epoch!r})"
            log.info(
                "sim epoch %r after %r (silent %.1f s): a restarted sim, starting over",
                epoch,
                self._sim_epoch,
                silent,
            )
            self.reset()
        if epoch and self._sim_epoch == epoch and self._sim_last is not None:
            last_seq, last_t = self._sim_last
            if seq < last_seq or (seq == last_seq and t != last_t):
                return f"seq: {seq} after {last_seq} within epoch {epoch!r}"
            if t < last_t:
                return f"t: {t:g} s after {last_t:g} s within epoch {epoch!r}"
        self._sim_epoch, self._sim_seen, self._sim_last = epoch, now, (seq, t)
        return ""

    def refuse(self, key: str, kind: str, why: str, now: float) -> None:
        """Count a refused input and log it, at most once per ``REFUSAL_LOG_S`` per key and kind."""
        k = (key, kind)
        self.refused[k] = self.refused.get(k, 0) + 1
        if now - self._refusal_logged.get(k, -math.inf) >= REFUSAL_LOG_S:
            self._refusal_logged[k] = now
            log.warning("refused on %s (%d so far): %s", key, self.refused[k], why)

    # --- the lockstep wait ---------------------------------------------------------------------

    def waiting(self, now: float) -> bool:
        """Whether the pending state still waits for the decision on its facts (lockstep).

        The wait's clock starts at the first call, once the facts are out; it ends when the
        decision echoing them (or a newer one) is accepted, the reasoner is gone, or
        ``decision_timeout`` has passed.
        """
        p = self.pending
        if p is None or p.facts is None or not self.opts.lockstep:
            return False
        if p.deadline is None:
            p.deadline = now + self.opts.decision_timeout
            p.next_repeat = now + self._repeat_period
        if not self.reasoner_alive:
            # gone: stop waiting (the safe stop follows). Not seen yet: a reasoner still starting
            # (its token comes when it is ready); waiting for it keeps a lockstep run the same
            # whichever process started first
            return not self.reasoner_seen and now < p.deadline
        d = self.progress.decision
        if d is not None and d.facts_seq >= p.facts.seq:
            return False
        return now < p.deadline

    def due_facts(self, now: float) -> Facts | None:
        """While waiting: the pending facts again when they are due for repeating, else None."""
        p = self.pending
        if p is None or p.next_repeat is None or now < p.next_repeat:
            return None
        p.next_repeat = now + self._repeat_period
        return p.facts

    def wait_s(self, now: float) -> float:
        """How long the service may wait for a decision before asking again (1 to 50 ms)."""
        p = self.pending
        if p is None or p.deadline is None or p.next_repeat is None:
            return 0.05
        return max(1e-3, min(min(p.deadline, p.next_repeat) - now, 0.05))

    @property
    def _repeat_period(self) -> float:
        """Wall seconds between two publications of unanswered facts (three reasoner periods)."""
        return STALE_PERIODS / self.opts.reason_hz

    # --- outputs -------------------------------------------------------------------------------

    def command(self, now: float) -> Step:
        """The pending state's command: safe stop, done, or the servo's joint velocities."""
        start = time.perf_counter()
        step = self._step(now)
        if step.command is not None:  # a tick: this state's facts plus its command
            self._tick_ms = 1e3 * (self._state_s + time.perf_counter() - start)
        return step

    def _step(self, now: float) -> Step:
        """:meth:`command` without its timing."""
        p = self.pending
        if p is None:
            return Step()
        self.pending = None
        lp = self.progress
        t = float(p.state.t)
        self._sim_seen = now  # busy with the sim's state until now: it was not silent
        # the status's reason (``said``) leaves out what changes with every state (the age)
        why, said, old = self._stop(now)  # old: realtime, alive, but slower than 3 periods
        pace = ""  # realtime, ``step``: the decision is old, so it paces the robot
        if not why and not self.opts.lockstep:
            age = self.decision_age(t)
            if age > self.max_decision_age_s:
                assert lp.decision is not None
                limit = f"decisions older than {self.max_decision_age_s:.2f} s"
                if self.task.safety.old_decision == "step":
                    safety = self.task.safety
                    pace = f"{limit}: a step of {safety.step_rad:g} rad or {safety.step_m:g} m each"
                    if self.step_left() <= 1e-9 and not self._finishing():  # hold until the next
                        self.servo.stop()
                        self._twists = {}
                        hold = f"{pace}, waiting for the next ({age:.2f} s old)"
                        cmd = self._command(
                            p.state, np.zeros(self.model.nv), stop=True, reason=hold
                        )
                        status = None
                        if p.reasoning or lp.phase != "running" or lp.reason != pace:
                            status = self.status(t, "running", pace)
                        return Step(command=cmd, status=status)
                else:
                    old = True
                    said = limit
                    why = f"decision on facts {lp.decision.facts_seq} is {age:.2f} s old ({said})"
        if why:
            hold = lp.decision is None or (old and self.task.safety.old_decision == "hold")
            posture = () if hold else self._posture(p)
            if posture:  # the safe posture: e.g. turn the source back upright, then hold
                hints = servo_hints(p.scene, self.semint, self.interp.memory)
                res = self.servo.tick(p.q, posture, replace(hints, upright_back=True))
                self._twists = res.twists
                cmd = self._command(p.state, res.qdot, reason=f"safe posture: {why}")
            else:
                self.servo.stop()
                self._twists = {}
                cmd = self._command(p.state, np.zeros(self.model.nv), stop=True, reason=why)
            status = None
            if p.reasoning or lp.phase != "safe_stop" or lp.reason != said:
                status = self.status(t, "safe_stop", said)
            return Step(pause=self.dt if self.opts.lockstep else 0.0, command=cmd, status=status)
        d = lp.decision
        assert d is not None
        if self._finishing():
            return self._finish(p.state, p.scene)
        self._posture_least = None  # following decisions: a next posture starts afresh
        hints = servo_hints(p.scene, self.semint, self.interp.memory)
        res = self.servo.tick(p.q, d.perform, hints)
        self._twists = res.twists
        for prim in res.unknown:
            if prim not in self._unknown_logged:
                self._unknown_logged.add(prim)
                log.warning("unknown primitive %s in decision %d: ignored", prim, d.facts_seq)
        cmd = self._command(p.state, res.qdot)
        status = None
        if p.reasoning or lp.phase != "running" or lp.reason != pace:
            status = self.status(t, "running", pace)
        return Step(command=cmd, status=status)

    def stop_reason(self, now: float) -> str:
        """Why the controller must not move now ('' when it may): see :meth:`_stop`."""
        return self._stop(now)[0]

    def _stop(self, now: float) -> tuple[str, str, bool]:
        """(why the controller must not move now, '' when it may; the same without the
        decision's age, for the status; whether it is a stale decision of a live reasoner).

        Both modes: no reasoner token, no decision yet. Lockstep: no decision on the latest
        facts (after the wait gave up). Realtime: no decision for ``STALE_PERIODS`` reasoner
        periods of wall time or, with ``step`` and a reasoner slower than its period, for
        ``STALE_PERIODS`` of its own intervals (a slow reasoner is not a lost one).
        """
        if not self.reasoner_alive:
            return "reasoner liveliness token gone", "reasoner liveliness token gone", False
        lp = self.progress
        d = lp.decision
        if d is None:
            return "no decision yet", "no decision yet", False
        if self.opts.lockstep:
            if d.facts_seq < lp.facts_seq:
                timeout = self.opts.decision_timeout
                late = f"no decision on facts {lp.facts_seq} within {timeout:g} s"
                return late, late, False
            return "", "", False
        age = now - lp.decision_wall
        period = 1.0 / self.opts.reason_hz
        # a slow reasoner's own pace: the longer of its last interval and its last answer time
        pace = max(lp.interval_s, lp.answer_s if math.isfinite(lp.answer_s) else 0.0)
        limit = ""
        if self.task.safety.old_decision == "step" and pace > period:
            if age > STALE_PERIODS * pace:
                limit = f"{STALE_PERIODS:g} times its {pace:.2f} s"
        elif age > STALE_PERIODS * period:
            limit = f"{STALE_PERIODS:g} reasoner periods"
        if limit:
            steady = f"no decision for more than {limit}"
            return f"no decision for {age:.2f} s (> {limit})", steady, True
        return "", "", False

    def _frame_poses(self, state: State) -> list[pin.SE3]:
        """Where the task's controlled frames are in ``state``: a held object's centre (the
        source's pose) or, for a frame without one, its arms' tool frames (the model holds
        this state's joint positions). A tool frame would count a turn about the held object's
        centre as travel too (the grasp's lever arm)."""
        poses: list[pin.SE3] = []
        roles = self._roles()
        for f in self.task.frames:
            name = roles.get(f.object, f.object) if f.object is not None else None
            pose = state.objects.get(name) if name is not None else None
            if pose is not None:
                poses.append(placement(pose))
            else:
                poses += [self.model.placement(self.model.tool_frames[a]) for a in f.arms]
        return poses

    def _measure_motion(self, state: State) -> None:
        """Add the controlled frames' motion since the last state to :attr:`moved`."""
        safety = self.task.safety
        poses = self._frame_poses(state)
        for old, new in zip(self._poses, poses, strict=False):
            turn = float(np.linalg.norm(pin.log3(old.rotation.T @ new.rotation)))
            travel = float(np.linalg.norm(new.translation - old.translation))
            self.moved += max(turn / safety.step_rad, travel / safety.step_m)
        self._poses = poses

    def step_left(self) -> float:
        """Realtime, ``step``: how far (in steps) the current, old decision may still move.

        Half a step after it came, and at most one step since its facts. A slow reasoner takes
        its next facts when its last decision goes out, before that decision's step: a decision
        then comes with about half a step of motion since its facts and makes about half a step
        of its own, and the motion it stands for stays within one step. (A budget counted from
        the facts alone made the steps alternate between a whole one and none.) The time the
        robot stood still does not count: the facts still say where it is.
        """
        lp = self.progress
        if lp.decision_facts is None:
            return 0.0
        return min(
            0.5 - (self.moved - lp.decision_moved), 1.0 - (self.moved - lp.decision_facts[2])
        )

    def _finishing(self) -> bool:
        """The done rule: settled (the goal reached, or idle with the source upright), and the
        current decision has no primitive and answers the latest facts or, in realtime, facts
        since which the robot has not moved (a slow reasoner answers facts that are never the
        latest sent: they come every period)."""
        lp = self.progress
        d = lp.decision
        if d is None or d.perform or not (lp.goal_reached or lp.idle > IDLE_DECISIONS):
            return False
        if d.facts_seq == lp.facts_seq:
            return True
        facts = lp.decision_facts
        return not self.opts.lockstep and facts is not None and self.moved - facts[2] <= STILL

    def decision_age(self, t: float) -> float:
        """How old the facts the current decision answers are, on the controller's clock (s).

        The wall time from sending those facts to receiving their answer, plus the sim time
        since those facts (``t`` is the state's now): the reasoner's clock is not ours.
        """
        lp = self.progress
        if lp.decision_facts is None:
            return math.inf
        return lp.answer_s + max(0.0, t - lp.decision_facts[1])

    def _posture(self, p: Pending) -> tuple[str, ...]:
        """The safe posture's primitives for this state (empty: hold still).

        The task's ``[safety].posture``, names filled in, while the source is tilted more than
        ``upright_deg`` (the source's z axis from the world's vertical) and its tilt has not grown
        ``POSTURE_PAST_DEG`` above the least seen in this posture; once ended, it stays ended
        (hold still) until decisions are followed again.
        """
        safety, setup = self.task.safety, self.setup
        if not safety.posture or setup is None or self._posture_least == math.inf:
            return ()
        pose = p.state.objects.get(setup.source)
        if pose is None:
            return ()
        z = placement(pose).rotation[2, 2]
        tilt = math.degrees(math.acos(max(-1.0, min(1.0, float(z)))))
        least = tilt if self._posture_least is None else min(self._posture_least, tilt)
        if tilt <= safety.upright_deg or tilt > least + POSTURE_PAST_DEG:
            if tilt > safety.upright_deg:
                log.warning("safe posture ended %.1f deg from upright: it passed its least", tilt)
            self._posture_least = math.inf
            return ()
        self._posture_least = least
        return tuple(prim.format(**self._roles()) for prim in safety.posture)

    def _roles(self) -> dict[str, str]:
        """The scene's object for each role name of the task config (none before the start)."""
        setup = self.setup
        return {} if setup is None else {"source": setup.source, "destination": setup.destination}

    def timing(self, t: float) -> dict[str, float]:
        """``Status.timing``: how fresh the decisions are (see :class:`protocol.Status`)."""
        lp = self.progress
        period = 1.0 / self.opts.reason_hz
        out = {"max_decision_age_s": self.max_decision_age_s, "reasoner_period_s": period}
        if lp.decision_facts is not None:
            out["decision_age_s"] = round(self.decision_age(t), 4)
            out["answer_s"] = round(lp.answer_s, 4)
            out["interval_s"] = round(lp.interval_s, 4)
            slow = lp.answer_s > period or lp.interval_s > 1.5 * period
            out["slow"] = 1.0 if slow and not self.opts.lockstep else 0.0
        if lp.decision is not None and "total_ms" in lp.decision.timing:
            out["reasoner_ms"] = float(lp.decision.timing["total_ms"])
        if self._tick_ms is not None:
            out["tick_ms"] = round(self._tick_ms, 4)
        return out

    def status(
        self, t: float, phase: str, reason: str = "", outcome: dict[str, Any] | None = None
    ) -> Status:
        """The status message of ``phase`` now; a change of phase or reason is logged."""
        lp = self.progress
        if phase != lp.phase or reason != lp.reason:
            log.info("phase %s%s", phase, f": {reason}" if reason else "")
        lp.phase, lp.reason = phase, reason
        return Status(
            robot=self.opts.robot,
            seq=lp.command_seq,
            t=t,
            phase=phase,
            reason=reason,
            perform=list(lp.perform),
            facts=dict(lp.last_literals),
            outcome=outcome or {},
            timing=self.timing(t),
            frames=self.frames(),
        )

    def frames(self) -> dict[str, dict[str, list[float]]]:
        """``Status.frames``: each controlled frame's world pose and its latest twist (world)."""
        if not self.servo.started:
            return {}
        R = self.servo.R_wc
        out: dict[str, dict[str, list[float]]] = {}
        for f in self.task.frames:
            T = self.servo.tasks[f.name][0].placement(self.model)
            x, y, z, w = pin.Quaternion(T.rotation).coeffs()
            xi = self._twists.get(f.name, np.zeros(6))
            twist = np.concatenate([R @ xi[:3], R @ xi[3:]])
            out[f.name] = {
                "pos": [float(v) for v in T.translation],
                "quat": [float(w), float(x), float(y), float(z)],
                "twist": [float(v) for v in twist],
            }
        return out

    def failed(self, state: State, exc: Exception) -> Step:
        """A state that could not be used: the ``failed`` status, once per distinct error.

        The loop goes on with the next state (a state we cannot use must not end the run).
        """
        self.pending = None
        why = f"{type(exc).__name__}: {exc}" if not isinstance(exc, ValueError) else str(exc)
        if why == self._last_error:  # once per distinct error, not 50 times a second
            return Step()
        self._last_error = why
        log.error(
            "state %d: %s", state.seq, why, exc_info=None if isinstance(exc, ValueError) else exc
        )
        return Step(status=self.status(float(state.t), "failed", why))

    def reset(self) -> None:
        """Forget the run: the next state starts the task again (grasp, frame, memory)."""
        self.servo.started = False
        self.interp.memory = type(self.interp.memory)()
        self.progress = Progress()
        self.pending = None
        self._answered = None
        self.epoch = new_epoch()  # answers to the old run's facts are refused from now on
        self._sent.clear()
        self._sim_last = None
        self.moved, self._poses = 0.0, []
        self._twists, self._tick_ms = {}, None

    # --- one state, inside ---------------------------------------------------------------------

    def _start(self, state: State) -> None:
        """First state: roles, common frame, grasp offsets, static facts, initial count."""
        setup = read_setup(state, self.model, self.substance)
        if bool(state.lockstep) != self.opts.lockstep:
            log.warning(
                "the sim runs %s but this controller %s: use the same mode on both",
                "in lockstep" if state.lockstep else "in realtime",
                "in lockstep" if self.opts.lockstep else "in realtime",
            )
        self.setup, self.substance = setup, setup.substance
        self.semint, ratios = relative_to_scene(
            self._semint_configured, state.scene, self.task.name
        )
        self.interp.config = self.semint
        scaled = {k: round(r, 4) for k, r in sorted(ratios.items()) if r != 1.0}
        if scaled:
            log.info("SEMINT thresholds scaled to the scene's sizes: %s", scaled)
        q = setup.joint_positions(state)
        self.servo.start(q, setup.objects, setup.source, setup.destination, setup.held)
        self.servo.avoid(state.scene, state.objects, q)
        self.interp.static = static_facts(self.task, setup)
        log.info(
            "started: task %s, theory %s, %s -> %s, n_t %s, %d %s",
            self.task.name,
            self.opts.theory,
            setup.source,
            setup.destination,
            np.round(self.servo.n_t, 3).tolist(),
            setup.total,
            setup.substance,
        )

    def _reason(self, state: State, scene: Scene) -> Facts:
        """SEMINT on the state, driven by the current queries: the facts to publish."""
        lp = self.progress
        res = self.interp.step(scene, lp.queries)
        for q in res.unknown_queries:
            if q not in self._unknown_logged:
                self._unknown_logged.add(q)
                log.warning("query %s: SEMINT has no family for it; ignored", q)
        lp.last_literals = res.literals
        lp.goal_reached = any(f.predicate == "goalReached" and f.holds for f in res.facts)
        lp.upright = any(f.predicate == "upright" and f.holds for f in res.facts)
        lp.facts_seq += 1
        goal = {} if scene.goal <= 0 else {self.substance: float(scene.goal)}
        return Facts(
            robot=self.opts.robot,
            seq=lp.facts_seq,
            t=float(state.t),
            theory=self.opts.theory,
            facts=res.literals,
            queries=list(lp.queries),
            goal=goal,
            epoch=self.epoch,
        )

    def _command(
        self, state: State, qd: np.ndarray, stop: bool = False, done: bool = False, reason: str = ""
    ) -> Command:
        """The command answering ``state`` (remembered: a repeat of the state gets it again)."""
        self.progress.command_seq += 1
        cmd = Command(
            robot=self.opts.robot,
            seq=self.progress.command_seq,
            t=float(state.t),
            state_seq=int(state.seq),
            joint_names=list(self.model.joint_names),
            qd=np.asarray(qd, dtype=float),
            stop=stop,
            done=done,
            reason=reason,
            epoch=state.epoch,
        )
        self._answered = cmd
        return cmd

    def _finish(self, state: State, scene: Scene) -> Step:
        """Nothing more to do: zero command marked done, the outcome in the status."""
        c = count(scene)
        lp = self.progress
        reached = lp.goal_reached
        outcome: dict[str, Any] = {
            "result": "goal_reached" if reached else "theory_done",
            "goal": float(scene.goal),
            "in_destination": c.in_destination,
            "in_source": c.in_source,
            "spilled": c.spilled,
            "t": float(state.t),
        }
        outcome.update({f"measured_{k}": v for k, v in state.measures.items()})
        why = "goal reached" if reached else f"upright, {lp.idle} empty decisions"
        cmd = self._command(state, np.zeros(self.model.nv), done=True, reason=why)
        status = self.status(float(state.t), "done", f"{why}, no primitive", outcome)
        log.info("done: %s", outcome)
        return Step(command=cmd, status=status, done=True)
