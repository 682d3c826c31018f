"""The controller service: the bus around :class:`controller.loop.ControlLoop`.

State in, facts out, decision in, joint velocity command out, over Zenoh. Every rule (which
decisions count, safe stop, the done rule, the lockstep wait, what is commanded) lives in
``controller.loop``; this module declares the subscribers, publishers and the liveliness token,
decodes what arrives, feeds the loop, publishes the :class:`~controller.loop.Step` it returns,
and undeclares everything at the end (the reasoner splits ``service.py`` from
``service_handlers.py`` the same way).

How it reads the bus (``protocol.channels``): Zenoh channels, polled on the main thread, no
callbacks. States: a FIFO in lockstep (each state is answered), a ring of one in realtime (only
the newest state matters). Decisions and reasoner liveliness: FIFOs (every decision counts for
the done rule and the wait; token events must keep their order).
"""

from __future__ import annotations

import logging
import threading
import time
from typing import Any

import zenoh

from controller.loop import ControlLoop, Options, Step
from controller.model import RobotModel
from protocol import Decision, State, keys, try_decode
from protocol.channels import drain, recv_within
from protocol.session import encoding, payload_bytes

__all__ = ["ControllerService", "Options"]  # Options lives in controller.loop

log = logging.getLogger("kbs.controller")

#: Lockstep states waiting to be read: the sim publishes one state and waits for its command,
#: repeating it every 0.5 s of wall time, so only a few are ever unread; a full FIFO would block
#: Zenoh's receiving thread (and with it the decisions), so this is sized far above that.
STATE_FIFO = 256
#: Decisions waiting to be read: one per facts (10 Hz) per reasoner, read at every state and
#: while waiting; every one counts (the done rule counts empty decisions), so none may be dropped.
DECISION_FIFO = 1024
#: Reasoner liveliness events waiting to be read: rare (a reasoner starting or going away), and
#: their order matters (a token that went and came back is alive).
ALIVE_FIFO = 256


class ControllerService:
    """One controller process bound to an open Zenoh session."""

    def __init__(self, session: Any, model: RobotModel, opts: Options) -> None:
        self.session, self.model, self.opts = session, model, opts
        self.loop = ControlLoop(model, opts)
        self.stop_event = threading.Event()
        r = opts.robot
        states = (
            zenoh.handlers.FifoChannel(STATE_FIFO)
            if opts.lockstep
            else zenoh.handlers.RingChannel(1)
        )
        self._states = session.declare_subscriber(keys.state(r), states)
        self._decisions = session.declare_subscriber(
            keys.decision(r), zenoh.handlers.FifoChannel(DECISION_FIFO)
        )
        self._alive_sub = session.liveliness().declare_subscriber(
            keys.alive_any("reasoner"), zenoh.handlers.FifoChannel(ALIVE_FIFO), history=True
        )
        self._token = session.liveliness().declare_token(keys.alive("controller", opts.ident))
        self._cmd_pub = session.declare_publisher(keys.command(r))
        self._facts_pub = session.declare_publisher(keys.facts(r))
        self._status_pub = session.declare_publisher(keys.status(r))
        self._encodings = {s: encoding(s) for s in ("kbs.Command", "kbs.Facts", "kbs.Status")}

    # --- the bus -------------------------------------------------------------------------------

    def _publish(self, step: Step) -> None:
        """Publish what the loop asked for: facts, (pause), command, status."""
        if step.facts is not None:
            self._put(self._facts_pub, step.facts)
        if step.pause > 0:
            self.stop_event.wait(step.pause)
        if step.command is not None:
            self._put(self._cmd_pub, step.command)
        if step.status is not None:
            self._put(self._status_pub, step.status)

    def _put(self, pub: Any, msg: Any) -> None:
        pub.put(msg.encode(), encoding=self._encodings[msg.SCHEMA])

    def _take_liveliness(self) -> None:
        """Hand every waiting reasoner token event to the loop."""
        for sample in drain(self._alive_sub.handler):
            self.loop.on_reasoner(str(sample.key_expr), sample.kind == zenoh.SampleKind.PUT)

    def _take_decision(self, sample: Any) -> None:
        """Decode one decision and hand it to the loop, or log why not."""
        msg = try_decode(payload_bytes(sample), Decision)
        if not isinstance(msg, Decision):
            log.warning("ignored a bad decision: %s", msg)
            return
        self.loop.on_decision(msg, time.monotonic())

    def _take_decisions(self) -> None:
        """Hand every waiting decision to the loop, oldest first."""
        for sample in drain(self._decisions.handler):
            self._take_decision(sample)

    # --- one state -----------------------------------------------------------------------------

    def handle(self, state: State) -> bool:
        """Answer one state with a command; returns True when the task is over.

        Lockstep, on a reasoning tick, this waits for the decision on the facts it published
        (see :meth:`ControlLoop.waiting`), publishing them again when the loop says so.
        """
        loop = self.loop
        self._publish(loop.on_state(state, time.monotonic()))
        if loop.pending is None:
            return False  # a repeat, answered again
        while not self.stop_event.is_set():
            self._take_liveliness()
            now = time.monotonic()
            if not loop.waiting(now):
                break
            self._publish(Step(facts=loop.due_facts(now)))
            sample = recv_within(self._decisions.handler, loop.wait_s(now))
            if sample is not None:
                self._take_decision(sample)
        self._take_decisions()
        self._take_liveliness()
        step = loop.command(time.monotonic())
        self._publish(step)
        return step.done

    # --- main loop -----------------------------------------------------------------------------

    def run(self) -> int:
        """Serve states until done, stopped (SIGTERM/SIGINT) or out of time; exit code."""
        start = time.monotonic()
        self._publish(Step(status=self.loop.status(0.0, "starting", "waiting for the sim's state")))
        while not self.stop_event.is_set():
            if self.opts.max_seconds and time.monotonic() - start > self.opts.max_seconds:
                self._publish(Step(status=self.loop.status(0.0, "failed", "time limit reached")))
                return 2
            sample = recv_within(self._states.handler, 0.1)
            if sample is None:
                self._take_decisions()
                self._take_liveliness()
                continue
            state = try_decode(payload_bytes(sample), State)
            if not isinstance(state, State):
                log.warning("ignored a bad state: %s", state)
                continue
            try:
                if self.handle(state):
                    self._linger()
                    return 0
            except Exception as exc:  # noqa: BLE001 - a state we cannot use must not kill us
                self._publish(self.loop.failed(state, exc))
        return 0

    def _linger(self, seconds: float = 0.5) -> None:
        """After the end: answer repeats with the final command and let the status get out."""
        end = time.monotonic() + seconds
        while time.monotonic() < end and not self.stop_event.is_set():
            sample = recv_within(self._states.handler, 0.05)
            if sample is None:
                continue
            state = try_decode(payload_bytes(sample), State)
            if isinstance(state, State):
                self._publish(self.loop.repeat(state) or Step())

    def close(self) -> None:
        """Undeclare everything (the session itself is closed by its owner)."""
        for ent in (self._states, self._decisions, self._alive_sub, self._token):
            try:
                ent.undeclare()
            except Exception:  # noqa: BLE001 - closing must not fail
                pass
