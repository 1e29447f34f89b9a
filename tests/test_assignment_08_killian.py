"""Assignment 08_killian: structure, full marks for the solution (and for correct
solutions written another way), 0 for the blank notebook, and every wrong implementation
of the bank caught by the cell it names.

The assignment works on the real Killian Court log (``robotsense.datasets``); its applied
task fits the odometry noise parameters by maximum likelihood and is graded against the
reference estimate (relative tolerance 1e-3) and statistically, on motions drawn with
known parameters (false-failure probability 1e-3, stated in the hidden test cell). The
autograding tests share one ``nbgrader autograde`` run of all submissions (module
fixture ``graded``).
"""

from __future__ import annotations

import re

import autograde_helpers as checks
import nbformat
import pytest
from wrong_implementations import BANK

from robotsense import posegraph

ASSIGNMENT = "08_killian"
WRONG = BANK[ASSIGNMENT]
IMPORTS = {"math", "numpy", "scipy.optimize"}

#: Correct solutions written another way (math on lists of poses via np.vectorize-free
#: loops, a rotation matrix, Nelder-Mead with tight tolerances from another start): they
#: must get full marks too, so that the tests grade meaning, not one way of coding.
ALTERNATIVES = {
    "relative_pose": """
def relative_pose(a, b):
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if a.ndim == 0 or b.ndim == 0 or a.shape[-1] != 3 or b.shape[-1] != 3:
        raise ValueError("a and b must have shape (..., 3)")
    if not (np.isfinite(a).all() and np.isfinite(b).all()):
        raise ValueError("a and b must be finite")
    shape = np.broadcast_shapes(a.shape, b.shape)
    a, b = np.broadcast_to(a, shape), np.broadcast_to(b, shape)
    rot_t = np.stack([np.stack([np.cos(a[..., 2]), np.sin(a[..., 2])], -1),
                      np.stack([-np.sin(a[..., 2]), np.cos(a[..., 2])], -1)], -2)
    xy = np.einsum("...ij,...j->...i", rot_t, b[..., :2] - a[..., :2])
    dtheta = np.arctan2(np.sin(b[..., 2] - a[..., 2]), np.cos(b[..., 2] - a[..., 2]))
    dtheta = np.where(dtheta >= np.pi, dtheta - 2 * np.pi, dtheta)
    return np.concatenate([xy, dtheta[..., None]], axis=-1)
""",
    "edge_error": """
def edge_error(x_i, x_j, z):
    x_i, x_j, z = (np.asarray(p, dtype=float) for p in (x_i, x_j, z))
    for name, p in (("x_i", x_i), ("x_j", x_j), ("z", z)):
        if p.ndim == 0 or p.shape[-1] != 3 or not np.isfinite(p).all():
            raise ValueError(f"{name} must be finite, of shape (..., 3)")
    np.broadcast_shapes(x_i.shape, x_j.shape, z.shape)
    # the prediction in the world frame, then rotated into the frame of z composed on x_i
    t = x_i[..., 2] + z[..., 2]
    zx = x_i[..., 0] + np.cos(x_i[..., 2]) * z[..., 0] - np.sin(x_i[..., 2]) * z[..., 1]
    zy = x_i[..., 1] + np.sin(x_i[..., 2]) * z[..., 0] + np.cos(x_i[..., 2]) * z[..., 1]
    dx, dy = x_j[..., 0] - zx, x_j[..., 1] - zy
    angle = x_j[..., 2] - t
    angle = (angle + np.pi) % (2 * np.pi) - np.pi
    return np.stack([np.cos(t) * dx + np.sin(t) * dy, -np.sin(t) * dx + np.cos(t) * dy,
                     angle], axis=-1)
""",
    "edge_chi2": """
def edge_chi2(x_i, x_j, z, information):
    x_i, x_j, z = (np.asarray(p, dtype=float) for p in (x_i, x_j, z))
    for name, p in (("x_i", x_i), ("x_j", x_j), ("z", z)):
        if p.ndim == 0 or p.shape[-1] != 3 or not np.isfinite(p).all():
            raise ValueError(f"{name} must be finite, of shape (..., 3)")
    omega = np.asarray(information, dtype=float)
    if omega.ndim < 2 or omega.shape[-2:] != (3, 3) or not np.isfinite(omega).all():
        raise ValueError("information must be finite, of shape (..., 3, 3)")
    if not np.allclose(omega, np.swapaxes(omega, -1, -2), rtol=0, atol=1e-9 * np.abs(omega).max()):
        raise ValueError("information must be symmetric")
    try:
        np.linalg.cholesky(omega)
    except np.linalg.LinAlgError:
        raise ValueError("information must be positive definite") from None
    c, s = np.cos(x_i[..., 2]), np.sin(x_i[..., 2])
    dx, dy = x_j[..., 0] - x_i[..., 0], x_j[..., 1] - x_i[..., 1]
    px, py, pt = c * dx + s * dy, -s * dx + c * dy, x_j[..., 2] - x_i[..., 2]
    c, s = np.cos(z[..., 2]), np.sin(z[..., 2])
    dx, dy = px - z[..., 0], py - z[..., 1]
    e = np.stack([c * dx + s * dy, -s * dx + c * dy,
                  (pt - z[..., 2] + np.pi) % (2 * np.pi) - np.pi], axis=-1)
    chi2 = np.sum(e * np.sum(omega * e[..., None, :], axis=-1), axis=-1)
    return float(chi2) if np.ndim(chi2) == 0 else chi2
""",
    "fit_odometry_alpha": """
def fit_odometry_alpha(delta, delta_ref):
    d, r = np.asarray(delta, dtype=float), np.asarray(delta_ref, dtype=float)
    if d.ndim != 2 or d.shape[1] != 3 or d.shape != r.shape or len(d) < 4:
        raise ValueError("delta and delta_ref must have the same shape (n, 3), n >= 4")
    if not (np.isfinite(d).all() and np.isfinite(r).all()):
        raise ValueError("delta and delta_ref must be finite")
    if (d[:, 1] < 0).any() or (r[:, 1] <= 0).any():
        raise ValueError("translations must be >= 0 (delta) and > 0 (delta_ref)")
    e = d - r
    e[:, 0] = np.arctan2(np.sin(e[:, 0]), np.cos(e[:, 0]))
    e[:, 2] = np.arctan2(np.sin(e[:, 2]), np.cos(e[:, 2]))
    r1, t, r2 = (r**2).T

    def variances(alpha):
        a1, a2, a3, a4 = alpha
        return np.column_stack([a1 * r1 + a2 * t, a3 * t + a4 * (r1 + r2), a1 * r2 + a2 * t])

    def nll(u):
        v = variances(np.exp(u))
        return 0.5 * np.sum(e**2 / v + np.log(2 * np.pi * v))

    u = np.log(np.full(4, 1e-2))
    for _ in range(3):     # restarts: Nelder-Mead stalls in 4 dimensions
        fit = optimize.minimize(nll, u, method="Nelder-Mead",
                                options={"xatol": 1e-11, "fatol": 1e-12, "maxiter": 40000,
                                         "maxfev": 40000})
        u = fit.x
    return np.exp(np.clip(u, np.log(1e-12), np.log(1e3)))
""",
}


def test_has_at_least_four_tasks_and_twelve_points():
    checks.check_tasks_and_points(ASSIGNMENT, min_tasks=4, min_points=12)


def test_each_solution_cell_defines_one_library_function_with_its_signature():
    checks.check_solution_cells(ASSIGNMENT, posegraph)


def test_solutions_import_nothing_but_numpy_math_and_scipy_optimize():
    checks.check_solutions_use_numpy_only(ASSIGNMENT, allowed=IMPORTS)


def test_every_function_has_visible_and_hidden_tests():
    checks.check_tests_per_function(ASSIGNMENT)


def test_visible_tests_check_signature_bad_input_and_type():
    for name, task in checks.tasks_of(checks.source_notebook(ASSIGNMENT)).items():
        (visible,) = task.visible
        assert f"grading.check_signature({name}," in visible.source, name
        assert f"grading.check_raises({name}," in visible.source, name
        assert "type_of_" in visible.source and "Hint(" in visible.source, name


def test_every_test_cell_runs_on_past_a_failure_in_jupyterlab():
    nb = checks.source_notebook(ASSIGNMENT)
    for cell in checks.graded_test_cells(nb).values():
        assert "raises-exception" in cell.metadata.get("tags", []), cell.id


def test_test_cells_use_only_the_function_they_test():
    checks.check_test_cells_use_only_their_function(ASSIGNMENT)


def test_the_estimate_is_graded_statistically_with_a_stated_false_failure_probability():
    task = checks.tasks_of(checks.source_notebook(ASSIGNMENT))["fit_odometry_alpha"]
    (hidden,) = task.hidden
    assert "odometry_alpha_information" in hidden.source and "chi2.ppf" in hidden.source
    comment = " ".join(ln[2:] for ln in hidden.source.split("\n") if ln.startswith("# "))
    assert re.search(r"False-failure probability: .* 1e-3", comment), comment


def test_the_student_notebook_names_no_document_students_do_not_have():
    text = nbformat.writes(checks.release_notebook(ASSIGNMENT))
    for phrase in ("ALGORITHMS.md", "seed 00", "lecture notes", "the slides", "contract"):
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


@pytest.mark.slow
def test_the_try_it_cells_run_with_the_students_functions(graded):
    cells = {c.id: c for c in graded["filled"].notebook.cells}
    for cid in ("try_relative_code", "try_chi2_code", "try_fit_code"):
        assert not [o for o in cells[cid].outputs if o.get("output_type") == "error"], cid
    assert "alpha = " in str(cells["try_fit_code"].outputs)
