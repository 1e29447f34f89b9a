"""Assignment 09_localization: what only this assignment has (the common checks of every
assignment, and its grading, are in ``tests/test_assignments.py``).

The resampling task is graded twice: exactly against the reference with seeded
generators (the task fixes the one uniform draw, so the indices are determined), and
statistically over 200 seeds in the hidden cell (checked in the table).
"""

from __future__ import annotations

import autograde_helpers as checks

ASSIGNMENT = "09_localization"


def test_the_underflow_case_is_visible():
    task = checks.tasks_of(checks.source_notebook(ASSIGNMENT))["normalize_log_weights"]
    (visible,) = task.visible
    assert "-1000.0" in visible.source
