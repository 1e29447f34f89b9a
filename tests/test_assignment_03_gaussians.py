"""Assignment 03_gaussians: structure, full marks for the solution, 0 for the blank
notebook, and every wrong implementation of the bank caught by the cell it names.

The graded functions come from two library modules (``gaussian`` and ``distributions``);
the samplers are graded statistically (``grading.check_sampler``). The autograding tests
share one ``nbgrader autograde`` run of all submissions (module fixture ``graded``).
"""

from __future__ import annotations

import types

import autograde_helpers as checks
import pytest
from wrong_implementations import BANK

from robotsense import distributions, gaussian

ASSIGNMENT = "03_gaussians"
WRONG = BANK[ASSIGNMENT]
#: The library functions the assignment's functions are compared with.
LIBRARY = types.SimpleNamespace(
    moments=gaussian.moments,
    fit_gaussian=gaussian.fit_gaussian,
    ellipse_axes=gaussian.ellipse_axes,
    sample_normal=distributions.sample_normal,
    sample_rejection=distributions.sample_rejection,
    transform_linear=gaussian.transform_linear,
    fusion_weight=gaussian.fusion_weight,
)

#: Correct solutions written another way (numpy's weighted averages and covariance, the
#: eigen-decomposition, samplers that draw in another order or one candidate at a time,
#: the fusion weight from the variance of the difference of the readings):
#: they must get full marks too, so that the tests grade meaning, not one way of coding.
ALTERNATIVES = {
    "moments": """
def moments(z, p=None):
    z = np.asarray(z, dtype=float)
    if z.ndim == 0 or z.shape[-1] == 0 or not np.isfinite(z).all():
        raise ValueError("z must hold finite samples along its last axis")
    if p is not None:
        p = np.asarray(p, dtype=float)
        if p.shape != z.shape or not np.isfinite(p).all() or (p < 0).any():
            raise ValueError("p must have the shape of z and be >= 0")
        if (p.sum(axis=-1) <= 0).any():
            raise ValueError("p must not be all zero")
    mean = np.average(z, axis=-1, weights=p)
    dev = z - mean[..., None]
    var = np.average(dev**2, axis=-1, weights=p)
    if np.any(var <= (10 * np.finfo(float).eps * np.abs(z).max(axis=-1)) ** 2):
        raise ValueError("z has zero variance")
    skew = np.average(dev**3, axis=-1, weights=p) / var**1.5
    kurt = np.average(dev**4, axis=-1, weights=p) / var**2 - 3
    if z.ndim == 1:
        return float(mean), float(var), float(skew), float(kurt)
    return mean, var, skew, kurt
""",
    "fit_gaussian": """
def fit_gaussian(Z, p=None):
    Z = np.asarray(Z, dtype=float)
    if Z.ndim != 2 or len(Z) == 0 or not np.isfinite(Z).all():
        raise ValueError("Z must be a finite array of shape (n, k), n >= 1")
    if p is not None:
        p = np.asarray(p, dtype=float)
        if p.shape != (len(Z),) or not np.isfinite(p).all() or (p < 0).any() or p.sum() <= 0:
            raise ValueError("p must have shape (n,), be >= 0 and not all zero")
    mean = np.average(Z, axis=0, weights=p)
    cov = np.cov(Z.T, aweights=p, bias=True).reshape(Z.shape[1], Z.shape[1])
    return mean, cov
""",
    "ellipse_axes": """
def ellipse_axes(cov):
    c = np.asarray(cov, dtype=float)
    if c.shape != (2, 2) or not np.isfinite(c).all():
        raise ValueError("cov must be a finite 2 x 2 matrix")
    scale = np.abs(c).max()
    if abs(c[0, 1] - c[1, 0]) > 1e-9 * scale:
        raise ValueError("cov must be symmetric")
    lam, vec = np.linalg.eigh(c)
    if lam[0] < -1e-10 * scale:
        raise ValueError("cov must be positive semi-definite")
    if lam[1] - lam[0] <= 1e-12 * max(scale, 1e-300):
        angle = 0.0  # a circle: every direction is an axis
    else:
        angle = math.atan2(vec[1, 1], vec[0, 1])
        if angle <= -math.pi / 2:
            angle += math.pi
        elif angle > math.pi / 2:
            angle -= math.pi
    return np.sqrt(np.clip(lam[::-1], 0.0, None)), angle
""",
    "sample_normal": """
def sample_normal(var, size=None, rng=None, method="exact"):
    if method not in ("exact", "sum12"):
        raise ValueError("method must be 'exact' or 'sum12'")
    v = np.asarray(var, dtype=float)
    if not np.isfinite(v).all() or (v < 0).any():
        raise ValueError("var must be finite and >= 0")
    std = np.sqrt(v)
    if size is not None:
        shape = (size,) if isinstance(size, int) else tuple(size)
        try:
            std = np.broadcast_to(std, shape)
        except ValueError:
            raise ValueError("var must broadcast to size") from None
    shape = std.shape
    rng = np.random.default_rng() if rng is None else rng
    if method == "exact":
        x = rng.normal(0.0, std)
    else:
        x = 0.5 * np.sum(rng.uniform(-std, std, size=(12,) + shape), axis=0)
    return float(x) if np.ndim(x) == 0 else x
""",
    "sample_rejection": """
def sample_rejection(f, b, f_max, size=None, rng=None):
    if not callable(f) or not b > 0 or not f_max > 0:
        raise ValueError("f must be callable, b > 0 and f_max > 0")
    rng = np.random.default_rng() if rng is None else rng
    n = 1 if size is None else math.prod(np.atleast_1d(size).tolist())
    out = []
    while len(out) < n:  # one candidate at a time, as the slide writes it
        x = rng.uniform(-b, b)
        y = rng.uniform(0.0, f_max)
        fx = float(f(x))
        if fx > f_max:
            raise ValueError("f_max must bound f on [-b, b]")
        if y <= fx:
            out.append(x)
    return out[0] if size is None else np.array(out).reshape(size)
""",
    "transform_linear": """
def transform_linear(mean, cov, A, b=None):
    m, c, a = (np.asarray(x, dtype=float) for x in (mean, cov, A))
    if m.ndim != 1 or m.size == 0 or c.shape != (m.size, m.size):
        raise ValueError("mean must have shape (k,) and cov (k, k)")
    if a.ndim != 2 or a.shape[1] != m.size:
        raise ValueError("A must have shape (m, k)")
    off = np.zeros(len(a)) if b is None else np.asarray(b, dtype=float)
    if off.shape != (len(a),):
        raise ValueError("b must have shape (m,)")
    if not all(np.isfinite(x).all() for x in (m, c, a, off)):
        raise ValueError("inputs must be finite")
    if not np.allclose(c, c.T):
        raise ValueError("cov must be symmetric")
    lam = np.linalg.eigvalsh(c)
    if lam[0] < -1e-10 * np.abs(lam).max():
        raise ValueError("cov must be positive semi-definite")
    return np.einsum("ij,j->i", a, m) + off, np.einsum("ij,jk,lk->il", a, c, a)
""",
    "fusion_weight": """
def fusion_weight(Z):
    Z = np.asarray(Z, dtype=float)
    if Z.ndim != 2 or Z.shape[1] != 2 or len(Z) < 2 or not np.isfinite(Z).all():
        raise ValueError("Z must be a finite array of shape (n, 2), n >= 2")
    cov = np.cov(Z.T, bias=True)
    # the variance of the difference z1 - z2, and the minimum of the parabola v(w)
    spread = np.var(Z[:, 0] - Z[:, 1])
    if spread <= 1e-12 * np.trace(cov):
        raise ValueError("z1 - z2 has no spread")
    w = 1 - (cov[0, 0] - cov[0, 1]) / spread
    a = np.array([w, 1 - w])
    return float(w), float(max(a @ cov @ a, 0.0))
""",
}


def test_has_at_least_four_tasks_and_twelve_points():
    checks.check_tasks_and_points(ASSIGNMENT, min_tasks=4, min_points=12)


def test_each_solution_cell_defines_one_library_function_with_its_signature():
    checks.check_solution_cells(ASSIGNMENT, LIBRARY)
    assert set(checks.tasks_of(checks.source_notebook(ASSIGNMENT))) == set(vars(LIBRARY))


def test_solutions_import_nothing_but_numpy_and_math():
    checks.check_solutions_use_numpy_only(ASSIGNMENT)


def test_every_function_has_visible_and_hidden_tests():
    checks.check_tests_per_function(ASSIGNMENT)


def test_samplers_are_graded_statistically_with_a_stated_false_failure_probability():
    tasks = checks.tasks_of(checks.source_notebook(ASSIGNMENT))
    for name in ("sample_normal", "sample_rejection"):
        for cell in tasks[name].visible + tasks[name].hidden:
            assert "grading.check_sampler(" in cell.source, name
            assert "probability" in cell.source.split("### BEGIN HIDDEN TESTS")[0], name


def test_test_cells_use_only_the_function_they_test():
    checks.check_test_cells_use_only_their_function(ASSIGNMENT)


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
