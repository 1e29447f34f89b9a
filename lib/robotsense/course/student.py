"""A student's ``nbgrader validate``: the failure's message first, not the test's code.

nbgrader 0.9.6 prints each failing cell as "The following cell failed:", the cell's whole
source (a test cell has about 60 lines) and only then "The error was:" with the
traceback, every line cut at 87 characters. In a student's environment the
``nbgrader_config.py`` that the students' wheel installs (:mod:`.wheel`) calls
:func:`message_first`, which replaces that report: the checker's message (at most 15
lines of < 80 characters, :func:`robotsense.grading.display_lines`) and then only the
first comment line of the cell, which names the test. The instructor's environment
never loads it.
"""

from __future__ import annotations


def _test_name(source: str) -> str:
    """The first comment line of a test cell, e.g. ``# Test of tof_distance (1 point).``"""
    for line in source.strip().splitlines():
        if line.strip():
            return line.strip()[:76]
    return "(an empty cell)"


def print_error(self, source: str, error: str) -> None:
    """Validator._print_error with the error first and one line of the cell."""
    self.stream.write("\n" + "=" * self.width + "\n")
    self.stream.write(f"A test failed: {_test_name(source)}\n\n")
    self.stream.write(self._indent(error) + "\n\n")


def message_first() -> None:
    """Make nbgrader's Validator print failures message first (idempotent)."""
    from nbgrader.validator import Validator

    Validator._print_error = print_error
