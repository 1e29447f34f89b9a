"""Assignment 06_sensor_models: what only this assignment has (the common checks of every
assignment, and its grading, are in ``tests/test_assignments.py``).
"""

from __future__ import annotations

import autograde_helpers as checks

ASSIGNMENT = "06_sensor_models"


def test_the_underflow_is_tested_on_a_scan_whose_raw_product_is_zero():
    """The visible log-likelihood test must hold a scan whose product of densities is 0."""
    tasks = checks.tasks_of(checks.source_notebook(ASSIGNMENT))
    (cell,) = tasks["log_likelihood"].visible
    assert "2000" in cell.source and "underflows to 0" in cell.source
