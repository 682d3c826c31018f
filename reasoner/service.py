"""The reasoner as a Zenoh service: queryables, the facts -> decision stream, hot swap, liveliness.

Threads, and why (see ``protocol/README.md`` and the Zenoh notes: no reply is ever sent from a
Zenoh callback; every queryable and subscriber is a Zenoh FIFO channel read by a thread of ours,
the way ``protocol.channels`` says every service reads the bus):

- one intake thread per queryable / subscriber, blocked in ``handler.recv()``. Cheap requests
  (list, get) are answered at once; inference, explanation and swap go to a bounded work queue
  served by ``workers`` threads. When that queue is full the intake answers ``busy`` at once, so a
  flood of queries never stalls Zenoh's receive path or the control loop;
- one decision thread for the control loop (see *Facts policy*);
- the file watcher thread (``reasoner.watch``) that parses changed files off the hot path;
- the main thread publishes theory events and waits for SIGTERM/SIGINT; after the start's load
  and after each event that changed what is served it settles the heap (``reasoner.heap``: the
  theories frozen out of the cyclic GC, whose full walks of a large library paused decisions for
  a second).

Facts policy (facts arriving faster than inference): **latest wins, per robot**. Facts of each
robot go into one slot; a newer ``Facts`` for a robot whose slot is still waiting replaces it,
the replaced one is never answered, and the count of such skipped facts is kept per robot
(``LatestPerRobot.skipped``, summed in the log line at stop) and logged at most once a second.
Robots are served in the order their slots filled, so one busy robot cannot starve another. In
lockstep a controller publishes one ``Facts`` and waits for its ``Decision``, so nothing is ever
skipped; in realtime mode the decision always answers the newest facts. Every decision echoes
``facts_seq`` and names the theory and the version that made it.

The answers themselves are computed in ``reasoner.service_handlers`` (no Zenoh there); this
module is the wiring. Errors never end the service: a bad query gets an ``ErrorReply`` (``code``
from the protocol's list), bad facts or an unknown theory get a ``Decision`` with ``error`` set
and ``perform`` empty (the controller then stops safely), each with a log line (at most 20 a
second per kind).
"""

from __future__ import annotations

import collections
import logging
import queue
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import zenoh

from protocol import (
    Decision,
    ErrorReply,
    Message,
    ProtocolError,
    SwapRequest,
    TheoryEvent,
    keys,
    try_decode,
)
from protocol.keys import BadName, check_name
from reasoner.heap import settle
from reasoner.library import Library
from reasoner.service_handlers import Handlers, error_decision, error_reply
from reasoner.theory import gc_paused

log = logging.getLogger("kbs.reasoner.service")

#: Robots whose decision counters and publishers are kept (beyond: forgotten, counters restart).
MAX_ROBOTS = 1024
#: Queries and samples waiting on each queryable and subscriber (Zenoh FIFO channels, the same
#: size as Zenoh's default). Each intake thread empties its channel at once (into the latest-wins
#: facts slots, the work queue, or a ``busy`` answer), so this never fills; a full one would
#: block Zenoh's receiving thread rather than drop anything.
INTAKE_FIFO = 256
#: Theory events after which what is served changed, so the heap is settled again.
CHANGED = frozenset({"loaded", "swapped", "unloaded"})


@dataclass
class ServiceOptions:
    """How one ``kbs reasoner`` runs."""

    theories: Path
    ident: str = "0"
    remote_swap: bool = True
    workers: int = 2
    backlog: int = 256
    watch: bool = True
    period_ms: float = 100.0  # a theory slower than this on its situations loads with a warning


# ------------------------------------------------------------------------------------------------
# Zenoh wiring
# ------------------------------------------------------------------------------------------------


class LogLimiter:
    """At most ``burst`` warnings a second per topic; the rest are counted, and the count is
    logged with the topic's first warning of a later second.

    A flood of bad queries or facts must not turn into a flood of log lines.
    """

    def __init__(self, burst: int = 20) -> None:
        self.burst = burst
        self._lock = threading.Lock()
        self._window: dict[str, tuple[float, int, int]] = {}  # topic -> (start, logged, dropped)

    def warn(self, topic: str, fmt: str, *args: Any) -> None:
        """``log.warning(fmt, *args)`` unless the topic is over its budget this second."""
        now = time.monotonic()
        with self._lock:
            start, logged, dropped = self._window.get(topic, (now, 0, 0))
            if now - start >= 1.0:
                if dropped:
                    log.warning(
                        "%d more warnings like %r in the last %.0f s", dropped, topic, now - start
                    )
                start, logged, dropped = now, 0, 0
            if logged < self.burst:
                self._window[topic] = (start, logged + 1, dropped)
                emit = True
            else:
                self._window[topic] = (start, logged, dropped + 1)
                emit = False
        if emit:
            log.warning(fmt, *args)


class LatestPerRobot:
    """Facts slots, one per robot, latest wins; robots are handed out in the order they filled."""

    def __init__(self) -> None:
        self._slots: dict[str, tuple[bytes, float]] = {}
        self._order: collections.deque[str] = collections.deque()
        self._cond = threading.Condition()
        self.skipped: collections.Counter[str] = collections.Counter()
        self._closed = False

    def put(self, robot: str, payload: bytes) -> bool:
        """Store the newest facts of ``robot``; True when it replaced unanswered facts."""
        with self._cond:
            replaced = robot in self._slots
            if replaced:
                self.skipped[robot] += 1
            else:
                self._order.append(robot)
            self._slots[robot] = (payload, time.perf_counter())
            self._cond.notify()
            return replaced

    def take(self, timeout: float = 0.2) -> tuple[str, bytes, float] | None:
        """The oldest-filled robot's newest facts (robot, payload, arrival), or None."""
        with self._cond:
            if not self._order and not self._closed:
                self._cond.wait(timeout)
            if not self._order:
                return None
            robot = self._order.popleft()
            payload, arrived = self._slots.pop(robot)
            return robot, payload, arrived

    def close(self) -> None:
        """Wake the decision thread for good (shutdown)."""
        with self._cond:
            self._closed = True
            self._cond.notify_all()


class ReasonerService:
    """One running reasoner: declares everything on ``session``, serves until :meth:`close`."""

    def __init__(self, session: Any, options: ServiceOptions) -> None:
        self.session = session
        self.opts = options
        self.events: queue.Queue[TheoryEvent] = queue.Queue()
        self.library = Library(
            options.theories, on_event=self.events.put, period_ms=options.period_ms
        )
        self.handlers = Handlers(self.library, options.remote_swap)
        self.stats: collections.Counter[str] = collections.Counter()
        self._work: queue.Queue[tuple[Callable[[], None], Any] | None] = queue.Queue(
            options.backlog
        )
        self._facts = LatestPerRobot()
        self._stop = threading.Event()
        self._threads: list[threading.Thread] = []
        self._declared: list[Any] = []
        self._publishers: dict[str, Any] = {}
        self._decision_seq: collections.Counter[str] = collections.Counter()
        self._skip_logged: dict[str, float] = {}
        self._warn = LogLimiter()
        self.watcher = None
        self.token = None

    # -- life ----------------------------------------------------------------------------------

    def start(self) -> None:
        """Load the library, declare queryables, subscribers and the token, start the threads."""
        with gc_paused():  # full collections would re-walk the theories loaded so far
            outcomes = self.library.load_all()
        settle()  # the loaded library out of the cyclic GC's full walks (reasoner/heap.py)
        good = [o.name for o in outcomes if o.ok]
        bad = [o.name for o in outcomes if not o.ok]
        log.info(
            "loaded %d theories from %s: %s%s",
            len(good),
            self.opts.theories,
            ", ".join(good) or "none",
            f"; in error: {', '.join(bad)}" if bad else "",
        )
        s = self.session
        r = keys.REASONER
        fifo = _intake_channel
        self._serve(s.declare_queryable(keys.THEORIES, fifo()), self._q_list, inline=True)
        self._serve(s.declare_queryable(f"{r}/theory/**", fifo()), self._q_theory, inline=True)
        self._serve(s.declare_queryable(f"{r}/infer/**", fifo()), self._q_infer)
        self._serve(s.declare_queryable(f"{r}/explain/**", fifo()), self._q_explain)
        self._serve(s.declare_queryable(f"{r}/swap/**", fifo()), self._q_swap)
        self._listen(s.declare_subscriber(f"{r}/theory/**", fifo()), self._on_theory_put)
        self._listen(s.declare_subscriber(f"{keys.ROOT}/*/facts", fifo()), self._on_facts)
        self._events_pub = s.declare_publisher(keys.EVENTS)
        for i in range(max(1, self.opts.workers)):
            self._thread(self._work_loop, f"worker-{i}")
        self._thread(self._decide_loop, "decide")
        if self.opts.watch:
            from reasoner.watch import FolderWatcher

            self.watcher = FolderWatcher(self.library)
            self.watcher.start()
        self.token = s.liveliness().declare_token(keys.alive("reasoner", self.opts.ident))
        log.info(
            "reasoner %s ready (remote swap %s)",
            self.opts.ident,
            "on" if self.opts.remote_swap else "off",
        )

    def run_until(self, stop: threading.Event) -> None:
        """Publish theory events until ``stop`` is set (the main thread's loop)."""
        while not stop.is_set():
            try:
                ev = self.events.get(timeout=0.05)
            except queue.Empty:
                continue
            self._publish_event(ev)
            if ev.kind in CHANGED and self.events.empty():
                settle()  # a swapped theory's leftovers collected, the new one frozen
        self._drain_events()

    def close(self) -> None:
        """Withdraw the token first (controllers stop safely), then end every thread."""
        self._stop.set()
        if self.token is not None:
            _quiet(self.token.undeclare)
        if self.watcher is not None:
            self.watcher.stop(timeout=0.3)
        for d in self._declared:
            _quiet(d.undeclare)
        self._facts.close()
        for _ in self._threads:
            try:
                self._work.put_nowait(None)
            except queue.Full:
                break
        deadline = time.monotonic() + 0.5
        for t in self._threads:
            t.join(max(0.0, deadline - time.monotonic()))
        skipped = sum(self._facts.skipped.values())
        log.info(
            "reasoner %s stopped: %s, facts skipped %d", self.opts.ident, dict(self.stats), skipped
        )

    # -- plumbing ------------------------------------------------------------------------------

    def _thread(self, target: Callable[..., None], name: str, *args: Any) -> None:
        """Start a daemon thread and remember it for :meth:`close`."""
        t = threading.Thread(target=target, args=args, name=name, daemon=True)
        t.start()
        self._threads.append(t)

    def _serve(
        self, queryable: Any, handler: Callable[[Any], Message], inline: bool = False
    ) -> None:
        """Read a channel queryable on an intake thread; cheap kinds inline, others to workers."""
        self._declared.append(queryable)
        self._thread(self._intake, f"q:{queryable.key_expr}", queryable.handler, handler, inline)

    def _listen(self, subscriber: Any, on_sample: Callable[[Any], None]) -> None:
        """Read a channel subscriber on a thread of its own."""
        self._declared.append(subscriber)
        self._thread(self._sample_loop, f"s:{subscriber.key_expr}", subscriber.handler, on_sample)

    def _intake(self, channel: Any, handler: Callable[[Any], Message], inline: bool) -> None:
        """Take queries off one channel: answer cheap ones, queue the rest or answer ``busy``."""
        while not self._stop.is_set():
            try:
                query = channel.recv()
            except Exception:  # the channel closed: the queryable was undeclared
                return
            self.stats["queries"] += 1
            if inline:
                self._answer(query, handler)
                continue
            try:
                self._work.put_nowait((lambda q=query, h=handler: self._answer(q, h), query))
            except queue.Full:
                self.stats["busy"] += 1
                self._reply(
                    query, error_reply("busy", "the reasoner is busy: too many queries waiting")
                )

    def _work_loop(self) -> None:
        """A worker: run queued answers until the ``None`` sentinel of :meth:`close`."""
        while True:
            item = self._work.get()
            if item is None:
                return
            job, query = item
            if self._stop.is_set():
                if query is not None:
                    _quiet(query.drop)
                continue
            try:
                job()
            except Exception:
                log.exception("a work item failed")

    def _answer(self, query: Any, handler: Callable[[Any], Message]) -> None:
        """Compute the answer of one query and reply; a bug becomes an ``internal`` error."""
        try:
            msg = handler(query)
        except Exception as exc:
            log.exception("internal error answering %s", query.key_expr)
            msg = error_reply("internal", f"internal error: {type(exc).__name__}: {exc}")
        if isinstance(msg, ErrorReply):
            self.stats["errors"] += 1
            self._warn.warn(
                f"query error {msg.code}",
                "query %s: %s: %s",
                _short(query.key_expr),
                msg.code,
                msg.message[:300],
            )
        self._reply(query, msg)

    def _reply(self, query: Any, msg: Message) -> None:
        """Reply on the query's key and always drop the query (else the caller waits it out)."""
        from protocol.session import encoding

        try:
            query.reply(query.key_expr, msg.encode(), encoding=encoding(msg.SCHEMA))
        except Exception as exc:
            log.warning("could not reply to %s: %s", _short(query.key_expr), exc)
        finally:
            _quiet(query.drop)

    def _sample_loop(self, channel: Any, on_sample: Callable[[Any], None]) -> None:
        """Hand every sample of one channel subscriber to ``on_sample``; a failure is logged."""
        while not self._stop.is_set():
            try:
                sample = channel.recv()
            except Exception:
                return
            try:
                on_sample(sample)
            except Exception:
                log.exception("failed to handle a sample on %s", sample.key_expr)

    # -- queryables ----------------------------------------------------------------------------

    @staticmethod
    def _name(query: Any, kind: str) -> str:
        """The part of the key after ``kbs/reasoner/<kind>/`` (checked by the handlers)."""
        key = str(query.key_expr)
        prefix = f"{keys.REASONER}/{kind}/"
        return key[len(prefix) :] if key.startswith(prefix) else key

    @staticmethod
    def _payload(query: Any) -> bytes:
        """The query's payload as bytes."""
        from protocol.session import payload_bytes

        return payload_bytes(query)

    def _q_list(self, query: Any) -> Message:
        """``kbs/reasoner/theories``."""
        return self.handlers.list_theories()

    def _q_theory(self, query: Any) -> Message:
        """``kbs/reasoner/theory/<name>`` (get)."""
        return self.handlers.get_theory(self._name(query, "theory"))

    def _q_infer(self, query: Any) -> Message:
        """``kbs/reasoner/infer/<name>``."""
        return self.handlers.infer(self._name(query, "infer"), self._payload(query))

    def _q_explain(self, query: Any) -> Message:
        """``kbs/reasoner/explain/<name>``."""
        return self.handlers.explain(self._name(query, "explain"), self._payload(query))

    def _q_swap(self, query: Any) -> Message:
        """``kbs/reasoner/swap/<name>``."""
        return self.handlers.swap(self._name(query, "swap"), self._payload(query))

    # -- subscribers ---------------------------------------------------------------------------

    def _on_theory_put(self, sample: Any) -> None:
        """A put of a ``SwapRequest`` on ``kbs/reasoner/theory/<name>``: a swap; outcome = event."""
        from protocol.session import payload_bytes

        key = str(sample.key_expr)
        name = key[len(f"{keys.REASONER}/theory/") :]
        if str(getattr(sample, "kind", "")).upper().endswith("DELETE"):
            log.warning("ignored a delete on %s (delete the file to unload a theory)", key)
            return
        try:
            check_name(name, "theory name")
        except BadName as exc:
            log.warning("ignored a put on %s: %s", key, exc)
            return
        if not self.opts.remote_swap:
            log.warning("ignored a put on %s: remote swap is off", key)
            cur = self.library.get(name)
            self.events.put(
                TheoryEvent(
                    name=name,
                    kind="rejected",
                    version=cur.version if cur else None,
                    previous=cur.version if cur else None,
                    diagnostics=["remote swap is off (kbs reasoner --remote-swap off)"],
                    wall_time=time.time(),
                )
            )
            return
        req = try_decode(payload_bytes(sample), SwapRequest)
        if isinstance(req, ProtocolError):
            self._warn.warn("bad put", "ignored a put on %s: %s: %s", key, req.code, req.message)
            return

        try:
            self._work.put_nowait((lambda: self.library.swap_source(name, req.source), None))
        except queue.Full:
            log.warning("dropped a put on %s: the reasoner is busy", key)

    def _on_facts(self, sample: Any) -> None:
        """Facts of one robot: into its latest-wins slot for the decision thread."""
        from protocol.session import payload_bytes

        key = str(sample.key_expr)
        parts = key.split("/")
        robot = parts[1] if len(parts) == 3 else ""
        self.stats["facts"] += 1
        try:
            check_name(robot, "robot")
        except BadName as exc:
            self._warn.warn("bad facts key", "dropped facts on %s: %s", key, exc)
            return
        if self._facts.put(robot, payload_bytes(sample)):
            now = time.monotonic()
            if now - self._skip_logged.get(robot, 0.0) > 1.0:
                self._skip_logged[robot] = now
                log.warning(
                    "facts of %s arrive faster than inference: latest wins, %d skipped so far",
                    robot,
                    self._facts.skipped[robot],
                )

    def _decide_loop(self) -> None:
        """The decision thread: newest facts of the next robot -> its decision, published."""
        while not self._stop.is_set():
            item = self._facts.take()
            if item is None:
                continue
            robot, payload, arrived = item
            if robot not in self._decision_seq and len(self._decision_seq) >= MAX_ROBOTS:
                self._decision_seq.clear()  # bounded memory under a flood of robot names
                self._skip_logged.clear()
            self._decision_seq[robot] += 1
            try:
                msg = self.handlers.decide(
                    robot,
                    payload,
                    self._decision_seq[robot],
                    waited_ms=(time.perf_counter() - arrived) * 1e3,
                )
            except Exception as exc:
                log.exception("internal error deciding for %s", robot)
                msg = error_decision(
                    robot, self._decision_seq[robot], -1, 0.0, "", "", f"internal: {exc}"
                )
            if msg.error:
                self.stats["decision_errors"] += 1
                self._warn.warn(
                    f"decision error {robot}",
                    "decision %s #%d: %s",
                    robot,
                    msg.facts_seq,
                    msg.error[:300],
                )
            self.stats["decisions"] += 1
            self._publish_decision(robot, msg)

    def _publish_decision(self, robot: str, msg: Decision) -> None:
        """Publish on ``kbs/<robot>/decision`` (one publisher per robot, kept)."""
        from protocol.session import encoding

        pub = self._publishers.get(robot)
        try:
            if pub is None:
                if len(self._publishers) >= MAX_ROBOTS:  # do not keep one per name forever
                    for p in self._publishers.values():
                        _quiet(p.undeclare)
                    self._publishers.clear()
                pub = self.session.declare_publisher(
                    keys.decision(robot), encoding=encoding(msg.SCHEMA)
                )
                self._publishers[robot] = pub
            pub.put(msg.encode())
        except Exception as exc:
            log.warning("could not publish the decision for %s: %s", robot, exc)

    def _publish_event(self, ev: TheoryEvent) -> None:
        """Publish one theory event on ``kbs/reasoner/events``."""
        from protocol.session import encoding

        try:
            self._events_pub.put(ev.encode(), encoding=encoding(ev.SCHEMA))
        except Exception as exc:
            log.warning("could not publish a theory event: %s", exc)

    def _drain_events(self) -> None:
        """Publish the events still queued (at shutdown)."""
        while True:
            try:
                self._publish_event(self.events.get_nowait())
            except queue.Empty:
                return


def _intake_channel() -> Any:
    """The channel of one queryable or subscriber (see ``INTAKE_FIFO``)."""
    return zenoh.handlers.FifoChannel(INTAKE_FIFO)


def _short(key: Any) -> str:
    """A key for a log line, cut to 120 characters."""
    text = str(key)
    return text if len(text) <= 120 else text[:117] + "..."


def _quiet(fn: Callable[[], Any]) -> None:
    """Call a cleanup function, ignoring its failure (shutdown must not raise)."""
    try:
        fn()
    except Exception:
        pass


def serve(session: Any, options: ServiceOptions, stop: threading.Event) -> int:
    """Run one reasoner on an open session until ``stop`` is set; returns the exit code."""
    service = ReasonerService(session, options)
    try:
        service.start()
        service.run_until(stop)
    finally:
        service.close()
    return 0
