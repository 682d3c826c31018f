"""The controller service: state in, facts out, decision in, joint velocity command out.

Per state (50 Hz of sim time): on reasoning ticks (10 Hz) SEMINT turns the state into facts,
driven by the theory's last queries, and publishes them; the latest decision's primitives become
a desired twist (eq. 1, 3) and the full-body QP (eq. 2) a command answering that state.

- lockstep: after publishing facts it waits for the decision echoing them before it commands
  (the sim waits for the command), so a run is reproducible;
- realtime: nobody waits; the latest decision is used.

Safe stop: no decision for three reasoner periods, or no reasoner liveliness token
(``kbs/alive/reasoner/*``) -> zero velocity, said in the log, the command and the status; it
resumes when decisions come back. A primitive no frame knows is logged (once per decision) and
ignored. The task ends when the goal is reached and the theory concludes no primitive, or when
it has concluded none for more than ``IDLE_DECISIONS`` decisions in a row with the source upright
(the authors' controller stopped after 10 empty decisions; upright, so that a theory holding a
pouring angle is not taken for done): draining's few-left stop ends short of the goal. The
outcome goes to ``kbs/<robot>/controller/status``.
"""

from __future__ import annotations

import logging
import queue
import signal
import threading
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from controller.config import TaskConfig
from controller.model import RobotModel
from controller.semint import Interpreter
from controller.semint.adapter import placement, roles_of, scene_from_state
from controller.semint.opening import corner_angle
from controller.servo import Hints, Servo

log = logging.getLogger("kbs.controller")

#: Safe stop after this many reasoner periods without a decision.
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
class LoopState:
    """What the loop knows between states (decisions, phase, counters)."""

    decision: Any = None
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


class ReasonerWatch:
    """Liveliness of the reasoner(s): a set of alive token keys updated by a Zenoh callback."""

    def __init__(self) -> None:
        self._alive: set[str] = set()
        self._lock = threading.Lock()

    def on_sample(self, sample: Any) -> None:
        """Liveliness subscriber callback: PUT adds a token, DELETE removes it (no Zenoh calls)."""
        import zenoh

        key = str(sample.key_expr)
        with self._lock:
            if sample.kind == zenoh.SampleKind.PUT:
                self._alive.add(key)
            else:
                self._alive.discard(key)

    @property
    def alive(self) -> bool:
        with self._lock:
            return bool(self._alive)


class ControllerService:
    """One controller process bound to an open Zenoh session."""

    def __init__(self, session: Any, model: RobotModel, opts: Options) -> None:
        from protocol import keys
        from protocol.session import encoding

        self.session, self.model, self.opts = session, model, opts
        self.task = opts.task
        self.dt = 1.0 / opts.rate_hz
        self.servo = Servo(model, self.task, self.dt)
        self.semint = self.task.semint_for(opts.theory)
        self.interp = Interpreter(self.semint, always=self.task.always_for(opts.theory))
        self.loop = LoopState()
        self.stop_event = threading.Event()
        self.watch = ReasonerWatch()
        self.substance = "cubes" if self.task.name == "scrape" else "particles"
        self.total = 0
        self.source = self.destination = ""
        self._unknown_logged: set[str] = set()
        self._answered: tuple[int, bytes] | None = None
        self._last_facts: bytes | None = None
        self._last_error = ""
        self._facts_encoding = encoding("kbs.Facts")
        r = opts.robot
        # Callbacks only hand payloads over (no Zenoh calls, no work in Zenoh's threads).
        self._state_q: queue.Queue[bytes] = queue.Queue()
        self._decision_q: queue.Queue[bytes] = queue.Queue()
        self._states = session.declare_subscriber(keys.state(r), self._on(self._state_q))
        self._decisions = session.declare_subscriber(keys.decision(r), self._on(self._decision_q))
        self._alive_sub = session.liveliness().declare_subscriber(
            keys.alive_any("reasoner"), self.watch.on_sample, history=True
        )
        self._token = session.liveliness().declare_token(keys.alive("controller", opts.ident))
        self._cmd_pub = session.declare_publisher(keys.command(r))
        self._facts_pub = session.declare_publisher(keys.facts(r))
        self._status_pub = session.declare_publisher(keys.status(r))

    # --- bus helpers -------------------------------------------------------------------------

    @staticmethod
    def _on(q: queue.Queue[bytes]) -> Any:
        """A subscriber callback that queues the sample's payload bytes."""
        from protocol.session import payload_bytes

        return lambda sample: q.put(payload_bytes(sample))

    def _put(self, pub: Any, msg: Any) -> None:
        from protocol.session import encoding

        pub.put(msg.encode(), encoding=encoding(msg.SCHEMA))

    def _status(self, t: float, phase: str, reason: str = "", outcome: dict | None = None) -> None:
        from protocol import Status

        if phase != self.loop.phase or reason != self.loop.reason:
            log.info("phase %s%s", phase, f": {reason}" if reason else "")
        self.loop.phase, self.loop.reason = phase, reason
        self._put(
            self._status_pub,
            Status(
                robot=self.opts.robot,
                seq=self.loop.command_seq,
                t=t,
                phase=phase,
                reason=reason,
                perform=list(self.loop.perform),
                facts=dict(self.loop.last_literals),
                outcome=outcome or {},
            ),
        )

    def _command(self, state: Any, qd: np.ndarray, stop=False, done=False, reason="") -> None:
        from protocol import Command
        from protocol.session import encoding

        self.loop.command_seq += 1
        msg = Command(
            robot=self.opts.robot,
            seq=self.loop.command_seq,
            t=float(state.t),
            state_seq=int(state.seq),
            joint_names=list(self.model.joint_names),
            qd=np.asarray(qd, dtype=float),
            stop=stop,
            done=done,
            reason=reason,
        )
        payload = msg.encode()
        self._answered = (int(state.seq), payload)
        self._cmd_pub.put(payload, encoding=encoding(msg.SCHEMA))

    def _repeat(self, state: Any) -> bool:
        """A state already answered (the sim repeats unanswered ones): send the same answer.

        Returns True when ``state`` was a repeat. A sequence number going back means a new sim
        run: the controller starts over from this state.
        """
        from protocol.session import encoding

        if self._answered is None:
            return False
        seq, payload = self._answered
        if int(state.seq) == seq:
            self._cmd_pub.put(payload, encoding=encoding("kbs.Command"))
            return True
        if int(state.seq) < seq:
            log.info(
                "state seq went back (%d after %d): a new sim run, starting over", state.seq, seq
            )
            self.reset()
        return False

    def reset(self) -> None:
        """Forget the run: the next state starts the task again (grasp, frame, memory)."""
        self.servo.started = False
        self.interp.memory = type(self.interp.memory)()
        self.loop = LoopState()
        self._answered = None

    def _take_decisions(self) -> None:
        """Drain the decision channel; keep the newest valid one, log changes of primitives."""
        while True:
            try:
                payload = self._decision_q.get_nowait()
            except queue.Empty:
                return
            self._decode_decision(payload)

    def _decode_decision(self, payload: bytes) -> None:
        """Decode one decision payload and accept it, or log why not."""
        from protocol import Decision, try_decode

        msg = try_decode(payload, Decision)
        if not isinstance(msg, Decision):
            log.warning("ignored a bad decision: %s", msg)
            return
        if msg.robot != self.opts.robot:
            return
        if msg.error:
            log.warning("reasoner error on facts %d: %s", msg.facts_seq, msg.error)
        self._accept(msg)

    def _accept(self, msg: Any) -> None:
        """Make ``msg`` the current decision; log what changed and why."""
        lp = self.loop
        if lp.decision is not None and msg.facts_seq < lp.decision.facts_seq:
            return  # an older answer arriving late
        perform = tuple(sorted(msg.perform))
        if lp.decision is None or msg.facts_seq > lp.decision.facts_seq:
            lp.idle = lp.idle + 1 if not perform and lp.upright else 0
        if perform != lp.perform or lp.decision is None:
            why = "; ".join(f"{p} <- {','.join(msg.rules.get(p, [])) or '?'}" for p in perform)
            log.info("decision %d (%s): %s", msg.facts_seq, msg.theory, why or "no primitive")
        lp.decision, lp.decision_wall, lp.perform = msg, time.monotonic(), perform
        lp.queries = list(msg.query)

    # --- one state ---------------------------------------------------------------------------

    def _start(self, state: Any) -> None:
        """First state: roles, common frame, grasp offsets, static facts, initial count."""
        self.source, self.destination = roles_of(state.scene)
        if bool(state.lockstep) != self.opts.lockstep:
            log.warning(
                "the sim runs %s but this controller %s: use the same mode on both",
                "in lockstep" if state.lockstep else "in realtime",
                "in lockstep" if self.opts.lockstep else "in realtime",
            )
        substance = state.scene.get("substance")
        if isinstance(substance, str) and substance in state.particles:
            self.substance = substance
        idx = [list(state.joint_names).index(j) for j in self.model.joint_names]
        self._joint_index = np.array(idx)
        q = np.asarray(state.q, dtype=float)[self._joint_index]
        objects = {n: placement(p) for n, p in state.objects.items()}
        held = state.scene.get("held") if isinstance(state.scene.get("held"), dict) else None
        self.servo.start(q, objects, self.source, self.destination, held)
        pts = state.particles.get(self.substance)
        counts = state.scene.get("counts", {})
        given = counts.get(self.substance) if isinstance(counts, dict) else None
        self.total = int(given) if isinstance(given, int) else (len(pts) if pts is not None else 0)
        names = {
            "source": self.source,
            "destination": self.destination,
            "substance": self.substance,
            "ball": "ball",
        }
        self.interp.static = [s.format(**names) for s in self.task.static]
        log.info(
            "started: task %s, theory %s, %s -> %s, n_t %s, %d %s",
            self.task.name,
            self.opts.theory,
            self.source,
            self.destination,
            np.round(self.servo.n_t, 3).tolist(),
            self.total,
            self.substance,
        )

    def _grippers(self) -> dict[str, np.ndarray]:
        """Tool points of the eq. (3) frames' arms (the free hand), world coordinates."""
        out = {}
        for f in self.task.frames:
            if f.equation == "eq3":
                for arm in f.arms:
                    out["gripper"] = self.model.placement(self.model.tool_frames[arm]).translation
        return out

    def _reason(self, state: Any, scene: Any) -> int:
        """Run SEMINT on the state and publish the facts; returns their sequence number."""
        from protocol import Facts

        res = self.interp.step(scene, self.loop.queries)
        for q in res.unknown_queries:
            if q not in self._unknown_logged:
                self._unknown_logged.add(q)
                log.warning("query %s: SEMINT has no family for it; ignored", q)
        self.loop.last_literals = res.literals
        self.loop.goal_reached = any(f.predicate == "goalReached" and f.holds for f in res.facts)
        self.loop.upright = any(f.predicate == "upright" and f.holds for f in res.facts)
        self.loop.facts_seq += 1
        goal = {} if scene.goal <= 0 else {self.substance: float(scene.goal)}
        msg = Facts(
            robot=self.opts.robot,
            seq=self.loop.facts_seq,
            t=float(state.t),
            theory=self.opts.theory,
            facts=res.literals,
            queries=list(self.loop.queries),
            goal=goal,
        )
        self._last_facts = msg.encode()
        self._facts_pub.put(self._last_facts, encoding=self._facts_encoding)
        return self.loop.facts_seq

    def _wait_decision(self, facts_seq: int) -> None:
        """Lockstep: wait for the decision echoing ``facts_seq`` while the reasoner is alive.

        Sim time stands still meanwhile, so a slow answer changes nothing in the run; the facts
        are published again every three reasoner periods (a reasoner that started late missed
        them) and the wait ends after ``decision_timeout`` wall seconds at most.
        """
        start = time.monotonic()
        deadline = start + self.opts.decision_timeout
        period = STALE_PERIODS / self.opts.reason_hz
        next_repeat = start + period
        while not self.stop_event.is_set() and self.watch.alive:
            d = self.loop.decision
            if d is not None and d.facts_seq >= facts_seq:
                return
            now = time.monotonic()
            if now >= deadline:
                return
            if now >= next_repeat and self._last_facts is not None:
                self._facts_pub.put(self._last_facts, encoding=self._facts_encoding)
                next_repeat = now + period
            try:
                wait = min(deadline, next_repeat) - now
                self._decode_decision(self._decision_q.get(timeout=max(1e-3, min(wait, 0.05))))
            except queue.Empty:
                pass

    def _stop_reason(self) -> str:
        """Why the controller must not move now ('' when it may).

        Realtime: no decision for three reasoner periods of wall time. Lockstep: no decision on
        the latest facts (after :meth:`_wait_decision` gave up). Both: no reasoner token.
        """
        if not self.watch.alive:
            return "reasoner liveliness token gone"
        d = self.loop.decision
        if d is None:
            return "no decision yet"
        if self.opts.lockstep:
            if d.facts_seq < self.loop.facts_seq:
                return (
                    f"no decision on facts {self.loop.facts_seq} within "
                    f"{self.opts.decision_timeout:g} s"
                )
            return ""
        age = time.monotonic() - self.loop.decision_wall
        if age > STALE_PERIODS / self.opts.reason_hz:
            return f"no decision for {age:.2f} s (> {STALE_PERIODS:g} reasoner periods)"
        return ""

    def handle(self, state: Any) -> bool:
        """Answer one state with a command; returns True when the task is over."""
        if self._repeat(state):
            return False
        if not self.servo.started:
            self._start(state)
        q = np.asarray(state.q, dtype=float)[self._joint_index]
        self.model.update(q)
        goal = self.opts.goal
        scene = scene_from_state(
            state, self.servo.R_wc, self.substance, goal, self.total, self._grippers()
        )
        t = float(state.t)
        reasoning = t + 1e-9 >= self.loop.next_facts_t
        if reasoning:
            self.loop.next_facts_t = t + 1.0 / self.opts.reason_hz
            seq = self._reason(state, scene)
            if self.opts.lockstep:
                self._wait_decision(seq)
        self._take_decisions()
        why = self._stop_reason()
        if why:
            if self.opts.lockstep:
                time.sleep(self.dt)  # the sim waits for us: while stopped, keep sim time ~wall time
            self.servo.stop()
            self._command(state, np.zeros(self.model.nv), stop=True, reason=why)
            if reasoning or self.loop.phase != "safe_stop":
                self._status(t, "safe_stop", why)
            return False
        d, lp = self.loop.decision, self.loop
        settled = lp.goal_reached or lp.idle > IDLE_DECISIONS
        if settled and not d.perform and d.facts_seq == lp.facts_seq:
            self._finish(state, scene)
            return True
        res = self.servo.tick(q, d.perform, self._hints(scene))
        for p in res.unknown:
            if p not in self._unknown_logged:
                self._unknown_logged.add(p)
                log.warning("unknown primitive %s in decision %d: ignored", p, d.facts_seq)
        self._command(state, res.qdot)
        if reasoning or self.loop.phase != "running":
            self._status(t, "running")
        return False

    def _hints(self, scene: Any) -> Hints:
        """Directions for ``moveTowards`` and ``rotateTowards`` from the scene (in C)."""
        d = scene.destination.pos[:2] - scene.source.pos[:2]
        n = float(np.linalg.norm(d))
        towards = np.array([d[0] / n, d[1] / n, 0.0]) if n > 1e-9 else None
        sign = 0.0
        if scene.has_edges:
            from controller.semint.context import Context

            ctx = Context(scene, self.semint, self.interp.memory)
            sign = float(np.sign(corner_angle(ctx)))
        return Hints(towards=towards, rotate_sign=sign)

    def _finish(self, state: Any, scene: Any) -> None:
        """Goal reached and nothing more to do: zero command marked done, outcome in the status."""
        from controller.semint.counts import count

        c = count(scene)
        reached = self.loop.goal_reached
        outcome = {
            "result": "goal_reached" if reached else "theory_done",
            "goal": float(scene.goal),
            "in_destination": c.in_destination,
            "in_source": c.in_source,
            "spilled": c.spilled,
            "t": float(state.t),
        }
        outcome.update({f"measured_{k}": v for k, v in state.measures.items()})
        why = "goal reached" if reached else f"upright, {self.loop.idle} empty decisions"
        self._command(state, np.zeros(self.model.nv), done=True, reason=why)
        self._status(float(state.t), "done", f"{why}, no primitive", outcome)
        log.info("done: %s", outcome)

    # --- main loop ---------------------------------------------------------------------------

    def run(self) -> int:
        """Serve states until done, stopped (SIGTERM/SIGINT) or out of time; exit code."""
        from protocol import State, try_decode

        start = time.monotonic()
        self._status(0.0, "starting", "waiting for the sim's state")
        while not self.stop_event.is_set():
            if self.opts.max_seconds and time.monotonic() - start > self.opts.max_seconds:
                self._status(0.0, "failed", "time limit reached")
                return 2
            try:
                payload = self._state_q.get(timeout=0.1)
            except queue.Empty:
                self._take_decisions()
                continue
            while not self.opts.lockstep and not self._state_q.empty():
                payload = self._state_q.get_nowait()  # realtime: only the newest state matters
            state = try_decode(payload, State)
            if not isinstance(state, State):
                log.warning("ignored a bad state: %s", state)
                continue
            try:
                if self.handle(state):
                    self._linger()
                    return 0
            except Exception as exc:  # noqa: BLE001 - a state we cannot use must not kill us
                why = (
                    f"{type(exc).__name__}: {exc}" if not isinstance(exc, ValueError) else str(exc)
                )
                if why != self._last_error:  # once per distinct error, not 50 times a second
                    self._last_error = why
                    log.error(
                        "state %d: %s", state.seq, why, exc_info=not isinstance(exc, ValueError)
                    )
                    self._status(float(state.t), "failed", why)
        return 0

    def _linger(self, seconds: float = 0.5) -> None:
        """After the end: answer repeats with the final command and let the status get out."""
        from protocol import State, try_decode

        end = time.monotonic() + seconds
        while time.monotonic() < end and not self.stop_event.is_set():
            try:
                payload = self._state_q.get(timeout=0.05)
            except queue.Empty:
                continue
            state = try_decode(payload, State)
            if isinstance(state, State):
                self._repeat(state)

    def close(self) -> None:
        """Undeclare everything (the session itself is closed by its owner)."""
        for ent in (self._states, self._decisions, self._alive_sub, self._token):
            try:
                ent.undeclare()
            except Exception:  # noqa: BLE001 - closing must not fail
                pass


def install_signal_handlers(service: ControllerService) -> None:
    """SIGTERM and SIGINT end the loop cleanly (the session is then closed)."""

    def _stop(signum: int, frame: Any) -> None:
        service.stop_event.set()

    signal.signal(signal.SIGTERM, _stop)
    signal.signal(signal.SIGINT, _stop)
