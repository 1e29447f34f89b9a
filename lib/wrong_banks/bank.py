"""The entries of the wrong-implementation banks and the list that holds one bank.

A :class:`Wrong` is the source of a whole solution cell (``def function(...)``, as a
student would write it, with numpy and math only) with one typical mistake, the grade_id
of the test cell that must catch it, and optionally a piece of the hint that cell must
print. Each assignment has one module ``wrong_NN_topic.py`` in this package that
defines ``ASSIGNMENT``, its :class:`Bank` ``WRONG`` and, optionally, ``RIGHT`` (submission
name -> {function: source}: correct solutions written another way, which must score full
marks); the package's ``__init__`` gathers them into ``BANK`` and ``RIGHT``.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import NamedTuple


class Wrong(NamedTuple):
    """One plausible wrong implementation of a graded function."""

    label: str  #: what the mistake is (unique in its bank; the id of its tests)
    function: str  #: the graded function the source defines
    source: str  #: the whole solution cell
    catches: str  #: grade_id of the test cell that must take points off
    hint: str | None = None  #: a piece of the hint that cell's message must hold


class Bank(list):
    """The wrong implementations of one assignment: a list that refuses a label twice.

    ``append``, ``extend``, ``+=`` and ``insert`` take only :class:`Wrong` entries and
    raise ``ValueError`` naming the label when the bank holds it already, so that a copied
    entry cannot silently replace another one's hint or test. Entries are not replaced in
    place (item assignment raises ``TypeError``).
    """

    def __init__(self, assignment: str, entries: Iterable[Wrong] = ()) -> None:
        super().__init__()
        self.assignment = assignment
        self.extend(entries)

    def _admit(self, wrong: object) -> Wrong:
        if not isinstance(wrong, Wrong):
            raise TypeError(f"bank {self.assignment}: entries must be Wrong, got {wrong!r}")
        if any(w.label == wrong.label for w in self):
            raise ValueError(f"bank {self.assignment}: the label {wrong.label!r} is used twice")
        return wrong

    def append(self, wrong: Wrong) -> None:
        super().append(self._admit(wrong))

    def insert(self, index, wrong: Wrong) -> None:
        super().insert(index, self._admit(wrong))

    def extend(self, entries: Iterable[Wrong]) -> None:
        for wrong in entries:
            self.append(wrong)

    def __iadd__(self, entries: Iterable[Wrong]) -> Bank:
        self.extend(entries)
        return self

    def __setitem__(self, index, value) -> None:
        raise TypeError(f"bank {self.assignment}: entries are added, never replaced")
