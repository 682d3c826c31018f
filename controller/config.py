"""Per-task controller configuration, read from ``controller/configs/<task>.toml``.

A task says which frames are controlled (the grasped object's centre for eq. (1), a free gripper
for eq. (3)), which primitive drives which axis token, the gains, the joint weights of the QP,
and which facts SEMINT always computes. A new theory with new primitives needs only a new table.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from controller.semint import SemintConfig
from controller.twist import TOKENS, Gains, parse_axis

CONFIG_DIR = Path(__file__).resolve().parent / "configs"


@dataclass(frozen=True)
class FrameConfig:
    """One controlled task frame and its primitive table.

    ``equation`` is ``eq1`` (translation, tilt, rotation) or ``eq3`` (push along ``push_axis``
    of the source object, signed towards the destination). ``arms`` hold it: with ``object``
    set, the frame is that object's centre, reached through each arm's grasp (two arms: two
    task rows sets, same twist). ``follow`` adds the named frame's motion at this frame's point
    (the scraping hand moves with the board and pushes along it).
    """

    name: str
    equation: str
    arms: tuple[str, ...]
    primitives: dict[str, str]
    object: str | None = None
    rotation_axis: str = "object_z"
    #: the axis a negative tilt turns about: ``"n_t"`` (the paper's fixed tilt axis) or
    #: ``"n_t_then_upright"`` (n_t while it still brings the frame up, then straight up;
    #: controller/twist.py)
    tilt_back_axis: str = "n_t"
    push_axis: str = "x"
    follow: str | None = None
    linear_weight: float = 1.0e4
    angular_weight: float = 1.0e4


#: What a frame's ``tilt_back_axis`` may say (see :class:`FrameConfig`).
TILT_BACK_AXES = ("n_t", "n_t_then_upright")


#: What ``[safety].old_decision`` may say (see :class:`Safety`).
OLD_DECISION = ("step", "posture", "hold")


@dataclass(frozen=True)
class Safety:
    """What the controller does while it must not follow the reasoner (``[safety]``).

    ``posture``: primitives (``{source}``/``{destination}`` filled in) driven while the reasoner
    is lost or stale, or its decision too old, until the source is within ``upright_deg`` of
    upright; then, and with no posture, the robot holds still. Pour and drain turn the source back
    upright at gamma so nothing more pours; scrape has none (it stops pushing).
    ``max_decision_age_s``: realtime, the oldest decision acted on (``None``: a few reasoner
    periods, ``controller.loop.DECISION_AGE_PERIODS``).
    """

    posture: tuple[str, ...] = ()
    upright_deg: float = 3.0
    max_decision_age_s: float | None = None
    #: realtime, on a decision too old or none for 3 periods while the reasoner's token is
    #: there: ``step`` (a slow reasoner paces the task: each decision moves the robot a bounded
    #: step, then it holds still until the next; see ``controller.loop``), ``posture`` (as for
    #: a lost reasoner) or ``hold`` (stand still until a fresh decision)
    old_decision: str = "step"
    #: ``step``: the most a task frame may have turned (rad) or moved (m) since the facts of an
    #: old decision while it is followed. In distance, not time: a slow primitive (tilting at
    #: beta, 0.03 rad/s) may go on for seconds on facts that old, a fast one (gamma, 1 rad/s,
    #: back towards upright) only for a few control periods, so it cannot turn past upright.
    step_rad: float = 0.2
    step_m: float = 0.01


@dataclass(frozen=True)
class Avoidance:
    """``[collision]``: collision avoidance in the QP (``controller/collision.py``,
    ``controller/limits/collision.py``)."""

    enabled: bool = True
    #: d_s: the distance the QP keeps (m)
    safety: float = 0.03
    #: d_i: pairs nearer than this get a velocity damper (m)
    influence: float = 0.10
    #: xi: the approach speed allowed at d_i, falling to 0 at d_s (m/s)
    speed: float = 0.05
    #: slack weight of each damper row (the tasks' are 1e4: the task yields)
    slack_weight: float = 1.0e8
    #: the closest pairs kept per tick
    max_pairs: int = 16
    #: clearance (``controller/tasks/clearance.py``): a held object pressed sideways against a
    #: scene shape whose top is at most ``lift_max`` above it rises at ``lift_speed`` (0: never)
    lift_speed: float = 0.02
    lift_max: float = 0.10
    lift_weight: float = 1.0e5
    #: which groups are checked against which (``controller.collision.GROUPS``), optionally
    #: with the pair's own safety and influence distances: ``(a, b, d_s, d_i)``
    pairs: tuple[tuple[Any, ...], ...] = (
        ("right_arm", "statics"),
        ("right_arm", "containers"),
        ("left_arm", "statics"),
        ("left_arm", "containers"),
        ("right_arm", "left_arm"),
        ("body", "statics"),
        ("held", "statics"),
    )
    #: body pairs never checked, as glob patterns of link names (``fnmatch``): two hands holding
    #: one rigid object keep their relative pose by the grasp, not by a damper (drain.toml)
    exclude: tuple[tuple[str, str], ...] = ()


def _avoidance(raw: dict[str, Any], name: str) -> Avoidance:
    """Validate ``[collision]``."""
    from controller.collision import GROUPS, ROBOT_GROUPS

    known = {f for f in Avoidance.__dataclass_fields__}
    unknown = set(raw) - known
    if unknown:
        raise ValueError(f"task {name!r}, [collision]: unknown keys {sorted(unknown)}")
    kw: dict[str, Any] = {}
    for key in (
        "safety",
        "influence",
        "speed",
        "slack_weight",
        "lift_speed",
        "lift_max",
        "lift_weight",
    ):
        if key in raw:
            kw[key] = float(raw[key])
            if not kw[key] >= 0:
                raise ValueError(f"task {name!r}, [collision].{key} must not be negative")
    if "enabled" in raw:
        kw["enabled"] = bool(raw["enabled"])
    if "max_pairs" in raw:
        kw["max_pairs"] = int(raw["max_pairs"])
    if "pairs" in raw:
        pairs = tuple(tuple(p) for p in raw["pairs"])
        for p in pairs:
            groups = set(p[:2])
            if len(p) not in (2, 4) or not groups <= set(GROUPS) or not groups & set(ROBOT_GROUPS):
                raise ValueError(
                    f"task {name!r}, [collision].pairs: {list(p)} is not two of {GROUPS} "
                    "with a robot group (and optionally its own safety and influence distances)"
                )
        kw["pairs"] = pairs
    if "exclude" in raw:
        exclude = tuple(tuple(p) for p in raw["exclude"])
        for p in exclude:
            if len(p) != 2 or not all(isinstance(x, str) and x for x in p):
                raise ValueError(
                    f"task {name!r}, [collision].exclude: {list(p)} is not two link name patterns"
                )
        kw["exclude"] = exclude
    a = Avoidance(**kw)
    for p in a.pairs:
        if len(p) == 4 and not 0.0 <= float(p[2]) < float(p[3]) <= a.influence:
            raise ValueError(
                f"task {name!r}, [collision].pairs: {list(p)} needs 0 <= safety < influence <= "
                f"[collision].influence ({a.influence})"
            )
    if not 0.0 <= a.safety < a.influence:
        raise ValueError(f"task {name!r}, [collision]: need 0 <= safety < influence")
    return a


def _safety(raw: dict[str, Any], name: str) -> Safety:
    """Validate ``[safety]``."""
    posture = raw.get("posture", [])
    if not isinstance(posture, list) or not all(isinstance(p, str) for p in posture):
        raise ValueError(f"task {name!r}, [safety].posture: a list of primitives")
    age = raw.get("max_decision_age_s")
    if age is not None and not float(age) > 0:
        raise ValueError(f"task {name!r}, [safety].max_decision_age_s must be positive")
    upright = float(raw.get("upright_deg", 3.0))
    if not 0 < upright < 90:
        raise ValueError(f"task {name!r}, [safety].upright_deg must be in (0, 90)")
    old = str(raw.get("old_decision", "step"))
    if old not in OLD_DECISION:
        raise ValueError(f"task {name!r}, [safety].old_decision must be one of {OLD_DECISION}")
    steps = {}
    for key in ("step_rad", "step_m"):
        if key in raw:
            steps[key] = float(raw[key])
            if not steps[key] > 0:
                raise ValueError(f"task {name!r}, [safety].{key} must be positive")
    return Safety(tuple(posture), upright, None if age is None else float(age), old, **steps)


@dataclass(frozen=True)
class TaskConfig:
    """Everything the controller needs for one task besides the robot and the scene."""

    name: str
    theory: str
    gains: Gains
    frames: tuple[FrameConfig, ...]
    joint_weights: dict[str, float] = field(default_factory=dict)
    acceleration: float = 4.0
    position_gain: float = 0.5
    semint: SemintConfig = field(default_factory=SemintConfig)
    always: tuple[str, ...] = ()
    static: tuple[str, ...] = ()
    #: Extra always-computed facts for particular theories (``[semint.theories.<name>]``).
    always_by_theory: dict[str, tuple[str, ...]] = field(default_factory=dict)
    #: Thresholds of particular theories (the other keys of ``[semint.theories.<name>]``), on
    #: top of the task's: a precision theory may stop at its own ``few_left_below``.
    semint_by_theory: dict[str, SemintConfig] = field(default_factory=dict)
    safety: Safety = field(default_factory=Safety)
    collision: Avoidance = field(default_factory=Avoidance)

    def always_for(self, theory: str) -> tuple[str, ...]:
        """The facts SEMINT computes every cycle when ``theory`` decides."""
        return self.always + self.always_by_theory.get(theory, ())

    def semint_for(self, theory: str) -> SemintConfig:
        """The SEMINT thresholds when ``theory`` decides: the task's, with the theory's own."""
        return self.semint_by_theory.get(theory, self.semint)

    @property
    def primitive_names(self) -> frozenset[str]:
        """Every primitive some frame of this task knows."""
        return frozenset(p for f in self.frames for p in f.primitives)

    def weight_of(self, joint: str) -> float:
        """QP weight of a joint: the longest matching prefix in ``joint_weights``, else 1."""
        best, weight = -1, 1.0
        for prefix, w in self.joint_weights.items():
            if joint.startswith(prefix) and len(prefix) > best:
                best, weight = len(prefix), float(w)
        return weight


def _is_axis(entry: str) -> bool:
    """Whether a primitive-table entry is a token, optionally scaled (``"t-*0.2"``)."""
    try:
        parse_axis(entry)
    except ValueError:
        return False
    return True


def _frame(raw: dict[str, Any]) -> FrameConfig:
    """Validate one ``[[frames]]`` table."""
    prims = {str(k): str(v) for k, v in raw.get("primitives", {}).items()}
    bad = {k: v for k, v in prims.items() if not _is_axis(v)}
    if bad:
        tokens = sorted(TOKENS)
        raise ValueError(
            f"frame {raw.get('name')!r}: unknown axis tokens {bad}; use {tokens} or TOKEN*SCALE"
        )
    eq = raw.get("equation", "eq1")
    if eq not in ("eq1", "eq3"):
        raise ValueError(f"frame {raw.get('name')!r}: equation must be eq1 or eq3, not {eq!r}")
    back = str(raw.get("tilt_back_axis", "n_t"))
    if back not in TILT_BACK_AXES:
        raise ValueError(
            f"frame {raw.get('name')!r}: tilt_back_axis must be one of "
            f"{TILT_BACK_AXES}, not {back!r}"
        )
    arms = tuple(raw.get("arms", ()))
    if not arms:
        raise ValueError(f"frame {raw.get('name')!r}: needs at least one arm")
    return FrameConfig(
        name=str(raw["name"]),
        equation=eq,
        arms=arms,
        primitives=prims,
        object=raw.get("object"),
        rotation_axis=raw.get("rotation_axis", "object_z"),
        tilt_back_axis=back,
        push_axis=raw.get("push_axis", "x"),
        follow=raw.get("follow"),
        linear_weight=float(raw.get("linear_weight", 1.0e4)),
        angular_weight=float(raw.get("angular_weight", 1.0e4)),
    )


def parse_task(raw: dict[str, Any], name: str = "task") -> TaskConfig:
    """A :class:`TaskConfig` from a parsed TOML document, with clear errors."""
    frames = tuple(_frame(f) for f in raw.get("frames", []))
    if not frames:
        raise ValueError(f"task {name!r}: no [[frames]]")
    names = [f.name for f in frames]
    for f in frames:
        if f.follow is not None and f.follow not in names:
            raise ValueError(f"frame {f.name!r} follows unknown frame {f.follow!r}")
    sem = raw.get("semint", {})
    thresholds = {k: v for k, v in sem.items() if k not in ("always", "static", "theories")}
    semint = SemintConfig().with_overrides(thresholds)
    per_theory = {str(t): dict(v) for t, v in sem.get("theories", {}).items()}
    by_theory = {t: tuple(v.pop("always", ())) for t, v in per_theory.items()}
    try:
        semint_by_theory = {t: semint.with_overrides(v) for t, v in per_theory.items() if v}
    except ValueError as exc:
        raise ValueError(f"task {name!r}, [semint.theories]: {exc}") from None
    return TaskConfig(
        name=str(raw.get("name", name)),
        theory=str(raw.get("theory", name)),
        gains=Gains(**raw.get("gains", {})),
        frames=frames,
        joint_weights=dict(raw.get("joint_weights", {})),
        acceleration=float(raw.get("qp", {}).get("acceleration", 4.0)),
        position_gain=float(raw.get("qp", {}).get("position_gain", 0.5)),
        semint=semint,
        always=tuple(sem.get("always", ())),
        static=tuple(sem.get("static", ())),
        always_by_theory=by_theory,
        semint_by_theory=semint_by_theory,
        safety=_safety(raw.get("safety", {}), name),
        collision=_avoidance(raw.get("collision", {}), name),
    )


def load_task(task: str | Path) -> TaskConfig:
    """Load ``controller/configs/<task>.toml`` (or a path to any TOML file)."""
    path = Path(task)
    if path.suffix != ".toml":
        path = CONFIG_DIR / f"{task}.toml"
    if not path.exists():
        known = sorted(p.stem for p in CONFIG_DIR.glob("*.toml"))
        raise FileNotFoundError(f"no task config {path} (known tasks: {known})")
    with path.open("rb") as fh:
        return parse_task(tomllib.load(fh), name=path.stem)
