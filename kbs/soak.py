"""The chaos soak (issue 19, part 7): closed-loop episodes back to back under injected faults.

One reasoner process, owned by the soak, serves a temporary copy of the theories on a fixed
loopback port for the whole soak (the long-lived service of real use). Each episode is a fresh
sim and controller started by the :class:`~kbs.launcher.Launcher` against that reasoner
(``RunConfig.reasoner_endpoint``). While an episode runs, the faults of its schedule (a pure
function of the seed and the episode's index, :func:`schedule`) are injected at their wall
times after the episode's three tokens were seen:

- ``reasoner_kill``: SIGKILL of the reasoner, restarted on the same port after ``down_s``. The
  episode must survive: the controller's ``safe_stop`` status, then ``running`` again (or the
  episode's normal end) once the new reasoner answers. Reaction times are measured on the
  soak's own session (status arrival, wall clock) from the kill.
- ``sim_kill`` / ``controller_kill``: SIGKILL of that child; the episode must be reported
  ``crashed`` naming it (and the next episode starts fresh).
- ``burst``: random bytes and typed-bad values (each checked to be refused by the decoder) on
  the robot's facts, state, command, decision and status keys, and garbage inference queries.
  Survived when every process lives on and the episode ends as the controller reports it.
- ``bad_swap`` / ``good_swap``: a remote hot swap of the live theory with a syntax error (the
  reply and a ``rejected`` event carry ``file:line:col``, the old version keeps serving) or with
  a harmless comment added (a new version, and a ``swapped`` event).

Every episode is also recounted: the soak's own session keeps the sim's ground-truth measures,
and the judge (:func:`kbs.outcome.judge`) applied to them must give what the launcher counted;
an episode whose end does not match the faults injected (a crash with no kill, a kill with no
crash) is counted wrongly. Resident memory (``VmRSS``) of every process is sampled each second;
:func:`memory_growth` says how much each role grew after its first episode.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import random
import re
import shutil
import signal
import statistics
import subprocess
import tempfile
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

from kbs.launcher import REPO, Launcher, RunConfig, RunResult, _death_signal, _kbs, child_env

#: The kinds of fault a schedule draws from.
FAULT_KINDS = (
    "reasoner_kill",
    "sim_kill",
    "controller_kill",
    "burst",
    "bad_swap",
    "good_swap",
)
#: Faults that end the episode they hit (the launcher must report it crashed, naming the role).
CRASH_FAULTS = {"sim_kill": "sim", "controller_kill": "controller"}
#: Wall seconds after an episode's start (its three tokens seen) a fault may come at.
FAULT_WINDOW_S = (2.0, 20.0)
#: Wall seconds an ending fault comes at the earliest after the episode's other faults.
CRASH_AFTER_S = 8.0
#: Wall seconds the killed reasoner stays down before its restart.
DOWN_S = (0.5, 2.5)
#: The largest growth of resident memory allowed after a role's first episode.
MAX_GROWTH = 0.10
#: Messages in one burst of bad messages.
BURST_SIZE = 60
#: Seconds between two memory samples.
RSS_PERIOD_S = 1.0


# -- the schedule ------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class Fault:
    """One fault of an episode: its kind and its wall time after the episode started (s)."""

    kind: str
    at_s: float
    #: reasoner_kill: how long the reasoner stays down before its restart (s)
    down_s: float = 0.0


def _stream(seed: int) -> Iterator[str]:
    """The fault kinds of a seed: shuffled rounds of every kind, so that a few episodes in a row
    meet them all (a two-minute soak sees most of them)."""
    rng = random.Random(f"kbs-soak-kinds:{seed}")
    while True:
        rnd = list(FAULT_KINDS)
        rng.shuffle(rnd)
        yield from rnd


def _episode_kinds(seed: int, episode: int) -> list[str]:
    """The kinds of one episode: the next ones of the stream; a second ending fault drawn for an
    episode is deferred to the next one (an episode can only end once)."""
    stream = _stream(seed)
    deferred: list[str] = []
    kinds: list[str] = []
    for j in range(episode + 1):
        pool, deferred, kinds = deferred, [], []
        while len(kinds) < _count(seed, j):
            kind = pool.pop(0) if pool else next(stream)
            if kind in CRASH_FAULTS and any(k in CRASH_FAULTS for k in kinds):
                deferred.append(kind)
            else:
                kinds.append(kind)
        deferred = pool + deferred
    return kinds


def _count(seed: int, episode: int) -> int:
    """How many faults an episode draws (one to three)."""
    return random.Random(f"kbs-soak:{seed}:{episode}").choice((1, 2, 2, 3))


def schedule(seed: int, episode: int) -> list[Fault]:
    """The faults of one episode, in time order: a pure function of the seed and the index.

    One to three faults, the next kinds of the seed's stream (:func:`_episode_kinds`), each at a
    wall time drawn in ``FAULT_WINDOW_S``. At most one ends the episode (a sim or controller
    kill) and it comes last, at least ``CRASH_AFTER_S`` after the
    others, so every fault before it can be judged.
    """
    kinds = _episode_kinds(seed, episode)
    rng = random.Random(f"kbs-soak-times:{seed}:{episode}")
    faults: list[Fault] = []
    for kind in kinds:
        at = round(rng.uniform(*FAULT_WINDOW_S), 2)
        down = round(rng.uniform(*DOWN_S), 2) if kind == "reasoner_kill" else 0.0
        faults.append(Fault(kind, at, down))
    crash = [f for f in faults if f.kind in CRASH_FAULTS]  # one at most
    faults = sorted((f for f in faults if f.kind not in CRASH_FAULTS), key=lambda f: f.at_s)
    if crash:
        # after the others have had their effect (a restarted reasoner answering again)
        at = max([f.at_s + CRASH_AFTER_S for f in faults] + [crash[0].at_s])
        faults.append(dataclasses.replace(crash[0], at_s=round(at, 2)))
    return faults


# -- memory ------------------------------------------------------------------------------------


def rss_kb(pid: int) -> int | None:
    """Resident memory of a process (kB, ``VmRSS`` of /proc/PID/status); None once it is gone."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    except (OSError, ValueError, IndexError):
        return None
    return None


def memory_growth(samples: list[dict[str, Any]], normal: set[int]) -> dict[str, dict[str, Any]]:
    """How much each role's resident memory grew after its first episode.

    ``samples``: dicts with ``role``, ``pid``, ``episode``, ``rss_kb``. ``normal``: the episodes
    that ran to their own end (no crash), the only ones compared: a killed sim never reached its
    full size. The reasoner is one process across episodes: its baseline is its peak during the
    first normal episode it served, and every later sample of the same process is compared with
    it (a restarted reasoner starts a new baseline). The sim and the controller are new processes
    each episode: each normal episode's peak is compared with the first normal episode's peak.
    Growth is ``max / baseline - 1``; ``ok`` when it is at most ``MAX_GROWTH``.
    """
    out: dict[str, dict[str, Any]] = {}
    for role in ("reasoner", "sim", "controller"):
        mine = [s for s in samples if s["role"] == role and s["rss_kb"]]
        if role == "reasoner":
            growths: list[float] = []
            baselines: list[int] = []
            for pid in dict.fromkeys(s["pid"] for s in mine):
                proc = [s for s in mine if s["pid"] == pid]
                eps = sorted({s["episode"] for s in proc if s["episode"] in normal})
                if not eps:
                    continue
                base = max(s["rss_kb"] for s in proc if s["episode"] == eps[0])
                later = [s["rss_kb"] for s in proc if s["episode"] > eps[0]]
                baselines.append(base)
                if later:
                    growths.append(max(later) / base - 1.0)
            growth = max(growths) if growths else None
            base_kb = baselines[0] if baselines else None
        else:
            peaks: dict[int, int] = {}
            for s in mine:
                if s["episode"] in normal:
                    peaks[s["episode"]] = max(peaks.get(s["episode"], 0), s["rss_kb"])
            eps = sorted(peaks)
            base_kb = peaks[eps[0]] if eps else None
            later_peaks = [peaks[e] for e in eps[1:]]
            growth = max(later_peaks) / base_kb - 1.0 if base_kb and later_peaks else None
        out[role] = {
            "baseline_kb": base_kb,
            "max_kb": max((s["rss_kb"] for s in mine), default=None),
            "growth": None if growth is None else round(growth, 4),
            "ok": growth is None or growth <= MAX_GROWTH,
        }
    return out


class _RssSampler(threading.Thread):
    """Samples the resident memory of the reasoner and the current episode's children."""

    def __init__(self) -> None:
        super().__init__(daemon=True, name="soak-rss")
        self.samples: list[dict[str, Any]] = []
        self.procs: dict[str, int] = {}
        self.episode = -1
        self._halt = threading.Event()
        self._lock = threading.Lock()
        self._t0 = time.monotonic()

    def watch(self, episode: int, procs: dict[str, int]) -> None:
        with self._lock:
            self.episode, self.procs = episode, dict(procs)

    def sample(self) -> None:
        with self._lock:
            procs, episode = dict(self.procs), self.episode
        now = round(time.monotonic() - self._t0, 2)
        for role, pid in procs.items():
            kb = rss_kb(pid)
            if kb is not None:
                self.samples.append(
                    {"t": now, "episode": episode, "role": role, "pid": pid, "rss_kb": kb}
                )

    def run(self) -> None:
        while not self._halt.wait(RSS_PERIOD_S):
            self.sample()

    def stop(self) -> None:
        self._halt.set()
        self.join(5)


# -- the reasoner the soak owns ----------------------------------------------------------------


class _Reasoner:
    """A `kbs reasoner` child on a fixed endpoint, killed and restarted at will."""

    def __init__(self, theories: Path, endpoint: str, log_dir: Path) -> None:
        self.theories, self.endpoint, self.log_dir = theories, endpoint, log_dir
        self.proc: subprocess.Popen[bytes] | None = None
        self.starts = 0

    def start(self) -> None:
        env = child_env()
        cmd = _kbs("reasoner", "--theories", str(self.theories), "--listen", self.endpoint)
        self.starts += 1
        log = open(self.log_dir / f"reasoner-{self.starts}.log", "wb")  # noqa: SIM115
        with log:
            self.proc = subprocess.Popen(
                cmd,
                stdout=log,
                stderr=subprocess.STDOUT,
                stdin=subprocess.DEVNULL,
                env=env,
                preexec_fn=_death_signal(),
            )

    def kill(self) -> None:
        assert self.proc is not None
        with contextlib.suppress(ProcessLookupError):
            self.proc.send_signal(signal.SIGKILL)
        self.proc.wait()

    def stop(self) -> None:
        if self.proc is None or self.proc.poll() is not None:
            return
        self.proc.send_signal(signal.SIGTERM)
        try:
            self.proc.wait(10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()


# -- the soak's own view of the bus ------------------------------------------------------------


class _Observer(threading.Thread):
    """Reads the robot's keys and the theory events on the soak's own session (channels, no
    callbacks): statuses with their arrival time, facts and decisions, the sim's measures."""

    def __init__(self, session: Any, robot: str) -> None:
        super().__init__(daemon=True, name="soak-observer")
        import zenoh

        from protocol import keys

        self.robot = robot
        self._sub = session.declare_subscriber(
            f"{keys.ROOT}/{robot}/**", zenoh.handlers.FifoChannel(32768)
        )
        self._events = session.declare_subscriber(keys.EVENTS, zenoh.handlers.FifoChannel(256))
        self._keys = {
            keys.status(robot): "status",
            keys.facts(robot): "facts",
            keys.decision(robot): "decision",
            keys.state(robot): "state",
        }
        self._halt = threading.Event()
        self.lock = threading.Lock()
        self.events: list[tuple[float, Any]] = []
        self.reset()

    def reset(self) -> None:
        with self.lock:
            self.statuses: list[tuple[float, str, str]] = []
            self.facts: set[int] = set()
            self.decided: set[int] = set()
            self.measures_at: dict[float, dict[str, float]] = {}
            self.epoch: str | None = None

    def _take(self, kind: str, payload: bytes) -> None:
        import protocol as p

        now = time.monotonic()
        with self.lock:
            if kind == "status":
                s = p.try_decode(payload, p.Status)
                if not isinstance(s, p.ProtocolError):
                    self.statuses.append((now, s.phase, s.reason))
            elif kind == "facts":
                f = p.try_decode(payload, p.Facts)
                if not isinstance(f, p.ProtocolError):
                    self.facts.add(f.seq)
            elif kind == "decision":
                d = p.try_decode(payload, p.Decision)
                if not isinstance(d, p.ProtocolError) and d.facts_seq != p.Decision.UNREAD:
                    self.decided.add(d.facts_seq)
            elif kind == "state":
                st = p.try_decode(payload, p.State)
                if isinstance(st, p.ProtocolError):
                    return
                if self.epoch is None:
                    self.epoch = st.epoch
                if st.epoch == self.epoch:
                    self.measures_at[st.t] = dict(st.measures)

    def run(self) -> None:
        from protocol.channels import drain, recv_within
        from protocol.session import payload_bytes

        with contextlib.suppress(Exception):  # the session closed under it: the soak is over
            self._read(drain, recv_within, payload_bytes)

    def _read(self, drain: Any, recv_within: Any, payload_bytes: Any) -> None:
        while not self._halt.is_set():
            for ev in drain(self._events.handler):
                import protocol as p

                e = p.try_decode(payload_bytes(ev), p.TheoryEvent)
                if not isinstance(e, p.ProtocolError):
                    with self.lock:
                        self.events.append((time.monotonic(), e))
            sample = recv_within(self._sub.handler, 0.1)
            while sample is not None:
                kind = self._keys.get(str(sample.key_expr))
                if kind is not None:
                    self._take(kind, payload_bytes(sample))
                sample = self._sub.handler.try_recv()

    def stop(self) -> None:
        self._halt.set()
        self.join(5)
        for sub in (self._sub, self._events):
            with contextlib.suppress(Exception):
                sub.undeclare()

    def measures_upto(self, t: float) -> dict[str, float] | None:
        """The sim's measures of its last state at or before sim time ``t``."""
        with self.lock:
            times = [x for x in self.measures_at if x <= t + 1e-9]
            return dict(self.measures_at[max(times)]) if times else None


# -- faults ------------------------------------------------------------------------------------


def bad_payloads(rng: random.Random, n: int) -> list[tuple[str, bytes]]:
    """``n`` (key kind, payload) pairs that every decoder must refuse: random bytes and valid
    msgpack maps of a real message with one field given a wrong value. Each is checked here to
    be refused by ``try_decode``, so a burst can never carry a message that would be obeyed."""
    import msgpack
    import numpy as np

    import protocol as p

    examples: dict[str, Any] = {
        "facts": p.Facts(robot="pr2", seq=2, t=0.1, theory="pour", facts={"a": 0.1}),
        "decision": p.Decision(
            robot="pr2",
            seq=3,
            t=0.1,
            facts_seq=2,
            theory="pour",
            version="ab",
            perform=["x"],
            query=[],
        ),
        "command": p.Command(
            robot="pr2", seq=1, t=0.0, state_seq=1, joint_names=["j"], qd=np.array([0.5])
        ),
        "state": p.State(
            robot="pr2",
            seq=7,
            t=0.14,
            joint_names=["base_x"],
            q=np.array([0.1]),
            qd=np.zeros(1),
            measures={"in_source": 140.0},
        ),
        "status": p.Status(robot="pr2", seq=4, t=0.2, phase="running"),
    }
    bad_values: list[Any] = [math.nan, math.inf, -math.inf, "x" * 3, -(2**63), 2**63, [1, "a"]]
    bad_values += [{"k": None}, b"\xff\x00", True]
    out: list[tuple[str, bytes]] = []
    kinds = sorted(examples)
    while len(out) < n:
        kind = rng.choice(kinds)
        msg = examples[kind]
        if rng.random() < 0.4:
            payload = rng.randbytes(rng.randint(0, 64))
        else:
            wire = msg.to_wire()
            field = rng.choice([k for k in wire if k != "v"])
            wire[field] = rng.choice(bad_values)
            try:
                payload = msgpack.packb(wire, use_bin_type=True)
            except (OverflowError, TypeError, ValueError):
                continue
        if isinstance(p.try_decode(payload, type(msg)), p.ProtocolError):
            out.append((kind, payload))
    return out


def _burst(session: Any, robot: str, theory: str, rng: random.Random) -> dict[str, Any]:
    """Publish a burst of bad messages and send garbage inference queries; count the answers."""
    from protocol import keys

    key_of = {
        "facts": keys.facts(robot),
        "decision": keys.decision(robot),
        "command": keys.command(robot),
        "state": keys.state(robot),
        "status": keys.status(robot),
    }
    payloads = bad_payloads(rng, BURST_SIZE)
    for kind, payload in payloads:
        session.put(key_of[kind], payload)
    answered = 0
    for _ in range(5):
        for reply in session.get(keys.infer(theory), payload=rng.randbytes(32), timeout=2.0):
            answered += 1 if getattr(reply, "ok", None) is not None else 0
            answered += 1 if getattr(reply, "err", None) is not None else 0
    return {"published": len(payloads), "garbage_queries": 5, "answered": answered}


def _swap(session: Any, theory: str, source: str) -> dict[str, Any]:
    """A remote hot swap; what the reasoner replied."""
    from protocol import SwapReply, SwapRequest, keys
    from protocol.client import ClientError, call

    try:
        reply = call(session, keys.swap(theory), SwapRequest(source=source), SwapReply, 10.0)
    except ClientError as exc:
        return {"ok": None, "error": str(exc)}
    return {"ok": reply.ok, "version": reply.version, "diagnostics": list(reply.diagnostics)}


_DIAG = re.compile(r":\d+:\d+")


# -- the soak ----------------------------------------------------------------------------------


@dataclasses.dataclass
class SoakConfig:
    """A soak: how long, which task, which seed; episodes run lockstep, one at a time."""

    minutes: float = 60.0
    seed: int = 0
    task: str = "pour"
    robot: str = "pr2"
    goal: float = 10.0
    theories: Path = REPO / "theories"
    max_sim_s: float = 120.0
    max_wall_s: float = 300.0
    #: a running episode is interrupted this long after the budget ran out (s)
    overrun_s: float = 120.0
    log_dir: Path | None = None


@dataclasses.dataclass
class _Episode:
    index: int
    seed: int
    faults: list[Fault]
    injected: list[dict[str, Any]] = dataclasses.field(default_factory=list)


def run_soak(cfg: SoakConfig, say: Callable[[str], None] = print) -> dict[str, Any]:
    """Run the soak to its budget and return its report (:func:`build_report`)."""
    from protocol.lifecycle import STOP_SIGNALS, stop_on_signals
    from protocol.session import free_port, loopback, open_session, wait_alive

    start = time.monotonic()
    budget_end = start + cfg.minutes * 60.0
    root = Path(tempfile.mkdtemp(prefix="kbs-soak-"))
    log_dir = cfg.log_dir or root / "logs"
    log_dir.mkdir(parents=True, exist_ok=True)
    theories = root / "theories"  # swaps go to this copy, never to the repo
    shutil.copytree(cfg.theories, theories)
    theory_file = theories / f"{cfg.task}.dfl"
    original = theory_file.read_text()
    endpoint = loopback(free_port())
    reasoner = _Reasoner(theories, endpoint, log_dir)
    sampler = _RssSampler()
    episodes: list[dict[str, Any]] = []
    say(f"soak: {cfg.minutes:g} min, seed {cfg.seed}, reasoner on {endpoint}, logs {log_dir}")
    # SIGTERM / Ctrl-C: no new episode, the running one interrupted, everything stopped
    stopping = threading.Event()
    current: dict[str, Launcher] = {}
    old_handlers = {sig: signal.getsignal(sig) for sig in STOP_SIGNALS}
    main_thread = threading.current_thread() is threading.main_thread()
    if main_thread:
        stop_on_signals(stopping, on_stop=lambda _sig: [x.interrupt() for x in current.values()])
    reasoner.start()
    try:
        with open_session(connect=[endpoint]) as session:
            observer = _Observer(session, cfg.robot)
            observer.start()
            try:
                if not wait_alive(session, "reasoner", timeout=120):
                    raise RuntimeError("the soak's reasoner did not come up")
                sampler.start()
                index = 0
                while time.monotonic() < budget_end and not stopping.is_set():
                    if reasoner.proc is None or reasoner.proc.poll() is not None:
                        reasoner.start()  # a restart that failed: try again before the episode
                        wait_alive(session, "reasoner", timeout=60)
                    ep = _Episode(index, cfg.seed * 1000 + index, schedule(cfg.seed, index))
                    rec = _run_episode(
                        cfg,
                        ep,
                        session,
                        observer,
                        reasoner,
                        sampler,
                        theories,
                        original,
                        budget_end,
                        current,
                    )
                    episodes.append(rec)
                    say(_episode_line(rec))
                    index += 1
            finally:
                sampler.stop()
                observer.stop()
    finally:
        reasoner.stop()
        shutil.rmtree(theories, ignore_errors=True)
        if main_thread:
            for sig, handler in old_handlers.items():
                signal.signal(sig, handler)
    report = build_report(episodes, sampler.samples, minutes=cfg.minutes, seed=cfg.seed)
    report["interrupted"] = stopping.is_set()
    report["wall_s"] = round(time.monotonic() - start, 1)
    report["log_dir"] = str(log_dir)
    return report


def _run_episode(
    cfg: SoakConfig,
    ep: _Episode,
    session: Any,
    observer: _Observer,
    reasoner: _Reasoner,
    sampler: _RssSampler,
    theories: Path,
    original: str,
    budget_end: float,
    current: dict[str, Launcher],
) -> dict[str, Any]:
    from kbs.outcome import judge, summarize

    rc = RunConfig(
        task=cfg.task,
        robot=cfg.robot,
        goal=cfg.goal,
        seed=ep.seed,
        lockstep=True,
        theories_dir=theories,
        max_sim_s=cfg.max_sim_s,
        max_wall_s=cfg.max_wall_s,
        log_dir=(cfg.log_dir or theories.parent / "logs"),
        reasoner_endpoint=reasoner.endpoint,
    )
    observer.reset()
    launcher = Launcher(rc)
    current["launcher"] = launcher
    box: dict[str, RunResult] = {}
    runner = threading.Thread(target=lambda: box.update(r=launcher.run()), daemon=True)
    runner.start()
    while not launcher.ready.wait(0.2) and runner.is_alive():
        pass
    t0 = time.monotonic()

    def procs() -> dict[str, int]:
        out = {role: p.pid for role, p in launcher.procs.items()}
        if reasoner.proc is not None:
            out["reasoner"] = reasoner.proc.pid
        return out

    sampler.watch(ep.index, procs())
    rng = random.Random(f"kbs-soak-burst:{cfg.seed}:{ep.index}")
    for fault in ep.faults:
        while runner.is_alive() and time.monotonic() < t0 + fault.at_s:
            time.sleep(0.05)
        entry: dict[str, Any] = {"kind": fault.kind, "at_s": fault.at_s}
        if not runner.is_alive() or not launcher.ready.is_set():
            entry["injected"] = False  # the episode ended first: nothing to judge
            ep.injected.append(entry)
            continue
        entry["injected"], entry["wall"] = True, time.monotonic()
        if fault.kind == "reasoner_kill":
            reasoner.kill()
            time.sleep(fault.down_s)
            reasoner.start()
            entry["restart_wall"] = time.monotonic()
            sampler.watch(ep.index, procs())
            entry["back"] = _wait_alive_pid(session, reasoner, 60.0)
        elif fault.kind in CRASH_FAULTS:
            proc = launcher.procs[CRASH_FAULTS[fault.kind]]
            with contextlib.suppress(ProcessLookupError):
                proc.send_signal(signal.SIGKILL)
        elif fault.kind == "burst":
            entry.update(_burst(session, cfg.robot, cfg.task, rng))
        elif fault.kind == "bad_swap":
            broken = original + "\nsoak_broken: SourceRole(?s => P_moveUp(?s)\n"
            entry["reply"] = _swap(session, cfg.task, broken)
        elif fault.kind == "good_swap":
            entry["reply"] = _swap(session, cfg.task, original + f"\n# soak swap {ep.index}\n")
        ep.injected.append(entry)
    while runner.is_alive():
        runner.join(0.5)
        if time.monotonic() > budget_end + cfg.overrun_s:
            launcher.interrupt()
    result = box.get("r")
    sampler.watch(ep.index, {"reasoner": reasoner.proc.pid} if reasoner.proc else {})
    if result is None:  # the launcher itself raised: say so, count it as not normal
        result = RunResult("startup", {}, {}, 0.0, 0.0, [], [], message="launcher raised")
    rec = summarize(cfg.task, cfg.goal, result)
    with observer.lock:
        statuses = list(observer.statuses)
        lost = sorted(observer.facts - observer.decided)
        n_facts = len(observer.facts)
        events = [(w, e) for w, e in observer.events if w >= t0]
    truth = observer.measures_upto(result.sim_time)
    out: dict[str, Any] = {
        "episode": ep.index,
        "seed": ep.seed,
        "ended": result.ended,
        "crashed": result.crashed,
        "success": rec["success"],
        "poured": rec["poured"],
        "spilled": rec["spilled"],
        "sim_s": rec["duration_s"],
        "wall_s": rec["wall_s"],
        "facts": n_facts,
        "decisions_lost": len(lost),
        "lost_seqs": lost[:20],
        "log_dir": result.log_dir,
    }
    # the recount: the judge on the sim's measures as seen by the soak's own session
    check: list[str] = []
    if truth is not None and result.ended in ("done", "failed", "timeout"):
        rt = dataclasses.replace(result, measures=truth)
        recount = summarize(cfg.task, cfg.goal, rt)
        if recount["poured"] != rec["poured"] or recount["success"] != rec["success"]:
            check.append(
                f"counted poured {rec['poured']:g} success {rec['success']}, the sim's measures "
                f"say poured {recount['poured']:g} success {recount['success']}"
            )
        if judge(cfg.task, rec) != rec["success"]:
            check.append("the record's success is not the judge's")
    elif result.ended in ("done", "failed"):
        check.append("no ground-truth state seen for the episode's end")
    kills = [f for f in ep.injected if f["injected"] and f["kind"] in CRASH_FAULTS]
    victim = CRASH_FAULTS[kills[0]["kind"]] if kills else ""
    if kills and not (result.ended == "crashed" and result.crashed == victim):
        check.append(f"{kills[0]['kind']} injected but the episode ended {result.ended}")
    if not kills and result.ended == "crashed":
        check.append(f"crashed ({result.crashed}) with no kill of it injected")
    out["counted_right"] = not check
    out["count_check"] = check
    out["faults"] = [
        _judge_fault(f, result, statuses, events, crash_after=_crash_after(f, kills))
        for f in ep.injected
    ]
    return out


def _crash_after(fault: dict[str, Any], kills: list[dict[str, Any]]) -> bool:
    """A sim or controller kill came after this fault: it, not this fault, ended the episode."""
    return any(k["wall"] >= fault.get("wall", math.inf) for k in kills if k is not fault)


def _wait_alive_pid(session: Any, reasoner: _Reasoner, timeout: float) -> bool:
    from protocol.session import wait_alive

    ok = wait_alive(session, "reasoner", timeout=timeout)
    return ok and reasoner.proc is not None and reasoner.proc.poll() is None


#: Reasoning-cycle statuses in phase "running" after a fault, the last one too, that show an
#: episode the soak cut at its own budget was still going (about a second of 10 Hz cycles).
RAN_ON_STATUSES = 10


def _ran_on(result: RunResult, statuses: list[tuple[float, str, str]], wall: float) -> bool:
    """The soak interrupted the episode at its own time budget while it still ran after ``wall``.

    On a loaded machine one episode can outlast the whole soak's budget; such an episode did not
    end abnormally because of a fault, so a survivable fault in it is judged by the loop's
    statuses after it: at least ``RAN_ON_STATUSES`` "running" ones, and running at the end (a
    stalled or stopped loop reports ``safe_stop``).
    """
    if result.ended != "interrupted":
        return False
    after = [ph for w, ph, _ in statuses if w >= wall]
    return bool(after) and after[-1] == "running" and after.count("running") >= RAN_ON_STATUSES


def _judge_fault(
    f: dict[str, Any],
    result: RunResult,
    statuses: list[tuple[float, str, str]],
    events: list[tuple[float, Any]],
    crash_after: bool = False,
) -> dict[str, Any]:
    """Whether one injected fault was survived, reported, or neither (``verdict`` missed)."""
    out = {k: v for k, v in f.items() if k not in ("wall", "restart_wall")}
    if not f["injected"]:
        out["verdict"] = "not injected"
        return out
    kind, wall = f["kind"], f["wall"]
    normal_end = result.ended in ("done", "failed") or _ran_on(result, statuses, wall)
    if kind in CRASH_FAULTS:
        ok = result.ended == "crashed" and result.crashed == CRASH_FAULTS[kind]
        out["verdict"] = "reported" if ok else "missed"
        return out
    if kind == "reasoner_kill":
        stop = next(
            (w for w, ph, why in statuses if w >= wall and ph == "safe_stop" and "reasoner" in why),
            None,
        )
        resume = None
        if stop is not None:
            resume = next((w for w, ph, _ in statuses if w >= stop and ph == "running"), None)
        out["stop_s"] = None if stop is None else round(stop - wall, 3)
        out["resume_s"] = None if resume is None else round(resume - wall, 3)
        out["restart_s"] = round(f["restart_wall"] - wall, 3)
        ok = bool(f.get("back")) and stop is not None
        ok = ok and (resume is not None and (normal_end or crash_after) or normal_end)
        out["verdict"] = "survived" if ok else "missed"
        return out
    later = [e for w, e in events if w >= wall - 0.5]
    if kind == "burst":
        ok = (normal_end or crash_after) and f.get("answered", 0) > 0
        out["verdict"] = "survived" if ok else "missed"
    elif kind == "bad_swap":
        reply = f.get("reply", {})
        rejected = [e for e in later if e.kind == "rejected" and e.name]
        diag = any(_DIAG.search(d) for d in reply.get("diagnostics", []))
        ev_diag = any(_DIAG.search(d) for e in rejected for d in e.diagnostics)
        ok = reply.get("ok") is False and diag and ev_diag and (normal_end or crash_after)
        out["reply"] = {**reply, "diagnostics": reply.get("diagnostics", [])[:2]}
        out["verdict"] = "survived" if ok else "missed"
    elif kind == "good_swap":
        reply = f.get("reply", {})
        swapped = [e for e in later if e.kind == "swapped" and e.version == reply.get("version")]
        ok = reply.get("ok") is True and bool(swapped) and (normal_end or crash_after)
        out["verdict"] = "survived" if ok else "missed"
    return out


def _episode_line(rec: dict[str, Any]) -> str:
    how = f"crashed ({rec['crashed']})" if rec["ended"] == "crashed" else rec["ended"]
    faults = ", ".join(f"{f['kind']}@{f['at_s']:g}s:{f['verdict']}" for f in rec["faults"])
    right = "" if rec["counted_right"] else f"  COUNTED WRONGLY: {'; '.join(rec['count_check'])}"
    return (
        f"episode {rec['episode']} (seed {rec['seed']}): {how}"
        f"{' success' if rec['success'] else ''}, poured {rec['poured']:g}, "
        f"{rec['sim_s']:.1f} sim s / {rec['wall_s']:.1f} wall s, lost {rec['decisions_lost']} "
        f"decisions; faults: {faults or 'none'}{right}"
    )


# -- the report --------------------------------------------------------------------------------


def _stats(xs: list[float]) -> dict[str, float] | None:
    if not xs:
        return None
    return {
        "n": len(xs),
        "min": round(min(xs), 3),
        "median": round(statistics.median(xs), 3),
        "max": round(max(xs), 3),
    }


def build_report(
    episodes: list[dict[str, Any]],
    samples: list[dict[str, Any]],
    minutes: float = 0.0,
    seed: int = 0,
) -> dict[str, Any]:
    """The soak's figures and whether its targets were met (a pure function of its records)."""
    ends: dict[str, int] = {}
    for e in episodes:
        how = f"crashed ({e['crashed']})" if e["ended"] == "crashed" else e["ended"]
        ends[how] = ends.get(how, 0) + 1
    faults = [f for e in episodes for f in e["faults"]]
    verdicts: dict[str, dict[str, int]] = {}
    for f in faults:
        by = verdicts.setdefault(f["kind"], {})
        by[f["verdict"]] = by.get(f["verdict"], 0) + 1
    kills = [f for f in faults if f["kind"] == "reasoner_kill" and f["verdict"] != "not injected"]
    normal = {e["episode"] for e in episodes if e["ended"] in ("done", "failed")}
    memory = memory_growth(samples, normal)
    missed = [f for f in faults if f["verdict"] == "missed"]
    wrong = [e["episode"] for e in episodes if not e["counted_right"]]
    clean = [e for e in episodes if not any(f["verdict"] != "not injected" for f in e["faults"])]
    targets = {
        "every_fault_survived_or_reported": not missed,
        "no_episode_counted_wrongly": not wrong,
        "memory_growth_at_most_10_percent": all(m["ok"] for m in memory.values()),
    }
    return {
        "minutes": minutes,
        "seed": seed,
        "episodes": len(episodes),
        "ended": ends,
        "successes": sum(1 for e in episodes if e["success"]),
        "faults": verdicts,
        "faults_injected": sum(1 for f in faults if f["verdict"] != "not injected"),
        "missed": missed,
        "counted_wrongly": wrong,
        "decisions_lost": sum(e["decisions_lost"] for e in episodes),
        "decisions_lost_clean_episodes": sum(e["decisions_lost"] for e in clean),
        "facts": sum(e["facts"] for e in episodes),
        "safe_stops": {
            "reasoner_kills": len(kills),
            "stop_s": _stats([f["stop_s"] for f in kills if f.get("stop_s") is not None]),
            "resume_s": _stats([f["resume_s"] for f in kills if f.get("resume_s") is not None]),
        },
        "memory": memory,
        "rss": samples,
        "targets": targets,
        "ok": all(targets.values()),
        "runs": episodes,
    }


def format_report(rep: dict[str, Any]) -> str:
    """The soak's figures in a few human lines."""
    lines = [
        f"soak: {rep['episodes']} episodes in {rep.get('wall_s', 0):g} s (seed {rep['seed']}), "
        f"{rep['successes']} successes; ended: "
        + ", ".join(f"{k} {v}" for k, v in sorted(rep["ended"].items())),
        f"faults injected: {rep['faults_injected']}; "
        + "; ".join(
            f"{k}: " + ", ".join(f"{v} {n}" for v, n in sorted(by.items()))
            for k, by in sorted(rep["faults"].items())
        ),
        f"decisions lost: {rep['decisions_lost']} of {rep['facts']} facts "
        f"({rep['decisions_lost_clean_episodes']} in episodes without a fault)",
    ]
    ss = rep["safe_stops"]
    for what in ("stop_s", "resume_s"):
        s = ss[what]
        if s:
            lines.append(
                f"reasoner kill -> {'safe stop' if what == 'stop_s' else 'running again'}: "
                f"min {s['min']:.3f} s, median {s['median']:.3f} s, max {s['max']:.3f} s "
                f"({s['n']} kills)"
            )
    for role, m in rep["memory"].items():
        growth = "n/a" if m["growth"] is None else f"{m['growth'] * 100:+.1f} %"
        base = "n/a" if m["baseline_kb"] is None else f"{m['baseline_kb'] / 1024:.0f} MiB"
        top = "n/a" if m["max_kb"] is None else f"{m['max_kb'] / 1024:.0f} MiB"
        lines.append(f"rss {role}: first episode {base}, max {top}, growth after it {growth}")
    for name, ok in rep["targets"].items():
        lines.append(f"target {name.replace('_', ' ')}: {'met' if ok else 'MISSED'}")
    return "\n".join(lines)
