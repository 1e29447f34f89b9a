"""Assignment 04_odometry: structure, full marks for the solution (and for other correct
ways of writing it), 0 for the blank notebook, and every wrong implementation of the
bank caught by the cell it names.

The autograding tests share one ``nbgrader autograde`` run of all submissions (module
fixture ``graded``).
"""

from __future__ import annotations

import autograde_helpers as checks
import pytest
from wrong_implementations import BANK

from robotsense import odometry

ASSIGNMENT = "04_odometry"
WRONG = BANK[ASSIGNMENT]

#: Correct solutions written differently from the source notebook's: wrap_angle with
#: np.mod, the dead reckoning vectorised with cumulative sums, the arc in the
#: "x - R sin(theta) + R sin(theta + omega dt)" form, the square-run calibration from mean
#: travels per interval. They must get full marks too.
ALTERNATIVES = {
    "wrap_angle": """
def wrap_angle(theta):
    t = np.asarray(theta, dtype=float)
    if not np.all(np.isfinite(t)):
        raise ValueError("theta must be finite")
    w = np.mod(t + np.pi, 2 * np.pi) - np.pi
    return float(w) if w.ndim == 0 else w
""",
    "integrate_odometry": """
def integrate_odometry(pose0, ds_left, ds_right, wheelbase):
    pose0 = np.asarray(pose0, dtype=float)
    if pose0.ndim == 0 or pose0.shape[-1] != 3:
        raise ValueError("pose0 must have shape (..., 3)")
    if np.ndim(wheelbase) != 0 or not wheelbase > 0:
        raise ValueError("wheelbase must be one number > 0")
    dl, dr = np.broadcast_arrays(np.atleast_1d(ds_left), np.atleast_1d(ds_right))
    batch, n = np.broadcast_shapes(pose0.shape[:-1], dl.shape[:-1]), dl.shape[-1]
    ds = np.broadcast_to((dr + dl) / 2, batch + (n,))
    dtheta = np.broadcast_to((dr - dl) / wheelbase, batch + (n,))
    start = np.broadcast_to(pose0, batch + (3,))
    after = start[..., 2:3] + np.cumsum(dtheta, axis=-1)
    mid = after - dtheta / 2
    out = np.empty(batch + (n + 1, 3))
    out[..., 0, :] = start
    out[..., 1:, 0] = start[..., 0:1] + np.cumsum(ds * np.cos(mid), axis=-1)
    out[..., 1:, 1] = start[..., 1:2] + np.cumsum(ds * np.sin(mid), axis=-1)
    out[..., 1:, 2] = after
    out[..., 2] = np.mod(out[..., 2] + np.pi, 2 * np.pi) - np.pi
    return out
""",
    "icc_step": """
def icc_step(pose, v_left, v_right, wheelbase, dt):
    pose = np.asarray(pose, dtype=float)
    if pose.ndim == 0 or pose.shape[-1] != 3:
        raise ValueError("pose must have shape (..., 3)")
    if np.any(np.asarray(wheelbase) <= 0) or np.any(np.asarray(dt) <= 0):
        raise ValueError("wheelbase and dt must be > 0")
    vl, vr = np.asarray(v_left, dtype=float), np.asarray(v_right, dtype=float)
    x, y, theta = pose[..., 0], pose[..., 1], pose[..., 2]
    omega = (vr - vl) / wheelbase
    v = (vr + vl) / 2
    new = theta + omega * dt
    with np.errstate(divide="ignore", invalid="ignore"):
        r = v / omega
        x_arc = x - r * np.sin(theta) + r * np.sin(new)
        y_arc = y + r * np.cos(theta) - r * np.cos(new)
    x_new = np.where(vr == vl, x + v * dt * np.cos(theta), x_arc)
    y_new = np.where(vr == vl, y + v * dt * np.sin(theta), y_arc)
    new = np.mod(new + np.pi, 2 * np.pi) - np.pi
    return np.stack(np.broadcast_arrays(x_new, y_new, new), axis=-1)
""",
    "calibrate_square_run": """
def calibrate_square_run(ds_left, ds_right, side, laps):
    dl, dr = np.asarray(ds_left, dtype=float), np.asarray(ds_right, dtype=float)
    if dl.ndim != 1 or len(dl) == 0 or dr.shape != dl.shape:
        raise ValueError("ds_left and ds_right must be 1-D logs of the same length")
    if not np.isfinite(dl).all() or not np.isfinite(dr).all() or not side > 0:
        raise ValueError("the logs must be finite and side > 0")
    if type(laps) is bool or int(laps) != laps or laps < 1:
        raise ValueError("laps must be an integer >= 1")
    # the mean travel per interval and the mean heading change per interval
    n = len(dl)
    scale = 4 * side * laps / (n * np.mean((dl + dr) / 2))
    turn_per_step = np.mean(scale * (dr - dl))
    if not scale > 0 or not turn_per_step > 0:
        raise ValueError("the run must go forward and counter-clockwise")
    return float(scale), float(n * turn_per_step / (2 * math.pi * laps))
""",
}


def test_has_at_least_four_tasks_and_twelve_points():
    checks.check_tasks_and_points(ASSIGNMENT, min_tasks=4, min_points=12)


def test_each_solution_cell_defines_one_library_function_with_its_signature():
    checks.check_solution_cells(ASSIGNMENT, odometry)


def test_solutions_import_nothing_but_numpy_and_math():
    checks.check_solutions_use_numpy_only(ASSIGNMENT)


def test_every_function_has_visible_and_hidden_tests():
    checks.check_tests_per_function(ASSIGNMENT)


def test_test_cells_use_only_the_function_they_test():
    """The condition for grading the bank packed (pack=True below)."""
    checks.check_test_cells_use_only_their_function(ASSIGNMENT)


def test_wrong_implementation_bank_is_complete():
    checks.check_bank(ASSIGNMENT, min_entries=8)


def test_the_bank_covers_every_graded_function():
    functions = set(checks.tasks_of(checks.source_notebook(ASSIGNMENT)))
    assert {w.function for w in WRONG} == functions


@pytest.fixture(scope="module")
def graded(tmp_path_factory):
    source, release = checks.source_notebook(ASSIGNMENT), checks.release_notebook(ASSIGNMENT)
    return checks.grade_assignment(
        ASSIGNMENT,
        tmp_path_factory.mktemp("grading") / "course",
        extra={"alternatives": checks.fill_release(release, source, ALTERNATIVES)},
        pack=True,  # wrong variants of different functions share a submission (fast)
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
def test_the_try_it_cells_run_in_the_graded_notebook(graded):
    """The ungraded cells that use the student's functions run without an error."""
    nb = graded["filled"].notebook
    for cell in nb.cells:
        if cell.cell_type == "code" and cell.id in {
            "try_log_code",
            "try_icc_code",
            "try_square_code",
        }:
            assert not [o for o in cell.outputs if o.get("output_type") == "error"], cell.id
            assert "end pose" in str(cell.outputs) or "exact arc" in str(cell.outputs)
