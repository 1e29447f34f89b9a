"""Assignment 03_gaussians: what only this assignment has (the common checks of every
assignment, and its grading, are in ``tests/test_assignments.py``).

The samplers are graded statistically (``grading.check_sampler``).
"""

from __future__ import annotations

import autograde_helpers as checks

ASSIGNMENT = "03_gaussians"


def test_samplers_are_graded_statistically_with_a_stated_false_failure_probability():
    tasks = checks.tasks_of(checks.source_notebook(ASSIGNMENT))
    for name in ("sample_normal", "sample_rejection"):
        for cell in tasks[name].visible + tasks[name].hidden:
            assert "grading.check_sampler(" in cell.source, name
            assert "probability" in cell.source.split("### BEGIN HIDDEN TESTS")[0], name
