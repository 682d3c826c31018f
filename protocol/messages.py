"""Message types of the whole kbs bus: sim state and command, facts, decisions, reasoner services.

Each class is a dataclass whose typed fields are the wire format (see ``protocol/README.md``).
Sim time ``t`` (seconds) and a sequence number ``seq`` are in every control-loop message; the
decision echoes ``facts_seq`` and the command echoes ``state_seq`` so lockstep can match them.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from protocol.codec import Message, ProtocolError

#: Most facts in one message: a cluttered table of 100 objects related pairwise sends ~58,000
#: (``kbs bench reasoner --clutter``), ~2 MB, inside the codec's 4 MB payload limit.
_MAX_FACTS = 100_000
#: Most goal prefixes of an inference, and what one looks like (the start of a predicate name).
_MAX_GOALS = 16
_GOAL = re.compile(r"[A-Za-z_][\w]*")
#: Largest sequence number accepted: 2**53, the largest integer every peer's float can hold, so
#: a forged ``seq`` of 2**63 is refused on the wire instead of winning every later comparison.
MAX_SEQ = 2**53
#: Largest sim time accepted (s): about 31 years, far above any run, and finite.
MAX_TIME = 1e9


def _clock(schema: str, t: float, **seqs: int) -> None:
    """Refuse a negative or absurd sim time and sequence numbers outside ``0..MAX_SEQ``."""
    if not 0.0 <= t <= MAX_TIME:
        raise ProtocolError("bad_field", f"{schema}.t: sim time must be in [0, {MAX_TIME:g}] s")
    for name, value in seqs.items():
        if not 0 <= value <= MAX_SEQ:
            raise ProtocolError("bad_field", f"{schema}.{name}: must be in [0, 2**53]")


#: Longest ``epoch`` accepted (a run's random tag: 16 hex digits from its sender).
MAX_EPOCH = 64


def _epoch(schema: str, epoch: str) -> None:
    """Refuse an absurdly long epoch (``""`` is an old peer's: unknown)."""
    if len(epoch) > MAX_EPOCH:
        raise ProtocolError("bad_field", f"{schema}.epoch: longer than {MAX_EPOCH} characters")


def _joints(schema: str, names: list[str], *arrays: tuple[str, np.ndarray]) -> None:
    """One finite value per joint in each array, and joint names that are unique and non-empty."""
    n = len(names)
    if len(set(names)) != n or not all(names):
        raise ProtocolError("bad_field", f"{schema}.joint_names: must be unique and non-empty")
    for field_name, arr in arrays:
        if arr.shape != (n,):
            raise ProtocolError(
                "bad_field", f"{schema}.{field_name}: shape {arr.shape}, expected ({n},) joints"
            )
        _finite(f"{schema}.{field_name}", arr)


def _finite(name: str, arr: np.ndarray, limit: float | None = None) -> None:
    """Refuse NaN, infinities and (optionally) magnitudes above ``limit`` in an array field."""
    if arr.size and not np.all(np.isfinite(arr)):
        raise ProtocolError("bad_field", f"{name}: contains NaN or infinity")
    if limit is not None and arr.size and float(np.max(np.abs(arr))) > limit:
        raise ProtocolError("bad_field", f"{name}: magnitude above {limit}")


#: Most robot contacts in one state (pairs of bodies), and the deepest penetration accepted (m).
MAX_CONTACTS = 1024
MAX_DEPTH = 1.0
CONTACT_KINDS = ("env", "self")
#: A control period with a robot contact deeper than this counts as a collision (m): the sim's
#: ``collisions`` measure and the launcher's trace of who touched what read the same figure.
COLLISION_DEPTH = 0.001


def _contacts(schema: str, contacts: list[dict[str, Any]]) -> None:
    """Each contact names two bodies, a kind of ``CONTACT_KINDS`` and a depth in [0, 1] m."""
    if len(contacts) > MAX_CONTACTS:
        raise ProtocolError("bad_field", f"{schema}.contacts: more than {MAX_CONTACTS}")
    for i, c in enumerate(contacts):
        where = f"{schema}.contacts[{i}]"
        if set(c) != {"robot", "other", "kind", "depth"}:
            raise ProtocolError("bad_field", f"{where}: keys robot, other, kind, depth")
        if not all(isinstance(c[k], str) and c[k] for k in ("robot", "other")):
            raise ProtocolError("bad_field", f"{where}: robot and other are body names")
        if c["kind"] not in CONTACT_KINDS:
            raise ProtocolError("bad_field", f"{where}.kind: one of {', '.join(CONTACT_KINDS)}")
        depth = c["depth"]
        if (
            isinstance(depth, bool)
            or not isinstance(depth, int | float)
            or not 0.0 <= depth <= MAX_DEPTH
        ):
            raise ProtocolError("bad_field", f"{where}.depth: a number in [0, {MAX_DEPTH}] m")


@dataclass
class State(Message):
    """The sim's world at one control period.

    ``q``/``qd`` follow ``joint_names`` (base joints first); ``objects`` maps object names to
    ``{"pos": [x, y, z], "quat": [w, x, y, z]}``; ``particles`` maps a group (``particles``,
    ``ball``, ``cubes``) to an (n, 3) float32 array of positions; ``scene`` describes the
    containers and roles (names, sizes) so facts can be computed from geometry; ``measures`` are
    the sim's ground-truth counts (in source, in destination, spilled, ...), for evaluation only.
    ``epoch`` is the sim run's random tag, new at each sim start (``""``: an old sim, unknown);
    ``seq`` and ``t`` move forward within one epoch. ``contacts`` are the robot's contacts in the
    control period that led to this state, deepest per pair of bodies: ``{"robot": its body,
    "other": a body, "kind": "env" (table, containers, obstacles) | "self" (the other arm),
    "depth": penetration in m}`` (none are intended: the sim excludes the grasps).
    """

    SCHEMA = "kbs.State"
    robot: str
    seq: int
    t: float
    joint_names: list[str]
    q: np.ndarray
    qd: np.ndarray
    objects: dict[str, dict[str, list[float]]] = field(default_factory=dict)
    particles: dict[str, np.ndarray] = field(default_factory=dict)
    scene: dict[str, Any] = field(default_factory=dict)
    measures: dict[str, float] = field(default_factory=dict)
    lockstep: bool = False
    epoch: str = ""
    contacts: list[dict[str, Any]] = field(default_factory=list)

    def validate(self) -> None:
        _clock(self.SCHEMA, self.t, seq=self.seq)
        _epoch(self.SCHEMA, self.epoch)
        _contacts(self.SCHEMA, self.contacts)
        _joints(self.SCHEMA, self.joint_names, ("q", self.q), ("qd", self.qd))
        for group, arr in self.particles.items():
            if arr.ndim != 2 or arr.shape[1] != 3:
                raise ProtocolError("bad_field", f"kbs.State.particles.{group}: shape (n, 3)")
            _finite(f"kbs.State.particles.{group}", arr)
        for name, pose in self.objects.items():
            if len(pose.get("pos", [])) != 3 or len(pose.get("quat", [])) != 4:
                raise ProtocolError("bad_field", f"kbs.State.objects.{name}: pos[3] and quat[4]")
            if sum(x * x for x in pose["quat"]) < 0.25:  # a unit quaternion, give or take
                raise ProtocolError("bad_field", f"kbs.State.objects.{name}: quat is not a unit")


@dataclass
class Command(Message):
    """Joint velocity command (rad/s or m/s per joint) answering the state ``state_seq``.

    ``stop`` asks for zero velocity (safe stop) with ``reason``; ``done`` says the task ended.
    ``epoch`` echoes the answered state's, so a sim can refuse commands meant for another run.
    """

    SCHEMA = "kbs.Command"
    robot: str
    seq: int
    t: float
    state_seq: int
    joint_names: list[str]
    qd: np.ndarray
    stop: bool = False
    done: bool = False
    reason: str = ""
    epoch: str = ""

    #: Largest joint speed accepted on the wire; the sim clamps to the URDF limits on top.
    MAX_SPEED = 10.0

    def validate(self) -> None:
        _clock(self.SCHEMA, self.t, seq=self.seq, state_seq=self.state_seq)
        _epoch(self.SCHEMA, self.epoch)
        _joints(self.SCHEMA, self.joint_names, ("qd", self.qd))
        _finite("kbs.Command.qd", self.qd, self.MAX_SPEED)


@dataclass
class Facts(Message):
    """Qualitative facts of one reasoning tick, for the theory ``theory``.

    ``facts`` maps a literal (``near(cup,bowl)``, ``-isTilted(cup)``) to the number behind it
    (a distance, a count) or None; ``queries`` are the ``Q_`` conclusions being answered;
    ``goal`` is the task goal (``{"particles": 40}``). ``conclusions``/``explain`` ask the
    reasoner to add all tagged conclusions / the proof of each primitive to the decision.
    ``epoch`` is the controller run's random tag (new at each start and each new sim run), which
    the decision echoes: the controller takes only answers to facts of its own epoch.
    """

    SCHEMA = "kbs.Facts"
    robot: str
    seq: int
    t: float
    theory: str
    facts: dict[str, float | None]
    queries: list[str] = field(default_factory=list)
    goal: dict[str, float] = field(default_factory=dict)
    conclusions: bool = False
    explain: bool = False
    epoch: str = ""

    def validate(self) -> None:
        _clock(self.SCHEMA, self.t, seq=self.seq)
        _epoch(self.SCHEMA, self.epoch)
        if len(self.facts) > _MAX_FACTS:
            raise ProtocolError("too_large", f"kbs.Facts: more than {_MAX_FACTS} facts")


@dataclass
class Decision(Message):
    """The reasoner's answer to one ``Facts``: primitives to perform and queries to perceive.

    ``theory``/``version`` name the exact theory text that decided; ``facts_seq`` echoes the
    facts; ``timing`` holds milliseconds (``ground_ms``, ``infer_ms``, ``total_ms``);
    ``rules`` maps each primitive to the labels of the rules that concluded it; ``error`` is set
    (and ``perform`` empty) when the facts could not be reasoned on; ``epoch`` echoes the facts'.
    """

    SCHEMA = "kbs.Decision"
    robot: str
    seq: int
    t: float
    facts_seq: int
    theory: str
    version: str
    perform: list[str]
    query: list[str]
    rules: dict[str, list[str]] = field(default_factory=dict)
    conclusions: dict[str, list[str]] | None = None
    explanations: dict[str, Any] | None = None
    timing: dict[str, float] = field(default_factory=dict)
    error: str | None = None
    epoch: str = ""

    #: ``facts_seq`` of an error decision whose facts could not be read (no seq to echo).
    UNREAD = -1

    def validate(self) -> None:
        _clock(self.SCHEMA, self.t, seq=self.seq)
        _epoch(self.SCHEMA, self.epoch)
        if self.facts_seq != self.UNREAD:
            _clock(self.SCHEMA, self.t, facts_seq=self.facts_seq)


@dataclass
class Status(Message):
    """Controller status: ``phase`` (running, safe_stop, done, failed) and the final ``outcome``.

    ``timing`` (seconds) says how fresh the controller's decisions are: ``decision_age_s`` (of the
    decision in use, on the controller's clock), ``max_decision_age_s`` (the limit past which it
    holds its safe posture), ``answer_s`` (facts sent -> their decision received, the latest),
    ``reasoner_period_s`` (the period facts are sent at) and ``reasoner_ms`` (the reasoner's own
    ``total_ms``); ``slow`` is 1.0 while decisions arrive slower than the period; ``tick_ms`` is
    the wall time of the controller's latest tick (facts, twist and QP; ms). ``frames`` gives, per
    controlled frame, its world pose and the twist last commanded to it (world axes, linear then
    angular): ``{"pos": [x, y, z], "quat": [w, x, y, z], "twist": [6]}``, for viewers.
    """

    SCHEMA = "kbs.Status"
    robot: str
    seq: int
    t: float
    phase: str
    reason: str = ""
    perform: list[str] = field(default_factory=list)
    facts: dict[str, float | None] = field(default_factory=dict)
    outcome: dict[str, Any] = field(default_factory=dict)
    timing: dict[str, float] = field(default_factory=dict)
    frames: dict[str, dict[str, list[float]]] = field(default_factory=dict)

    PHASES = ("starting", "running", "safe_stop", "done", "failed")

    def validate(self) -> None:
        _clock(self.SCHEMA, self.t, seq=self.seq)
        if self.phase not in self.PHASES:
            raise ProtocolError("bad_field", f"kbs.Status.phase must be one of {self.PHASES}")


@dataclass
class InferRequest(Message):
    """Remote inference: ``facts`` (literals), pattern ``ask``s, semantics ``options``.

    ``options`` keys: ``ambiguity`` (blocking|propagating), ``team_defeat`` and
    ``well_founded`` (bool), ``engine`` (auto|python|native). ``explain`` adds the proof of each
    primitive to the reply.
    ``goals`` (predicate name prefixes, e.g. ``["P_", "Q_"]``): reason only about what the
    literals of those predicates depend on (the result then leaves the others out).
    """

    SCHEMA = "kbs.InferRequest"
    facts: list[str]
    ask: list[str] = field(default_factory=list)
    options: dict[str, Any] = field(default_factory=dict)
    explain: bool = False
    goals: list[str] = field(default_factory=list)

    def validate(self) -> None:
        if len(self.facts) > _MAX_FACTS:
            raise ProtocolError("too_large", f"kbs.InferRequest: more than {_MAX_FACTS} facts")
        if len(self.goals) > _MAX_GOALS:
            raise ProtocolError("too_large", f"kbs.InferRequest: more than {_MAX_GOALS} goals")
        for g in self.goals:
            if not _GOAL.fullmatch(g):
                raise ProtocolError(
                    "bad_field", f"kbs.InferRequest: goal {g!r} is not a predicate name prefix"
                )


@dataclass
class ExplainRequest(Message):
    """Explain one literal of a theory on the given facts."""

    SCHEMA = "kbs.ExplainRequest"
    literal: str
    facts: list[str] = field(default_factory=list)
    options: dict[str, Any] = field(default_factory=dict)


@dataclass
class InferReply(Message):
    """Answer to an inference: ``result`` is exactly the object ``kbs reason --json`` prints."""

    SCHEMA = "kbs.InferReply"
    theory: str
    version: str
    result: dict[str, Any]
    explanations: dict[str, Any] | None = None


@dataclass
class ErrorReply(Message):
    """Any request that could not be served: a machine-readable ``code`` and a message.

    Codes: not_msgpack, bad_version, bad_schema, bad_message, missing_field, bad_field,
    too_large, bad_name, unknown_theory, bad_literal, theory_error, swap_disabled, busy, internal.
    ``diagnostics`` carries ``file:line:col: message`` lines for theory errors.
    """

    SCHEMA = "kbs.Error"
    code: str
    message: str
    diagnostics: list[str] = field(default_factory=list)


@dataclass
class TheoryInfo(Message):
    """What the reasoner serves under one name: version (content hash), status, last error."""

    SCHEMA = "kbs.TheoryInfo"
    name: str
    version: str | None
    status: str
    error: str | None
    rules: int
    loaded_at: float | None = None
    files: list[str] = field(default_factory=list)
    source: str | None = None


@dataclass
class TheoryList(Message):
    """Answer of ``kbs/reasoner/theories``."""

    SCHEMA = "kbs.TheoryList"
    theories: list[dict[str, Any]]


@dataclass
class SwapRequest(Message):
    """New source text for a theory (also the payload of a put on the theory key)."""

    SCHEMA = "kbs.SwapRequest"
    source: str

    MAX_SOURCE = 2 * 1024 * 1024

    def validate(self) -> None:
        if len(self.source) > self.MAX_SOURCE:
            raise ProtocolError("too_large", "kbs.SwapRequest: source above 2 MiB")


@dataclass
class SwapReply(Message):
    """Outcome of a swap: ``ok`` with the new version, or the theory's diagnostics."""

    SCHEMA = "kbs.SwapReply"
    name: str
    ok: bool
    version: str | None
    diagnostics: list[str] = field(default_factory=list)


@dataclass
class TheoryEvent(Message):
    """A change in the theory library: loaded, swapped, rejected or unloaded."""

    SCHEMA = "kbs.TheoryEvent"
    name: str
    kind: str
    version: str | None
    previous: str | None = None
    diagnostics: list[str] = field(default_factory=list)
    wall_time: float = 0.0

    KINDS = ("loaded", "swapped", "rejected", "unloaded")

    def validate(self) -> None:
        if self.kind not in self.KINDS:
            raise ProtocolError("bad_field", f"kbs.TheoryEvent.kind must be one of {self.KINDS}")


@dataclass
class SimStatus(Message):
    """The sim's own status: whether its command watchdog holds the robot still.

    Realtime only: with no fresh command for ``command_timeout`` wall seconds (a dead or stalled
    controller) the sim sets a zero joint velocity and publishes ``watchdog: true`` with
    ``reason``; the next command moves the robot again and clears it. Published at start and on
    every change; ``command_age`` is the wall time since the last command (s).
    """

    SCHEMA = "kbs.SimStatus"
    robot: str
    seq: int
    t: float
    watchdog: bool = False
    reason: str = ""
    command_timeout: float = 0.0
    command_age: float = 0.0

    def validate(self) -> None:
        _clock(self.SCHEMA, self.t, seq=self.seq)
        for name in ("command_timeout", "command_age"):
            value = float(getattr(self, name))
            if not 0.0 <= value <= MAX_TIME:
                raise ProtocolError("bad_field", f"{self.SCHEMA}.{name}: must be in [0, 1e9] s")
