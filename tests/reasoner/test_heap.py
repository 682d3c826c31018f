"""reasoner.heap.settle: garbage collected first, survivors frozen, earlier frozen cycles freed."""

from __future__ import annotations

import gc
import weakref

from reasoner.heap import settle


class _Node:
    """An object that can be put in a reference cycle and watched through a weak reference."""

    def __init__(self) -> None:
        self.other: _Node | None = None


def _cycle() -> weakref.ref:
    """A two-node reference cycle nobody holds; a weak reference to one node."""
    a, b = _Node(), _Node()
    a.other, b.other = b, a
    return weakref.ref(a)


def test_settle_collects_cyclic_garbage_then_freezes_what_lives() -> None:
    try:
        dead = _cycle()
        alive = _Node()
        settle()
        assert dead() is None  # collected before the freeze, not frozen for good
        assert gc.get_freeze_count() > 0
        assert gc.is_tracked(alive)
        assert alive not in gc.get_objects()  # frozen: the cyclic GC's generations skip it
    finally:
        gc.unfreeze()


def test_a_theory_replaced_after_a_settle_is_collected_by_the_next() -> None:
    try:
        a, b = _Node(), _Node()
        a.other, b.other = b, a
        ref = weakref.ref(a)
        settle()  # the cycle is alive, so frozen
        del a, b  # replaced: now cyclic garbage in the permanent generation
        gc.collect()
        assert ref() is not None  # a frozen cycle survives ordinary collections
        settle()
        assert ref() is None  # the next settle unfreezes before it collects
    finally:
        gc.unfreeze()
