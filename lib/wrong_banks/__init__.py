"""The banks of wrong implementations of every assignment, one module ``wrong_NN_topic.py`` each.

This package is the instructors' and the tests' data, never the students': it sits next to
``robotsense`` in ``lib/`` so that the editable install of the repository (``make env``)
makes it importable by the tests and the scripts alike, but ``pyproject.toml`` finds only
``robotsense`` for a wheel or a ``pip install .``, and the students' wheel
(:mod:`robotsense.course.wheel`) is built from ``lib/robotsense`` alone. Each entry is
nearly a solution, which is why it must stay out of what students install
(``tests/test_wrong_banks_home.py`` checks both).

Each module ``wrong_NN_topic.py`` defines ``ASSIGNMENT`` (its ``NN_topic``), ``WRONG``
(a :class:`~wrong_banks.bank.Bank` of :class:`~wrong_banks.bank.Wrong` entries: a solution
cell with one typical mistake, the test cell that must catch it and, optionally, a piece
of the hint that cell must print) and, optionally, ``RIGHT`` (submission name ->
{function: source}: correct solutions written another way, which must score full marks).
An assignment is added by adding its module; this file only gathers them.

``tests/test_assignments.py`` puts each source into the solution cell of a copy of the
release notebook (the other cells hold the correct solutions), autogrades them in one
nbgrader run per assignment, and checks that every wrong variant loses points in the cell
it names, with its hint.
"""

from __future__ import annotations

import importlib
from pathlib import Path

from wrong_banks.bank import Bank, Wrong

__all__ = ["BANK", "RIGHT", "Bank", "Wrong"]


def _gather() -> tuple[dict[str, Bank], dict[str, dict[str, dict[str, str]]]]:
    banks: dict[str, Bank] = {}
    right: dict[str, dict[str, dict[str, str]]] = {}
    for path in sorted(Path(__file__).parent.glob("wrong_[0-9][0-9]_*.py")):
        module = importlib.import_module(f"{__name__}.{path.stem}")
        assignment = path.stem.removeprefix("wrong_")
        if module.ASSIGNMENT != assignment:
            raise ValueError(
                f"{path.name}: ASSIGNMENT is {module.ASSIGNMENT!r}, not {assignment!r}"
            )
        if not isinstance(module.WRONG, Bank) or module.WRONG.assignment != assignment:
            raise TypeError(f"{path.name}: WRONG must be Bank({assignment!r})")
        banks[assignment] = module.WRONG
        right[assignment] = dict(getattr(module, "RIGHT", {}))
    return banks, right


#: Assignment -> its bank of wrong implementations (a list of :class:`Wrong`).
BANK: dict[str, Bank]
#: Assignment -> {submission name: {function: source}} of correct alternative solutions.
RIGHT: dict[str, dict[str, dict[str, str]]]
BANK, RIGHT = _gather()
