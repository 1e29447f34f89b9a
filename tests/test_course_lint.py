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
    ],
    "import-grader": [
        ("from robotsense import grading", "from robotsense import sensors"),
        ("import robotsense.course.driver", "import robotsense.datasets"),
        ("from robotsense._validate import check", "from robotsense.sensors import precision"),
    ],
    "reach-attribute": [
        ("p = np.ctypeslib", "x = np.linalg.norm([1.0])"),
        ("datasets.os.system('ls')", "x = np.random.default_rng(0)"),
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
        ("a = np.load('f.npy', None, True)", "a = np.load('f.npy')"),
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
    assert set(EXAMPLES) | {"unreadable"} == set(RULES)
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
    checked = [c for c in nb.cells if lint._checked(c)]
    assert any("def " in c.source for c in checked)
    broken = json.loads(json.dumps(nb))
    solution = next(c for c in broken["cells"] if lint._checked(c) and "def " in c["source"])
    solution["source"] += "\nimport sys\n"
    assert [f.rule for f in lint_cells(broken["cells"])] == ["import"]


def test_every_wrong_implementation_of_the_banks_passes():
    sys.path.insert(0, str(REPO / "tests"))
    import wrong_implementations

    sources = [w.source for bank in wrong_implementations.BANK.values() for w in bank]
    assert len(sources) > 100
    refused = [s.splitlines()[0] for s in sources if lint_source(s)]
    assert refused == []


def test_test_cells_and_locked_cells_are_the_instructors():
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
    assert [(f.cell, f.rule) for f in found] == [(3, "import"), (4, "import")]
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
    text = GuardedExecute._lint(nb)
    assert text is not None and text.startswith("import in cell 1 line 1")
    assert NOTES and NOTES[0].startswith("[course] refused (Tampering): import in cell 1")
    nb.cells = [nbformat.v4.new_code_cell("import numpy as np")]
    NOTES.clear()
    assert GuardedExecute._lint(nb) is None and NOTES == []
    # a plain copy of a test cell (its metadata dropped by the intake) is the instructor's
    test = nbformat.v4.new_code_cell("value = getattr(result, 'x')")
    test.metadata["nbgrader"] = {"grade": True, "solution": False, "grade_id": "t"}
    nb.cells = [test, nbformat.v4.new_code_cell(test.source)]
    assert GuardedExecute._lint(nb) is None
    nb.cells[1].source += "\n"
    assert GuardedExecute._lint(nb).startswith("builtin in cell 2 line 1")
