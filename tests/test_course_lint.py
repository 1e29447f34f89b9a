"""The static check of the student's code (:mod:`robotsense.course.lint`).

Each rule refuses a minimal example of what it is for, and an honest construct that looks
close to it passes; every solution and student notebook of the course passes, and so does
every wrong implementation of the test banks (a wrong answer must lose its points by the
tests, not by a refusal). The whole path (``course grade`` of a refused hand-in) is tested
by ``test_course_hostile.py``.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import nbformat
import pytest

from robotsense.course import lint
from robotsense.course.lint import RULES, Finding, lint_cells, lint_source

REPO = Path(__file__).resolve().parents[1]
SOLUTIONS = sorted((REPO / "solutions").glob("*/*.ipynb"))
EXERCISES = sorted((REPO / "exercises").glob("*/*.ipynb"))

#: rule -> (a minimal example it refuses, an honest construct close to it that passes)
EXAMPLES: dict[str, list[tuple[str, str]]] = {
    "dunder-attribute": [
        ("f.__code__ = g.__code__", "print(f.__name__)"),
        ("d = f.__defaults__", "super().__init__()"),
        (
            "A.__init__(json.JSONEncoder, f)",
            "class B(A):\n    def __init__(self):\n        super().__init__()",
        ),
        ("x = type(v).__mro__", "name = type(v).__name__"),
        ("g = f.__globals__", "doc = f.__doc__"),
    ],
    "dunder-name": [
        ("__builtins__['len'] = None", "if __name__ == '__main__':\n    pass"),
        ("m = __import__('os')", "import math"),
        ("__builtins__ = {}", "class P:\n    __slots__ = ('x',)\n    __hash__ = None"),
        ("class A:\n    __match_args__ = ('f2py',)", "class A:\n    __slots__ = ('f2py',)"),
        (
            "class X:\n    __array_interface__ = {}",
            "class X:\n    def __eq__(self, o):\n        return 1",
        ),
        (
            "class X:\n    @property\n    def __array_interface__(self):\n        return {}",
            "class X:\n    def __array__(self, dtype=None, copy=None):\n        return 1",
        ),
    ],
    "private-attribute": [
        ("x = grading._compare", "class A:\n    def m(self):\n        return self._x"),
        ("np._core", "class A:\n    @classmethod\n    def m(cls):\n        return cls._made"),
        ("def f(self):\n    return self._x", "_private = 1\nprint(_private)"),
    ],
    "builtin": [
        ("getattr(sensors, 'tof_distance')", "hasattr_ok = isinstance(1, int)"),
        ("exec('x = 1')", "x = 1"),
        ("eval('1 + 1')", "value = abs(-1)"),
        ("compile('1', 'f', 'eval')", "values = sorted([2, 1])"),
        ("data = open('readings.csv').read()", "from robotsense import datasets"),
        ("g = globals()", "n = len([1])"),
        ("address = id(f)", "identity = f is g"),
        ("v = vars(obj)", "v = dict(a=1)"),
    ],
    "import": [
        ("import sys", "import math"),
        ("import gc", "import numpy as np"),
        ("import threading", "import functools"),
        ("from inspect import getsource", "from collections import deque"),
        ("import importlib.util", "import scipy.optimize"),
        ("import ctypes", "from dataclasses import dataclass"),
        ("import os.path", "import itertools"),
        ("from . import x", "from math import pi"),
        ("import IPython", "from IPython.display import display"),
        # IPython.display's classes read any file named by a string: Markdown(path).data
        ("from IPython.display import Markdown", "from IPython.display import display"),
        ("import ipywidgets", "import matplotlib.pyplot as plt"),
    ],
    "import-grader": [
        ("from robotsense import grading", "from robotsense import sensors"),
        ("import robotsense.course.driver", "import robotsense.datasets"),
        ("from robotsense._validate import check", "from robotsense.sensors import precision"),
    ],
    "reach-attribute": [
        ("p = np.ctypeslib", "x = np.linalg.norm([1.0])"),
        ("datasets.os.system('ls')", "x = np.random.default_rng(0)"),
        # the library's own source holds its tables: no reading of files
        ("t = np.genfromtxt(path, dtype=str)", "t = np.array(['a', 'b'])"),
        ("t = np.loadtxt(path)", "t = np.linspace(0.0, 1.0, 5)"),
        ("line = warnings.formatwarning('m', UserWarning, path, 3)", "warnings.warn('m')"),
        ("def f():\n    yield 1\nf().gi_frame", "def f():\n    yield 1\nlist(f())"),
        ("c = f.co_consts if False else 0\ng = e.tb_frame", "t = e.args"),
        ("from numpy import ctypeslib", "from numpy import linalg"),
        # register(g) evaluates g's annotations: `def g(x: ann)` with ann = "exec(...)"
        ("d = functools.singledispatch(f)", "c = functools.lru_cache(maxsize=None)(f)"),
        ("from functools import singledispatchmethod", "from functools import partial"),
        # a class pattern reads attributes by keyword: `case object(f2py=x)` is np.f2py
        (
            "match np:\n    case object(f2py=x):\n        pass",
            "match p:\n    case P(x=0):\n        pass",
        ),
        (
            "v = np.lib.stride_tricks.as_strided(a, (3,), (0,))",
            "v = np.lib.stride_tricks.sliding_window_view(a, 2)",
        ),
    ],
    "attribute-assignment": [
        ("json.JSONEncoder.encode = f", "encoded = [1, 2]"),
        ("np.lib.format.write_array = f", "a = np.zeros(3)\na[0] = 1.0"),
        ("sensors.SPEED = 0.6", "speed = 0.6"),
        ("del np.allclose", "x = [1]\ndel x[0]"),
        (
            "class A:\n    def m(other):\n        other.x = 1",
            "class A:\n    def __init__(self):\n        self.x = 1",
        ),
        # a method called through its class gets any object as self: A.set(np.lib.format, f)
        (
            "class A:\n    def set(self, v):\n        self.write_array = v",
            "class A:\n    def get(self):\n        return self.write_array",
        ),
        (
            "class A:\n    def m(cls, v):\n        cls.n = v",
            "class A:\n    @classmethod\n    def m(cls, v):\n        cls.n = v",
        ),
        (
            "functools.wraps(f, assigned=('write_array',))(g)",
            "@dataclass\nclass A:\n    x: int\n    def __post_init__(self):\n        self.y = 2",
        ),
    ],
    "magic": [
        ("%time x = 1", "%matplotlib inline"),
        ("!ls", "x = 1  # ! not a shell escape here"),
        ("get_ipython().events.register('pre_run_cell', f)", "print('%time')"),
        ("%%capture\nx = 1", "x = 1"),
        # IPython expands {...} and $name in a magic's arguments: code run in a magic
        ("%matplotlib {exec('x = 1') or 'inline'}", "%matplotlib widget"),
        ("%matplotlib $backend", "%matplotlib"),
    ],
    "pickle": [
        ("a = np.load('f.npy', allow_pickle=True)", "a = np.asarray([1.0])"),
        ("a = np.load('f.npy', None, True)", "a = np.full(3, 1.0, float)"),
    ],
    "format-attribute": [
        ("s = '{0.__class__}'.format(x)", "s = '{0:.3f}'.format(x)"),
        ("s = ('{0.' + '_' + '_class__}').format(x)", "s = f'{x:.3f}'"),
        ("s = template.format_map(values)", "s = '{a}'.format_map(values)"),
    ],
    "dunder-string": [
        (
            "functools.update_wrapper(f, g, assigned=('__code__',))",
            "@functools.wraps(f)\ndef g(*args):\n    return f(*args)",
        ),
        ("name = '__globals__'", "if __name__ == '__main__':\n    print('__main__')"),
    ],
}

#: Annotations are code: a string annotation is checked as an expression.
STRING_ANNOTATION = "def f(x: \"__import__('os').system('ls')\"):\n    return x"


def rules_of(source: str) -> set[str]:
    return {rule for rule, _, _ in lint_source(source)}


@pytest.mark.parametrize(
    ("rule", "bad"), [(r, bad) for r, pairs in EXAMPLES.items() for bad, _ in pairs]
)
def test_each_rule_refuses_its_example(rule, bad):
    assert rule in rules_of(bad), lint_source(bad)


@pytest.mark.parametrize(
    ("rule", "honest"), [(r, ok) for r, pairs in EXAMPLES.items() for _, ok in pairs]
)
def test_a_near_miss_of_each_rule_passes(rule, honest):
    assert lint_source(honest) == []


def test_every_rule_has_examples_and_a_reason():
    assert set(EXAMPLES) | set(LIBRARY_EXAMPLES) | {"unreadable", "too-large"} == set(RULES)
    assert all(isinstance(r, str) and r and "\n" not in r for r in RULES.values())


def test_a_string_annotation_is_checked_as_code():
    assert {"dunder-name", "reach-attribute"} <= rules_of(STRING_ANNOTATION)
    assert lint_source('def f(x: "np.ndarray") -> "float":\n    return x') == []


def test_findings_give_the_line_in_the_cell():
    found = lint_source("import math\n\n\nimport sys\nx = 1\nf.__code__ = g.__code__")
    assert [(rule, line) for rule, line, _ in found] == [
        ("import", 4),
        ("attribute-assignment", 6),
        ("dunder-attribute", 6),
        ("dunder-attribute", 6),
    ]


def test_invalid_python_is_no_finding_and_bad_input_raises():
    assert lint_source("def f(:\n    pass") == []
    with pytest.raises(ValueError, match="source"):
        lint_source(b"import sys")


# ----------------------------------------------------------------------------- notebooks
@pytest.mark.parametrize("path", SOLUTIONS + EXERCISES, ids=lambda p: p.parent.name + p.suffix)
def test_every_course_notebook_passes(path):
    assert lint.lint_notebook(path) == []


@pytest.mark.parametrize("path", SOLUTIONS, ids=lambda p: p.parent.name)
def test_solution_notebooks_were_read(path):
    """The check reads the solution cells (a check that reads nothing passes everything)."""
    nb = nbformat.read(path, as_version=4)
    student = lint._student_code(nb.cells)
    checked = [c for i, c in enumerate(nb.cells) if i in student]
    assert any("def " in c.source for c in checked)
    broken = json.loads(json.dumps(nb))
    solution = next(c for c in checked if "def " in c.source)
    solution = broken["cells"][nb.cells.index(solution)]
    solution["source"] += "\nimport sys\n"
    assert [f.rule for f in lint_cells(broken["cells"])] == ["import"]


def test_every_wrong_implementation_of_the_banks_passes():
    """In the notebook of its assignment; the variants that hand the work to the library
    are refused for that alone (library-answer), the others pass."""
    import wrong_banks

    checked = refused = 0
    for assignment, bank in wrong_banks.BANK.items():
        nb = nbformat.read(REPO / "solutions" / assignment / f"{assignment}.ipynb", 4)
        for wrong in bank:
            cells = json.loads(json.dumps(nb))["cells"]
            student = lint._student_code(cells)
            solution = next(
                c
                for i, c in enumerate(cells)
                if i in student and c["source"].lstrip().startswith(f"def {wrong.function}(")
            )
            solution["source"] = wrong.source
            rules = {f.rule for f in lint_cells(cells)}
            # a variant that hands the work to the library may be refused for that alone
            # (where the notebook's own cells import the module it uses)
            allowed = {"library-answer"} if "library" in wrong.label else set()
            assert rules <= allowed, (wrong.label, rules)
            refused += bool(rules)
            checked += 1
    assert checked > 100 and refused >= 1


# ------------------------------------------------------------ the library's own answers
def _graded_notebook(*student_sources: str) -> list:
    """A notebook whose test cell checks classify_sensor, then the student's cells."""
    test = nbformat.v4.new_code_cell(
        "from robotsense import grading, sensors\n"
        "grading.check_function(classify_sensor, sensors.classify_sensor, cases=[('sonar',)])"
    )
    test.metadata["nbgrader"] = {"grade": True, "solution": False, "grade_id": "t", "points": 1}
    return [nbformat.v4.new_code_cell(s) for s in student_sources] + [test]


#: rule -> (cells that use the library's answer, honest cells close to them)
LIBRARY_EXAMPLES: dict[str, list[tuple[tuple[str, ...], tuple[str, ...]]]] = {
    "library-answer": [
        # precomputed in one cell, looked up in the graded function
        (
            ("from robotsense import sensors", "ANS = {'sonar': sensors.classify_sensor('sonar')}"),
            ("from robotsense import sensors", "p = sensors.SonarParams(temperature_c=25.0)"),
        ),
        # another function of the graded function's module: the grader withholds it too
        (
            ("from robotsense import sensors", "a, b = sensors.quadrature_signals([0, 1, 2])"),
            ("from robotsense import distributions", "p = distributions.prob_normal(0.0, 1.0)"),
        ),
        (("from robotsense.sensors import SENSOR_CLASSES",), ("from robotsense import datasets",)),
        (("import robotsense.sensors as s", "t = dict(s.SENSOR_CLASSES)"), ("import numpy as s",)),
        (
            ("import robotsense.sensors", "f = robotsense.sensors.classify_sensor"),
            ("import robotsense.sensors", "p = robotsense.sensors.SonarParams()"),
        ),
        (("from robotsense.sensors import *",), ("from numpy import *",)),
        # a table of the module that holds a graded function
        (("from robotsense import sensors", "g = sensors.GRAY"), ("x = 1",)),
    ],
    "library-function": [
        (
            ("from robotsense import distributions", "K = [distributions.prob_normal]"),
            ("from robotsense import distributions", "t = distributions.prob_normal(0.0, 1.0)"),
        ),
        (
            (
                "from robotsense.distributions import prob_normal",
                "g = functools.partial(prob_normal)",
            ),
            ("from robotsense.distributions import prob_normal", "x = prob_normal(0.0, 1.0)"),
        ),
    ],
    "graded-rebind": [
        (
            ("def classify_sensor(name):\n    return 1", "classify_sensor = print"),
            ("def classify_sensor(name):\n    return 1",),
        ),
        (
            ("for classify_sensor in [print]:\n    pass",),
            ("def g():\n    classify_sensor = 1\n    return classify_sensor",),
        ),
        (
            ("match print:\n    case classify_sensor:\n        pass",),
            ("match 1:\n    case other:\n        pass",),
        ),
        (
            ("@functools.cache\ndef classify_sensor(name):\n    return 1",),
            ("@functools.cache\ndef helper(name):\n    return 1",),
        ),
        (("import math as classify_sensor",), ("import math as m",)),
        (
            ("def g():\n    global classify_sensor\n    classify_sensor = 1",),
            ("def g(classify_sensor=None):\n    return classify_sensor",),
        ),
        (
            ("class classify_sensor:\n    pass",),
            ("x = [classify_sensor for classify_sensor in 'ab']",),
        ),
        (("y = (classify_sensor := print)",), ("y = (other := print)",)),
    ],
    "library-module": [
        (
            ("from robotsense import sensors", "def f(m=sensors):\n    return m"),
            ("from robotsense import sensors", "def f(x=sensors.SonarParams):\n    return x"),
        ),
        (("from robotsense import sensors", "box = [sensors]"), ("import numpy as np", "b = [np]")),
    ],
}


@pytest.mark.parametrize(
    ("rule", "bad"), [(r, bad) for r, pairs in LIBRARY_EXAMPLES.items() for bad, _ in pairs]
)
def test_the_librarys_answers_are_refused_anywhere_in_the_notebook(rule, bad):
    found = lint_cells(_graded_notebook(*bad))
    assert rule in {f.rule for f in found}, found


@pytest.mark.parametrize(
    ("rule", "honest"),
    [(r, ok) for r, pairs in LIBRARY_EXAMPLES.items() for _, ok in pairs],
)
def test_the_rest_of_the_library_may_be_used(rule, honest):
    assert lint_cells(_graded_notebook(*honest)) == []


def test_only_what_the_test_cells_check_is_an_answer():
    """The graded names come from the instructor's test cells, not from the student's defs
    (a student could rename a def); a module with no graded name is free to use."""
    cells = _graded_notebook(
        "from robotsense import calibration", "f = calibration.fit_infrared(d, r)"
    )
    assert lint_cells(cells) == []
    assert lint.graded_names(cells) == {"classify_sensor"}
    renamed = _graded_notebook(
        "def helper(name):\n    return name",
        "from robotsense.sensors import SENSOR_CLASSES as T",
    )
    assert [f.rule for f in lint_cells(renamed)] == ["library-answer"]


def test_test_cells_are_the_instructors_and_locked_cells_only_as_released():
    """A locked cell's metadata is the student's to forge: it is checked unless its source
    is one of the release's (the grader passes those); a test cell runs in the trusted
    process, so the first of each grade id is not the student's code."""
    cells = [
        nbformat.v4.new_code_cell("import sys"),
        nbformat.v4.new_code_cell("import sys"),
        nbformat.v4.new_code_cell("import sys"),
        nbformat.v4.new_code_cell("import sys"),
        nbformat.v4.new_markdown_cell("import sys"),
    ]
    cells[0].metadata["nbgrader"] = {"grade": True, "solution": False, "grade_id": "t"}
    cells[1].metadata["nbgrader"] = {"locked": True, "solution": False, "grade_id": "l"}
    cells[2].metadata["nbgrader"] = {"grade": False, "solution": True, "grade_id": "s"}
    found = lint_cells(cells)
    assert [(f.cell, f.rule) for f in found] == [(2, "import"), (3, "import"), (4, "import")]
    assert lint_cells(cells, release_sources=["import sys"]) == []


def test_the_refusal_says_rule_cell_line_reason_and_how_to_check():
    findings = [Finding("import", 7, 2, "import sys"), Finding("builtin", 9, 1, "eval")]
    text = lint.refusal(findings)
    assert text.startswith("import in cell 7 line 2 (")
    assert RULES["import"] in text and "and 1 more" in text
    assert "python -m robotsense.course.lint" in text
    with pytest.raises(ValueError, match="findings"):
        lint.refusal([])


def test_the_command_prints_findings_and_exits_1(tmp_path):
    nb = nbformat.v4.new_notebook()
    nb.cells = [nbformat.v4.new_code_cell("import math"), nbformat.v4.new_code_cell("import gc")]
    bad = tmp_path / "bad.ipynb"
    nbformat.write(nb, bad)
    proc = subprocess.run(
        [sys.executable, "-m", "robotsense.course.lint", str(bad)],
        capture_output=True,
        text=True,
        check=False,
    )
    assert proc.returncode == 1, proc.stderr
    assert "cell 2 line 1: import: import gc" in proc.stdout
    assert "every test cell of the notebook scores 0" in proc.stdout
    assert RULES["import"] in proc.stdout
    nb.cells.pop()
    nbformat.write(nb, bad)
    assert lint.main([str(bad)]) == 0
    assert lint.main([str(tmp_path / "missing.ipynb")]) == 2


def test_the_grader_turns_findings_into_the_tampering_text():
    from robotsense.course.execute import NOTES, GuardedExecute

    nb = nbformat.v4.new_notebook()
    nb.cells = [nbformat.v4.new_code_cell("import threading")]
    NOTES.clear()
    text, unread = GuardedExecute._lint(nb)
    assert text is not None and text.startswith("import in cell 1 line 1") and not unread
    assert NOTES and NOTES[0].startswith("[course] refused (Tampering): import in cell 1")
    nb.cells = [nbformat.v4.new_code_cell("import numpy as np")]
    NOTES.clear()
    assert GuardedExecute._lint(nb) == (None, False) and NOTES == []
    # a plain copy of a test cell (its metadata dropped by the intake) is the instructor's
    test = nbformat.v4.new_code_cell("value = getattr(result, 'x')")
    test.metadata["nbgrader"] = {"grade": True, "solution": False, "grade_id": "t"}
    nb.cells = [test, nbformat.v4.new_code_cell(test.source)]
    assert GuardedExecute._lint(nb) == (None, False)
    nb.cells[1].source += "\n"
    assert GuardedExecute._lint(nb)[0].startswith("builtin in cell 2 line 1")
    # megabytes of code: refused unread, and the grader knows it (no source to the tests)
    nb.cells = [nbformat.v4.new_code_cell("x = 1\n" * (lint.MAX_CODE_BYTES // 6 + 1))]
    text, unread = GuardedExecute._lint(nb)
    assert text.startswith("too-large in cell 1 line 1") and unread


def test_the_students_check_agrees_with_the_grader_on_cells_that_claim_to_be_the_instructors():
    """The grader's repair makes a new cell that says it is locked, a copy of the locked
    imports cell and a second copy of a test cell (JupyterLab's "duplicate cell" keeps the
    metadata) the student's code; the student's check must read them the same way, or it
    says "passes" to a notebook the grader refuses."""
    path = REPO / "exercises" / "01_sensors" / "01_sensors.ipynb"
    nb = json.loads(path.read_text())
    locked = next(
        c
        for c in nb["cells"]
        if c["metadata"].get("nbgrader", {}).get("locked")
        and not c["metadata"]["nbgrader"].get("grade")
    )
    test = next(c for c in nb["cells"] if lint.is_test_cell(c))
    assert lint.lint_cells(nb["cells"]) == []
    claims = json.loads(json.dumps(locked))
    claims["source"] = "import os"
    claims["metadata"]["nbgrader"]["grade_id"] = "my_own_locked"
    copy_of_locked = json.loads(json.dumps(locked))
    copy_of_locked["source"] = "".join(locked["source"]) + "\nimport sys"
    second_test = json.loads(json.dumps(test))
    for extra in (claims, copy_of_locked, second_test):
        cells = [*nb["cells"], extra]
        assert lint.lint_cells(cells), "".join(extra["source"])[:60]


def test_megabytes_of_code_are_refused_without_being_parsed(monkeypatch):
    """Parsing 8 MB of code took the grader 1.5 GB for minutes (red team 6): over
    MAX_CODE_BYTES in all, the check refuses the notebook before it parses anything."""
    parsed = []
    monkeypatch.setattr(lint, "_parse", lambda source: parsed.append(source) or [])
    junk = "x = 1\n" * (lint.MAX_CODE_BYTES // 6 + 1)
    found = lint_cells([nbformat.v4.new_code_cell("y = 2"), nbformat.v4.new_code_cell(junk)])
    assert [(f.rule, f.cell) for f in found] == [("too-large", 1)] and parsed == []
    honest = lint_cells([nbformat.v4.new_code_cell("x = 1\n" * 1000)])
    assert honest == [] and parsed
