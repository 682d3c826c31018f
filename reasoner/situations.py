"""Situation files (``theories/tests/NAME.toml``): reading them into facts and expectations.

The reading half of the situation tests (the format: ``kbs/theory_tests.py`` and
docs/theories.md, "Testing a theory"): here, in the reasoner, because the theory library times a
theory on its own situations when it loads it, and ``reasoner/`` imports nothing of ``kbs/``.
``kbs/theory_tests.py`` runs and reports them.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

#: Keys a situation table may have; anything else is a typo and is refused.
SITUATION_KEYS = frozenset(
    {
        "name",
        "doc",
        "like",
        "facts",
        "drop",
        "perform",
        "query",
        "query_match",
        "provable",
        "unprovable",
        "options",
    }
)
TOP_KEYS = frozenset({"theory", "description", "options", "defaults", "situation"})


class SituationFileError(ValueError):
    """A situation file that cannot be read or is malformed; the message names file and place."""


@dataclass(frozen=True)
class Situation:
    """One named situation: facts in, expected decision out (literals in canonical text)."""

    name: str
    facts: tuple[str, ...]
    perform: frozenset[str]
    query: frozenset[str]
    query_exact: bool
    provable: tuple[str, ...] = ()
    unprovable: tuple[str, ...] = ()
    options: dict[str, Any] = field(default_factory=dict)
    doc: str = ""


@dataclass(frozen=True)
class Suite:
    """The situations of one TOML file and the theory files they run against."""

    path: Path
    theory: tuple[Path, ...]
    situations: tuple[Situation, ...]
    description: str = ""


# ---------------------------------------------------------------------------------------------
# Reading


def canonical(text: str, where: str) -> str:
    """Canonical text of a literal (``p(a,b)``, ``-p(a)``), as the reasoner prints conclusions.

    Uses the reasoner's own literal parser, so a malformed literal is reported here with the
    situation it came from instead of failing silently as a string that never matches.
    """
    from reasoner.syntax import TheoryError, parse_literal

    if not isinstance(text, str):
        raise SituationFileError(f"{where}: a literal must be a string, not {text!r}")
    try:
        return str(parse_literal(text))
    except TheoryError as exc:
        raise SituationFileError(f"{where}: bad literal {text!r}: {exc}") from None


def _string_list(table: dict[str, Any], key: str, where: str) -> list[str]:
    value = table.get(key, [])
    if isinstance(value, str):
        value = [value]
    if not isinstance(value, list):
        raise SituationFileError(f"{where}: '{key}' must be a list of strings")
    return [canonical(v, f"{where}, {key}") for v in value]


def _complement(lit: str) -> str:
    return lit[1:] if lit.startswith("-") else "-" + lit


def load_suite(path: str | Path) -> Suite:
    """Read and check one situation file; SituationFileError says what is wrong and where."""
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise SituationFileError(f"{path}: cannot read: {exc.strerror or exc}") from None
    except tomllib.TOMLDecodeError as exc:
        raise SituationFileError(f"{path}: not valid TOML: {exc}") from None
    unknown = set(data) - TOP_KEYS
    if unknown:
        raise SituationFileError(f"{path}: unknown keys {sorted(unknown)}")
    theory = data.get("theory")
    if isinstance(theory, str):
        theory = [theory]
    if not theory or not all(isinstance(t, str) for t in theory):
        raise SituationFileError(f"{path}: 'theory' must name the theory file(s) to test")
    theory_paths = tuple((path.parent / t).resolve() for t in theory)
    base_options = data.get("options", {})
    if not isinstance(base_options, dict):
        raise SituationFileError(f"{path}: [options] must be a table")
    defaults = data.get("defaults", {})
    default_facts = _string_list(defaults, "facts", f"{path} [defaults]")

    raw = data.get("situation", [])
    if not isinstance(raw, list) or not raw:
        raise SituationFileError(f"{path}: no [[situation]] tables")
    by_name: dict[str, list[str]] = {}
    situations: list[Situation] = []
    for i, table in enumerate(raw, 1):
        name = table.get("name")
        where = f"{path} situation {i}" + (f" ({name!r})" if name else "")
        if not isinstance(name, str) or not name:
            raise SituationFileError(f"{where}: every situation needs a 'name'")
        if name in by_name:
            raise SituationFileError(f"{where}: duplicate situation name")
        bad = set(table) - SITUATION_KEYS
        if bad:
            raise SituationFileError(f"{where}: unknown keys {sorted(bad)}")
        own = _string_list(table, "facts", where)
        drop = _string_list(table, "drop", where)
        like = table.get("like")
        if like is not None:
            if like not in by_name:
                raise SituationFileError(f"{where}: 'like' names no earlier situation: {like!r}")
            facts = list(by_name[like])
            missing = [d for d in drop if d not in facts]
            if missing:
                raise SituationFileError(
                    f"{where}: 'drop' removes facts it does not have: {missing}"
                )
            facts = [f for f in facts if f not in drop]
            for lit in own:
                facts = [f for f in facts if f != _complement(lit) and f != lit]
                facts.append(lit)
        else:
            if drop:
                raise SituationFileError(f"{where}: 'drop' needs 'like'")
            facts = list(dict.fromkeys(default_facts + own))
        clash = sorted({f for f in facts if _complement(f) in facts and not f.startswith("-")})
        if clash:
            raise SituationFileError(f"{where}: both a fact and its negation: {clash}")
        by_name[name] = facts
        qm = table.get("query_match", "subset")
        if qm not in ("subset", "exact"):
            raise SituationFileError(f"{where}: query_match is 'subset' or 'exact', not {qm!r}")
        if "perform" not in table:
            raise SituationFileError(f"{where}: 'perform' is required (use [] for no motion)")
        options = dict(base_options)
        extra_options = table.get("options", {})
        if not isinstance(extra_options, dict):
            raise SituationFileError(f"{where}: 'options' must be a table")
        options.update(extra_options)
        situations.append(
            Situation(
                name=name,
                facts=tuple(facts),
                perform=frozenset(_string_list(table, "perform", where)),
                query=frozenset(_string_list(table, "query", where)),
                query_exact=qm == "exact",
                provable=tuple(_string_list(table, "provable", where)),
                unprovable=tuple(_string_list(table, "unprovable", where)),
                options=options,
                doc=str(table.get("doc", "")),
            )
        )
    return Suite(path, theory_paths, tuple(situations), str(data.get("description", "")))


def situation_facts(path: str | Path) -> list[tuple[str, tuple[str, ...]]]:
    """(name, facts) of every situation of one situation file; SituationFileError if malformed."""
    return [(s.name, s.facts) for s in load_suite(path).situations]
