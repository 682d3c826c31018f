"""The theories' own tests: every situation of theories/tests/*.toml, plus checks on the files.

Each situation (facts in, expected primitives and queries out) is one pytest case, so a failing
snapshot is named in the report with the diff ``kbs test-theory`` prints. The file checks keep
the theories loadable by the control loop: no parser warnings, only primitives the controller
knows, a situation file for every theory, and facts documented in docs/theories.md.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

import reasoner
from controller.config import CONFIG_DIR, load_task
from kbs.theory_tests import (
    SituationFileError,
    TheoryCache,
    load_suite,
    run_situation,
)

REPO = Path(__file__).resolve().parents[2]
HERE = REPO / "theories"  # the theory files and their situation files
SUITES = sorted((HERE / "tests").glob("*.toml"))
THEORIES = sorted(HERE.glob("*.dfl"))

#: Primitive names the controller maps to motion: every [frames.primitives] key of every task
#: config (controller/configs/*.toml), so a theory's new primitive needs its table entry first.
KNOWN_PRIMITIVES = frozenset().union(
    *(load_task(p).primitive_names for p in sorted(CONFIG_DIR.glob("*.toml")))
)

_CACHE = TheoryCache()


def _cases():
    for path in SUITES:
        suite = load_suite(path)
        for situation in suite.situations:
            yield pytest.param(suite, situation, id=f"{path.stem}::{situation.name}")


@pytest.mark.parametrize(("suite", "situation"), list(_cases()))
def test_situation(suite, situation):
    """The theory concludes exactly the expected primitives and the expected queries."""
    result = run_situation(suite, situation, _CACHE)
    assert result.passed, f"{result.test_id}\n{situation.doc}\n{result.diff()}"


@pytest.mark.parametrize("theory", THEORIES, ids=lambda p: p.name)
def test_theory_loads_without_warnings(theory):
    """strict=True turns parser warnings (duplicate labels, unbound head variables) into errors."""
    loaded = reasoner.load_theory([str(theory)], strict=True)
    assert loaded.rule_count > 0


@pytest.mark.parametrize("theory", THEORIES, ids=lambda p: p.name)
def test_primitives_are_known_to_the_controller(theory):
    """Every P_ head names a primitive some task config maps to a twist axis."""
    from reasoner.syntax import parse_sources

    parsed = parse_sources([(str(theory), None, None)])
    assert not parsed.errors, parsed.errors
    heads = [r.head for r in parsed.templates] + [
        reasoner.parse_literal(g[2]) for g in parsed.ground
    ]
    used = {h.pred[2:] for h in heads if h.pred.startswith("P_") and not h.neg}
    assert used, f"{theory.name} concludes no primitive"
    assert used <= KNOWN_PRIMITIVES, sorted(used - KNOWN_PRIMITIVES)


@pytest.mark.parametrize("theory", THEORIES, ids=lambda p: p.name)
def test_every_theory_has_situations(theory):
    """A theory without situation tests is untested; each needs a suite naming it."""
    named = {t for path in SUITES for t in load_suite(path).theory}
    assert theory.resolve() in named


def test_facts_used_in_situations_are_documented():
    """Every fact predicate the situations send is described in docs/theories.md."""
    doc = (REPO / "docs" / "theories.md").read_text(encoding="utf-8")
    documented = set(re.findall(r"`-?([A-Za-z_]\w*)\(", doc))
    used: set[str] = set()
    for path in SUITES:
        suite = load_suite(path)
        if suite.theory[0].parent != HERE:  # teaching examples under tests/ are not theories
            continue
        for situation in suite.situations:
            used |= {reasoner.parse_literal(f).pred for f in situation.facts}
    assert used <= documented, sorted(used - documented)


# ---------------------------------------------------------------------------------------------
# The runner itself: a wrong expectation must fail, and say how.


def _write(tmp_path: Path, text: str) -> Path:
    (tmp_path / "t.dfl").write_text("r1: a(?x) => P_moveUp(?x)\nr2: a(?x) => Q_b(?x)\n")
    path = tmp_path / "t.toml"
    path.write_text(text)
    return path


def test_wrong_expectation_fails_with_a_diff(tmp_path):
    path = _write(
        tmp_path,
        'theory = "t.dfl"\n[[situation]]\nname = "s"\nfacts = ["a(k)"]\n'
        'perform = ["moveDown(k)"]\nquery = ["b(k)", "c(k)"]\n',
    )
    result = run_situation(load_suite(path), load_suite(path).situations[0], TheoryCache())
    assert not result.passed
    assert result.perform_missing == {"moveDown(k)"}
    assert result.perform_extra == {"moveUp(k)"}
    assert result.query_missing == {"c(k)"}
    text = result.diff()
    assert "- missing moveDown(k)" in text and "+ extra   moveUp(k)" in text


def test_exact_queries_and_like(tmp_path):
    path = _write(
        tmp_path,
        'theory = "t.dfl"\n'
        '[[situation]]\nname = "base"\nfacts = ["a(k)", "-z(k)"]\nperform = ["moveUp(k)"]\n'
        '[[situation]]\nname = "more"\nlike = "base"\nfacts = ["a(m)", "z(k)"]\n'
        'perform = ["moveUp(k)", "moveUp(m)"]\nquery = ["b(k)"]\nquery_match = "exact"\n',
    )
    suite = load_suite(path)
    assert set(suite.situations[1].facts) == {"a(k)", "a(m)", "z(k)"}  # z(k) replaced -z(k)
    result = run_situation(suite, suite.situations[1], TheoryCache())
    assert not result.passed and result.query_extra == {"b(m)"}


@pytest.mark.parametrize(
    ("body", "message"),
    [
        ('[[situation]]\nname = "s"\nperform = []\n', "'theory'"),
        ('theory = "t.dfl"\n[[situation]]\nname = "s"\n', "'perform' is required"),
        ('theory = "t.dfl"\n[[situation]]\nname = "s"\nperform = ["p("]\n', "bad literal"),
        ('theory = "t.dfl"\n[[situation]]\nname = "s"\nperform = []\nfact = []\n', "unknown keys"),
        (
            'theory = "t.dfl"\n[[situation]]\nname = "s"\nperform = []\n'
            'facts = ["a(k)", "-a(k)"]\n',
            "negation",
        ),
        ('theory = "t.dfl"\n[[situation]]\nname = "s"\nlike = "x"\nperform = []\n', "'like'"),
    ],
)
def test_malformed_situation_files_are_refused(tmp_path, body, message):
    with pytest.raises(SituationFileError, match=message):
        load_suite(_write(tmp_path, body))


def test_cli_exit_codes(tmp_path, capsys):
    from kbs.cli import main

    good = _write(
        tmp_path,
        'theory = "t.dfl"\n[[situation]]\nname = "ok"\nfacts = ["a(k)"]\nperform = ["moveUp(k)"]\n',
    )
    assert main(["test-theory", str(good)]) == 0
    assert "1 passed, 0 failed" in capsys.readouterr().out
    bad = tmp_path / "bad.toml"
    bad.write_text(
        'theory = "t.dfl"\n[[situation]]\nname = "no"\nfacts = []\nperform = ["moveUp(k)"]\n'
    )
    assert main(["test-theory", str(bad)]) == 1
    out = capsys.readouterr().out
    assert "FAIL  no" in out and "- missing moveUp(k)" in out
    assert main(["test-theory", str(tmp_path / "missing.toml")]) == 2


def test_cli_finds_the_situations_of_a_theory(tmp_path, capsys):
    """Given a .dfl, kbs test-theory runs every tests/*.toml beside it that names it."""
    from kbs.cli import main

    (tmp_path / "tests").mkdir()
    (tmp_path / "t.dfl").write_text("r1: a(?x) => P_moveUp(?x)\n")
    (tmp_path / "other.dfl").write_text("r1: a(?x) => P_moveDown(?x)\n")
    (tmp_path / "tests" / "t.toml").write_text(
        'theory = "../t.dfl"\n[[situation]]\nname = "up"\nfacts = ["a(k)"]\n'
        'perform = ["moveUp(k)"]\n'
    )
    (tmp_path / "tests" / "other.toml").write_text(
        'theory = "../other.dfl"\n[[situation]]\nname = "down"\nfacts = ["a(k)"]\n'
        'perform = ["moveUp(k)"]\n'  # wrong on purpose: must not be run for t.dfl
    )
    assert main(["test-theory", str(tmp_path / "t.dfl")]) == 0
    out = capsys.readouterr().out
    assert "PASS  up" in out and "down" not in out
    assert main(["test-theory", str(tmp_path / "other.dfl")]) == 1
