"""The compiled inference (``kbs_native``, built from ``native/`` where Rust is present) behind
the same ``infer`` as ``engine.py``, and the choice between the two (``Options.engine``).

The Rust core is a line-for-line port of ``engine.infer``: the same tags and the same proof
order, so explanations read its conclusions unchanged; the pure-Python engine stays the
reference (``tests/reasoner/test_native.py`` compares them on random theories in every variant).
The indexes explanations read (rules by head, superiority by rule) are rebuilt in Python only
when an explanation asks for them.
"""

from __future__ import annotations

import functools
import warnings
from types import ModuleType

from . import engine
from .engine import Conclusions, Options
from .grounding import Grounder
from .syntax import DEFEATER, STRICT, Literal

#: The engine names ``Options.engine`` takes: ``auto`` is the native one where it is built.
ENGINES = ("auto", "python", "native")
#: The core this Python side calls (native/Cargo.toml's version): an older build is not used.
CORE_VERSION = "0.5.0"


@functools.cache
def module() -> ModuleType | None:
    """The compiled core, or None where it is not built (``scripts/setup.sh`` says so) or is
    a build of another version (a warning: rerun scripts/setup.sh)."""
    try:
        import kbs_native
    except ImportError:
        return None
    if getattr(kbs_native, "__version__", None) != CORE_VERSION:
        warnings.warn(
            f"kbs_native {getattr(kbs_native, '__version__', '?')} is installed, this reasoner "
            f"calls {CORE_VERSION}: the pure-Python engine runs (rerun scripts/setup.sh)",
            RuntimeWarning,
            stacklevel=2,
        )
        return None
    return kbs_native


def fact_intake() -> object | None:
    """A new ``kbs_native.FactIntake`` (the change finder alone: its fast grammar is tested
    against ``parse_literal`` with it), or None without the core."""
    core = module()
    return core.FactIntake() if core is not None else None


def fact_store(pids: dict, parse: object) -> object | None:
    """A new ``kbs_native.FactStore`` (``reasoner/factstore.py``'s compiled tables) numbering
    predicates by ``pids`` and reading what its grammar does not with ``parse``; None without
    the core."""
    core = module()
    return core.FactStore(pids, parse) if core is not None else None


def compiled_grounder(
    g: Grounder,
    statics: dict[str, int],
    kinds: list[int],
    origin: list[int] | None = None,
    loaders: dict[int, list[tuple[int, tuple[int, ...]]]] | None = None,
    g_heads: list[int] | None = None,
    t_sup: list[tuple[int, int]] | None = None,
    g_kinds: list[int] | None = None,
    g_bodies: list[tuple[int, ...]] | None = None,
    g_sup: list[tuple[int, int]] | None = None,
) -> object | None:
    """A ``kbs_native.Grounder`` running ``g``'s plans (the same join orders), or None without
    the core or for a program beyond it (a literal of more than 16 arguments).

    ``statics``: the theory's literal table (text -> id); ``kinds[ti]``/``origin[ti]``: the
    kind and the theory template template ``ti``'s instances report (``origin`` -1: none, a
    magic rule; without, each template reports itself); ``loaders``: the magic predicates'
    (``DemandGrounder.loaders``); ``g_heads``/``t_sup``: the theory's ground rules' head ids
    and its superiority pairs naming a template (``Theory.t_sup``), for the pairs between a
    cycle's instances; ``g_kinds``/``g_bodies``/``g_sup``: the rest of its ground rules and
    their superiority, for the inference run with the grounding (:func:`variant`).
    """
    core = module()
    if core is None:
        return None
    pids = g.pids
    templates = []
    for ti, t in enumerate(g.templates):
        var_slot: dict[str, int] = {}
        for lit in t.body:
            for a in lit.args:
                if a.startswith("?") and a not in var_slot:
                    var_slot[a] = len(var_slot)

        def terms(lit: Literal, var_slot: dict[str, int] = var_slot) -> list:
            return [var_slot[a] if a.startswith("?") else a for a in lit.args]

        rec = g.build_as[ti] if g.build_as and g.build_as[ti] is not None else t
        orders = [Grounder.join_order(t.body, i) for i in range(len(t.body))]
        templates.append(
            (
                (pids[t.head.signature], terms(t.head)),
                [(pids[b.signature], terms(b)) for b in t.body],
                len(var_slot),
                (_signed(rec.head), terms(rec.head)),
                [(_signed(b), terms(b)) for b in rec.body],
                orders,
            )
        )
    names = [""] * len(g.specs)
    for (name, _), p in pids.items():
        names[p] = name
    flat = [(m, f, list(pos)) for m, lo in (loaders or {}).items() for f, pos in lo]
    try:
        return core.Grounder(
            len(g.specs),
            templates,
            g.static_atoms,
            flat,
            origin if origin is not None else list(range(len(templates))),
            kinds,
            names,
            statics,
            list(g_heads or ()),
            list(t_sup or ()),
            list(g_kinds or ()),
            list(g_bodies or ()),
            list(g_sup or ()),
        )
    except ValueError:
        return None


def variant(options: Options) -> tuple[bool, bool, bool, int, int]:
    """The engine's variant as ``kbs_native`` takes it (``Grounder.reason``'s ``variant``)."""
    return (
        options.ambiguity == "propagating",
        options.team_defeat,
        options.well_founded,
        STRICT,
        DEFEATER,
    )


def _signed(lit: Literal) -> str:
    return ("-" if lit.neg else "") + lit.pred


def available() -> bool:
    """Whether the native engine can run here."""
    return module() is not None


def chosen(options: Options) -> str:
    """The engine that runs for these options: ``native`` or ``python``."""
    if options.engine == "python" or (options.engine == "auto" and not available()):
        return "python"
    return "native"


class NativeConclusions(Conclusions):
    """Conclusions of the compiled core; the indexes explanations use are built when asked."""

    __slots__ = ("_rules_for", "_sup_over", "_sup_under", "_pairs")

    @property
    def rules_for(self) -> list:  # type: ignore[override]
        if self._rules_for is None:
            out: list = [None] * len(self.D)
            for r, h in enumerate(self.heads):
                x = out[h]
                if x is None:
                    out[h] = [r]
                else:
                    x.append(r)
            self._rules_for = out
        return self._rules_for

    @property
    def sup_over(self) -> list:  # type: ignore[override]
        if self._sup_over is None:
            self._build_sup()
        return self._sup_over

    @property
    def sup_under(self) -> list:  # type: ignore[override]
        if self._sup_under is None:
            self._build_sup()
        return self._sup_under

    def _build_sup(self) -> None:
        """``sup_over``/``sup_under`` as engine.py builds them."""
        self._sup_over, self._sup_under = engine.superiority_index(self.heads, self._pairs)


def infer(
    n_lits: int,
    heads: list[int],
    kinds: list[int],
    bodies: list[tuple[int, ...]],
    sup_pairs: list[tuple[int, int]],
    options: Options,
) -> Conclusions:
    """``engine.infer`` by the engine ``options.engine`` chooses; ``.engine`` says which ran."""
    which = chosen(options)
    if which == "python":
        out = engine.infer(n_lits, heads, kinds, bodies, sup_pairs, options)
        out.engine = "python"
        return out
    core = module()
    if core is None:
        raise RuntimeError(
            "the native engine is not built here (scripts/setup.sh builds it where cargo is "
            "present); use engine 'python' or 'auto'"
        )
    got = core.infer(n_lits, heads, kinds, bodies, sup_pairs, *variant(options))
    return conclusions(got, heads, kinds, bodies, sup_pairs, options)


def conclusions(
    got: tuple,
    heads: list[int],
    kinds: list[int],
    bodies: list[tuple[int, ...]],
    sup_pairs: list[tuple[int, int]],
    options: Options,
) -> NativeConclusions:
    """The conclusions of the compiled engine's answer ``(D, d, S, unfounded, stamp, dstamp,
    rounds)`` on these rules (``kbs_native.infer``'s, or ``Grounder.reason``'s with a variant)."""
    D, d, S, unfounded, stamp, dstamp, rounds = got
    AP = options.ambiguity == "propagating"
    out = NativeConclusions()
    out.D, out.d, out.S = D, d, S
    out.stamp, out.dstamp, out.unfounded = stamp, dstamp, unfounded
    out.heads, out.kinds, out.bodies = heads, kinds, bodies
    out._rules_for = out._sup_over = out._sup_under = None
    out._pairs = sup_pairs
    out.propagating, out.team_defeat = AP, options.team_defeat
    out.well_founded = options.well_founded
    out.rounds = rounds
    out.engine = "native"
    return out
