"""Assignment 05_motion_models: what only this assignment has (the common checks of every
assignment, and its grading, are in ``tests/test_assignments.py``).

The sampler is graded statistically, with a false-failure probability stated in its test
cells (the moments fit of the applied task too, checked in the table).
"""

from __future__ import annotations

import re

import autograde_helpers as checks

ASSIGNMENT = "05_motion_models"


def test_the_sampler_is_graded_statistically_with_a_stated_false_failure_probability():
    tasks = checks.tasks_of(checks.source_notebook(ASSIGNMENT))
    for cell in tasks["sample_motion_model_odometry"].visible + (
        tasks["sample_motion_model_odometry"].hidden
    ):
        assert "grading.check_sampler(" in cell.source
        assert re.search(r"p_false=1e-3 / \d", cell.source) and "seed=" in cell.source
        comment = " ".join(ln[2:] for ln in cell.source.split("\n") if ln.startswith("# "))
        assert "false-failure probability" in comment and "1e-3" in comment
