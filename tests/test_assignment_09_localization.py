"""Assignment 09_localization: structure, full marks for the solution (and for correct
solutions written another way), 0 for the blank notebook, and every wrong implementation
of the bank caught by the cell it names.

The resampling task is graded twice: exactly against the reference with seeded
generators (the task fixes the one uniform draw, so the indices are determined), and
statistically over 200 seeds in the hidden cell (false-failure probability 1e-3, stated
there). The autograding tests share one ``nbgrader autograde`` run of all submissions
(module fixture ``graded``).
"""

from __future__ import annotations

import re

import autograde_helpers as checks
import nbformat
import pytest
from wrong_implementations import BANK

from robotsense import localization

ASSIGNMENT = "09_localization"
WRONG = BANK[ASSIGNMENT]

#: Correct solutions written another way (Python loops as in Thrun et al.'s tables,
#: scipy-free log-sum-exp with np.logaddexp, complex numbers for the circular mean, the
#: gain through np.linalg.solve, the Joseph form of the covariance update): they must get
#: full marks too, so that the tests grade meaning, not one way of coding.
ALTERNATIVES = {
    "normalize_log_weights": """
def normalize_log_weights(log_w):
    lw = np.array(log_w, dtype=float)
    if lw.ndim == 0 or lw.shape[-1] == 0 or np.isnan(lw).any() or (lw == np.inf).any():
        raise ValueError("log_w must have shape (..., M), M >= 1, without NaN or +inf")
    total = np.logaddexp.reduce(lw, axis=-1, keepdims=True)
    if np.isneginf(total).any():
        raise ValueError("log_w: a row has only -inf (all weights 0)")
    return np.exp(lw - total)
""",
    "effective_sample_size": """
def effective_sample_size(w):
    w = np.asarray(w, dtype=float)
    if w.ndim == 0 or w.shape[-1] == 0 or not np.isfinite(w).all() or (w < 0).any():
        raise ValueError("w must be finite weights >= 0 of shape (..., M)")
    if (abs(w.sum(axis=-1) - 1) > 1e-9).any():
        raise ValueError("w must sum to 1")
    out = 1 / np.einsum("...i,...i->...", w, w)
    return out.item() if out.ndim == 0 else out
""",
    "low_variance_resample": """
def low_variance_resample(w, rng=None):
    w = np.asarray(w, dtype=float)
    if w.ndim != 1 or len(w) == 0 or not np.isfinite(w).all() or (w < 0).any():
        raise ValueError("w must be finite weights >= 0 of shape (M,)")
    if abs(w.sum() - 1) > 1e-9:
        raise ValueError("w must sum to 1")
    if not isinstance(rng, np.random.Generator):
        rng = np.random.default_rng(rng)
    M = len(w)
    r = rng.uniform(0.0, 1.0 / M)
    c, i, out = w[0], 0, np.empty(M, dtype=int)
    for m in range(M):                      # Table 4.4, counting from 0
        U = r + m / M
        while U > c and i < M - 1:
            i += 1
            c += w[i]
        out[m] = i
    return out
""",
    "weighted_mean_pose": """
def weighted_mean_pose(poses, weights=None):
    p = np.asarray(poses, dtype=float)
    if p.ndim != 2 or p.shape[1] != 3 or len(p) == 0 or not np.isfinite(p).all():
        raise ValueError("poses must be finite, of shape (M, 3), M >= 1")
    w = np.ones(len(p)) / len(p) if weights is None else np.asarray(weights, dtype=float)
    if w.shape != (len(p),) or not np.isfinite(w).all() or (w < 0).any():
        raise ValueError("weights must be one finite weight >= 0 per pose")
    if abs(w.sum() - 1) > 1e-9:
        raise ValueError("weights must sum to 1")
    heading = np.angle(np.sum(w * np.exp(1j * p[:, 2])))
    heading = -np.pi if heading >= np.pi else heading
    return np.array([np.dot(w, p[:, 0]), np.dot(w, p[:, 1]), heading])
""",
    "ekf_localization_known_correspondences": """
def ekf_localization_known_correspondences(mu, Sigma, u, z, c, landmarks, dt, alpha, var_r,
                                           var_phi):
    def wrap(a):
        return (a + np.pi) % (2 * np.pi) - np.pi

    mu, Sigma, u = (np.asarray(x, dtype=float) for x in (mu, Sigma, u))
    z, landmarks, alpha = (np.asarray(x, dtype=float) for x in (z, landmarks, alpha))
    c = np.asarray(c, dtype=float).ravel()
    if mu.shape != (3,) or Sigma.shape != (3, 3) or u.shape != (2,) or alpha.shape != (4,):
        raise ValueError("mu (3,), Sigma (3, 3), u (2,) and alpha (4,) have wrong shapes")
    if z.size == 0:
        z = z.reshape(0, 2)
    if z.ndim != 2 or z.shape[1] != 2 or landmarks.ndim != 2 or landmarks.shape[1] != 2:
        raise ValueError("z must be (K, 2) and landmarks (n, 2)")
    for name, x in (("mu", mu), ("Sigma", Sigma), ("u", u), ("z", z), ("c", c),
                    ("landmarks", landmarks), ("alpha", alpha),
                    ("dt, var_r, var_phi", np.array([dt, var_r, var_phi], dtype=float))):
        if not np.isfinite(x).all():
            raise ValueError(f"{name} must be finite")
    if not np.allclose(Sigma, Sigma.T, rtol=0, atol=1e-12):
        raise ValueError("Sigma must be symmetric")
    if len(landmarks) == 0 or (z[:, 0] < 0).any() or (alpha < 0).any():
        raise ValueError("landmarks must not be empty, ranges and alpha must be >= 0")
    if len(c) != len(z) or (c % 1 != 0).any() or (c < 0).any() or (c >= len(landmarks)).any():
        raise ValueError("c must be one landmark index per feature")
    if dt <= 0 or var_r <= 0 or var_phi <= 0:
        raise ValueError("dt, var_r and var_phi must be > 0")
    v, w = u
    th = mu[2]
    if abs(w) < 1e-9:
        move = v * dt * np.array([np.cos(th), np.sin(th), 0.0])
        G = np.eye(3)
        G[:2, 2] = v * dt * np.array([-np.sin(th), np.cos(th)])
        V = np.array([[dt * np.cos(th), -0.5 * v * dt * dt * np.sin(th)],
                      [dt * np.sin(th), 0.5 * v * dt * dt * np.cos(th)], [0.0, dt]])
    else:
        t2 = th + w * dt
        move = np.array([v / w * (np.sin(t2) - np.sin(th)), v / w * (np.cos(th) - np.cos(t2)),
                         w * dt])
        G = np.eye(3)
        G[0, 2] = v / w * (np.cos(t2) - np.cos(th))
        G[1, 2] = v / w * (np.sin(t2) - np.sin(th))
        V = np.zeros((3, 2))
        V[0, 0] = (np.sin(t2) - np.sin(th)) / w
        V[1, 0] = (np.cos(th) - np.cos(t2)) / w
        V[0, 1] = v * (np.sin(th) - np.sin(t2)) / w**2 + v * np.cos(t2) * dt / w
        V[1, 1] = -v * (np.cos(th) - np.cos(t2)) / w**2 + v * np.sin(t2) * dt / w
        V[2, 1] = dt
    M = np.diag([alpha[0] * v * v + alpha[1] * w * w, alpha[2] * v * v + alpha[3] * w * w])
    m, P = mu + move, G @ Sigma @ G.T + V @ M @ V.T
    Q = np.diag([var_r, var_phi])
    for k in range(len(z)):
        dx, dy = landmarks[int(c[k])] - m[:2]
        q = dx * dx + dy * dy
        if q == 0:
            raise ValueError("a landmark lies at the predicted position")
        H = np.array([[-dx / np.sqrt(q), -dy / np.sqrt(q), 0.0], [dy / q, -dx / q, -1.0]])
        S = H @ P @ H.T + Q
        K = np.linalg.solve(S, H @ P).T
        nu = z[k] - np.array([np.sqrt(q), np.arctan2(dy, dx) - m[2]])
        nu[1] = wrap(nu[1])
        m = m + K @ nu
        A = np.eye(3) - K @ H
        P = A @ P @ A.T + K @ Q @ K.T          # Joseph form: the same matrix, symmetric
    m[2] = wrap(m[2])
    return m, 0.5 * (P + P.T)
""",
}


def test_has_at_least_five_tasks_and_fifteen_points():
    checks.check_tasks_and_points(ASSIGNMENT, min_tasks=5, min_points=15)


def test_each_solution_cell_defines_one_library_function_with_its_signature():
    checks.check_solution_cells(ASSIGNMENT, localization)


def test_solutions_import_nothing_but_numpy_and_math():
    checks.check_solutions_use_numpy_only(ASSIGNMENT)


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


def test_the_underflow_case_is_visible():
    task = checks.tasks_of(checks.source_notebook(ASSIGNMENT))["normalize_log_weights"]
    (visible,) = task.visible
    assert "-1000.0" in visible.source


def test_resampling_is_graded_statistically_with_a_stated_false_failure_probability():
    task = checks.tasks_of(checks.source_notebook(ASSIGNMENT))["low_variance_resample"]
    (hidden,) = task.hidden
    assert "SEEDS = 200" in hidden.source and "stats.norm.isf(1e-3" in hidden.source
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
