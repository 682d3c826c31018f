"""The fact store keeps facts by predicate and index across cycles, applying only changes."""

from __future__ import annotations

from reasoner.factstore import FactStore


def _parse(f: str) -> tuple[str, tuple]:
    """A stand-in for Theory._fact: 'p(a,b)' -> ('p(a,b)', (pid, args)); 'x...' has no pid."""
    text = f.replace(" ", "")
    if text.startswith("x"):
        return text, (None, ())
    name, rest = text.split("(")
    return text, ({"p": 0, "-p": 1, "q": 2}[name], tuple(rest[:-1].split(",")))


def test_update_applies_the_difference_and_indexes_follow():
    s = FactStore(_parse)
    s.update(["p(a,b)", "p(a,c)", "q(b,c)", "xz"])
    assert list(s.lookup(0, (0,), ("a",))) == [("a", "b"), ("a", "c")]
    assert list(s.lookup(0, (), ())) == [("a", "b"), ("a", "c")]
    assert s.counts() == {0: 2, 2: 1} and list(s.loose) == ["xz"]
    s.update(["p(a,c)", "q(b,c)", "-p(a,b)"])
    assert list(s.lookup(0, (0,), ("a",))) == [("a", "c")]  # the index made earlier followed
    assert list(s.lookup(1, (1,), ("b",))) == [("a", "b")]
    assert list(s.lookup(0, (1,), ("b",))) == []
    assert s.counts() == {0: 1, 1: 1, 2: 1} and not s.loose
    s.update([])
    assert s.counts() == {0: 0, 1: 0, 2: 0} and s.distinct() == 0


def test_two_spellings_of_one_fact_count_once():
    s = FactStore(_parse)
    s.update(["p(a,b)", "p(a, b)", "p(a,b)"])
    assert s.distinct() == 1 and list(s.lookup(0, (), ())) == [("a", "b")]
    s.update(["p(a, b)"])  # one spelling left: the fact stays
    assert list(s.lookup(0, (0,), ("a",))) == [("a", "b")]
    s.update(["q(a,b)"])
    assert list(s.lookup(0, (0,), ("a",))) == [] and s.distinct() == 1


def test_loose_goals_are_recomputed_when_loose_facts_change():
    s = FactStore(_parse)
    s.update(["xP_a", "xb"])
    # a loose fact is a goal when its name starts with a goal prefix
    assert s.loose_goals(("xP",)) == ["xP_a"]
    s.update(["xb"])
    assert s.loose_goals(("xP",)) == []
