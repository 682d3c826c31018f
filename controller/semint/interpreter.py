"""SEMINT: from a scene and last cycle's queries to this cycle's facts (``Y = SEMINT(X, Q)``).

Query-driven: a fact family runs when the task always needs it or the theory queried one of its
predicates last cycle; nobody's facts are computed for nothing. Static facts (roles, container
types) are sent every cycle unless a computed fact about the same atom replaces them.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field

from controller.semint.config import SemintConfig
from controller.semint.context import Context, Memory
from controller.semint.facts import Fact, predicate_of
from controller.semint.families import FAMILIES, PREDICATES, families_for
from controller.semint.scene import Scene


@dataclass
class Interpretation:
    """One cycle's output: the facts, the literals to send with their numbers, what ran."""

    facts: list[Fact]
    literals: dict[str, float | None]
    families: list[str]
    unknown_queries: list[str] = field(default_factory=list)


class Interpreter:
    """Stateful SEMINT for one task run (it remembers counts to measure flows)."""

    def __init__(
        self,
        config: SemintConfig | None = None,
        always: Iterable[str] = (),
        static: Iterable[str] = (),
    ) -> None:
        self.config = config or SemintConfig()
        self.always = frozenset(always)
        unknown = self.always - PREDICATES
        if unknown:
            known = sorted(PREDICATES)
            raise ValueError(f"SEMINT cannot compute {sorted(unknown)}; known: {known}")
        self.static = list(static)
        self.memory = Memory()
        #: (always, queries) -> the plan of a cycle; the theory asks the same few queries cycle
        #: after cycle, so parsing them and choosing the families is done once per combination.
        self._plans: dict[tuple[frozenset[str], tuple[str, ...]], _Plan] = {}

    def _plan(self, queries: tuple[str, ...]) -> _Plan:
        """The wanted predicates, the families to run and the unknown queries for ``queries``."""
        key = (self.always, queries)
        plan = self._plans.get(key)
        if plan is None:
            if len(self._plans) >= _MAX_PLANS:  # a bound, should queries never repeat
                self._plans.clear()
            queried = {predicate_of(q) for q in queries}
            wanted = self.always | (queried & PREDICATES)
            unknown = sorted(queried - PREDICATES)
            names = families_for(wanted)
            whole = [FAMILIES[name][0] <= wanted for name in names]
            plan = self._plans[key] = _Plan(wanted, names, whole, unknown)
        return plan

    def step(self, scene: Scene, queries: Iterable[str] = ()) -> Interpretation:
        """Facts for ``scene``, given the ``Q_`` conclusions of the previous cycle."""
        plan = self._plan(tuple(queries))
        wanted = plan.wanted
        ctx = Context(scene, self.config, self.memory)
        facts: list[Fact] = []
        for name, whole in zip(plan.names, plan.whole, strict=True):
            family = FAMILIES[name][1]  # looked up each cycle: the registry may be wrapped
            if whole:  # every predicate of the family is wanted: nothing to filter
                facts.extend(family(ctx))
            else:
                facts.extend([f for f in family(ctx) if f.predicate in wanted])
        if len(scene.points):
            ctx.remember()
        literals: dict[str, float | None] = {}
        if self.static:
            computed = {f.atom for f in facts}
            for lit in self.static:
                if lit.lstrip("-") not in computed:
                    literals[lit] = None
        for f in facts:
            literal = f.literal
            if literal is not None:
                literals[literal] = None if f.value is None else float(f.value)
        return Interpretation(facts, literals, plan.names, list(plan.unknown))


#: Plans kept per interpreter before the memo starts afresh.
_MAX_PLANS = 256


@dataclass(frozen=True)
class _Plan:
    """What one combination of queries asks of a cycle (see :meth:`Interpreter._plan`)."""

    wanted: frozenset[str]
    names: list[str]
    #: Per family: whether all its predicates are wanted (its facts need no filtering).
    whole: list[bool]
    unknown: list[str]
