"""Literal interning: canonical literal text <-> integer id, a literal and its complement paired.

The engine works on integer ids: a literal and its complement are ids 2k and 2k+1 (the positive
one even), so the complement of an id is ``id ^ 1``. A theory interns the literals of its rules
once; each reasoning cycle numbers the literals new in that cycle after the theory's, in a table
of its own (``first_id``), so reasoning never changes the theory.
"""

from __future__ import annotations


class LiteralTable:
    """Canonical literal text <-> integer id, ids from ``first_id`` on, complements paired."""

    __slots__ = ("first_id", "ids", "texts")

    def __init__(self, first_id: int = 0) -> None:
        self.first_id = first_id
        self.ids: dict[str, int] = {}
        self.texts: list[str] = []  # texts[i - first_id] is the text of id i

    def intern(self, text: str) -> int:
        """The id of a canonical literal text, numbering it (and its complement) if new."""
        i = self.ids.get(text)
        return self.add(text) if i is None else i

    def add(self, text: str) -> int:
        """Number a literal not in the table and its complement: the next even id is the positive.

        Hot loops look up ``ids`` themselves and call this only for a new literal.
        """
        base = self.first_id + len(self.texts)
        ids = self.ids
        if text.startswith("-"):  # the complement inline (syntax.complement_text): one call less
            comp = text[1:]
            self.texts += (comp, text)
            ids[comp] = base
            ids[text] = base + 1
            return base + 1
        comp = "-" + text
        self.texts += (text, comp)
        ids[text] = base
        ids[comp] = base + 1
        return base
