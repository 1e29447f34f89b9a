"""Assignment 07_mle: structure, full marks for the solution, 0 for the blank notebook,
and every wrong implementation of the bank caught by the cell it names.

The notebook imports ``scipy.optimize`` besides numpy and math: the numerical estimates
may use it (the book's page "Notation and conventions", "Maximum likelihood"). The
autograding tests share one ``nbgrader autograde`` run of all submissions (module
fixture ``graded``).
"""

from __future__ import annotations

import autograde_helpers as checks
import pytest
from wrong_implementations import BANK

from robotsense import mle

ASSIGNMENT = "07_mle"
WRONG = BANK[ASSIGNMENT]
IMPORTS = {"math", "numpy", "scipy.optimize"}

#: Correct solutions written another way (np.average, a loop over the readings,
#: minimize's own args, least_squares with its default method and tolerances): they must
#: get full marks too, so that the tests grade meaning, not one way of coding.
ALTERNATIVES = {
    "neg_log_likelihood_gaussian": """
def neg_log_likelihood_gaussian(theta, z, var):
    th = np.asarray(theta, dtype=float)
    z = np.atleast_1d(np.asarray(z, dtype=float))
    v = np.asarray(var, dtype=float)
    if z.ndim != 1 or z.size == 0 or v.ndim > 1 or (v.ndim == 1 and v.shape != z.shape):
        raise ValueError("z must have shape (n,), var be a scalar or of shape (n,)")
    if not (np.isfinite(th).all() and np.isfinite(z).all() and np.isfinite(v).all()):
        raise ValueError("inputs must be finite")
    if (v <= 0).any():
        raise ValueError("var must be > 0")
    total = np.zeros(th.shape)
    for zi, vi in zip(z, np.broadcast_to(v, z.shape)):
        total = total + 0.5 * ((th - zi) ** 2 / vi + math.log(2 * math.pi * vi))
    return float(total) if total.ndim == 0 else total
""",
    "mle_gaussian": """
def mle_gaussian(z, var):
    z = np.atleast_1d(np.asarray(z, dtype=float))
    v = np.asarray(var, dtype=float)
    if z.ndim != 1 or z.size == 0 or v.ndim > 1 or (v.ndim == 1 and v.shape != z.shape):
        raise ValueError("z must have shape (n,), var be a scalar or of shape (n,)")
    if not (np.isfinite(z).all() and np.isfinite(v).all()) or (v <= 0).any():
        raise ValueError("z must be finite and var finite and > 0")
    weights = np.broadcast_to(1 / v, z.shape)
    return float(np.average(z, weights=weights)), float(1 / weights.sum())
""",
    "mle_numeric": """
def mle_numeric(neg_log_likelihood, x0, args=(), **kwargs):
    if not callable(neg_log_likelihood):
        raise ValueError("neg_log_likelihood must be callable")
    x0 = np.asarray(x0, dtype=float)
    if not np.isfinite(x0).all():
        raise ValueError("x0 must be finite")
    def f(x, *a):
        return np.asarray(neg_log_likelihood(x.reshape(x0.shape), *a)).item()
    f0 = np.asarray(neg_log_likelihood(x0, *args), dtype=float)
    if f0.size != 1 or not np.isfinite(f0).all():
        raise ValueError("neg_log_likelihood must be one finite number at x0")
    res = optimize.minimize(f, x0.ravel(), args=tuple(args), **kwargs)
    if not res.success:
        raise RuntimeError(res.message)
    return res.x.reshape(x0.shape)[()] if x0.ndim == 0 else res.x.reshape(x0.shape)
""",
    "neg_log_likelihood_ranges": """
def neg_log_likelihood_ranges(position, beacons, ranges, var):
    x, b, r, v = (np.asarray(a, dtype=float) for a in (position, beacons, ranges, var))
    if b.ndim != 2 or b.shape[1] != 2 or len(b) == 0 or r.shape != (len(b),):
        raise ValueError("beacons must have shape (n, 2) and ranges shape (n,)")
    if x.ndim == 0 or x.shape[-1] != 2:
        raise ValueError("position must have shape (..., 2)")
    if v.ndim > 1 or (v.ndim == 1 and v.shape != r.shape):
        raise ValueError("var must be a scalar or of shape (n,)")
    if not all(np.isfinite(a).all() for a in (x, b, r, v)):
        raise ValueError("inputs must be finite")
    if (r < 0).any() or (v <= 0).any():
        raise ValueError("ranges must be >= 0 and var > 0")
    e = np.linalg.norm(x[..., np.newaxis, :] - b, axis=-1) - r
    nll = np.sum(e**2 / (2 * v) + 0.5 * np.log(2 * np.pi * v), axis=-1)
    return float(nll) if nll.ndim == 0 else nll
""",
    "mle_pose_from_ranges": """
def mle_pose_from_ranges(beacons, ranges, var, x0):
    b, r, v, x0 = (np.asarray(a, dtype=float) for a in (beacons, ranges, var, x0))
    if b.ndim != 2 or b.shape[1] != 2 or len(b) < 2 or r.shape != (len(b),):
        raise ValueError("beacons must have shape (n, 2), n >= 2, ranges shape (n,)")
    if v.ndim > 1 or (v.ndim == 1 and v.shape != r.shape) or x0.shape != (2,):
        raise ValueError("var must be a scalar or of shape (n,), x0 of shape (2,)")
    if not all(np.isfinite(a).all() for a in (b, r, v, x0)):
        raise ValueError("inputs must be finite")
    if (r < 0).any() or (v <= 0).any():
        raise ValueError("ranges must be >= 0 and var > 0")
    sigma = np.sqrt(np.broadcast_to(v, r.shape))
    fit = optimize.least_squares(lambda x: (np.linalg.norm(x - b, axis=1) - r) / sigma, x0)
    diff = fit.x - b
    jac = diff / np.linalg.norm(diff, axis=1)[:, None]
    info = jac.T @ np.diag(1 / sigma**2) @ jac
    lam = np.linalg.eigvalsh(info)
    if lam[0] <= 1e-10 * lam[-1]:
        raise ValueError("the beacons do not determine the position")
    return fit.x, np.linalg.inv(info)
""",
    "fuse_two_sensors": """
def fuse_two_sensors(z_a, z_b):
    a, b = np.asarray(z_a, dtype=float), np.asarray(z_b, dtype=float)
    for name, z in (("z_a", a), ("z_b", b)):
        if z.ndim != 1 or len(z) < 2 or not np.isfinite(z).all():
            raise ValueError(f"{name} must be finite, of shape (n,), n >= 2")
        if np.ptp(z) == 0:
            raise ValueError(f"{name} must not be all equal")
    var_a = float(np.mean((a - a.mean()) ** 2))
    var_b = float(np.mean((b - b.mean()) ** 2))
    weights = np.concatenate([np.full(len(a), 1 / var_a), np.full(len(b), 1 / var_b)])
    x_hat = float(np.average(np.concatenate([a, b]), weights=weights))
    return x_hat, float(1 / weights.sum()), var_a, var_b
""",
}


def test_has_at_least_four_tasks_and_twelve_points():
    checks.check_tasks_and_points(ASSIGNMENT, min_tasks=4, min_points=12)


def test_each_solution_cell_defines_one_library_function_with_its_signature():
    checks.check_solution_cells(ASSIGNMENT, mle)


def test_solutions_import_nothing_but_numpy_math_and_scipy_optimize():
    checks.check_solutions_use_numpy_only(ASSIGNMENT, allowed=IMPORTS)


def test_every_function_has_visible_and_hidden_tests():
    checks.check_tests_per_function(ASSIGNMENT)


def test_test_cells_use_only_the_function_they_test():
    checks.check_test_cells_use_only_their_function(ASSIGNMENT)


def test_visible_tests_check_signature_bad_input_and_type():
    for name, task in checks.tasks_of(checks.source_notebook(ASSIGNMENT)).items():
        (visible,) = task.visible
        assert f"grading.check_signature({name}," in visible.source, name
        assert f"grading.check_raises({name}," in visible.source, name
        if name != "mle_numeric":  # check_function tells a float from a 1-element array
            assert f"type_of_{name}" in visible.source, name


def test_every_test_cell_runs_on_past_a_failure_in_jupyterlab():
    for cell in checks.graded_test_cells(checks.source_notebook(ASSIGNMENT)).values():
        assert "raises-exception" in cell.metadata.get("tags", []), cell.id


def test_the_student_notebook_names_no_document_students_do_not_have():
    text = "\n".join(c.source for c in checks.release_notebook(ASSIGNMENT).cells)
    for phrase in ("ALGORITHMS.md", "seed 00", "lecture notes", "slide", "contract"):
        assert phrase not in text, phrase


def test_wrong_implementation_bank_is_complete():
    checks.check_bank(ASSIGNMENT, min_entries=8)


def test_the_bank_covers_every_graded_function():
    functions = set(checks.tasks_of(checks.source_notebook(ASSIGNMENT)))
    assert {w.function for w in WRONG} == functions == set(ALTERNATIVES)


@pytest.fixture(scope="module")
def graded(tmp_path_factory):
    # the test cells call only the function they test: variants of different functions
    # share a submission (pack=True), which keeps this module fast
    source, release = checks.source_notebook(ASSIGNMENT), checks.release_notebook(ASSIGNMENT)
    return checks.grade_assignment(
        ASSIGNMENT,
        tmp_path_factory.mktemp("grading") / "course",
        extra={"alternatives": checks.fill_release(release, source, ALTERNATIVES)},
        pack=True,
    )


@pytest.mark.slow
@pytest.mark.parametrize("student", ["solution", "filled", "alternatives"])
def test_solution_scores_full_marks(graded, student):
    checks.check_full_marks(graded[student])


@pytest.mark.slow
def test_blank_notebook_scores_zero_on_not_implemented_error(graded):
    checks.check_blank(graded["blank"])


@pytest.mark.slow
@pytest.mark.parametrize("index", range(len(WRONG)), ids=[w.label for w in WRONG])
def test_wrong_implementation_loses_points_in_its_cell(graded, index):
    checks.check_wrong(graded[checks.student_id(index)], WRONG[index])
