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
  realtime when no decision came for ``STALE_PERIODS`` reasoner periods of wall time. It
  resumes by itself when decisions come back. In lockstep the stop command goes out after one
  control period of wall time (:attr:`Step.pause`): the sim waits for it, so sim time keeps
  close to wall time while stopped.
- **Done**: the goal is reached, or the theory concluded no primitive for more than
  ``IDLE_DECISIONS`` decisions in a row with the source upright (the authors' controller stopped
  after 10 empty decisions; upright, so that a theory holding a pouring angle is not taken for
  done: draining's few-left stop ends short of the goal), and the decision on the latest facts
  has no primitive: a zero command with ``done`` set, and the outcome in the status.
- A primitive no frame knows, or a query SEMINT has no family for, is logged once and ignored.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from typing import Any

import numpy as np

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
from controller.semint.adapter import scene_from_state
from controller.semint.counts import count
from controller.semint.scene import Scene
from controller.servo import Servo
from protocol import Command, Decision, Facts, State, Status

log = logging.getLogger("kbs.controller")

#: Safe stop after this many reasoner periods without a decision (realtime); lockstep: the
#: facts are published again after this many periods without their decision.
STALE_PERIODS = 3.0
#: Empty decisions in a row, the source upright, after which the theory is done (the authors': 10).
IDLE_DECISIONS = 10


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
        self.semint = self.task.semint_for(opts.theory)
        self.interp = Interpreter(self.semint, always=self.task.always_for(opts.theory))
        self.progress = Progress()
        #: the substance of the run; a run's first state may name another one (kept across runs)
        self.substance = "cubes" if self.task.name == "scrape" else "particles"
        self.setup: Setup | None = None
        #: the state waiting for its command (None between states)
        self.pending: Pending | None = None
        self._reasoners: set[str] = set()
        self._answered: Command | None = None
        self._unknown_logged: set[str] = set()
        self._last_error = ""

    # --- inputs --------------------------------------------------------------------------------

    def on_reasoner(self, token: str, alive: bool) -> None:
        """A reasoner liveliness token appeared (``alive``) or went away."""
        if alive:
            self._reasoners.add(token)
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
        if msg.error:
            log.warning("reasoner error on facts %d: %s", msg.facts_seq, msg.error)
        lp = self.progress
        if lp.decision is not None and msg.facts_seq < lp.decision.facts_seq:
            return False  # an older answer arriving late
        perform = tuple(sorted(msg.perform))
        if lp.decision is None or msg.facts_seq > lp.decision.facts_seq:
            lp.idle = lp.idle + 1 if not perform and lp.upright else 0
        if perform != lp.perform or lp.decision is None:
            why = "; ".join(f"{p} <- {','.join(msg.rules.get(p, [])) or '?'}" for p in perform)
            log.info("decision %d (%s): %s", msg.facts_seq, msg.theory, why or "no primitive")
        lp.decision, lp.decision_wall, lp.perform = msg, now, perform
        lp.queries = list(msg.query)
        return True

    def repeat(self, state: State) -> Step | None:
        """The answer again if ``state`` is the one answered last, else None.

        A sequence number going back means a new sim run: the loop starts over from this state.
        """
        if self._answered is None:
            return None
        seq = self._answered.state_seq
        if int(state.seq) == seq:
            return Step(command=self._answered)
        if int(state.seq) < seq:
            log.info(
                "state seq went back (%d after %d): a new sim run, starting over", state.seq, seq
            )
            self.reset()
        return None

    def on_state(self, state: State, now: float) -> Step:
        """A decoded state arrived: a repeat's answer, or this state's facts (it is then pending).

        Raises when the state cannot be used (no roles, an unknown joint, ...): the service
        reports it with :meth:`failed` and goes on with the next state.
        """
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
        lp = self.progress
        reasoning = t + 1e-9 >= lp.next_facts_t
        self.pending = Pending(state, q, scene, reasoning)
        if reasoning:
            lp.next_facts_t = t + 1.0 / self.opts.reason_hz
            self.pending.facts = self._reason(state, scene)
        return Step(facts=self.pending.facts)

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
            return False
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
        p = self.pending
        if p is None:
            return Step()
        self.pending = None
        lp = self.progress
        t = float(p.state.t)
        why = self.stop_reason(now)
        if why:
            self.servo.stop()
            cmd = self._command(p.state, np.zeros(self.model.nv), stop=True, reason=why)
            status = None
            if p.reasoning or lp.phase != "safe_stop":
                status = self.status(t, "safe_stop", why)
            return Step(pause=self.dt if self.opts.lockstep else 0.0, command=cmd, status=status)
        d = lp.decision
        assert d is not None
        settled = lp.goal_reached or lp.idle > IDLE_DECISIONS
        if settled and not d.perform and d.facts_seq == lp.facts_seq:
            return self._finish(p.state, p.scene)
        hints = servo_hints(p.scene, self.semint, self.interp.memory)
        res = self.servo.tick(p.q, d.perform, hints)
        for prim in res.unknown:
            if prim not in self._unknown_logged:
                self._unknown_logged.add(prim)
                log.warning("unknown primitive %s in decision %d: ignored", prim, d.facts_seq)
        cmd = self._command(p.state, res.qdot)
        status = None
        if p.reasoning or lp.phase != "running":
            status = self.status(t, "running")
        return Step(command=cmd, status=status)

    def stop_reason(self, now: float) -> str:
        """Why the controller must not move now ('' when it may).

        Both modes: no reasoner token, no decision yet. Lockstep: no decision on the latest
        facts (after the wait gave up). Realtime: no decision for ``STALE_PERIODS`` reasoner
        periods of wall time.
        """
        if not self.reasoner_alive:
            return "reasoner liveliness token gone"
        lp = self.progress
        d = lp.decision
        if d is None:
            return "no decision yet"
        if self.opts.lockstep:
            if d.facts_seq < lp.facts_seq:
                timeout = self.opts.decision_timeout
                return f"no decision on facts {lp.facts_seq} within {timeout:g} s"
            return ""
        age = now - lp.decision_wall
        if age > STALE_PERIODS / self.opts.reason_hz:
            return f"no decision for {age:.2f} s (> {STALE_PERIODS:g} reasoner periods)"
        return ""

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
        )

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
        q = setup.joint_positions(state)
        self.servo.start(q, setup.objects, setup.source, setup.destination, setup.held)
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
