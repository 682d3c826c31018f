"""Defeasible reasoner: theory language, grounding, every semantics variant, explanations.

Parse once, reason many times::

    from reasoner import load_theory, Options
    theory = load_theory(["theories/pour.dfl"])
    result = theory.reason(["near(cup,bowl)", "-isTilted(cup)"], options=Options())
    result.perform, result.query, result.tags("canPourTo(cup,bowl)")

Modules: ``syntax`` (lexer/parser, diagnostics, includes), ``loader`` (``load_theory``,
``parse_theory_text``), ``theory`` (the Theory: labels, superiority, the facts-independent
arrays), ``interning`` (literal ids), ``grounding`` (semi-naive instantiation of rule templates),
``demand`` (goal-directed grounding: a magic-sets rewrite for the
``P_``/``Q_`` goals), ``factstore`` (the facts of the last cycle, updated by what changed),
``engine`` (the proof conditions, one linear worklist), ``result`` (the Result and Answer API),
``explain`` (proof graphs), ``bench`` (the benchmark families).
"""

from .engine import Options
from .loader import load_theory, parse_theory_text
from .result import Answer, Result
from .syntax import Diagnostic, Literal, TheoryError, parse_literal
from .theory import Theory

__all__ = [
    "Answer",
    "Diagnostic",
    "Literal",
    "Options",
    "Result",
    "Theory",
    "TheoryError",
    "load_theory",
    "parse_literal",
    "parse_theory_text",
]
