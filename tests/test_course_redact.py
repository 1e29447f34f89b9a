"""The library the student's kernel sees while grading (robotsense.course.redact).

For every assignment: the copy withholds each graded function (and its helpers and the
tables of its module), every module of the copy still imports, every withheld part raises
``Withheld`` whatever is done with it, the withheld functions' source is gone from the
copy's files, and the given and solution cells of the assignment run in it without an
error (what a student's notebook needs of the library is still there). In the bwrap
sandbox the copy is what the kernel finds at the package's own path.
"""

from __future__ import annotations

import ast
import json
import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

import robotsense
from robotsense.course import redact, sandbox
from robotsense.course.lint import graded_names
from robotsense.course.sandbox import bwrap_command, kernel_env, python_binds

ROOT = Path(__file__).resolve().parents[1]
ASSIGNMENTS = sorted(p.name for p in (ROOT / "solutions").iterdir() if p.is_dir())


def _solution(assignment: str) -> dict:
    return json.loads((ROOT / "solutions" / assignment / f"{assignment}.ipynb").read_text())


def _graded(assignment: str) -> set[str]:
    return graded_names(_solution(assignment)["cells"])


def _run(code: str, copy_parent: Path, cwd: Path | None = None) -> subprocess.CompletedProcess:
    env = {"PYTHONPATH": str(copy_parent), "MPLBACKEND": "Agg", "PATH": "/usr/bin:/bin"}
    return subprocess.run(
        [sys.executable, "-c", code],
        env=env,
        cwd=cwd or copy_parent,
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )


@pytest.fixture(scope="module", params=ASSIGNMENTS)
def built(request, tmp_path_factory):
    assignment = request.param
    graded = _graded(assignment)
    dest = tmp_path_factory.mktemp(f"library-{assignment}") / "copy"
    copy = redact.build(graded, dest)
    names = redact.withheld(graded, redact.package_dir())
    return assignment, graded, dest, copy, names


def test_every_graded_function_of_the_library_is_withheld(built):
    assignment, graded, _, _, names = built
    withheld = {name for _, name in names}
    library = {n for m in redact._Index(redact.package_dir()).modules.values() for n in m.defs}
    assert graded, assignment
    assert graded & library <= withheld, sorted((graded & library) - withheld)


def test_the_copy_keeps_no_body_of_a_withheld_function(built):
    _, _, _, copy, names = built
    by_module: dict[str, set[str]] = {}
    for module, name in names:
        by_module.setdefault(module, set()).add(name)
    for module, members in by_module.items():
        rel = Path(*module.split(".")[1:])
        path = copy / rel / "__init__.py" if (copy / rel).is_dir() else copy / f"{rel}.py"
        tree = ast.parse(path.read_text())
        seen = set()
        for node in tree.body:
            if isinstance(node, ast.FunctionDef) and node.name in members:
                seen.add(node.name)
                body = node.body[1:] if ast.get_docstring(node) is not None else node.body
                assert len(body) == 1 and isinstance(body[0], ast.Raise), (module, node.name)
                assert not node.decorator_list, (module, node.name)
            elif isinstance(node, (ast.Assign, ast.AnnAssign)):
                target = node.targets[0] if isinstance(node, ast.Assign) else node.target
                if isinstance(target, ast.Name) and target.id in members:
                    seen.add(target.id)
                    assert "WithheldValue" in ast.unparse(node.value), (module, target.id)
        assert seen == members, (module, members - seen)


def test_every_module_of_the_copy_imports_and_every_withheld_part_refuses_use(built):
    _, _, dest, copy, names = built
    code = textwrap.dedent(
        f"""
        import importlib, pkgutil, robotsense
        assert robotsense.__file__.startswith({str(copy)!r}), robotsense.__file__
        from robotsense._withheld import Withheld
        for info in pkgutil.walk_packages(robotsense.__path__, "robotsense."):
            importlib.import_module(info.name)
        uses = [lambda v: v(), lambda v: v(1.0), lambda v: v["sonar"], lambda v: len(v),
                lambda v: list(v), lambda v: bool(v), lambda v: v + 1, lambda v: v.keys(),
                lambda v: "sonar" in v, lambda v: float(v), lambda v: v == 1, lambda v: hash(v)]
        for module, name in {sorted(names)!r}:
            value = getattr(importlib.import_module(module), name)
            is_function = type(value).__name__ == "function"
            for use in uses[:2] if is_function else uses:
                try:
                    use(value)
                except Withheld as exc:
                    assert name in str(exc) and "withheld" in str(exc)
                else:
                    raise AssertionError(f"{{module}}.{{name}} answered a use")
        print("ok", len({sorted(names)!r}))
        """
    )
    done = _run(code, dest)
    assert done.returncode == 0, done.stderr[-3000:]
    assert done.stdout.startswith("ok"), done.stdout


def test_the_given_and_solution_cells_run_with_the_copy(built, tmp_path):
    """What an honest notebook uses of the library (data sets, simulators, parameter
    classes) is still there: every non-test cell of the solution runs without an error."""
    assignment, _, dest, copy, _ = built
    cells = [
        "".join(c["source"])
        for c in _solution(assignment)["cells"]
        if c["cell_type"] == "code" and not c["metadata"].get("nbgrader", {}).get("grade")
    ]
    (tmp_path / "cells.json").write_text(json.dumps(cells))
    code = textwrap.dedent(
        f"""
        import json, robotsense
        from IPython.core.interactiveshell import InteractiveShell
        assert robotsense.__file__.startswith({str(copy)!r}), robotsense.__file__
        shell = InteractiveShell.instance()
        for i, source in enumerate(json.load(open({str(tmp_path / "cells.json")!r}))):
            result = shell.run_cell(source, silent=True)
            if not result.success:
                error = result.error_in_exec or result.error_before_exec
                raise SystemExit(f"cell {{i}}: {{error!r}}")
        print("ran", len(json.load(open({str(tmp_path / "cells.json")!r}))))
        """
    )
    done = _run(code, dest, cwd=ROOT / "solutions" / assignment)
    assert done.returncode == 0, (done.stdout[-2000:], done.stderr[-3000:])


# ------------------------------------------------------------------ the rules, small
def test_rewrite_keeps_name_and_docstring_and_drops_the_body_and_decorators():
    source = textwrap.dedent(
        '''
        import functools
        TABLE = {"a": 1}

        @functools.lru_cache
        def answer(x: float, *, scale: float = 2.0) -> float:
            """Doc."""
            return TABLE["a"] * x * scale

        def other():
            return 1
        '''
    )
    out = redact.rewrite(source, "pkg.mod", {"answer", "TABLE"})
    tree = ast.parse(out)
    func = next(n for n in tree.body if isinstance(n, ast.FunctionDef) and n.name == "answer")
    assert ast.get_docstring(func) == "Doc."
    assert ast.unparse(func.args) == "*args, **kwargs"
    assert not func.decorator_list and func.returns is None
    assert "return TABLE" not in out and "def other():\n    return 1" in out
    assert "WithheldValue('pkg.mod.TABLE')" in out


def test_a_helper_shared_across_modules_is_kept_unless_a_graded_function_returns_it():
    """wrap_angle (graded in 04) returns _se2.wrap(...): withheld there, kept elsewhere
    (the motion models of 05 use it and a student in 05 may call odometry.wrap_angle)."""
    here = redact.package_dir()
    assert ("robotsense._se2", "wrap") in redact.withheld({"wrap_angle"}, here)
    assert ("robotsense._se2", "wrap") not in redact.withheld(_graded("05_motion_models"), here)


def test_a_check_used_by_a_parameter_class_is_kept():
    """SonarParams checks its temperature with a helper of sensors: 01 withholds
    speed_of_sound, but the class (and so the module) must still load."""
    names = redact.withheld(_graded("01_sensors"), redact.package_dir())
    assert ("robotsense.sensors", "speed_of_sound") in names
    assert ("robotsense.sensors", "_check_temperature") not in names


def test_student_library_is_built_once_and_reused(tmp_path):
    graded = _graded("01_sensors")
    first = redact.student_library(graded, tmp_path)
    mark = first / "_withheld.py"
    stamp = mark.stat().st_mtime_ns
    assert redact.student_library(graded, tmp_path) == first
    assert mark.stat().st_mtime_ns == stamp
    assert redact.student_library(_graded("04_odometry"), tmp_path) != first
    shutil.rmtree(tmp_path)  # the scratch folder of a class is gone; the process is not
    again = redact.student_library(graded, tmp_path)
    assert again == first and (again / "_withheld.py").is_file()


# ------------------------------------------------------------------ in the sandbox
@pytest.mark.skipif(not sandbox.bwrap_works(), reason="bubblewrap cannot run here")
def test_in_the_sandbox_the_package_path_holds_the_copy(tmp_path):
    """The kernel imports the copy from the package's own path, and no file of the
    original (its source or a cached bytecode) is readable there."""
    package = redact.package_dir()
    copy = redact.student_library(_graded("01_sensors"), tmp_path / "lib")
    kernel_dir = tmp_path / "kernel"
    for sub in ("home", "work", "tmp", "ipc"):
        (kernel_dir / sub).mkdir(parents=True)
    probe = textwrap.dedent(
        """
        import inspect, json, os, robotsense.sensors as s
        text = open(s.__file__).read()
        cached = os.path.join(os.path.dirname(s.__file__), "__pycache__")
        print(json.dumps({"file": s.__file__, "withheld": "Withheld" in inspect.getsource(
            s.classify_sensor), "table": "SENSOR_CLASSES[key]" in text,
            "pycache": os.path.isdir(cached)}))
        """
    )
    uid = sandbox.BASE_UID if os.geteuid() == 0 else None
    if uid is not None:
        for folder, dirs, files in os.walk(kernel_dir):
            for name in [folder, *(os.path.join(folder, n) for n in dirs + files)]:
                os.chown(name, uid, uid)
    cmd = bwrap_command(
        [sys.executable, "-c", probe],
        kernel_dir,
        python_binds(),
        uid,
        overlay=(str(copy), str(package)),
    )
    path = os.pathsep.join([str(Path(sys.executable).parent), "/usr/bin"])
    done = subprocess.run(
        cmd, env=kernel_env(kernel_dir, path), capture_output=True, text=True, timeout=120
    )
    assert done.returncode == 0, done.stderr
    seen = json.loads(done.stdout)
    assert seen == {
        "file": str(package / "sensors.py"),
        "withheld": True,
        "table": False,
        "pycache": False,
    }
    assert Path(robotsense.__file__).resolve().parent == package


def test_bwrap_command_refuses_an_overlay_outside_the_bound_folders(tmp_path):
    with pytest.raises(ValueError, match="overlay folder"):
        bwrap_command(["true"], tmp_path / "k", ["/opt/x"], None, overlay=("/a", "/srv/pkg"))


def test_the_command_lists_the_graded_and_withheld_names_of_a_release(capsys):
    release = ROOT / "exercises" / "01_sensors" / "01_sensors.ipynb"
    assert redact.main([str(release)]) == 0
    out = capsys.readouterr().out
    assert "graded functions: accuracy, classify_sensor," in out
    assert "withheld: robotsense.sensors.SENSOR_CLASSES\n" in out
    assert "withheld: robotsense.sensors.tof_distance\n" in out


def test_the_command_names_the_argument_of_an_unreadable_notebook(tmp_path, capsys):
    bad = tmp_path / "bad.ipynb"
    bad.write_text("{not json")
    with pytest.raises(SystemExit) as exc:
        redact.main([str(bad)])
    assert exc.value.code == 2
    assert "notebook: cannot read cells of" in capsys.readouterr().err
