"""The local compose launcher: reasoner, sim and controller as three processes on one Zenoh bus.

The reasoner listens on a free loopback port and the others connect to it (peer mode, no
router). The launcher joins the bus itself to wait for the three liveliness tokens, to follow the
run (decisions, controller status, the sim's ground-truth measures) and to decide when it is over:
the controller reports ``done`` or ``failed`` (then the follower waits, bounded, for the decision
on the last facts it saw, which can arrive after the status), a child dies (checked every
``CRASH_CHECK_S`` whatever the traffic: ``crashed`` naming it), the sim-time budget runs out, or
the user presses Ctrl-C. Every child is then sent SIGTERM (SIGKILL after a grace period). The
trace also says where the children's logs are, the reasoner's theory events (a refused swap with
its ``file:line:col`` diagnostics, a swap with its new version), the sim's command watchdog and
decisions slower than the reasoner's period.
"""

from __future__ import annotations

import contextlib
import dataclasses
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

ROLES = ("reasoner", "sim", "controller")
REPO = Path(__file__).resolve().parent.parent
#: Samples of the run waiting for the follower. It reads one FIFO of every key of the robot, so
#: it sees them in the order they arrived (a state published after the final status must not
#: count) and every one of them (the journal looks up the measures of the state each facts came
#: from). Deliberately large: the services publish about 150 samples a second and the launcher
#: reads none while it waits for their liveliness tokens (up to two minutes); a full FIFO would
#: block the launcher's Zenoh thread (the services' publishers would drop samples for the launcher
#: rather than wait: Zenoh's default congestion control).
FOLLOW_FIFO = 32768
#: While the reasoner is not listening yet, the launcher's session retries connecting every this
#: many milliseconds. Zenoh's own schedule (1 s, then 2 s, 4 s) joined the bus up to 4 s after
#: the reasoner listened, and a run that began before that lost its first decisions from the
#: follower and the journal (seen with the code before and after the channels: 8 decisions of a
#: run that started 2.8 s after launch). Retrying this often, it joins before the reasoner has
#: loaded its theories, so before any decision can exist.
FOLLOW_CONNECT_RETRY_MS = 50
#: Wall seconds between two checks that every child is still running, whatever the traffic (a
#: check only when the bus was idle never came in a busy run: a reasoner killed mid-run was
#: blamed on the time budget 239 s later).
CRASH_CHECK_S = 0.2
#: Wall seconds the follower waits, after the controller's final status, for the decision on the
#: last facts it saw. Status and decision come from two processes by two routes, so the status
#: can overtake the run's last decision (about 1 run in 3); the journal must still have it.
END_WAIT_S = 2.0
#: Wall seconds a child that exited by itself (code >= 0) has for its final status to arrive
#: before its exit counts as a crash.
EXIT_GRACE_S = 0.3
#: The reasoner's period (sim s between two facts); decisions much slower are said in the trace.
REASONER_PERIOD_S = 0.1
#: Decisions this many periods apart (median of the last ``SLOW_WINDOW``) are "slower".
SLOW_FACTOR = 2.0
SLOW_WINDOW = 20


@dataclasses.dataclass
class RunConfig:
    """Everything one closed-loop run needs; the defaults are the paper's pouring setup."""

    task: str = "pour"
    robot: str = "pr2"
    theory: str | None = None
    goal: float | None = None
    seed: int = 0
    friction: float | None = None
    lockstep: bool = True
    view: bool = False
    record: str | None = None
    #: write every reasoning cycle (facts with values, decision, sim measures) as a JSON line
    journal: Path | None = None
    #: a Rerun recording of the run (``kbs.record.sinks.RerunTarget``: viewer, web, file), made
    #: from the follower's messages; None: none
    rerun: Any = None
    theories_dir: Path = REPO / "theories"
    max_sim_s: float = 120.0
    max_wall_s: float = 900.0
    log_dir: Path | None = None
    extra_sim_args: tuple[str, ...] = ()
    extra_controller_args: tuple[str, ...] = ()
    #: cert folder of the secure profile (``kbs certs``): TLS, mTLS and access control
    secure: Path | None = None
    #: realtime: the sim's command watchdog (``kbs sim --command-timeout``; None: its default)
    command_timeout: float | None = None
    #: the scene as data (``sim.scene_file.Scene``: the file and the ``--set`` overrides), given
    #: to the sim as ``--set`` flags of every checked value; None: the task's default scene
    scene: Any = None
    #: the endpoint of a reasoner already running (``kbs soak`` owns one across episodes): the
    #: launcher then starts only the sim and the controller, connected there, and waits for that
    #: reasoner's token as for its own (None: it starts a reasoner of its own, the default)
    reasoner_endpoint: str | None = None

    @property
    def theory_name(self) -> str:
        """The theory the controller asks for: ``--theory`` or the task's own."""
        return self.theory or self.task


@dataclasses.dataclass
class TraceEvent:
    """One line of the live trace: sim time, kind and text, plus the raw payload."""

    t: float
    kind: str
    text: str
    data: dict[str, Any] = dataclasses.field(default_factory=dict)


@dataclasses.dataclass
class RunResult:
    """What a run ended with: how, the controller's outcome, the last sim measures, the timeline."""

    ended: str  # done | failed | crashed | timeout | interrupted | startup
    outcome: dict[str, Any]
    measures: dict[str, float]
    sim_time: float
    wall_s: float
    decisions: list[dict[str, Any]]
    series: list[tuple[float, dict[str, float], list[str]]]
    message: str = ""
    logs: dict[str, str] = dataclasses.field(default_factory=dict)
    #: the role of the child whose death ended the run (``ended == "crashed"``)
    crashed: str = ""
    #: the folder of the children's logs
    log_dir: str = ""
    #: decisions that kept the primitives but changed the rules behind them
    rule_changes: int = 0


def _death_signal() -> Callable[[], None] | None:
    """A ``preexec_fn`` that makes a child get SIGTERM when the launcher dies, even by SIGKILL.

    Linux ``prctl(PR_SET_PDEATHSIG)``. libc is resolved here, in the parent, so the child runs no
    import between fork and exec (eval starts launchers from several threads).
    """
    if sys.platform != "linux":
        return None
    try:
        import ctypes

        prctl = ctypes.CDLL("libc.so.6", use_errno=True).prctl
    except (OSError, AttributeError):
        return None
    sig = int(signal.SIGTERM)
    return lambda: prctl(1, sig)  # 1 = PR_SET_PDEATHSIG


def child_env() -> dict[str, str]:
    """The environment of a local child service: this one, minus the bus settings (the local
    bus is self-contained), offscreen MuJoCo, unbuffered output for its log."""
    from protocol.secure import ENV_IDENTITY, ENV_SECURE
    from protocol.session import ENV_CONFIG

    env = dict(os.environ)
    for name in (ENV_CONFIG, ENV_SECURE, ENV_IDENTITY):
        env.pop(name, None)
    env.setdefault("MUJOCO_GL", "osmesa")
    env["PYTHONUNBUFFERED"] = "1"
    return env


def _kbs(*args: str) -> list[str]:
    """Command line of a kbs subcommand in this interpreter's environment."""
    return [sys.executable, "-m", "kbs.cli", *args]


def child_commands(cfg: RunConfig, endpoint: str) -> dict[str, list[str]]:
    """The command line of each of the three services for one run."""
    mode = "--lockstep" if cfg.lockstep else "--realtime"
    sim = ["sim", "--task", cfg.task, "--robot", cfg.robot, "--seed", str(cfg.seed), mode]
    sim += ["--connect", endpoint]
    if cfg.scene is not None:
        sim += cfg.scene.args()
    if cfg.friction is not None:
        sim += ["--friction", str(cfg.friction)]
    if not cfg.lockstep and cfg.command_timeout is not None:
        sim += ["--command-timeout", str(cfg.command_timeout)]
    if cfg.view:
        sim.append("--view")
    if cfg.record:
        sim += ["--record", cfg.record]
    ctl = ["controller", "--task", cfg.task, "--robot", cfg.robot, "--theory", cfg.theory_name]
    ctl += [mode, "--connect", endpoint]
    if cfg.goal is not None:
        ctl += ["--goal", str(cfg.goal)]
    reasoner = ["reasoner", "--theories", str(cfg.theories_dir), "--listen", endpoint]
    if cfg.secure is not None:  # each service uses its own identity from the folder
        for cmd in (sim, ctl, reasoner):
            cmd += ["--secure", str(cfg.secure)]
    return {
        "reasoner": _kbs(*reasoner),
        "sim": _kbs(*sim, *cfg.extra_sim_args),
        "controller": _kbs(*ctl, *cfg.extra_controller_args),
    }


class Launcher:
    """Starts the three services, follows the run on the bus, and always stops them."""

    def __init__(self, cfg: RunConfig, on_event: Callable[[TraceEvent], None] | None = None):
        self.cfg = cfg
        self.on_event = on_event or (lambda ev: None)
        self.procs: dict[str, subprocess.Popen[bytes]] = {}
        self.logs: dict[str, Path] = {}
        self.log_dir: Path | None = None  # the folder of this run's logs, once started
        self._interrupted = False
        self.endpoint: str | None = None  # the bus of the run, for observers such as tests
        self.ready = threading.Event()  # set once the three liveliness tokens are seen

    # -- processes ---------------------------------------------------------------------------

    def _start(self, endpoint: str) -> None:
        log_dir = self.cfg.log_dir or Path(os.environ.get("TMPDIR", "/tmp")) / "kbs-runs"
        log_dir = log_dir / f"{self.cfg.task}-{self.cfg.seed}-{os.getpid()}-{int(time.time())}"
        log_dir.mkdir(parents=True, exist_ok=True)
        self.log_dir = log_dir
        env = child_env()
        die_with_us = _death_signal()
        for role, cmd in child_commands(self.cfg, endpoint).items():
            if role == "reasoner" and self.cfg.reasoner_endpoint is not None:
                continue  # someone else's reasoner, already listening there
            path = log_dir / f"{role}.log"
            self.logs[role] = path
            with open(path, "wb") as log:
                self.procs[role] = subprocess.Popen(
                    cmd,
                    stdout=log,
                    stderr=subprocess.STDOUT,
                    stdin=subprocess.DEVNULL,
                    env=env,
                    preexec_fn=die_with_us,
                )

    def interrupt(self) -> None:
        """Ask a running :meth:`run` (in another thread) to stop, as Ctrl-C would."""
        self._interrupted = True

    def stop(self, grace: float = 5.0) -> None:
        """SIGTERM every child still running, then SIGKILL whoever outlives the grace period."""
        for proc in self.procs.values():
            if proc.poll() is None:
                with contextlib.suppress(ProcessLookupError):
                    proc.send_signal(signal.SIGTERM)
        deadline = time.monotonic() + grace
        for proc in self.procs.values():
            try:
                proc.wait(timeout=max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()

    def log_tail(self, role: str, lines: int = 15) -> str:
        """The last lines a child wrote, for crash reports."""
        path = self.logs.get(role)
        if not path or not path.exists():
            return ""
        return "\n".join(path.read_text(errors="replace").splitlines()[-lines:])

    def _crashed(self) -> str | None:
        for role, proc in self.procs.items():
            if proc.poll() is not None:
                return role
        return None

    def _died(self, role: str, follow: _Follower, grace_over: bool) -> bool:
        """Whether the exit of ``role`` is a crash, not the end of a run the follower saw.

        A child killed by a signal always crashed; one that exited by itself (the controller
        after its final status) ended the run if the follower has that final status, which
        may still be on its way until ``grace_over``.
        """
        code = self.procs[role].returncode
        if code is None or code < 0:
            return True
        return grace_over and follow.end is None and follow.ending is None

    def _recorder(self) -> Any:
        """The Rerun recorder of this run, when asked for (``cfg.rerun``), else None."""
        if not self.cfg.rerun:
            return None
        from kbs.record.recorder import Recorder

        name = f"{self.cfg.task} {self.cfg.robot} {self.cfg.theory_name} seed {self.cfg.seed}"

        def say(text: str) -> None:
            self.on_event(TraceEvent(0.0, "rerun", text))

        return Recorder(self.cfg.rerun, self.cfg.robot, name, self.cfg.theories_dir, say)

    # -- the run -----------------------------------------------------------------------------

    def run(self) -> RunResult:
        """Run one closed-loop episode to its end and return what happened."""
        import zenoh

        from protocol import keys
        from protocol.channels import drain, recv_within
        from protocol.lifecycle import STOP_SIGNALS, stop_on_signals
        from protocol.secure import Profile, tls_endpoint
        from protocol.session import alive_peers, free_port, loopback, payload_bytes

        endpoint = self.endpoint = self.cfg.reasoner_endpoint or loopback(free_port())
        secure = None
        if self.cfg.secure is not None:  # the launcher follows the run as a read-only viewer
            secure = Profile(self.cfg.secure, "viewer")
            endpoint = self.endpoint = tls_endpoint(endpoint)
        start_wall = time.monotonic()
        recorder = self._recorder()
        follow = _Follower(self.cfg, self.on_event, tap=recorder.take if recorder else None)
        ended, message, crashed = "timeout", "", ""
        old_handlers = {sig: signal.getsignal(sig) for sig in STOP_SIGNALS}
        main_thread = threading.current_thread() is threading.main_thread()
        if main_thread:  # eval runs several launchers from worker threads
            stop_on_signals(on_stop=lambda _signum: self.interrupt())
        r = self.cfg.robot
        try:
            self._start(endpoint)
            self.on_event(TraceEvent(0.0, "logs", f"{self.log_dir}"))
            with _follower_session(endpoint, secure) as session:
                kinds = {
                    keys.decision(r): "decision",
                    keys.status(r): "status",
                    keys.state(r): "state",
                    keys.facts(r): "facts",
                }  # the robot's other keys (its commands) are not followed
                kinds[keys.sim_status(r)] = "sim_status"
                sub = session.declare_subscriber(
                    f"{keys.ROOT}/{r}/**", zenoh.handlers.FifoChannel(FOLLOW_FIFO)
                )
                # the reasoner's theory events (swaps, refusals): a few per run
                events = session.declare_subscriber(keys.EVENTS, zenoh.handlers.FifoChannel(256))

                def take(sample: Any) -> None:
                    kind = kinds.get(str(sample.key_expr))
                    if kind is not None:
                        follow.handle(kind, payload_bytes(sample))

                # wait for the three liveliness tokens
                waiting = set(ROLES)
                deadline = time.monotonic() + 120
                while waiting and time.monotonic() < deadline and not self._interrupted:
                    if (role := self._crashed()) is not None:
                        raise _Crash(role)
                    for role in list(waiting):
                        if alive_peers(session, role, timeout=0.3):
                            waiting.discard(role)
                            self.on_event(TraceEvent(0.0, "alive", f"{role} is up"))
                if waiting:
                    ended = "interrupted" if self._interrupted else "startup"
                    message = f"no liveliness token from: {', '.join(sorted(waiting))}"
                    raise _Stop()
                self.ready.set()
                attach = f"--secure {self.cfg.secure} " if self.cfg.secure else ""
                self.on_event(
                    TraceEvent(
                        0.0,
                        "bus",
                        f"{endpoint} (attach: kbs theories {attach}--connect {endpoint})",
                    )
                )
                next_check = time.monotonic() + CRASH_CHECK_S
                exited_at: float | None = None  # when a child was first seen to have exited
                while not self._interrupted:
                    now = time.monotonic()
                    if now - start_wall > self.cfg.max_wall_s:
                        ended, message = "timeout", f"wall time above {self.cfg.max_wall_s} s"
                        break
                    for ev in drain(events.handler):
                        follow.handle("event", payload_bytes(ev))
                    if now >= next_check:  # whatever the traffic, every CRASH_CHECK_S
                        next_check = now + CRASH_CHECK_S
                        if (role := self._crashed()) is not None:
                            exited_at = now if exited_at is None else exited_at
                            if self._died(role, follow, now - exited_at >= EXIT_GRACE_S):
                                raise _Crash(role)
                            # exited by itself: its final status is in or still on its way,
                            # and the run ends as that status says (``tick``)
                    sample = recv_within(sub.handler, CRASH_CHECK_S)
                    if sample is not None:
                        take(sample)
                    follow.tick()
                    if follow.end is not None:
                        ended, message = follow.end
                        break
                else:
                    ended = "interrupted"
                sub.undeclare()
                events.undeclare()
        except _Crash as crash:
            ended, crashed = "crashed", crash.role
            code = self.procs[crash.role].returncode
            how = f"was killed by signal {-code}" if code < 0 else f"exited with code {code}"
            message = f"{crash.role} {how}:\n{self.log_tail(crash.role)}"
            self.on_event(TraceEvent(follow.sim_time, "crashed", f"{crash.role} {how}"))
        except _Stop:
            pass
        finally:
            follow.close()
            if recorder is not None:
                recorder.close()
                self.on_event(TraceEvent(follow.sim_time, "rerun", recorder.summary()))
            self.stop(grace=120.0 if self.cfg.record else 5.0)  # a recorder writes on exit
            if main_thread:
                for sig, handler in old_handlers.items():
                    signal.signal(sig, handler)
        return RunResult(
            ended=ended,
            outcome=follow.outcome,
            measures=follow.measures,
            sim_time=follow.sim_time,
            wall_s=time.monotonic() - start_wall,
            decisions=follow.decisions,
            series=follow.series,
            message=message,
            logs={k: str(v) for k, v in self.logs.items()},
            crashed=crashed,
            log_dir=str(self.log_dir or ""),
            rule_changes=follow.rule_changes,
        )


@contextlib.contextmanager
def _follower_session(endpoint: str, secure: Any = None) -> Iterator[Any]:
    """The launcher's session on the run's bus, retrying its connection every
    ``FOLLOW_CONNECT_RETRY_MS`` until the reasoner listens; always closed."""
    import json

    import zenoh

    from protocol.session import make_config

    cfg = make_config(connect=[endpoint], secure=secure)
    period = FOLLOW_CONNECT_RETRY_MS
    retry = {"period_init_ms": period, "period_max_ms": period, "period_increase_factor": 1.0}
    cfg.insert_json5("connect/retry", json.dumps(retry))
    session = zenoh.open(cfg)
    try:
        yield session
    finally:
        with contextlib.suppress(Exception):
            session.close()


class _Follower:
    """Reads the bus traffic of one run: the trace, the time series, and whether it has ended."""

    def __init__(
        self,
        cfg: RunConfig,
        on_event: Callable[[TraceEvent], None],
        tap: Callable[[str, Any], None] | None = None,
    ) -> None:
        self.cfg, self.on_event = cfg, on_event
        #: gets each decoded message the follower counts (kind, message): the recorder
        self.tap = tap or (lambda kind, msg: None)
        #: decisions whose primitives stayed and whose rules changed (counted, said with -v)
        self.rule_changes = 0
        self.decisions: list[dict[str, Any]] = []
        self.series: list[tuple[float, dict[str, float], list[str]]] = []
        self.measures: dict[str, float] = {}
        self.outcome: dict[str, Any] = {}
        self.sim_time = 0.0
        self._sim_epoch: str | None = None  # the run's sim, from its first state
        self._sim_t = 0.0
        self._foreign_said = False
        self.perform: list[str] = []
        self._rules: dict[str, list[str]] = {}
        self.end: tuple[str, str] | None = None
        self._last_print = -1e9
        self._last_phase = ""
        self._facts: dict[int, dict[str, Any]] = {}
        #: the sim's measures of the latest states by sim time (facts carry their state's time)
        self._measures_at: dict[float, dict[str, float]] = {}
        self._journal = cfg.journal.open("w") if cfg.journal else None
        self._pending: list[Any] = []  # decisions waiting for their facts (journal)
        #: trace entries whose decision came before its facts, by facts seq (filled on arrival)
        self._entries_awaiting: dict[int, dict[str, Any]] = {}
        #: the controller's final status, seen while the decision on its last facts is not yet
        #: (``end`` once it is, or after ``END_WAIT_S``), and when it came (monotonic)
        self.ending: tuple[str, str] | None = None
        self._ending_since = 0.0
        self._last_facts_seq = -1  # the newest facts seen
        self._last_decided = -1  # the newest facts answered by a decision
        #: facts seqs already journaled or waiting to be: a decision on facts the controller
        #: sent again (lockstep resend after 0.3 s without an answer) is journaled once
        self._journaled: set[int] = set()
        #: arrival (monotonic) and reasoner time (s) of the latest decisions (slow check)
        self._decided_at: list[tuple[float, float]] = []
        self._said_slow = False
        #: robot contact pairs (robot body, other body) already traced, with their deepest depth
        self.contacts: dict[tuple[str, str], float] = {}

    def tick(self, now: float | None = None) -> None:
        """End a run whose final status has waited ``END_WAIT_S`` for its last decision."""
        now = time.monotonic() if now is None else now
        if self.ending is not None and now - self._ending_since >= END_WAIT_S:
            self.finish()

    def finish(self) -> None:
        """End the run now with the final status seen, if any (its last decision or not)."""
        if self.ending is not None and self.end is None:
            self.end = self.ending

    def close(self) -> None:
        """Write what is still pending and close the journal, if any."""
        if self._journal is not None:
            self._flush_journal(force=True)
            self._journal.close()
            self._journal = None

    def _flush_journal(self, force: bool = False) -> None:
        """Write the pending decisions in order, each once its facts have arrived.

        Facts (from the controller), decisions (from the reasoner) and states (from the sim)
        reach the launcher by different routes, so a decision can come first; one still without
        facts, or without the measures of the state they were computed from, 8 decisions later
        (or at the end) is written with what there is (then the latest measures).
        """
        import json

        assert self._journal is not None
        while self._pending and (
            force or len(self._pending) > 8 or self._complete(self._pending[0])
        ):
            d = self._pending.pop(0)
            f = self._facts.get(d.facts_seq, {})
            measures = self._measures_at.get(f.get("t", -1.0), self.measures)
            line = {
                "t": d.t,
                "seq": d.facts_seq,
                "facts": f.get("facts", {}),
                "perform": sorted(d.perform),
                "query": list(d.query),
                "rules": d.rules,
                "version": d.version,
                "error": d.error,
                "measures": measures,
            }
            self._journal.write(json.dumps(line) + "\n")

    def _complete(self, d: Any) -> bool:
        """A pending decision's facts and their state's measures have both arrived."""
        f = self._facts.get(d.facts_seq)
        return f is not None and f["t"] in self._measures_at

    #: Largest step of sim time between two states of one sim the follower sees (s): it reads
    #: every state, one control period (20 ms) apart, so a bigger step is not this run's sim.
    MAX_STATE_STEP_S = 1.0

    def _from_our_sim(self, st: Any) -> bool:
        """Whether a state is the run's own sim's: its epoch (the first state's) and a sim time
        that moves forward by at most ``MAX_STATE_STEP_S``. A foreign or forged state (``t`` of
        999 s would end the run "over budget") is ignored and said once in the trace."""
        if self._sim_epoch is None:
            self._sim_epoch, self._sim_t = st.epoch, st.t
        ok = st.epoch == self._sim_epoch and (
            self._sim_t <= st.t <= self._sim_t + self.MAX_STATE_STEP_S
        )
        if ok:
            self._sim_t = st.t
        elif not self._foreign_said:
            self._foreign_said = True
            self.on_event(
                TraceEvent(
                    self.sim_time,
                    "bus",
                    f"ignored a state not from this run's sim (epoch {st.epoch!r}, t {st.t:g} s)",
                )
            )
        return ok

    def handle(self, kind: str, payload: bytes) -> None:
        """Take one message of the run (state, decision or status)."""
        import protocol as p

        if kind == "facts":
            f = p.try_decode(payload, p.Facts)
            if isinstance(f, p.ProtocolError):
                return
            self._last_facts_seq = max(self._last_facts_seq, f.seq)
            self.tap("facts", f)
            self._facts[f.seq] = {
                "facts": f.facts,
                "goal": f.goal,
                "theory": f.theory,
                "t": f.t,  # the time of the state they were computed from (its measures)
            }
            _keep_newest(self._facts, 64)  # only the facts of decisions still to come
            entry = self._entries_awaiting.pop(f.seq, None)
            if entry is not None:
                entry["facts"] = f.facts
            if self._journal is not None:
                self._flush_journal()
        elif kind == "state":
            st = p.try_decode(payload, p.State)
            if isinstance(st, p.ProtocolError) or self.ending is not None:
                return  # a state after the final status does not count
            if not self._from_our_sim(st):
                return
            self.tap("state", st)
            self._trace_contacts(st)
            self.sim_time, self.measures = st.t, dict(st.measures)
            self._measures_at[st.t] = self.measures
            _keep_newest(self._measures_at, 256)
            if self._journal is not None and self._pending:
                self._flush_journal()
            if not self.series or st.t - self.series[-1][0] >= 0.1:
                self.series.append((st.t, dict(st.measures), list(self.perform)))
            if st.t - self._last_print >= 2.0:
                self._last_print = st.t
                self.on_event(
                    TraceEvent(st.t, "measures", _fmt_measures(st.measures), dict(st.measures))
                )
            if st.t > self.cfg.max_sim_s:
                self.end = ("timeout", f"sim time above {self.cfg.max_sim_s} s")
        elif kind == "decision":
            d = p.try_decode(payload, p.Decision)
            if isinstance(d, p.ProtocolError):
                return
            if d.error:
                self.on_event(TraceEvent(d.t, "error", f"reasoner: {d.error}"))
            again = d.facts_seq in self._journaled  # the answer to facts sent twice
            if d.facts_seq != p.Decision.UNREAD and not again:
                self.tap("decision", d)
                self._journaled.add(d.facts_seq)
                self._last_decided = max(self._last_decided, d.facts_seq)
                self._check_pace(d.t, float(d.timing.get("total_ms", 0.0)) / 1000.0)
            if self._journal is not None and not again:
                self._pending.append(d)
                self._flush_journal()
            if self.ending is not None and self._last_decided >= self._last_facts_seq:
                self.finish()  # the run's last decision is in
            rules = {k: sorted(v) for k, v in d.rules.items()}
            if sorted(d.perform) != self.perform or rules != self._rules:
                # a new primitive set (a trace line), or the same one now concluded by other
                # rules (counted; a "rules" line, which the trace shows only with -v)
                kind = "decision" if sorted(d.perform) != self.perform else "rules"
                self.rule_changes += kind == "rules"
                self.perform, self._rules = sorted(d.perform), rules
                why = "; ".join(
                    f"{prim} <= {','.join(d.rules.get(prim, [])) or '?'}" for prim in self.perform
                )
                entry = {
                    "t": d.t,
                    "perform": self.perform,
                    "rules": d.rules,
                    "query": d.query,
                    "version": d.version,
                    "facts": self._facts.get(d.facts_seq, {}).get("facts", {}),
                }
                self.decisions.append(entry)
                if d.facts_seq not in self._facts:  # the decision came first: fill in later
                    self._entries_awaiting[d.facts_seq] = entry
                    _keep_newest(self._entries_awaiting, 64)
                text = f"perform {', '.join(self.perform) or 'nothing'}"
                self.on_event(TraceEvent(d.t, kind, text + (f"  [{why}]" if why else ""), entry))
        elif kind == "status":
            s = p.try_decode(payload, p.Status)
            if isinstance(s, p.ProtocolError) or self.ending is not None:
                return
            self.tap("status", s)
            if s.phase != self._last_phase and s.phase in ("safe_stop", "running"):
                if s.phase == "safe_stop" or self._last_phase == "safe_stop":
                    self.on_event(TraceEvent(s.t, s.phase, s.reason or s.phase))
            self._last_phase = s.phase
            if s.phase in ("done", "failed"):
                self.outcome = dict(s.outcome)
                self.ending, self._ending_since = (s.phase, s.reason), time.monotonic()
                if self._last_decided >= self._last_facts_seq:
                    self.finish()  # else wait (bounded, ``tick``) for the last decision
        elif kind == "sim_status":
            ss = p.try_decode(payload, p.SimStatus)
            if isinstance(ss, p.ProtocolError):
                return
            if ss.watchdog:
                self.on_event(TraceEvent(ss.t, "watchdog", f"sim: {ss.reason}"))
            elif ss.reason == "commands again":
                self.on_event(TraceEvent(ss.t, "watchdog", "sim: commands again, robot moves"))
        elif kind == "event":
            ev = p.try_decode(payload, p.TheoryEvent)
            if isinstance(ev, p.ProtocolError) or ev.kind == "loaded":
                return
            self.tap("event", ev)
            if ev.kind == "rejected":
                text = f"{ev.name} refused, still {ev.version or 'none'}"
                self.on_event(TraceEvent(self.sim_time, "theory", text))
                for line in ev.diagnostics:
                    self.on_event(TraceEvent(self.sim_time, "theory", f"  {line}"))
            elif ev.kind == "swapped":
                text = f"{ev.name} swapped: {ev.previous or 'none'} -> {ev.version}"
                self.on_event(TraceEvent(self.sim_time, "theory", text))
            else:
                self.on_event(TraceEvent(self.sim_time, "theory", f"{ev.name} {ev.kind}"))

    def _trace_contacts(self, st: Any) -> None:
        """A trace line the first time each pair of bodies is in contact deeper than the
        collision depth (``protocol.messages.COLLISION_DEPTH``, the sim's), so a run that reports
        collisions says what touched what and when; each pair's deepest stays in ``contacts``."""
        from protocol.messages import COLLISION_DEPTH

        for c in st.contacts:
            pair = (str(c.get("robot", "?")), str(c.get("other", "?")))
            depth = float(c.get("depth", 0.0))
            if depth <= COLLISION_DEPTH:
                continue
            if pair not in self.contacts:
                kind = "the other arm" if c.get("kind") == "self" else "the world"
                text = f"{pair[0]} touches {pair[1]} ({kind}), {depth * 1000:.1f} mm deep"
                self.on_event(TraceEvent(st.t, "contact", text))
            self.contacts[pair] = max(depth, self.contacts.get(pair, 0.0))

    def _check_pace(self, t: float, took: float, now: float | None = None) -> None:
        """Say once when decisions come slower than the reasoner's period.

        How often they come is the median of the last ``SLOW_WINDOW`` gaps between their
        arrivals (realtime: the wall clock is the sim's) or of the reasoner's own time per
        decision (``timing.total_ms``; lockstep waits for it, whatever the wall clock does).
        """
        now = time.monotonic() if now is None else now
        self._decided_at.append((now, took))
        del self._decided_at[:-SLOW_WINDOW]
        if self._said_slow or len(self._decided_at) < SLOW_WINDOW:
            return
        every = sorted(x[1] for x in self._decided_at)[SLOW_WINDOW // 2]
        if not self.cfg.lockstep:
            arrivals = [x[0] for x in self._decided_at]
            gaps = sorted(b - a for a, b in zip(arrivals, arrivals[1:], strict=False))
            every = max(every, gaps[len(gaps) // 2])
        if every > SLOW_FACTOR * REASONER_PERIOD_S:
            self._said_slow = True
            text = (
                f"reasoner: decisions every {every:.2f} s, "
                f"slower than its {REASONER_PERIOD_S:.2f} s period"
            )
            self.on_event(TraceEvent(t, "slow", text))


def _keep_newest(d: dict[Any, Any], n: int) -> None:
    """Drop a dict's oldest insertions until ``n`` are left (the follower's bounded windows)."""
    while len(d) > n:
        d.pop(next(iter(d)))


class _Crash(Exception):
    def __init__(self, role: str) -> None:
        super().__init__(role)
        self.role = role


class _Stop(Exception):
    pass


def _fmt_measures(m: dict[str, float]) -> str:
    """A short human line of the sim's ground-truth counts."""
    order = ("in_destination", "in_source", "spilled", "ball_retained", "cubes_in_bowl")
    parts = [f"{k}={m[k]:g}" for k in order if k in m]
    parts += [f"{k}={v:g}" for k, v in sorted(m.items()) if k not in order]
    return " ".join(parts)
