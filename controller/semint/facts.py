"""A perceived fact: a predicate on scene objects, whether it holds, and the number behind it."""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass(frozen=True, init=False)
class Fact:
    """``pred(args)`` holds or not; ``value`` is the measurement that decided it (for the trace).

    When the fact does not hold it is sent as ``-pred(args)`` if ``negatable``, else not at all
    (the authors sent no negations for flow rates and relative placements).
    """

    predicate: str
    args: tuple[str, ...]
    holds: bool
    value: float | None = None
    negatable: bool = True
    #: ``pred(a,b)`` without sign (computed once: facts are built and read every cycle).
    atom: str = field(init=False, repr=False, compare=False)

    def __init__(
        self,
        predicate: str,
        args: tuple[str, ...],
        holds: bool,
        value: float | None = None,
        negatable: bool = True,
    ) -> None:
        # A frozen dataclass's own __init__ sets each field through object.__setattr__, a call
        # apiece; one update of the instance's dict sets the same attributes at half the cost
        # (SEMINT builds some 16 facts a cycle). Frozen all the same: assignment still raises.
        self.__dict__.update(
            predicate=predicate,
            args=args,
            holds=holds,
            value=value,
            negatable=negatable,
            atom=f"{predicate}({','.join(args)})",
        )

    @property
    def literal(self) -> str | None:
        """The literal to send (``atom`` or ``-atom``), or None when nothing is sent."""
        if self.holds:
            return self.atom
        return f"-{self.atom}" if self.negatable else None


def predicate_of(literal: str) -> str:
    """``"Q_poursTo(cup,bowl)"``, ``"-poursTo(cup,bowl)"`` or ``"poursTo"`` -> ``"poursTo"``."""
    name = literal.strip().lstrip("-~").split("(", 1)[0].strip()
    return name[2:] if name.startswith("Q_") else name
