"""LiteralTable: a literal and its complement get ids 2k, 2k+1 (the positive even), numbered on."""

from __future__ import annotations

from reasoner.interning import LiteralTable


def test_a_literal_and_its_complement_are_a_pair_with_the_positive_even() -> None:
    t = LiteralTable()
    assert t.intern("p(a)") == 0 and t.ids["-p(a)"] == 1
    assert t.intern("-q") == 3 and t.ids["q"] == 2  # a negated literal first: still q even
    assert t.intern("-p(a)") == 1 and t.intern("q") == 2  # known: no new ids
    assert t.texts == ["p(a)", "-p(a)", "q", "-q"]
    assert all(t.ids[text] == i for i, text in enumerate(t.texts))


def test_a_table_of_a_cycle_numbers_after_the_theory_and_leaves_it_alone() -> None:
    theory = LiteralTable()
    theory.intern("p")
    cycle = LiteralTable(first_id=len(theory.texts))
    assert cycle.add("-r") == 3 and cycle.ids == {"r": 2, "-r": 3} and cycle.texts == ["r", "-r"]
    assert theory.texts == ["p", "-p"] and theory.ids == {"p": 0, "-p": 1}
