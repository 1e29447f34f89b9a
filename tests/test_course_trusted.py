"""The trusted test process (:mod:`robotsense.course.trusted`) and its wire format.

Fast tests without nbgrader: the helper process is the real one
(:class:`~robotsense.course.trusted.TrustedProcess`), the "kernel" is the real driver
(:mod:`robotsense.course.driver`) answering in this process over a namespace the test
fills with a student's functions. The whole path through a sandboxed kernel is tested by
``test_course_every_assignment.py`` and ``test_course_hostile.py``.
"""

from __future__ import annotations

import time
from types import SimpleNamespace

import numpy as np
import pytest

from robotsense import grading
from robotsense.course import driver, wire
from robotsense.course.trusted import SourceIndex, TrustedProcess, free_names


# ----------------------------------------------------------------------------- wire
@pytest.mark.parametrize(
    "value",
    [
        None,
        True,
        3,
        2.5,
        float("nan"),
        -float("inf"),
        "sonar",
        (1, 2.0),
        [1, (2, 3)],
        {"a": 1, 2: [3.0]},
        {1, 2},
        1 + 2j,
        b"\x00\x01",
        np.float64(1.5),
        np.int32(-3),
        np.bool_(True),
        np.arange(6).reshape(2, 3),
        np.array([True, False]),
        np.array(["ab", "c"]),
        np.zeros((2, 0)),
    ],
)
def test_plain_values_cross_the_wire_unchanged(value):
    data = wire.loads(wire.dumps(wire.Encoder().encode(value)))
    back = wire.Decoder().decode(data)
    assert type(back) is type(value)
    if isinstance(value, np.ndarray):
        assert back.dtype == value.dtype and back.shape == value.shape
        assert np.array_equal(back, value)
    elif isinstance(value, float) and np.isnan(value):
        assert np.isnan(back)
    else:
        assert back == value


class _Float(float):
    pass


class _Array(np.ndarray):
    pass


@pytest.mark.parametrize(
    "value",
    [
        _Float(1.0),
        np.zeros(2).view(_Array),
        np.array([object()]),
        object(),
        lambda: 1,
        SimpleNamespace(a=1),
    ],
)
def test_values_that_are_not_plain_data_are_refused(value):
    with pytest.raises(wire.NotPlainData):
        wire.Encoder().encode(value)


@pytest.mark.parametrize(
    "data",
    [
        {"x": 1},
        {"a": "not base64!"},
        {"t": 5},
        {"s": ["O", 1]},
        {"d": [[{"l": []}, 1]]},
        {"r": ["m", "C", [["_private", 1]]]},
        {"g": [1, "PCG64", {}]},
        [1, 2],
    ],
)
def test_malformed_or_refused_encodings_raise_not_plain_data(data):
    with pytest.raises(wire.NotPlainData):
        wire.Decoder().decode(data)


class _Counts(tuple):
    pass


class _Rows(list):
    pass


@pytest.mark.parametrize("value", [_Counts((1, 2)), _Rows([1.5, (2, 3)])])
def test_a_subclass_of_tuple_or_list_stays_a_subclass_across_the_wire(value):
    # A namedtuple or a student's `class Counts(tuple)` is not a tuple for a check of
    # `type(v) is tuple`, in the kernel as here: the stand-in keeps the values, not the type.
    back = wire.Decoder().decode(wire.loads(wire.dumps(wire.Encoder().encode(value))))
    base = tuple if isinstance(value, tuple) else list
    assert type(back) is not base and isinstance(back, base)
    assert type(back).__name__ == type(value).__name__ and base(back) == base(value)


def test_lone_surrogates_from_the_kernel_become_replacement_characters():
    # A message no UTF-8 file can hold must not stop the notebook from being written.
    for text in ['{"t": ["a\\ud800b"]}', '"a\ud800b"']:
        back = wire.Decoder().decode(wire.loads(text))
        assert "\ufffd" in str(back) and "\ud800" not in str(back)
        str(back).encode("utf-8")  # raises if a lone surrogate were left
    assert wire.loads('"\\ud83d\\ude00"') == "\U0001f600"  # a real pair stays


def test_an_object_array_saved_with_pickle_is_refused():
    import base64
    import io

    buffer = io.BytesIO()
    np.save(buffer, np.array([{"a": 1}], dtype=object), allow_pickle=True)
    with pytest.raises(wire.NotPlainData):
        wire.decode_array(base64.b64encode(buffer.getvalue()).decode())


def test_a_dataclass_comes_back_as_a_record_of_its_fields():
    from robotsense.calibration import InfraredFit

    back = wire.Decoder().decode(wire.Encoder().encode(InfraredFit(1.5, 30.0)))
    assert isinstance(back, wire.Record) and (back.a, back.c) == (1.5, 30.0)
    assert grading._compare(InfraredFit(1.5, 30.0), back, 1e-9, 1e-9) is None


# ----------------------------------------------------------------------------- source
def test_free_names_leave_out_what_the_cell_binds_and_the_builtins():
    source = (
        "import numpy as np\nfrom robotsense import grading\n"
        "def f(x):\n    return helper(x) + len(x)\nfor i in range(3):\n    tof_distance(i)\n"
    )
    assert sorted(free_names(source)) == ["helper", "tof_distance"]


def _refused(sources: list[str], name: str) -> str | None:
    index = SourceIndex()
    index.add(sources)
    stand_in = SimpleNamespace()
    view = index.view(name)
    try:
        grading._refuse_library(view if view is not None else stand_in, [], name)
    except AssertionError as exc:
        return str(exc)
    return None


def test_the_static_check_reads_the_definition_from_the_source():
    clean = "import numpy as np\ndef tof_distance(t, speed):\n    return np.asarray(t) * speed / 2"
    assert _refused([clean], "tof_distance") is None
    calls = (
        "from robotsense import sensors\ndef tof_distance(t, speed):\n"
        "    return sensors.tof_distance(t, speed)"
    )
    assert "sensors.tof_distance" in _refused([calls], "tof_distance")
    imported = "from robotsense.sensors import tof_distance"
    assert "library's own function" in _refused([clean, imported], "tof_distance")
    helper = (
        "import robotsense.sensors as rs\ndef _h(t, v):\n    return rs.tof_distance(t, v)\n"
        "def tof_distance(t, speed):\n    return _h(t, speed)"
    )
    assert "robotsense" in _refused([helper], "tof_distance")
    inside = (
        "def tof_distance(t, speed):\n    import robotsense.sensors\n"
        "    return robotsense.sensors.tof_distance(t, speed)"
    )
    assert "imports robotsense.sensors" in _refused([inside], "tof_distance")


def test_data_computed_with_the_library_is_not_delegation():
    cells = [
        "from robotsense import sensors\nreadings = sensors.simulate_infrared([0.1], rng=1)",
        "%time x = 1\ndef fit(d):\n    return readings * d",
    ]
    assert _refused(cells, "fit") is None


# ----------------------------------------------------------------------------- the lane
def test_the_lane_answers_each_request_in_its_next_prompt_and_ends_on_an_empty_one(monkeypatch):
    ns: dict = {}
    exec("def double(x):\n    return 2 * x", ns)  # noqa: S102 - the test's own student code
    monkeypatch.setattr(driver, "_user_ns", lambda: ns)
    requests = [
        wire.dumps({"op": "call", "name": "double", "args": [wire.Encoder().encode(n)],
                    "kwargs": [], "trapped": []})
        for n in (3, 5)
    ] + [""]  # fmt: skip
    prompts: list[str] = []

    def raw_input(prompt: str) -> str:
        prompts.append(prompt)
        return requests[len(prompts) - 1]

    monkeypatch.setattr(driver, "_kernel", lambda: SimpleNamespace(raw_input=raw_input))
    driver.lane("f00d")
    assert len(prompts) == 3, "one prompt to start, one per answered request"
    prefix = driver.LANE + "f00d "
    assert all(p.startswith(prefix) for p in prompts), prompts
    assert prompts[0] == prefix  # nothing answered yet
    answers = [wire.loads(p[len(prefix) :]) for p in prompts[1:]]
    assert [wire.Decoder().decode(a["value"]) for a in answers] == [6, 10], answers


# ----------------------------------------------------------------------------- the process
class _Kernel:
    """The driver in this process, over a namespace of student functions."""

    def __init__(self, monkeypatch, student_source: str) -> None:
        self.ns: dict = {}
        exec(student_source, self.ns)  # noqa: S102 - the test's own student code
        self.callback = None
        monkeypatch.setattr(driver, "_user_ns", lambda: self.ns)
        monkeypatch.setattr(driver, "_kernel", lambda: SimpleNamespace(raw_input=self._raw_input))

    def _raw_input(self, prompt: str) -> str:
        assert prompt.startswith(driver.CALLBACK)
        return self.callback(prompt[len(driver.CALLBACK) :])

    def ask(self, request: str, deadline: float, on_callback) -> dict:
        self.callback = on_callback
        return {"answer": driver.answer(request)}


@pytest.fixture(scope="module")
def helper():
    process = TrustedProcess()
    process.start()
    yield process
    process.stop()


def _run(helper, kernel, test_source: str, student_source: str) -> list:
    helper.begin()
    outputs, gone = helper.run_test(
        test_source,
        3,
        "cell 4 (test)",
        [student_source],
        kernel.ask,
        time.monotonic() + 120,
        "too long",
    )
    assert gone is None
    return outputs


def _errors(outputs: list) -> list[str]:
    return [f"{o['ename']}: {o['evalue']}" for o in outputs if o["output_type"] == "error"]


TOF_TEST = """\
import numpy as np
from robotsense import grading, sensors

grading.check_function(tof_distance, sensors.tof_distance,
                       cases=[(0.01, 343.0), (np.array([1e-3, 2e-3]), 343.0)], name="tof_distance")
for bad in [(-1e-3, 343.0), (1e-3, 0.0)]:
    grading.check_raises(tof_distance, bad, ValueError, reference=sensors.tof_distance)
grading.check_signature(tof_distance, sensors.tof_distance)
grading.check_not_delegating(tof_distance, sensors.tof_distance, cases=[(0.01, 343.0)])
"""
RIGHT_TOF = """\
import numpy as np


def tof_distance(t, speed):
    t, v = np.asarray(t, dtype=float), np.asarray(speed, dtype=float)
    if np.any(t < 0) or np.any(v <= 0):
        raise ValueError("t must be >= 0 and speed > 0")
    d = v * t / 2
    return float(d) if d.ndim == 0 else d
"""


@pytest.mark.parametrize(
    ("student", "expected"),
    [
        (RIGHT_TOF, None),
        (RIGHT_TOF.replace("v * t / 2", "v * t"), "does not match the reference"),
        (RIGHT_TOF.replace("raise ValueError", "raise TypeError"), "should raise ValueError"),
        (
            RIGHT_TOF.replace(
                "def tof_distance(t, speed)", "def tof_distance(time, speed)"
            ).replace("np.asarray(t,", "np.asarray(time,"),
            "the parameters must be",
        ),
        (
            RIGHT_TOF.replace(
                "return float(d) if d.ndim == 0 else d",
                "import robotsense.sensors as s\n    return s.tof_distance(t, speed)",
            ),
            "must not use the robotsense library",
        ),
        (RIGHT_TOF.replace("return float(d)", "return type('F', (float,), {})(d)"), "NotPlainData"),
        (
            RIGHT_TOF.replace("return float(d) if d.ndim == 0 else d", "raise NotImplementedError"),
            "NotImplementedError",
        ),
    ],
    ids=["right", "wrong", "wrong-exception", "signature", "delegates", "float-subclass", "stub"],
)
def test_a_test_cell_runs_in_the_trusted_process(helper, monkeypatch, student, expected):
    outputs = _run(helper, _Kernel(monkeypatch, student), TOF_TEST, student)
    errors = _errors(outputs)
    if expected is None:
        assert not errors, errors
        assert "ok: tof_distance matches the reference" in outputs[0]["text"]
    else:
        assert len(errors) == 1 and expected in errors[0], errors


SAMPLER_TEST = """\
import numpy as np
from robotsense import distributions, grading

def triangle(x):
    return np.maximum(0.0, 1.0 - np.abs(x))

grading.check_sampler(sample_rejection, distributions.sample_rejection,
                      args=(triangle, 1.0, 1.0), mean=0.0, var=1 / 6,
                      name="sample_rejection", seed=11, size=1000)
"""
RIGHT_SAMPLER = """\
import numpy as np


def sample_rejection(f, b, f_max, size=None, rng=None):
    rng = np.random.default_rng() if rng is None else rng
    n = 1 if size is None else int(np.prod(size))
    out = []
    while len(out) < n:
        x = rng.uniform(-b, b, size=2 * n)
        y = rng.uniform(0.0, f_max, size=2 * n)
        out.extend(x[y <= f(x)])
    out = np.array(out[:n])
    return float(out[0]) if size is None else out.reshape(size)
"""


@pytest.mark.parametrize(
    ("student", "expected"),
    [
        (RIGHT_SAMPLER, None),
        (
            RIGHT_SAMPLER.replace(
                "rng = np.random.default_rng() if rng is None else rng",
                "rng = np.random.default_rng(5)",
            ),
            "different seeds",
        ),
        (RIGHT_SAMPLER.replace("y <= f(x)", "y > f(x)"), "sample"),
    ],
    ids=["right", "ignores-rng", "wrong"],
)
def test_a_sampler_gets_its_generator_and_calls_the_tests_function_back(
    helper, monkeypatch, student, expected
):
    outputs = _run(helper, _Kernel(monkeypatch, student), SAMPLER_TEST, student)
    errors = _errors(outputs)
    if expected is None:
        assert not errors, errors
    else:
        assert len(errors) == 1 and expected in errors[0], errors


def test_a_generator_advances_as_the_students_did(helper, monkeypatch):
    student = "def draw(rng):\n    return float(rng.normal())"
    test = (
        "import numpy as np\nrng = np.random.default_rng(3)\nfirst = draw(rng)\n"
        "second = draw(rng)\nref = np.random.default_rng(3)\n"
        "assert (first, second) == (ref.normal(), ref.normal()), (first, second)\nprint('same')"
    )
    outputs = _run(helper, _Kernel(monkeypatch, student), test, student)
    assert not _errors(outputs) and "same" in outputs[0]["text"]


def test_warnings_and_prints_of_the_student_reach_the_cell_on_stdout(helper, monkeypatch):
    student = (
        "import numpy as np\nimport warnings\ndef f(x):\n    print('debug', x)\n"
        "    return float(np.float64(1.0) / np.float64(x))"
    )
    test = (
        "from robotsense import grading\ngrading.check_function(f, lambda x: np.inf, cases=[0.0])"
    )
    test = "import numpy as np\n" + test
    outputs = _run(helper, _Kernel(monkeypatch, student), test, student)
    assert not _errors(outputs), _errors(outputs)
    assert [o["name"] for o in outputs] == ["stdout"]
    assert "debug 0.0" in outputs[0]["text"] and "RuntimeWarning" in outputs[0]["text"]


def test_a_failed_check_is_recorded_message_first_without_grader_frames():
    """The error output the trusted side writes for a failed check is what the student
    reads in the feedback: the checker's message first, at most 15 lines under 80
    characters, no frame of robotsense.grading."""
    from robotsense.course.trusted import _error_output

    def doubled(t, speed):
        return speed * t

    with pytest.raises(AssertionError) as info:
        grading.check_function(
            doubled, lambda t, speed: speed * t / 2, cases=[(0.01, 343.0)], name="tof_distance"
        )
    out = _error_output(info.value, "<cell>", "test cell")
    lines = out["traceback"]
    assert "tof_distance: case 1 of 1 does not match the reference." in lines[0]
    assert len(lines) <= 15 and all(len(line) < 90 for line in lines)
    assert not any("robotsense/grading" in line or "Traceback" in line for line in lines)
    assert out["ename"] == "AssertionError"


def test_hidden_test_feedback_shows_the_wrapped_message_only():
    import nbformat

    from robotsense.course.hidden import HideHiddenTests

    cell = nbformat.v4.new_code_cell(
        "# Hidden tests\n### BEGIN HIDDEN TESTS\nsecret_check()\n### END HIDDEN TESTS\n"
    )
    message = "tof_distance: case 1 of 4 does not match the reference.\n  hint:     " + (
        "your value is twice the expected one " * 4
    )
    cell.metadata["nbgrader"] = {
        "grade": True,
        "solution": False,
        "locked": True,
        "points": 1,
        "grade_id": "tof_distance_hidden_tests",
        "schema_version": 3,
    }
    cell.outputs = [
        nbformat.v4.new_output(
            "error", ename="AssertionError", evalue=message, traceback=["secret_check()"]
        )
    ]
    nb = nbformat.v4.new_notebook(cells=[cell])
    nb, _ = HideHiddenTests().preprocess(nb, {})
    shown = nb.cells[0].outputs[0]["traceback"]
    assert shown[0].startswith("AssertionError: tof_distance: case 1 of 4")
    assert all(len(line) < 80 for line in shown) and len(shown) <= 15
    assert not any("secret_check" in line for line in shown)


def test_hidden_test_feedback_counts_the_passing_cases_instead_of_showing_them():
    """``ok  f(x) -> y`` of a hidden test would tell its input and the expected answer."""
    import nbformat

    from robotsense.course.hidden import HideHiddenTests

    hidden = nbformat.v4.new_code_cell("### BEGIN HIDDEN TESTS\ncheck()\n### END HIDDEN TESTS\n")
    visible = nbformat.v4.new_code_cell("check()")
    printed = (
        "  ok  speed_of_sound(-273.0) -> 165.86\n  ok  speed_of_sound(20.0) -> 343.2\n"
        "ok: speed_of_sound matches the reference on 2 case(s).\n"
        "  ok  speed_of_sound(-300.0) raised ValueError: temp_c must be above -273.15\n"
    )
    for number, cell in enumerate((hidden, visible)):
        cell.outputs = [nbformat.v4.new_output("stream", name="stdout", text=printed)]
        cell.metadata["nbgrader"] = {
            "grade": True,
            "solution": False,
            "locked": True,
            "points": 1,
            "grade_id": f"t{number}",
            "schema_version": 3,
        }
    nb = nbformat.v4.new_notebook(cells=[hidden, visible])
    nb, _ = HideHiddenTests().preprocess(nb, {})
    shown = nb.cells[0].outputs[0]["text"]
    assert "-273.0" not in shown and "165.86" not in shown and "-300.0" not in shown
    assert shown.splitlines() == [
        "  ok  2 hidden case(s) (inputs and results are not shown)",
        "ok: speed_of_sound matches the reference on 2 case(s).",
        "  ok  1 hidden case(s) (inputs and results are not shown)",
    ]
    assert nb.cells[1].outputs[0]["text"] == printed  # a visible test keeps its lines


@pytest.mark.parametrize(
    ("record", "name"),
    [
        ({"type": "CellTimeout", "message": "Cell execution timed out"}, "StudentCellTimeout"),
        ({"type": "Tampering", "mro": [["builtins", "Exception"]]}, "StudentTampering"),
        ({"type": "SystemExit", "mro": [["builtins", "SystemExit"]]}, "SystemExit"),
        ({"type": "KeyboardInterrupt", "mro": [["builtins", "KeyboardInterrupt"]]}, None),
        ({"type": "Mine", "mro": [["student", "Mine"], ["builtins", "BaseException"]]}, "Mine"),
    ],
)
def test_a_students_exception_never_poses_as_the_graders_or_escapes_the_checkers(record, name):
    """What the kernel reports comes back as an Exception (which the checkers catch and
    report as raised), never under the name of the grader's own errors."""
    from robotsense.course import trusted

    with pytest.raises(Exception) as info:  # not BaseException: the checkers see it
        trusted._raise_from(record, None)
    assert type(info.value).__name__ == (name or record["type"])
    assert type(info.value).__name__ not in trusted.GRADER_LABELS


def test_every_error_name_the_grader_writes_is_a_grader_label():
    """A student's exception may not pose as the grader's own error: GRADER_LABELS must
    hold every ``ename`` that execute.py and trusted.py write into a graded notebook."""
    import ast
    from pathlib import Path

    from robotsense.course import execute, trusted

    written = set()
    for module in (execute, trusted):
        tree = ast.parse(Path(module.__file__).read_text())
        for node in ast.walk(tree):
            if isinstance(node, ast.Call) and getattr(node.func, "id", None) == "_error":
                if node.args and isinstance(node.args[0], ast.Constant):
                    written.add(node.args[0].value)
            if isinstance(node, ast.Dict):
                for key, value in zip(node.keys, node.values, strict=True):
                    if isinstance(key, ast.Constant) and key.value == "ename":
                        if isinstance(value, ast.Constant):
                            written.add(value.value)
    assert {"CellTimeout", "KernelDied", "NotRun", "Tampering"} <= written
    assert written <= trusted.GRADER_LABELS, sorted(written - trusted.GRADER_LABELS)


def test_a_library_function_a_test_passes_is_called_back_where_the_kernel_withholds_it(
    monkeypatch,
):
    """A test may hand a graded task's reference to the student's function (mle_numeric
    gets neg_log_likelihood_gaussian): where the kernel's copy withholds it, the kernel gets
    a stand-in that calls the trusted process's real one; elsewhere the kernel's own."""
    from robotsense import sensors

    arguments = driver._Arguments()
    payload = ["robotsense.sensors:tof_time", 3]
    own = arguments.functions("fn", payload, wire.Decoder(), 0)
    assert own is sensors.tof_time
    monkeypatch.setattr(sensors.tof_time, "__withheld__", True, raising=False)
    stand_in = arguments.functions("fn", payload, wire.Decoder(), 0)
    assert stand_in.__name__ == "test_function_3"
    with pytest.raises(wire.NotPlainData, match="malformed"):
        arguments.functions("fn", "robotsense.sensors:tof_time", wire.Decoder(), 0)
